"""ER-CNN data sets: the paper's Algorithm 2, from training logs to labelled, split images.

Pass 1 replays the logs that ``herrank train --log-episodes`` wrote (``RUN_DIR/episodes/``),
restores each episode's final state, renders the fixed scene camera and names the file
``<distance>.png``, or ``<distance>O.png`` when the episode "opened" (the door's hinge is open by
more than 0.05 rad; for Fetch, the object moved by more than 2 cm), keeping the paper's naming.
Pass 2 loops over the images and groups them 0-4 *from their names* alone, with the same bin
edges as the oracle ranker. The result is ``OUT/images/*.png``, ``OUT/manifest.csv`` (one row per
image) and ``OUT/dataset.json`` (env, edges, histogram, splits, skipped files).
"""

from __future__ import annotations

import csv
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from herrank.errors import UsageError
from herrank.ranking import N_GROUPS, group_by_distance, make_ranker

#: File name of an image: distance (m, 4 decimals), "O" if opened, "-k" if the name was taken.
NAME_RE = re.compile(r"^(?P<distance>\d+\.\d+)(?P<opened>O?)(?:-(?P<dup>\d+))?\.png$")
MANIFEST = "manifest.csv"
META = "dataset.json"
IMAGE_DIR = "images"
SPLITS = ("train", "val", "test")
MANIFEST_FIELDS = ("file", "distance", "opened", "opening", "group", "split", "source_run",
                   "episode", "epoch")


def format_name(distance: float, opened: bool) -> str:
    """The paper's file name: ``0.3127.png``, or ``0.3127O.png`` when opened."""
    if not np.isfinite(distance) or distance < 0:
        raise ValueError(f"distance must be a finite number >= 0, got {distance}")
    return f"{distance:.4f}{'O' if opened else ''}.png"


def parse_name(name: str) -> tuple[float, bool]:
    """``(distance, opened)`` from a file name written by :func:`format_name`."""
    m = NAME_RE.match(Path(name).name)
    if m is None:
        raise ValueError(f"{name!r} is not named <distance>.png or <distance>O.png")
    return float(m["distance"]), bool(m["opened"])


def group_from_name(name: str, edges: Sequence[float]) -> int:
    """Algorithm 2's second pass: 'O' is group 0, else a group 1-4 from the distance."""
    distance, opened = parse_name(name)
    return int(group_by_distance(np.array([opened]), np.array([distance]), edges)[0])


def oracle_edges(env_id: str) -> tuple[float, ...]:
    """The oracle ranker's default bin edges for ``env_id`` (the labels must agree with it)."""
    ranker = make_ranker("oracle", env_id)
    return tuple(ranker.edges)  # type: ignore[union-attr]


def stratified_splits(groups: np.ndarray, fractions: Sequence[float], seed: int) -> np.ndarray:
    """A split name per item, each group divided by ``fractions`` (train, val, test)."""
    f = np.asarray(fractions, dtype=np.float64)
    if f.shape != (3,) or np.any(f < 0) or not np.isclose(f.sum(), 1.0):
        raise UsageError(f"--splits needs 3 fractions >= 0 summing to 1, got {list(fractions)}")
    rng = np.random.default_rng(seed)
    out = np.empty(len(groups), dtype=object)
    for g in np.unique(groups):
        idx = rng.permutation(np.flatnonzero(groups == g))
        n_val = int(round(f[1] * len(idx)))
        n_test = int(round(f[2] * len(idx)))
        out[idx[:n_test]] = "test"
        out[idx[n_test:n_test + n_val]] = "val"
        out[idx[n_test + n_val:]] = "train"
    return out


@dataclass
class EpisodeLog:
    """The logged episodes of one or more runs, concatenated."""

    env_id: str
    sim_state: np.ndarray
    distance: np.ndarray
    opening: np.ndarray
    opened: np.ndarray
    episode: np.ndarray
    epoch: np.ndarray
    source: np.ndarray


def read_episode_logs(runs: Sequence[Path]) -> EpisodeLog:
    """Read ``RUN_DIR/episodes/epoch_*.npz`` of every run (all of one env)."""
    env_ids, parts = set(), []
    for run in runs:
        cfg_path = Path(run) / "config.json"
        if not cfg_path.is_file():
            raise UsageError(f"{run} holds no herrank run (no config.json)")
        env_ids.add(json.loads(cfg_path.read_text())["env_id"])
        files = sorted((Path(run) / "episodes").glob("epoch_*.npz"))
        if not files:
            raise UsageError(f"{run} has no episode logs; train it with --log-episodes")
        for f in files:
            try:
                with np.load(f) as z:
                    parts.append({k: z[k] for k in ("sim_state", "distance", "opening", "opened",
                                                    "episode", "epoch")} | {"source": str(run)})
            except Exception as exc:  # noqa: BLE001 - one bad file is a user-facing error
                raise UsageError(f"cannot read episode log {f}: {type(exc).__name__}: {exc}") from None
    if len(env_ids) != 1:
        raise UsageError(f"runs mix envs {sorted(env_ids)}; build one data set per env")
    cat = {k: np.concatenate([p[k] for p in parts]) for k in parts[0] if k != "source"}
    source = np.concatenate([np.full(len(p["episode"]), p["source"], dtype=object) for p in parts])
    return EpisodeLog(env_ids.pop(), source=source, **cat)


def select_episodes(log: EpisodeLog, edges: Sequence[float], max_images: int | None,
                    per_group: int | None, seed: int) -> np.ndarray:
    """Indices of the episodes to render: all, or at most ``per_group`` per oracle group and
    ``max_images`` in all (random, stratified by group)."""
    groups = group_by_distance(log.opened, log.distance, edges)
    rng = np.random.default_rng(seed)
    keep = []
    for g in range(N_GROUPS):
        idx = rng.permutation(np.flatnonzero(groups == g))
        keep.append(idx[:per_group] if per_group else idx)
    chosen = np.concatenate(keep)
    if max_images and len(chosen) > max_images:
        # Stratified: the same fraction of every group.
        frac = max_images / len(chosen)
        chosen = np.concatenate([k[: int(np.ceil(frac * len(k)))] for k in keep])[:max_images]
    return np.sort(chosen)


def build_rank_dataset(runs: Sequence[Path], out: Path, size: int = 256, max_images: int | None = None,
                       per_group: int | None = None, splits: Sequence[float] = (0.7, 0.15, 0.15),
                       seed: int = 0, progress: bool = True, force: bool = False,
                       test_runs: Sequence[Path] = (), quality: str = "full",
                       view: str = "scene") -> dict[str, Any]:
    """Algorithm 2: render the logged final states, name them, group them by name, split them.

    Without ``test_runs`` every image gets a split by ``splits``, stratified by group (images of
    one run then share epochs across splits). With ``test_runs`` (some of ``runs``), every image of
    those runs is a test image and the other runs' images are split into train and val in the
    ratio of ``splits``' first two fractions: the test set is disjoint from training by episode
    and by run (training seed). ``quality`` is the render quality (``full`` or ``lean``,
    :data:`herrank.vision.render.QUALITIES`), recorded so that a ranker renders as its data did.

    Returns the ``dataset.json`` content (histogram, split counts, skipped files, ...).
    """
    from PIL import Image

    from herrank.vision.render import SceneRenderer

    out = Path(out)
    if (out / MANIFEST).exists() and not force:
        raise UsageError(f"{out} already holds a data set; pass --force to replace it")
    held_out = {str(r) for r in test_runs}
    if held_out - {str(r) for r in runs}:
        raise UsageError(f"--test-run {sorted(held_out - {str(r) for r in runs})} is not among --from-run")
    if held_out and held_out == {str(r) for r in runs}:
        raise UsageError("--test-run holds out every run: no training images would be left")
    log = read_episode_logs(runs)
    edges = oracle_edges(log.env_id)
    chosen = select_episodes(log, edges, max_images, per_group, seed)
    if len(chosen) == 0:
        raise UsageError("no logged episodes to render")
    image_dir = out / IMAGE_DIR
    if image_dir.exists() and force:
        for p in image_dir.glob("*.png"):
            p.unlink()
    image_dir.mkdir(parents=True, exist_ok=True)
    renderer = SceneRenderer(log.env_id, size, quality, view)
    rows: dict[str, dict[str, Any]] = {}
    try:
        # Pass 1: replay the logs, render each episode's end, name it by distance (+ "O").
        for i in tqdm(chosen, desc="render", unit="img", disable=not progress, dynamic_ncols=True):
            name = format_name(float(log.distance[i]), bool(log.opened[i]))
            k = 0
            while (image_dir / name).exists():
                k += 1
                name = name.split("-")[0].removesuffix(".png") + f"-{k}.png"
            Image.fromarray(renderer.render(log.sim_state[i])).save(image_dir / name)
            rows[name] = {"distance": float(log.distance[i]), "opened": int(log.opened[i]),
                          "opening": float(log.opening[i]), "source_run": str(log.source[i]),
                          "episode": int(log.episode[i]), "epoch": int(log.epoch[i])}
    finally:
        renderer.close()
    # Pass 2: loop over the images and group them from their names alone.
    files, groups, skipped = [], [], []
    for p in sorted(image_dir.glob("*.png")):
        try:
            groups.append(group_from_name(p.name, edges))
            files.append(p.name)
        except ValueError as exc:
            skipped.append({"file": p.name, "why": str(exc)})
    if held_out:
        source = np.array([rows.get(f, {}).get("source_run", "") for f in files], dtype=object)
        test = np.isin(source, list(held_out))
        split = np.full(len(files), "test", dtype=object)
        a, b = float(splits[0]), float(splits[1])
        split[~test] = stratified_splits(np.asarray(groups)[~test], (a / (a + b), b / (a + b), 0.0), seed)
    else:
        split = stratified_splits(np.asarray(groups), splits, seed)
    with open(out / MANIFEST, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=MANIFEST_FIELDS)
        w.writeheader()
        for f, g, s in zip(files, groups, split, strict=True):
            extra = rows.get(f, {"distance": parse_name(f)[0], "opened": int(parse_name(f)[1]),
                                 "opening": "", "source_run": "", "episode": "", "epoch": ""})
            w.writerow({"file": f, "group": g, "split": s, **extra})
    garr = np.asarray(groups)
    meta = {
        "task": "rank", "env_id": log.env_id, "edges": list(edges), "image_size": size,
        "render_quality": quality, "view": view, "opening": "hinge_angle_rad" if log.env_id.startswith("herrank/AuboDoor") else "object_displacement_m",
        "n_images": len(files), "runs": [str(r) for r in runs],
        "histogram": [int(np.sum(garr == k)) for k in range(N_GROUPS)],
        "splits": {s: [int(np.sum((garr == k) & (split == s))) for k in range(N_GROUPS)]
                   for s in SPLITS},
        "logged_episodes": len(log.episode), "seed": seed, "skipped": skipped,
        "split_by": "run" if held_out else "image", "test_runs": sorted(held_out),
    }
    (out / META).write_text(json.dumps(meta, indent=2) + "\n")
    return meta


def format_histogram(meta: dict[str, Any]) -> str:
    """A small table of the group histogram per split."""
    lines = ["group  " + "  ".join(f"{s:>6}" for s in (*SPLITS, "all"))]
    for k in range(N_GROUPS):
        counts = [meta["splits"][s][k] for s in SPLITS] + [meta["histogram"][k]]
        lines.append(f"{k:>5}  " + "  ".join(f"{c:>6}" for c in counts))
    return "\n".join(lines)


@dataclass
class ImageSet:
    """Images of one split, ready for the CNN."""

    images: np.ndarray  # (N, S, S, 3) uint8
    labels: np.ndarray  # (N,) int64
    files: list[str]
    skipped: list[dict[str, str]]


def load_split(data_dir: Path, split: str, input_size: int, n_classes: int,
               progress: bool = False, crop: tuple[int, int, int] | None = None) -> ImageSet:
    """Read one split listed in ``data_dir/manifest.csv``, cropped (see :func:`resize`) and
    resized to ``input_size``.

    Unreadable images and files whose name disagrees with their manifest group are skipped and
    listed in ``ImageSet.skipped`` (never silently dropped).
    """
    data_dir = Path(data_dir)
    meta_path, manifest = data_dir / META, data_dir / MANIFEST
    if not manifest.is_file() or not meta_path.is_file():
        raise UsageError(f"{data_dir} is not a herrank data set (no {MANIFEST} / {META}); "
                         "build one with 'herrank dataset'")
    meta = json.loads(meta_path.read_text())
    with open(manifest, newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r.get("split") == split]
    images, labels, files, skipped = [], [], [], []
    edges = meta.get("edges")
    for r in tqdm(rows, desc=f"load {split}", unit="img", disable=not progress, dynamic_ncols=True):
        path = data_dir / IMAGE_DIR / r["file"]
        try:
            label = int(r["group"])
            if not 0 <= label < n_classes:
                raise ValueError(f"group {label} outside 0..{n_classes - 1}")
            if edges is not None and group_from_name(r["file"], edges) != label:
                raise ValueError(f"named as group {group_from_name(r['file'], edges)}, "
                                 f"listed as {label}")
            images.append(read_image(path, input_size, crop))
        except Exception as exc:  # noqa: BLE001 - every bad file is skipped and reported
            skipped.append({"file": r["file"], "why": f"{type(exc).__name__}: {exc}"})
            continue
        labels.append(label)
        files.append(r["file"])
    arr = np.stack(images) if images else np.zeros((0, input_size, input_size, 3), np.uint8)
    return ImageSet(arr, np.asarray(labels, dtype=np.int64), files, skipped)


def read_image(path: Path, size: int, crop: tuple[int, int, int] | None = None) -> np.ndarray:
    """An RGB image file as ``(size, size, 3)`` uint8 (see :func:`resize`)."""
    from PIL import Image

    with Image.open(path) as im:
        return resize(np.asarray(im.convert("RGB")), size, crop)


def parse_crop(text: str) -> tuple[int, int, int] | None:
    """``"top,left,side"`` (pixels) -> a square crop box; ``""`` -> None (the whole image)."""
    if not text:
        return None
    try:
        top, left, side = (int(x) for x in text.split(","))
    except ValueError:
        raise UsageError(f"--crop must be 'top,left,side' in pixels, got {text!r}") from None
    if top < 0 or left < 0 or side <= 0:
        raise UsageError(f"--crop needs top, left >= 0 and side > 0, got {text!r}")
    return top, left, side


def resize(image: np.ndarray, size: int, crop: tuple[int, int, int] | None = None) -> np.ndarray:
    """Crop the square ``crop = (top, left, side)`` (if given), then area-average (PIL ``BOX``)
    resize an ``(H, W, 3)`` uint8 image to ``size``; the data set loader and the CNN ranker both
    use it, so training and ranking see the same pixels. An image of ``k`` square views side by
    side (``W = k H``, :data:`herrank.vision.render.VIEWS`) becomes ``(size, k size, 3)``, each
    view resized on its own (a crop is for a single view)."""
    h, w = image.shape[:2]
    if w != h and w % h == 0:
        if crop is not None:
            raise UsageError("--crop applies to a single-view image, not to several views side by side")
        return np.concatenate([resize(image[:, i * h:(i + 1) * h], size) for i in range(w // h)], axis=1)
    if crop is not None:
        top, left, side = crop
        if top + side > image.shape[0] or left + side > image.shape[1]:
            raise ValueError(f"crop {crop} exceeds the {image.shape[0]}x{image.shape[1]} image")
        image = image[top:top + side, left:left + side]
    if image.shape[0] == size and image.shape[1] == size:
        return np.ascontiguousarray(image[..., :3])
    from PIL import Image

    return np.asarray(Image.fromarray(image[..., :3]).resize((size, size), Image.Resampling.BOX))
