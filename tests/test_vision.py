"""ER-CNN: naming and grouping, sim states, the data set and manifest, the CNN, fitting, and the
CNN ranker agreeing with the oracle (on a model fitted here; nothing is downloaded)."""

import csv
import json
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import herrank  # noqa: F401  (registers the envs)
from herrank.envs.door import scripted_door_action
from herrank.envs.state import SimStateInfo, get_sim_state, set_sim_state
from herrank.errors import UsageError
from herrank.ranking import DoorOracleRanker
from herrank.replay.episode import Episodes
from herrank.vision.dataset import (
    build_rank_dataset,
    format_name,
    group_from_name,
    load_split,
    parse_name,
    read_image,
    stratified_splits,
)
from herrank.vision.fit import FitConfig, fit_cnn, load_cnn, lr_at, metrics, predict, validate
from herrank.vision.model import PaperCNN, feature_sizes, to_input
from tests.cli_helpers import herrank_cli, one_error_line

DOOR = "herrank/AuboDoor-v0"
EDGES = (0.28, 0.36, 0.44)


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# ----------------------------------------------------------------- naming and grouping
def test_name_round_trip_and_groups_at_the_edges() -> None:
    assert format_name(0.31274, False) == "0.3127.png"
    assert format_name(0.31274, True) == "0.3127O.png"
    assert parse_name("0.3127O.png") == (0.3127, True)
    assert parse_name("0.3127-2.png") == (0.3127, False)
    assert group_from_name("0.9000O.png", EDGES) == 0  # opened beats any distance
    cases = {0.2799: 1, 0.28: 2, 0.3599: 2, 0.36: 3, 0.4399: 3, 0.44: 4, 1.5: 4, 0.0: 1}
    for d, g in cases.items():
        assert group_from_name(format_name(d, False), EDGES) == g, d
    for bad in ("x.png", "0.31.jpg", "O0.31.png", "-0.3.png"):
        with pytest.raises(ValueError):
            parse_name(bad)
    with pytest.raises(ValueError):
        format_name(float("nan"), False)


def test_stratified_splits_keep_every_group_in_proportion() -> None:
    groups = np.repeat(np.arange(5), [100, 40, 20, 20, 20])
    split = stratified_splits(groups, (0.7, 0.15, 0.15), seed=0)
    for g, n in zip(range(5), (100, 40, 20, 20, 20), strict=True):
        sel = split[groups == g]
        assert abs(np.sum(sel == "test") - 0.15 * n) <= 1
        assert abs(np.sum(sel == "val") - 0.15 * n) <= 1


# ----------------------------------------------------------------- the CNN
def test_paper_cnn_shapes() -> None:
    assert feature_sizes(256) == [128, 64, 32, 16, 8, 4]
    x = torch.zeros(2, 3, 256, 256)
    assert PaperCNN(5)(x).shape == (2, 5)
    assert PaperCNN(2, batch_norm=True)(x).shape == (2, 2)
    assert PaperCNN(5)(torch.zeros(1, 3, 64, 64)).shape == (1, 5)
    kernels = [m.kernel_size for m in PaperCNN(5).modules() if isinstance(m, torch.nn.Conv2d)]
    assert kernels == [(20, 20), (15, 15), (10, 10), (1, 1)]
    p = PaperCNN(5).predict_proba(torch.zeros(1, 3, 64, 64))
    assert torch.allclose(p.sum(-1), torch.ones(1))


def test_keypoint_cnn_reads_each_view_and_its_model_file_round_trips(door_data, tmp_path) -> None:
    """The keypoint CNN is built for one input shape of square views side by side, gives every
    keypoint coordinates in [-1, 1] per view (a bright spot moves its keypoint with it), refuses
    other shapes; a fit with ``arch="keypoint"`` writes its shape into model.pt and load_cnn
    rebuilds the same model."""
    from herrank.vision import KeypointCNN

    torch.manual_seed(0)
    net = KeypointCNN(5, (32, 64)).eval()
    assert net(torch.zeros(2, 3, 32, 64)).shape == (2, 5)
    with pytest.raises(ValueError, match="built for"):
        net(torch.zeros(1, 3, 32, 32))
    with pytest.raises(ValueError, match="square views"):
        KeypointCNN(5, (32, 48))
    x = torch.full((1, 3, 32, 64), -0.5)
    coords = net.coordinates(x)
    assert coords.shape == (1, 2, net.keypoints, 2) and coords.abs().max() <= 1.0
    spot = x.clone()
    spot[:, :, 20:26, 32 + 20:32 + 26] = 0.5  # a bright spot in the second view only
    moved = net.coordinates(spot)
    torch.testing.assert_close(moved[:, 0], coords[:, 0])  # the first view's keypoints stay put
    assert not torch.allclose(moved[:, 1], coords[:, 1])
    fit_cnn(door_data, "rank", tmp_path / "fit", FitConfig(epochs=1, batch_size=8, samples_per_epoch=16,
                                                           input_size=32, arch="keypoint", batch_norm=True),
            progress=False, tensorboard=False)
    model, meta = load_cnn(tmp_path / "fit" / "model.pt", task="rank")
    assert isinstance(model, KeypointCNN) and meta["arch"] == "keypoint" and tuple(meta["input_hw"]) == (32, 32)
    saved = torch.load(tmp_path / "fit" / "model.pt", weights_only=False)["state_dict"]
    for k, v in model.state_dict().items():
        torch.testing.assert_close(v, saved[k])
    with pytest.raises(UsageError, match="--arch"):
        fit_cnn(door_data, "rank", tmp_path / "bad", FitConfig(arch="huge"), progress=False, tensorboard=False)


def test_distance_head_is_a_distribution_over_the_groups(door_data, tmp_path) -> None:
    """The distance head's outputs are group log-probabilities: they sum to 1, a confident
    'opened' is group 0, a confident distance falls in its bin; a fit with it round-trips."""
    from herrank.vision.model import DistanceGroups, make_cnn

    head = make_cnn("keypoint", 5, True, (32, 32), "distance", (0.28, 0.36, 0.44))
    assert isinstance(head, DistanceGroups)
    logit = torch.tensor([8.0, -8.0, -8.0, -8.0, -8.0])
    mu = torch.tensor([0.1, 0.1, 0.30, 0.40, 0.60])
    logp = head.group_log_probs(logit, mu, torch.full((5,), 0.005))
    torch.testing.assert_close(logp.exp().sum(-1), torch.ones(5))
    assert logp.argmax(-1).tolist() == [0, 1, 2, 3, 4]
    x = torch.zeros(2, 3, 32, 32)
    _, loss = head.distance_loss(x, torch.tensor([0.3, 0.5]))
    assert torch.isfinite(loss)
    with pytest.raises(ValueError, match="edges"):
        make_cnn("keypoint", 5, True, (32, 32), "distance", (0.3,))
    fit_cnn(door_data, "rank", tmp_path / "fit", FitConfig(epochs=1, batch_size=8, samples_per_epoch=16,
                                                           input_size=32, arch="keypoint", head="distance"),
            progress=False, tensorboard=False)
    model, meta = load_cnn(tmp_path / "fit" / "model.pt", task="rank")
    assert isinstance(model, DistanceGroups) and meta["head"] == "distance"
    assert predict(model, np.zeros((3, 32, 32, 3), np.uint8)).shape == (3,)
    with pytest.raises(UsageError, match="rank task"):
        fit_cnn(door_data, "handle", tmp_path / "h", FitConfig(epochs=1, input_size=32, head="distance"),
                progress=False, tensorboard=False)


def test_one_training_step_lowers_the_loss() -> None:
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    images = rng.integers(0, 60, size=(20, 64, 64, 3), dtype=np.uint8)
    labels = np.arange(20) % 5
    for i, k in enumerate(labels):  # a bright square whose corner tells the class
        images[i, 8 * k:8 * k + 16, 8 * k:8 * k + 16] = 250
    model = PaperCNN(5, batch_norm=True)
    opt = torch.optim.SGD(model.parameters(), lr=0.05)
    x, y = to_input(torch.from_numpy(images)), torch.from_numpy(labels)
    loss0 = torch.nn.functional.cross_entropy(model(x), y)
    opt.zero_grad()
    loss0.backward()
    opt.step()
    loss1 = torch.nn.functional.cross_entropy(model(x), y)
    assert loss1.item() < loss0.item()


def test_metrics_confusion() -> None:
    m = metrics(np.array([0, 0, 1, 2]), np.array([0, 1, 1, 2]), 3)
    assert m["confusion"] == [[1, 1, 0], [0, 1, 0], [0, 0, 1]]
    assert m["accuracy"] == 0.75
    assert m["per_class_accuracy"] == [0.5, 1.0, 1.0]
    assert m["precision"] == [1.0, 0.5, 1.0]


def test_cosine_lr_schedule() -> None:
    cfg = FitConfig(epochs=4, lr=0.1, lr_schedule="cosine")
    assert [round(lr_at(cfg, e), 6) for e in range(4)] == [0.1, 0.085355, 0.05, 0.014645]
    assert lr_at(FitConfig(epochs=4, lr=0.1), 3) == 0.1  # constant is the default
    with pytest.raises(UsageError, match="lr-schedule"):
        validate(FitConfig(lr_schedule="step"))


# ----------------------------------------------------------------- sim states
@pytest.mark.parametrize("env_id", [DOOR, "FetchPush-v4"])
def test_sim_state_restores_the_final_state(env_id: str) -> None:
    from herrank.envs.make import make_goal_env

    env = SimStateInfo(make_goal_env(env_id))
    obs, _ = env.reset(seed=3)
    start = obs["achieved_goal"].copy()
    rng = np.random.default_rng(0)
    for _ in range(env.spec.max_episode_steps):  # type: ignore[union-attr]
        obs, _, term, trunc, info = env.step(rng.uniform(-1, 1, 4))
    assert trunc and "sim_state" in info
    other = make_goal_env(env_id)
    other.reset(seed=11)  # a different door position / object start
    got_start = set_sim_state(other, info["sim_state"])
    np.testing.assert_allclose(got_start, start)
    again = other.unwrapped._get_obs()  # type: ignore[attr-defined]
    for k in ("observation", "achieved_goal", "desired_goal"):
        np.testing.assert_allclose(again[k], obs[k], atol=1e-9, err_msg=k)
    np.testing.assert_allclose(get_sim_state(other, start), info["sim_state"])


# ----------------------------------------------------------------- data set, fit, ranker
def door_states(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Final states after a scripted approach of varying length: every group appears."""
    env = gym.make(DOOR)
    rng = np.random.default_rng(seed)
    out: dict[str, list] = {k: [] for k in ("sim_state", "distance", "opening", "opened")}
    for i in range(n):
        obs, _ = env.reset(seed=seed * 1000 + i)
        start = obs["achieved_goal"].copy()
        info = env.unwrapped._get_info()  # type: ignore[attr-defined]
        if i % 4 == 0:  # scripted: opens the door (group 0)
            for _ in range(25):
                obs, _, _, _, info = env.step(scripted_door_action(obs))
        else:  # drift in a fixed random direction: any distance, door closed
            direction = rng.uniform(-1, 1, 4)
            for _ in range(int(rng.integers(0, 8))):
                obs, _, _, _, info = env.step(direction)
        out["sim_state"].append(get_sim_state(env, start))
        out["distance"].append(info["ee_handle_distance"])
        out["opening"].append(info["hinge_angle"])
        out["opened"].append(info["hinge_angle"] > 0.05)
    env.close()
    return {k: np.asarray(v) for k, v in out.items()}


@pytest.fixture(scope="module")
def door_run(tmp_path_factory) -> Path:
    """A fake run directory whose episode log holds scripted final states of the door env."""
    run = tmp_path_factory.mktemp("door") / "run"
    (run / "episodes").mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"env_id": DOOR}))
    s = door_states(70)
    n = len(s["distance"])
    np.savez(run / "episodes" / "epoch_00001.npz", **s, episode=np.arange(n), epoch=np.ones(n, int))
    return run


@pytest.fixture(scope="module")
def door_data(door_run, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "ds"
    meta = build_rank_dataset([door_run], out, size=48, splits=(0.6, 0.2, 0.2), progress=False)
    assert meta["n_images"] == 70
    return out


def test_dataset_manifest_matches_the_oracle(door_run, door_data) -> None:
    meta = json.loads((door_data / "dataset.json").read_text())
    with np.load(door_run / "episodes" / "epoch_00001.npz") as z:
        oracle = DoorOracleRanker().rank(Episodes(
            np.zeros((70, 2, 20)), np.zeros((70, 2, 3)), np.zeros((70, 1, 3)), np.zeros((70, 1, 4)),
            {"hinge_angle": z["opening"], "ee_handle_distance": z["distance"]}))
    rows = read_rows(door_data / "manifest.csv")
    assert len(rows) == 70 == len(list((door_data / "images").glob("*.png")))
    assert all(h > 0 for h in meta["histogram"]), meta["histogram"]  # every group present
    assert sorted(int(r["group"]) for r in rows) == sorted(oracle.tolist())
    for r in rows:
        assert int(r["group"]) == group_from_name(r["file"], EDGES)
        assert int(r["group"]) == oracle[int(r["episode"])]
        assert r["file"].endswith("O.png") == (float(r["opening"]) > 0.05)
    assert {r["split"] for r in rows} == {"train", "val", "test"}
    ds = load_split(door_data, "train", 48, 5)
    assert ds.images.shape[1:] == (48, 48, 3) and not ds.skipped


def test_dataset_can_hold_out_whole_runs(door_run, tmp_path) -> None:
    """--test-run: every image of the held-out run is a test image and no other image is, so
    test images share no run (and no episode) with training."""
    other = tmp_path / "other"
    shutil.copytree(door_run, other)
    out = tmp_path / "ds"
    meta = build_rank_dataset([door_run, other], out, size=32, splits=(0.6, 0.2, 0.2), progress=False,
                              test_runs=[other])
    rows = read_rows(out / "manifest.csv")
    assert meta["split_by"] == "run" and meta["test_runs"] == [str(other)]
    assert {r["split"] for r in rows if r["source_run"] == str(other)} == {"test"}
    assert {r["split"] for r in rows if r["source_run"] == str(door_run)} == {"train", "val"}
    with pytest.raises(UsageError, match="every run"):
        build_rank_dataset([door_run], tmp_path / "x", size=32, progress=False, test_runs=[door_run])


@pytest.fixture(scope="module")
def door_model(door_data) -> Path:
    """Fit the ER-CNN on the train split; the ranker test reuses it.

    40 epochs: at 25 the oracle agreement passed 0.8 on the host this was written on and was
    0.79 on another (the logged door episodes differ in the last bits between CPUs); at 40 it
    was 0.89 there.
    """
    out = door_data / "fit"
    cfg = FitConfig(epochs=40, batch_size=16, samples_per_epoch=64, lr=3e-3, optimizer="adam",
                    input_size=48, batch_norm=True, balanced=True)
    report = fit_cnn(door_data, "rank", out, cfg, progress=False, tensorboard=False)
    assert (out / "eval_test.json").is_file() and (out / "confusion_test.png").is_file()
    assert len(report["test"]["confusion"]) == 5
    return out / "model.pt"


@pytest.mark.slow
def test_cnn_ranker_sees_the_data_set_pixels_and_learnt_them(door_run, door_data, door_model) -> None:
    """The ranker's render -> crop -> resize path reproduces the data set's pixels exactly, so it
    predicts what the fitted model predicts on the data set; and the fit learnt its training
    images well above chance (balanced over groups).

    Pixels and predictions are compared on one host, so this holds on every host; the scripted
    door states (and with them the fit) differ in the last bits between CPUs, so the learning
    check asks for much less than the fits reach (balanced training accuracy 0.9 to 1.0).
    """
    from herrank.vision.ranker import CNNRanker

    with np.load(door_run / "episodes" / "epoch_00001.npz") as z:
        n = len(z["distance"])
        episodes = Episodes(np.zeros((n, 2, 20)), np.zeros((n, 2, 3)), np.zeros((n, 1, 3)),
                            np.zeros((n, 1, 4)), {"sim_state": z["sim_state"],
                                                  "hinge_angle": z["opening"],
                                                  "ee_handle_distance": z["distance"]})
    ranker = CNNRanker(door_model, DOOR)
    try:
        seen = ranker.images(episodes)
        got = ranker.rank(episodes)
    finally:
        ranker.close()
    rows = read_rows(door_data / "manifest.csv")
    order = [int(r["episode"]) for r in rows]
    stored = np.stack([read_image(door_data / "images" / r["file"], ranker.input_size, ranker.crop)
                       for r in rows])
    np.testing.assert_array_equal(seen[order], stored)
    model, _ = load_cnn(door_model, task="rank")
    np.testing.assert_array_equal(got[order], predict(model, stored))
    train = [i for i, r in enumerate(rows) if r["split"] == "train"]
    labels = np.array([int(rows[i]["group"]) for i in train])
    m = metrics(labels, got[[order[i] for i in train]], 5)
    assert m["balanced_accuracy"] >= 0.6, m


@pytest.mark.slow
def test_train_with_cnn_ranker_logs_agreement(door_model, tmp_path) -> None:
    run = tmp_path / "run"
    r = herrank_cli("train", "--env", DOOR, "--preset", "smoke", "--epochs", "1", "--n-cycles", "2",
                    "--ranker", f"cnn:{door_model}", "--log-episodes", "--run-dir", str(run),
                    "--no-progress", "--no-tensorboard")
    assert r.returncode == 0, r.stderr
    row = read_rows(run / "progress.csv")[-1]
    assert 0.0 <= float(row["rank/cnn_oracle_agreement"]) <= 1.0
    with np.load(run / "episodes" / "epoch_00001.npz") as z:
        assert z["sim_state"].shape[0] == 4 and np.all(z["ranker_group"] >= 0)


def test_fit_resume_continues(door_data, tmp_path) -> None:
    out = tmp_path / "fit"
    cfg = FitConfig(epochs=1, batch_size=8, samples_per_epoch=16, optimizer="adam", input_size=48,
                    batch_norm=True, lr_schedule="cosine")
    fit_cnn(door_data, "rank", out, cfg, progress=False, tensorboard=False)
    fit_cnn(door_data, "rank", out, FitConfig(epochs=2), resume=True, progress=False, tensorboard=False)
    rows = read_rows(out / "progress.csv")
    assert [int(r["epoch"]) for r in rows] == [1, 2]
    # the schedule is a function of the epoch: after resume epoch 2 of 2 runs at lr/2
    assert [float(r["train/lr"]) for r in rows] == [1e-3, 5e-4]
    _, meta = load_cnn(out / "model.pt", "rank")
    assert meta["input_size"] == 48  # the resumed fit kept its own settings


def test_fit_device_is_checked_and_cpu_without_cuda(door_data, tmp_path) -> None:
    """``auto`` trains on CUDA only where torch sees a device; ``cuda`` without one is a
    one-line error before anything is written; an unknown device is refused."""
    from herrank.vision.fit import resolve_device

    assert resolve_device("cpu").type == "cpu"
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(UsageError, match="unknown device"):
        resolve_device("tpu")
    if not torch.cuda.is_available():
        out = tmp_path / "fit"
        one_error_line(herrank_cli("fit-cnn", "--data", str(door_data), "--out", str(out), "--device", "cuda",
                                   "--no-progress", "--epochs", "1"), "no CUDA device")
        assert not out.exists()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_fit_on_cuda_writes_a_cpu_model_and_resumes_on_cpu(door_data, tmp_path) -> None:
    """A fit on the GPU writes CPU tensors: the model loads and predicts on a CPU as the fit
    evaluated it, and the fit resumes on the CPU."""
    out = tmp_path / "fit"
    cfg = FitConfig(epochs=1, batch_size=8, samples_per_epoch=16, optimizer="adam", input_size=48, batch_norm=True)
    report = fit_cnn(door_data, "rank", out, cfg, progress=False, tensorboard=False, device="cuda")
    model, _ = load_cnn(out / "model.pt", "rank")
    assert all(p.device.type == "cpu" for p in model.parameters())
    test = load_split(door_data, "test", 48, 5)
    pred = predict(model, test.images)
    assert float(np.mean(pred == test.labels)) == pytest.approx(report["test"]["accuracy"])
    fit_cnn(door_data, "rank", out, FitConfig(epochs=2), resume=True, progress=False, tensorboard=False, device="cpu")
    assert [int(r["epoch"]) for r in read_rows(out / "progress.csv")] == [1, 2]


# ----------------------------------------------------------------- bad input
@pytest.mark.slow
def test_bad_data_dirs_and_models(door_data, door_model, tmp_path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    one_error_line(herrank_cli("fit-cnn", "--data", str(empty), "--out", str(tmp_path / "f0"), "--no-progress"),
                   "not a herrank data set")
    # A copy whose images are all gone: no readable images.
    import shutil

    gone = tmp_path / "gone"
    shutil.copytree(door_data, gone, ignore=shutil.ignore_patterns("fit"))
    for p in (gone / "images").glob("*.png"):
        p.unlink()
    one_error_line(herrank_cli("fit-cnn", "--data", str(gone), "--out", str(tmp_path / "f1"), "--no-progress"),
                   "no readable images")
    # One class removed from the training split.
    nogroup = tmp_path / "nogroup"
    shutil.copytree(door_data, nogroup, ignore=shutil.ignore_patterns("fit"))
    rows = read_rows(nogroup / "manifest.csv")
    with open(nogroup / "manifest.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(r for r in rows if not (r["group"] == "2" and r["split"] == "train"))
    one_error_line(herrank_cli("fit-cnn", "--data", str(nogroup), "--out", str(tmp_path / "f2"), "--no-progress"),
                   "no training examples")
    # A handle (2-output) task on a rank model: output width mismatch.
    one_error_line(herrank_cli("train", "--env", DOOR, "--ranker", f"cnn:{tmp_path / 'nope.pt'}",
                               "--run-dir", str(tmp_path / "r0")), "does not exist")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a model")
    one_error_line(herrank_cli("train", "--env", DOOR, "--ranker", f"cnn:{bad}",
                               "--run-dir", str(tmp_path / "r1")), "corrupt or unreadable")
    state = torch.load(door_model, weights_only=True)
    state["n_classes"] = 2
    two = tmp_path / "two.pt"
    torch.save(state, two)
    one_error_line(herrank_cli("train", "--env", DOOR, "--ranker", f"cnn:{two}",
                               "--run-dir", str(tmp_path / "r2")), "needs 5")
    one_error_line(herrank_cli("train", "--env", "FetchPush-v4", "--ranker", f"cnn:{door_model}",
                               "--run-dir", str(tmp_path / "r3")), "was fitted on")
    one_error_line(herrank_cli("dataset", "--from-run", str(tmp_path), "--out", str(tmp_path / "d")),
                   "no herrank run")
    assert not (tmp_path / "r1").exists() and not (tmp_path / "r2").exists()


def test_unreadable_and_mislabelled_files_are_skipped_and_reported(door_data, tmp_path) -> None:
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(door_data, copy, ignore=shutil.ignore_patterns("fit"))
    rows = read_rows(copy / "manifest.csv")
    train = [r for r in rows if r["split"] == "train"]
    (copy / "images" / train[0]["file"]).write_bytes(b"garbage")
    wrong = train[1]
    wrong["group"] = str((int(wrong["group"]) + 1) % 5)
    with open(copy / "manifest.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    ds = load_split(copy, "train", 48, 5)
    assert len(ds.skipped) == 2
    assert len(ds.labels) == len(train) - 2
    assert {s["file"] for s in ds.skipped} == {train[0]["file"], wrong["file"]}


@pytest.mark.slow
def test_log_episodes_resume_drops_logs_of_a_killed_epoch(tmp_path) -> None:
    run = tmp_path / "run"
    base = ["--preset", "smoke", "--n-cycles", "2", "--no-progress", "--no-tensorboard"]
    r = herrank_cli("train", "--env", DOOR, "--epochs", "1", "--log-episodes", "--run-dir", str(run), *base)
    assert r.returncode == 0, r.stderr
    stale = run / "episodes" / "epoch_00002.npz"
    stale.write_bytes(b"half-written by a killed epoch")
    r = herrank_cli("train", "--resume", str(run), "--epochs", "2", "--no-progress", "--no-tensorboard")
    assert r.returncode == 0, r.stderr
    with np.load(stale) as z:  # rewritten by the resumed epoch 2
        assert z["episode"].tolist() == [4, 5, 6, 7] and np.all(z["epoch"] == 2)
    r = herrank_cli("train", "--env", "herrank/PointGoal-v0", "--log-episodes", "--run-dir",
                    str(tmp_path / "p"), *base)
    one_error_line(r, "cannot save its sim state")
    assert not (tmp_path / "p").exists()


def test_crop_then_resize_is_the_same_in_loader_and_ranker(tmp_path) -> None:
    from PIL import Image

    from herrank.errors import UsageError
    from herrank.vision.dataset import parse_crop, read_image, resize

    img = np.zeros((64, 64, 3), np.uint8)
    img[16:48, 8:40] = 200
    assert parse_crop("16,8,32") == (16, 8, 32) and parse_crop("") is None
    out = resize(img, 16, parse_crop("16,8,32"))
    assert out.shape == (16, 16, 3) and np.all(out == 200)
    Image.fromarray(img).save(tmp_path / "a.png")
    np.testing.assert_array_equal(read_image(tmp_path / "a.png", 16, (16, 8, 32)), out)
    with pytest.raises(ValueError):
        resize(img, 16, (40, 40, 32))
    with pytest.raises(UsageError):
        parse_crop("1,2")


def test_full_render_is_the_door_camera_and_lean_is_recorded_and_reused(door_run, tmp_path) -> None:
    """``full`` renders the door's scene camera as ``render_camera`` does, bit for bit; ``lean``
    (no shadows, no multisampling) renders other pixels of the same scene; a lean data set
    records its quality, its fitted model carries it, and the CNN ranker renders lean from it."""
    from herrank.vision.ranker import CNNRanker
    from herrank.vision.render import SceneRenderer

    with np.load(door_run / "episodes" / "epoch_00001.npz") as z:
        states = z["sim_state"][:3]
    env = gym.make(DOOR)
    env.reset(seed=0)
    full, lean = SceneRenderer(DOOR, 48, "full"), SceneRenderer(DOOR, 48, "lean")
    try:
        for s in states:
            set_sim_state(env, s)
            reference = env.unwrapped.render_camera("scene_cam", 48, 48)  # type: ignore[attr-defined]
            np.testing.assert_array_equal(full.render(s), reference)
            other = lean.render(s)
            assert other.shape == reference.shape and not np.array_equal(other, reference)
    finally:
        full.close()
        lean.close()
        env.close()
    with pytest.raises(UsageError, match="render quality"):
        SceneRenderer(DOOR, 48, "fancy")
    out = tmp_path / "lean"
    meta = build_rank_dataset([door_run], out, size=32, splits=(0.6, 0.2, 0.2), progress=False, quality="lean")
    assert meta["render_quality"] == "lean"
    fit_cnn(out, "rank", tmp_path / "fit", FitConfig(epochs=1, batch_size=8, samples_per_epoch=16, input_size=32),
            progress=False, tensorboard=False)
    ranker = CNNRanker(tmp_path / "fit" / "model.pt", DOOR)
    try:
        assert ranker.quality == "lean"
        with np.load(door_run / "episodes" / "epoch_00001.npz") as z:
            n = 4
            episodes = Episodes(np.zeros((n, 2, 20)), np.zeros((n, 2, 3)), np.zeros((n, 1, 3)),
                                np.zeros((n, 1, 4)), {"sim_state": z["sim_state"][:n]})
        rows = {int(r["episode"]): r["file"] for r in read_rows(out / "manifest.csv")}
        stored = np.stack([read_image(out / "images" / rows[i], ranker.input_size, ranker.crop) for i in range(n)])
        np.testing.assert_array_equal(ranker.images(episodes), stored)
    finally:
        ranker.close()


def test_near_view_is_centred_on_the_object_start_and_fetch_only() -> None:
    """``side+top+near`` adds a third, close top view whose centre is the object's start: the
    start marker (translucent blue) sits at its centre wherever the object started (resets
    whose objects lie centimetres apart, and starts 6 cm off the object); the door refuses it."""
    from herrank.envs.make import make_goal_env
    from herrank.vision.render import SceneRenderer

    def marker_centre(image: np.ndarray) -> np.ndarray:
        px = image.astype(int)
        blue = px[..., 2] - px[..., 0] > 60
        assert blue.sum() > 20  # the marker is in view
        return np.argwhere(blue).mean(0)

    env = make_goal_env("FetchPush-v4")
    near = SceneRenderer("FetchPush-v4", 64, "flat", "side+top+near")
    try:
        centre = np.array([31.5, 31.5])
        starts = []
        for seed, offset in ((0, (0.0, 0.0)), (1, (0.06, 0.0)), (2, (0.0, 0.06))):
            obs, _ = env.reset(seed=seed)
            start = obs["achieved_goal"] + np.array([*offset, 0.0])  # as if the object had moved
            starts.append(start)
            image = near.render(get_sim_state(env, start))
            assert image.shape == (64, 192, 3)
            np.testing.assert_allclose(marker_centre(image[:, 128:]), centre, atol=1.0)
        assert min(np.linalg.norm(a - b) for i, a in enumerate(starts) for b in starts[i + 1:]) > 0.03
    finally:
        near.close()
        env.close()
    with pytest.raises(UsageError, match="for the Fetch tasks"):
        SceneRenderer(DOOR, 32, "flat", "side+top+near")


def _drawn_bodies(renderer) -> set[str]:  # noqa: ANN001 - a SceneRenderer
    """Names of the bodies whose geoms the renderer's last render drew."""
    import mujoco

    model = renderer.env.unwrapped.model
    scene = renderer._renderer.scene
    out = set()
    for i in range(scene.ngeom):
        g = scene.geoms[i]
        if g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
            out.add(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.geom_bodyid[g.objid])))
    return out


def test_focus_render_draws_only_the_bodies_the_groups_read() -> None:
    """``focus`` draws the tool, last wrist link and door leaf of the door, and the Fetch
    gripper and object with the start marker, where ``flat`` draws the whole scene; the
    near view's marker stays at the image centre, and the picture differs from ``flat``."""
    import mujoco

    from herrank.envs.make import make_goal_env
    from herrank.vision.render import FOCUS_BODIES, SceneRenderer

    env = make_goal_env("FetchPush-v4")
    obs, _ = env.reset(seed=0)
    state = get_sim_state(env, obs["achieved_goal"])
    env.close()
    flat = SceneRenderer("FetchPush-v4", 64, "flat", "side+top+near")
    focus = SceneRenderer("FetchPush-v4", 64, "focus", "side+top+near")
    try:
        for r in (flat, focus):  # stale ids in the free scene slots must not reach the marker geom
            r.render(state)
            for g in r._renderer.scene.geoms:
                g.objtype, g.objid = mujoco.mjtObj.mjOBJ_GEOM, 10**6
        a, b = flat.render(state), focus.render(state)
        assert a.shape == b.shape == (64, 192, 3) and not np.array_equal(a, b)
        assert {"robot0:base_link", "table0", "robot0:shoulder_pan_link"} <= _drawn_bodies(flat)
        assert {*FOCUS_BODIES["fetch"], "object0"} <= _drawn_bodies(focus) <= {*FOCUS_BODIES["fetch"], "object0", "world"}
        near = b[:, 128:].astype(int)
        blue = np.argwhere(near[..., 2] - near[..., 0] > 60)  # the start marker, over the object
        assert len(blue) > 20
        np.testing.assert_allclose(blue.mean(0), [31.5, 31.5], atol=1.5)
    finally:
        flat.close()
        focus.close()
    env = gym.make(DOOR)
    env.reset(seed=0)
    state = get_sim_state(env, np.zeros(3))
    env.close()
    door = SceneRenderer(DOOR, 48, "focus", "side+top")
    try:
        image = door.render(state)
        assert image.shape == (48, 96, 3) and image.any()
        assert _drawn_bodies(door) <= {*FOCUS_BODIES["door"], "world"}
        assert {"tool", "door"} <= _drawn_bodies(door)
    finally:
        door.close()


def test_inference_copy_predicts_as_the_model() -> None:
    """``for_inference`` folds each conv's BatchNorm into it and goes channels-last: the same
    logits up to rounding and the same groups as the model in eval mode, for the keypoint CNN
    with the distance head and for the paper CNN (whose BatchNorms follow ReLUs and stay); the
    model itself keeps its BatchNorms."""
    from herrank.vision.model import for_inference, make_cnn

    torch.manual_seed(0)
    for arch, head, hw, folded in (("keypoint", "distance", (32, 96), True), ("keypoint", "classes", (32, 64), True),
                                   ("paper", "classes", (64, 64), False)):
        model = make_cnn(arch, 5, True, hw, head, (0.1, 0.2, 0.3))
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm2d):  # stats a fit would have left, not the identity
                m.running_mean.uniform_(-1, 1)
                m.running_var.uniform_(0.5, 2.0)
                m.weight.data.uniform_(0.5, 1.5)
                m.bias.data.uniform_(-0.5, 0.5)
        model.eval()
        fast = for_inference(model)
        bns = sum(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules())
        assert bns > 0
        assert sum(isinstance(m, torch.nn.BatchNorm2d) for m in fast.modules()) == (0 if folded else bns)
        images = torch.randint(0, 256, (9, *hw, 3), dtype=torch.uint8)
        with torch.inference_mode():
            want = model(to_input(images))
            got = fast(to_input(images).contiguous(memory_format=torch.channels_last))
        torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-4)
        assert torch.equal(got.argmax(-1), want.argmax(-1))


def test_side_top_view_is_two_door_cameras_and_travels_to_the_ranker(door_run, tmp_path) -> None:
    """``side+top`` renders ``side_cam`` and ``top_cam`` side by side, each bit for bit as
    ``render_camera``; a data set records its view, the fitted model carries it, the CNN ranker
    renders both views and feeds the pixels the loader read; views are resized one by one, and
    a crop of several views is refused."""
    from herrank.vision.dataset import resize
    from herrank.vision.ranker import CNNRanker
    from herrank.vision.render import SceneRenderer

    with np.load(door_run / "episodes" / "epoch_00001.npz") as z:
        states = z["sim_state"][:2]
    env = gym.make(DOOR)
    env.reset(seed=0)
    two = SceneRenderer(DOOR, 40, "full", "side+top")
    try:
        for s in states:
            set_sim_state(env, s)
            image = two.render(s)
            assert image.shape == (40, 80, 3)
            np.testing.assert_array_equal(image[:, :40], env.unwrapped.render_camera("side_cam", 40, 40))  # type: ignore[attr-defined]
            np.testing.assert_array_equal(image[:, 40:], env.unwrapped.render_camera("top_cam", 40, 40))  # type: ignore[attr-defined]
        small = resize(image, 20)
        assert small.shape == (20, 40, 3)
        np.testing.assert_array_equal(small[:, 20:], resize(np.ascontiguousarray(image[:, 40:]), 20))
        with pytest.raises(UsageError, match="single-view"):
            resize(image, 20, (0, 0, 30))
    finally:
        two.close()
        env.close()
    with pytest.raises(UsageError, match="unknown view"):
        SceneRenderer(DOOR, 40, "full", "front")
    out = tmp_path / "views"
    meta = build_rank_dataset([door_run], out, size=32, splits=(0.6, 0.2, 0.2), progress=False, view="side+top")
    assert meta["view"] == "side+top"
    fit_cnn(out, "rank", tmp_path / "fit", FitConfig(epochs=1, batch_size=8, samples_per_epoch=16, input_size=32),
            progress=False, tensorboard=False)
    ranker = CNNRanker(tmp_path / "fit" / "model.pt", DOOR)
    try:
        assert ranker.view == "side+top"
        with np.load(door_run / "episodes" / "epoch_00001.npz") as z:
            n = 3
            episodes = Episodes(np.zeros((n, 2, 20)), np.zeros((n, 2, 3)), np.zeros((n, 1, 3)),
                                np.zeros((n, 1, 4)), {"sim_state": z["sim_state"][:n]})
        rows = {int(r["episode"]): r["file"] for r in read_rows(out / "manifest.csv")}
        stored = np.stack([read_image(out / "images" / rows[i], ranker.input_size, ranker.crop) for i in range(n)])
        assert stored.shape == (n, 32, 64, 3)
        np.testing.assert_array_equal(ranker.images(episodes), stored)
        assert ranker.rank(episodes).shape == (n,)
    finally:
        ranker.close()
