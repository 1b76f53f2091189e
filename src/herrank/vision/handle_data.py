"""Handle-detector data sets: simulated (plain or domain-randomised) end-effector camera frames,
and user folders of photos in the class-per-folder layout (``DIR/handle/*``, ``DIR/no_handle/*``).

Both kinds end up as a herrank data set (``images/<class>/*.png``, ``manifest.csv``,
``dataset.json`` with ``task = "handle"``), so ``herrank fit-cnn --task handle`` trains on either.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from herrank.errors import UsageError
from herrank.vision.dataset import (
    IMAGE_DIR,
    MANIFEST,
    META,
    SPLITS,
    ImageSet,
    read_image,
    stratified_splits,
)
from herrank.vision.handle import CLASS_NAMES, EVIDENCE_FIELDS, LabelRule

HANDLE_FIELDS = ("file", "group", "class", "split", "source", "episode", "env_seed", "step",
                 *EVIDENCE_FIELDS[1:])
#: Episode ``k`` of a data set built with seed ``s`` resets the env with seed ``BASE * (s + 1) + k``.
EPISODE_SEED_BASE = 1_000_000
#: Folder names accepted for each class in a user's photo folder.
FOLDER_ALIASES = {0: ("no_handle", "nohandle", "no-handle", "negative", "neg", "0"),
                  1: ("handle", "positive", "pos", "1")}
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".gif", ".webp", ".tif", ".tiff")


def build_handle_dataset(out: Path, env_id: str = "herrank/AuboDoor-v0", per_class: Sequence[int] = (1484, 1500),
                         randomize: bool = False, policy_run: Path | None = None, size: int = 256,
                         steps: int = 30, every: int = 3, splits: Sequence[float] = (0.7, 0.15, 0.15),
                         seed: int = 0, camera: str = "ee_cam", rule: LabelRule | None = None,
                         progress: bool = True, force: bool = False,
                         max_episodes: int = 20000, split_by: str = "episode") -> dict[str, Any]:
    """Render labelled end-effector frames from approach episodes until each class has its quota.

    Episodes cycle through random actions, the scripted door policy and (with ``policy_run``) a
    trained policy, each from a random start in front of the door. Ambiguous frames (handle partly
    visible) are counted but not kept. Returns the ``dataset.json`` content.

    ``split_by="episode"`` (the default) gives each approach episode one split, drawn with the
    ``splits`` fractions, and resets episode ``k`` with env seed ``EPISODE_SEED_BASE * (seed + 1)
    + k``: test frames then come from episodes, and env seeds, that gave no training frame.
    ``split_by="frame"`` splits the frames, stratified by class, as earlier versions did: frames a
    few steps apart in one episode land on both sides (a near-duplicate test set).
    """
    from PIL import Image

    from herrank.envs.make import make_goal_env
    from herrank.vision.handle import DomainRandomizer, HandleLabeler, approach_frames, check_camera

    out = Path(out)
    if (out / MANIFEST).exists() and not force:
        raise UsageError(f"{out} already holds a data set; pass --force to replace it")
    if len(per_class) != 2 or min(per_class) <= 0:
        raise UsageError(f"need two positive per-class counts (no_handle, handle), got {list(per_class)}")
    env = make_goal_env(env_id)
    u: Any = env.unwrapped
    if not hasattr(u, "render_camera") or not hasattr(u, "handle_position"):
        env.close()
        raise UsageError(f"{env_id} is not a door env; the handle data set needs herrank/AuboDoor-v0")
    try:
        check_camera(u.model, camera)
    except UsageError:
        env.close()
        raise
    policy = None
    modes = ["random", "scripted"]
    if policy_run is not None:
        from herrank.checkpoint import load_policy

        policy = load_policy(policy_run).act
        modes.append("policy")
    image_dir = out / IMAGE_DIR
    if image_dir.exists() and force:
        shutil.rmtree(image_dir)
    for name in CLASS_NAMES:
        (image_dir / name).mkdir(parents=True, exist_ok=True)
    if split_by not in ("episode", "frame"):
        env.close()
        raise UsageError(f"split_by must be 'episode' or 'frame', got {split_by!r}")
    rng = np.random.default_rng(seed)
    split_rng = np.random.default_rng([seed, 1])
    edges = np.cumsum(np.asarray(splits, np.float64))
    labeler = HandleLabeler(u.model, size, camera, rule)
    randomizer = DomainRandomizer(seed=seed, size=size, camera=camera, rule=rule) if randomize else None
    counts = [0, 0]
    ambiguous = 0
    rows: list[dict[str, Any]] = []
    by_mode = {m: [0, 0] for m in modes}
    bar = tqdm(total=int(sum(per_class)), desc="handle frames", unit="img", disable=not progress,
               dynamic_ncols=True)
    try:
        episode = 0
        while (counts[0] < per_class[0] or counts[1] < per_class[1]) and episode < max_episodes:
            mode = modes[episode % len(modes)]
            ep_split = SPLITS[min(int(np.searchsorted(edges, split_rng.random(), side="right")), 2)]
            env_seed = EPISODE_SEED_BASE * (seed + 1) + episode if split_by == "episode" else None
            for fr in approach_frames(env, mode, episode, rng, labeler, policy, steps, every, randomizer,
                                      env_seed=env_seed):
                label = fr.evidence["label"]
                if label < 0:
                    ambiguous += 1
                    continue
                if counts[label] >= per_class[label]:
                    continue
                file = f"{CLASS_NAMES[label]}/{len(rows):05d}.png"
                Image.fromarray(fr.image).save(image_dir / file)
                rows.append({"file": file, "group": label, "class": CLASS_NAMES[label], "source": mode,
                             "episode": episode, "step": fr.step, "episode_split": ep_split,
                             "env_seed": "" if env_seed is None else env_seed,
                             **{k: fr.evidence[k] for k in EVIDENCE_FIELDS[1:]}})
                counts[label] += 1
                by_mode[mode][label] += 1
                bar.update(1)
            episode += 1
    finally:
        bar.close()
        labeler.close()
        if randomizer is not None:
            randomizer.close()
        env.close()
    if min(counts) == 0:
        raise UsageError(f"only one class was rendered ({counts}); check the label rule")
    labels = np.asarray([r["group"] for r in rows])
    if split_by == "episode":
        split = np.array([r.pop("episode_split") for r in rows], dtype=object)
    else:
        for r in rows:
            r.pop("episode_split")
        split = stratified_splits(labels, splits, seed)
    with open(out / MANIFEST, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=HANDLE_FIELDS)
        w.writeheader()
        for r, s in zip(rows, split, strict=True):
            w.writerow({**r, "split": s})
    r_ = rule or LabelRule()
    meta = {"task": "handle", "env_id": env_id, "camera": camera, "image_size": size,
            "randomized": randomize, "class_names": list(CLASS_NAMES), "n_images": len(rows),
            "histogram": counts, "ambiguous_dropped": ambiguous, "episodes": episode,
            "by_source": by_mode, "label_rule": dataclasses.asdict(r_),
            "splits": {s: [int(np.sum((labels == k) & (split == s))) for k in range(2)] for s in SPLITS},
            "policy_run": str(policy_run) if policy_run else None, "seed": seed, "skipped": [],
            "split_by": split_by}
    (out / META).write_text(json.dumps(meta, indent=2) + "\n")
    return meta


def folder_class(name: str) -> int | None:
    """The class index of a photo sub-folder name, or None if it is not a class folder."""
    low = name.lower()
    for label, names in FOLDER_ALIASES.items():
        if low in names:
            return label
    return None


def load_folder(root: Path, input_size: int, crop: tuple[int, int, int] | None = None,
                progress: bool = False) -> ImageSet:
    """A user's photo folder in the class-per-folder layout (``handle/`` and ``no_handle/``).

    Unreadable files are skipped and listed; a folder with fewer than two classes, or with no
    readable image, is a one-line error.
    """
    root = Path(root)
    if not root.is_dir():
        raise UsageError(f"{root} is not a folder of photos")
    classes: dict[int, list[Path]] = {}
    for sub in sorted(p for p in root.iterdir() if p.is_dir()):
        label = folder_class(sub.name)
        if label is not None:
            classes.setdefault(label, []).extend(
                sorted(p for p in sub.rglob("*") if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES))
    found = {CLASS_NAMES[k]: len(v) for k, v in classes.items() if v}
    if len(found) < 2:
        raise UsageError(f"{root} needs images in both class folders (handle/ and no_handle/); "
                         f"found {found or 'none'}")
    images, labels, files, skipped = [], [], [], []
    todo = [(k, p) for k, ps in sorted(classes.items()) for p in ps]
    for label, path in tqdm(todo, desc=f"load {root.name}", unit="img", disable=not progress):
        rel = str(path.relative_to(root))
        try:
            images.append(read_image(path, input_size, crop))
        except Exception as exc:  # noqa: BLE001 - every bad file is skipped and reported
            skipped.append({"file": rel, "why": f"{type(exc).__name__}: {exc}"})
            continue
        labels.append(label)
        files.append(rel)
    if len(set(labels)) < 2:
        raise UsageError(f"{root}: fewer than two classes have readable images "
                         f"({len(skipped)} unreadable files)")
    return ImageSet(np.stack(images), np.asarray(labels, np.int64), files, skipped)


def import_folder(root: Path, out: Path, splits: Sequence[float] = (0.7, 0.15, 0.15), seed: int = 0,
                  size: int = 256, force: bool = False) -> dict[str, Any]:
    """Turn a class-per-folder photo set into a herrank handle data set (resized to ``size``),
    so that ``herrank fit-cnn --task handle`` trains and evaluates on real photos."""
    from PIL import Image

    out = Path(out)
    if (out / MANIFEST).exists() and not force:
        raise UsageError(f"{out} already holds a data set; pass --force to replace it")
    ds = load_folder(root, size)
    for name in CLASS_NAMES:
        (out / IMAGE_DIR / name).mkdir(parents=True, exist_ok=True)
    split = stratified_splits(ds.labels, splits, seed)
    with open(out / MANIFEST, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=HANDLE_FIELDS, restval="")
        w.writeheader()
        for i, (img, label, src) in enumerate(zip(ds.images, ds.labels, ds.files, strict=True)):
            file = f"{CLASS_NAMES[label]}/{i:05d}.png"
            Image.fromarray(img).save(out / IMAGE_DIR / file)
            w.writerow({"file": file, "group": int(label), "class": CLASS_NAMES[label],
                        "split": split[i], "source": f"photo:{src}"})
    meta = {"task": "handle", "env_id": None, "image_size": size, "randomized": False, "real": str(root),
            "class_names": list(CLASS_NAMES), "n_images": len(ds.labels),
            "histogram": [int(np.sum(ds.labels == k)) for k in range(2)],
            "splits": {s: [int(np.sum((ds.labels == k) & (split == s))) for k in range(2)] for s in SPLITS},
            "seed": seed, "skipped": ds.skipped}
    (out / META).write_text(json.dumps(meta, indent=2) + "\n")
    return meta
