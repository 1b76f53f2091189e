"""Handle detector: ground-truth labels on handmade camera poses, the data set and its
manifest, augmentation, online fine-tuning, the gate, and bad input. Nothing is downloaded: the
detectors here are built or fitted in the tests."""

import csv
import json
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest
import torch

import herrank  # noqa: F401  (registers the envs)
from herrank.errors import UsageError
from herrank.vision.augment import augment_batch, make_augmenter, parse_augment
from herrank.vision.fit import PRESETS, FitConfig, fit_cnn, load_cnn, model_payload
from herrank.vision.handle import HandleLabeler, LabelRule, place_tool
from herrank.vision.handle_data import build_handle_dataset, load_folder
from herrank.vision.model import PaperCNN
from herrank.vision.online import OnlineDetector
from tests.cli_helpers import herrank_cli, one_error_line

DOOR = "herrank/AuboDoor-v0"


def aim_camera_at_handle(env, depth: float) -> None:
    """Place the tool so that the ee camera looks straight at the handle from ``depth`` metres."""
    u = env.unwrapped
    cam = u.model.camera("ee_cam").id
    for _ in range(3):  # the tool's orientation is held by IK, so two or three passes converge
        offset = u.data.cam_xpos[cam] - u.ee_position()
        z_cam = u.data.cam_xmat[cam].reshape(3, 3)[:, 2]
        place_tool(env, u.handle_position() + depth * z_cam - offset)


@pytest.fixture()
def door():
    env = gym.make(DOOR)
    env.reset(seed=3)
    labeler = HandleLabeler(env.unwrapped.model, 128)  # type: ignore[attr-defined]
    yield env, labeler
    labeler.close()
    env.close()


def test_label_dead_centre_out_of_view_and_occluded(door) -> None:
    env, labeler = door
    u = env.unwrapped
    rule = LabelRule()
    # Dead centre, 30 cm away: projected at the image centre, fully visible.
    aim_camera_at_handle(env, 0.3)
    ev = labeler.evidence(u.data)
    assert abs(ev["u"] - 64) < 6 and abs(ev["v"] - 64) < 6, ev
    assert ev["in_fov"] == 1 and ev["visible_frac"] > 0.95 and ev["label"] == 1, ev
    # Out of view: 60 cm to the side.
    place_tool(env, u.handle_position() + np.array([-0.3, 0.6, 0.0]))
    ev = labeler.evidence(u.data)
    assert ev["in_fov"] == 0 and ev["visible_px"] == 0 and ev["label"] == 0, ev
    # Occluded: a 10 cm box moved between the camera and the handle (in view, but not visible).
    aim_camera_at_handle(env, 0.3)
    m, d = u.model, u.data
    box = m.geom("chassis").id
    body = m.geom_bodyid[box]
    cam = m.camera("ee_cam").id
    mid = 0.5 * (d.cam_xpos[cam] + u.handle_position())
    m.geom_size[box] = (0.05, 0.05, 0.05)
    m.geom_pos[box] = d.xmat[body].reshape(3, 3).T @ (mid - d.xpos[body])
    mujoco.mj_forward(m, d)
    ev = labeler.evidence(d)
    assert ev["in_fov"] == 1 and ev["full_px"] > rule.min_pixels // 4, ev
    assert ev["visible_px"] < rule.max_negative_pixels and ev["label"] == 0, ev


def test_label_rule_edges() -> None:
    rule = LabelRule(min_pixels=100, min_fraction=0.5, max_negative_pixels=10)
    assert rule.label(100, 200) == 1 and rule.label(99, 100) == -1
    assert rule.label(150, 301) == -1  # visible but mostly occluded: ambiguous
    assert rule.label(500, 500, in_fov=False) == -1  # centre outside the frame: ambiguous
    assert LabelRule(min_pixels=100, require_centre=False).label(500, 500, in_fov=False) == 1
    assert rule.label(9, 100) == 0 and rule.label(10, 100) == -1 and rule.label(0, 0) == 0


@pytest.fixture(scope="module")
def handle_data(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("handle") / "ds"
    meta = build_handle_dataset(out, per_class=(24, 24), size=64, steps=12, every=3, progress=False,
                                rule=LabelRule(min_pixels=10, max_negative_pixels=2))
    assert meta["histogram"] == [24, 24]
    return out


def test_splits_are_disjoint_by_episode_and_env_seed(handle_data) -> None:
    """The default split gives each approach episode one split and its own env seed, so no test
    frame shares an episode or an env seed with a training frame."""
    with open(handle_data / "manifest.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    meta = json.loads((handle_data / "dataset.json").read_text())
    assert meta["split_by"] == "episode"
    split_of: dict[str, set[str]] = {}
    for r in rows:
        split_of.setdefault(r["episode"], set()).add(r["split"])
    assert all(len(v) == 1 for v in split_of.values()), split_of
    seeds = {s: {r["env_seed"] for r in rows if r["split"] == s} for s in ("train", "val", "test")}
    assert not seeds["test"] & seeds["train"] and not seeds["val"] & seeds["train"]
    assert len({r["env_seed"] for r in rows}) == len(split_of)  # one env seed an episode


def test_dataset_is_balanced_with_evidence(handle_data) -> None:
    with open(handle_data / "manifest.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 48
    rule = LabelRule(min_pixels=10, max_negative_pixels=2)
    for r in rows:
        assert (handle_data / "images" / r["file"]).is_file()
        assert r["file"].startswith(r["class"] + "/")
        assert rule.label(int(r["visible_px"]), int(r["full_px"]), r["in_fov"] == "1") == int(r["group"])
        if r["group"] == "1":
            assert r["in_fov"] == "1" and float(r["visible_frac"]) >= 0.5
    assert {r["split"] for r in rows} == {"train", "val", "test"}
    meta = json.loads((handle_data / "dataset.json").read_text())
    assert meta["task"] == "handle" and sum(sum(c) for c in meta["by_source"].values()) == 48


def test_augmentation_keeps_shapes_and_a_centred_handle_in_view() -> None:
    cfg = parse_augment("paper,color_p=0")
    assert cfg is not None and cfg.rotation == 15.0 and cfg.color_p == 0.0
    aug = make_augmenter(cfg)
    torch.manual_seed(0)
    images = np.zeros((32, 64, 64, 3), np.uint8)
    images[:, 22:42, 28:36] = 255  # a bright bar in the centre: the "handle"
    out = augment_batch(aug, images)
    assert out.shape == (32, 3, 64, 64) and out.min() >= -0.5 and out.max() <= 0.5
    bright = (out + 0.5 > 0.5).float().mean(dim=(1, 2, 3)) * 64 * 64 * 3
    assert bool((bright > 0.8 * 20 * 8 * 3).all())  # every copy still shows the handle
    assert not torch.equal(out[0], out[1])  # and the copies differ
    assert parse_augment("none") is None and parse_augment("") is None
    for bad in ("flip=2", "spin=3", "rotation=x", "rotation=-1"):
        with pytest.raises(UsageError):
            parse_augment(bad)


def write_detector(path: Path, bias: tuple[float, float] | None = None) -> Path:
    model = PaperCNN(2, batch_norm=True)
    if bias is not None:  # a detector that always answers one class
        last = [m for m in model.modules() if isinstance(m, torch.nn.Conv2d)][-1]
        with torch.no_grad():
            last.weight.zero_()
            last.bias.copy_(torch.tensor(bias))
    cfg = PRESETS["cpu"]
    torch.save(model_payload(model, cfg, "handle", {"image_size": 256, "env_id": DOOR}, 0.5, 1), path)
    return path


def test_fine_tuning_step_changes_weights_and_lr_decays(tmp_path) -> None:
    det = OnlineDetector(write_detector(tmp_path / "m.pt"), online=True, lr=0.01, decay=0.5,
                         momentum=0.0, steps=1, batch=4, holdout=2, pool=16)
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 255, (12, 128, 128, 3), dtype=np.uint8)
    labels = np.array([0, 1] * 5 + [-1, -1])
    det.observe(frames, labels)
    assert len(det.hold_y) == 2 and det.pool_n == 8  # every 4th frame held out; ambiguous dropped
    before = [p.detach().clone() for p in det.model.parameters()]
    assert det.lr == pytest.approx(0.01)
    det.train()
    assert any(not torch.equal(a, b) for a, b in zip(before, det.model.parameters(), strict=True))
    assert det.lr == pytest.approx(0.01 / (1 + 0.5 * 1))
    det.train()
    det.train()
    assert det.lr == pytest.approx(0.01 / (1 + 0.5 * 3)) and det.sgd_steps == 3
    row = det.log_row()
    assert row["vision/handle_acc_before"] == row["vision/handle_acc_before"]  # not NaN: hold-out full
    det.save(tmp_path)
    model, meta = load_cnn(tmp_path / "handle_detector.pt", "handle")
    assert meta["sgd_steps"] == 3


@pytest.fixture(scope="module")
def door_policy(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("pol") / "run"
    r = herrank_cli("train", "--env", DOOR, "--epochs", "1", "--n-cycles", "1", "--n-batches", "2",
                    "--n-test-rollouts", "1", "--run-dir", str(run), "--no-progress", "--no-tensorboard")
    assert r.returncode == 0, r.stderr
    return run


@pytest.mark.slow
def test_gate_hands_over_only_on_a_positive(door_policy, tmp_path) -> None:
    from herrank.vision.gate import run_gated

    _, oracle = run_gated(door_policy, "oracle", episodes=4, scan_steps=12, push_steps=2, progress=False)
    for r in oracle:
        assert (r.handed_over and r.handover_label == 1) or (not r.handed_over and r.handover_step == 12)
        assert not r.false_handover
    never = write_detector(tmp_path / "never.pt", bias=(5.0, -5.0))
    summary, res = run_gated(door_policy, str(never), episodes=3, scan_steps=5, push_steps=2, progress=False)
    assert summary["handover_rate"] == 0 and summary["success_rate"] == 0
    assert all(r.handover_step == 5 for r in res)
    always = write_detector(tmp_path / "always.pt", bias=(-5.0, 5.0))
    _, res = run_gated(door_policy, str(always), episodes=4, scan_steps=5, push_steps=2, progress=False)
    assert all(r.handed_over and r.handover_step == 0 for r in res)
    # A hand-over with the handle out of view is a false positive and never a success.
    assert all(r.false_handover == (r.start_label == 0) for r in res)
    assert all(not r.success for r in res if r.false_handover)


@pytest.mark.slow
def test_train_with_online_detector_logs_accuracy(tmp_path) -> None:
    det = write_detector(tmp_path / "m.pt")
    run = tmp_path / "run"
    r = herrank_cli("train", "--env", DOOR, "--epochs", "2", "--n-cycles", "2", "--n-batches", "2",
                    "--n-test-rollouts", "1", "--run-dir", str(run), "--no-progress", "--no-tensorboard",
                    "--handle-detector", str(det), "--detector-online", "--detector-holdout", "4",
                    "--detector-every", "10")
    assert r.returncode == 0, r.stderr
    with open(run / "progress.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 and float(rows[-1]["vision/frames"]) > 0
    assert 0.0 <= float(rows[-1]["vision/handle_acc"]) <= 1.0
    # 2 SGD steps per cycle once the pool holds a batch of 16 (the first cycle's 10 frames do not)
    steps = int(float(rows[-1]["vision/sgd_steps"]))
    assert steps in (4, 6, 8), steps
    _, meta = load_cnn(run / "handle_detector.pt", "handle")
    assert meta["sgd_steps"] == steps
    r = herrank_cli("train", "--resume", str(run), "--epochs", "3", "--no-progress", "--no-tensorboard")
    assert r.returncode == 0, r.stderr
    _, meta = load_cnn(run / "handle_detector.pt", "handle")
    assert meta["sgd_steps"] > steps  # resumed from the saved step count and hold-out set


def test_fit_handle_detector_with_augmentation_and_photo_folder(handle_data, tmp_path) -> None:
    from PIL import Image

    photos = tmp_path / "photos"
    for k, name in enumerate(("no_handle", "handle")):
        (photos / name).mkdir(parents=True)
        for i in range(3):
            Image.fromarray(np.full((40, 50, 3), 80 * k + 10 * i, np.uint8)).save(photos / name / f"{i}.jpg")
    (photos / "handle" / "broken.png").write_bytes(b"not an image")
    ds = load_folder(photos, 32)
    assert len(ds.labels) == 6 and ds.skipped and ds.skipped[0]["file"].endswith("broken.png")
    cfg = FitConfig(epochs=2, batch_size=8, samples_per_epoch=32, optimizer="adam", input_size=32,
                    batch_norm=True, balanced=True)
    rep = fit_cnn(handle_data, "handle", tmp_path / "fit", cfg, progress=False, tensorboard=False,
                  eval_sets={"real": photos})
    assert rep["augment"] == "paper" and (tmp_path / "fit" / "augment_grid.png").is_file()
    for key in ("test", "eval:real"):
        assert set(rep[key]) >= {"accuracy", "handle_precision", "handle_recall", "confusion"}
    assert rep["eval:real"]["n"] == 6 and (tmp_path / "fit" / "confusion_real.png").is_file()


@pytest.mark.slow
def test_bad_handle_input(handle_data, tmp_path) -> None:
    one_error_line(herrank_cli("train", "--env", DOOR, "--handle-detector", str(tmp_path / "nope.pt"),
                               "--run-dir", str(tmp_path / "r0")), "does not exist")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"garbage")
    one_error_line(herrank_cli("train", "--env", DOOR, "--handle-detector", str(bad),
                               "--run-dir", str(tmp_path / "r1")), "corrupt or unreadable")
    one_error_line(herrank_cli("train", "--env", "FetchReach-v4", "--handle-detector",
                               str(write_detector(tmp_path / "m.pt")), "--run-dir", str(tmp_path / "r2")),
                   "--handle-detector")
    one_error_line(herrank_cli("run", "--policy", str(tmp_path), "--gate", str(bad)), "corrupt or unreadable")
    one_error_line(herrank_cli("dataset", "--task", "handle", "--camera", "nose_cam", "--out",
                               str(tmp_path / "d")), "no camera 'nose_cam'")
    one_cls = tmp_path / "one"
    (one_cls / "handle").mkdir(parents=True)
    from PIL import Image

    Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(one_cls / "handle" / "a.png")
    one_error_line(herrank_cli("dataset", "--task", "handle", "--from-photos", str(one_cls), "--out",
                               str(tmp_path / "d2")), "both class folders")
    (one_cls / "no_handle").mkdir()
    (one_cls / "no_handle" / "x.png").write_bytes(b"unreadable")
    one_error_line(herrank_cli("fit-cnn", "--task", "handle", "--data", str(handle_data), "--out",
                               str(tmp_path / "f"), "--real", str(one_cls), "--epochs", "1", "--no-progress"),
                   "fewer than two classes have readable images")
    assert not (tmp_path / "r0").exists() and not (tmp_path / "r1").exists()
