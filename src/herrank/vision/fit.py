"""Fit the paper's CNN on a herrank data set: presets, checkpoints and resume, held-out metrics.

``OUT/model.pt`` is the deployable model (best validation accuracy), ``OUT/checkpoints/last.pt``
the resumable state, ``OUT/progress.csv`` and ``OUT/tb`` the per-epoch logs, and
``OUT/eval_test.json`` / ``OUT/confusion_test.png`` the held-out confusion matrix and per-class
accuracy.
"""

from __future__ import annotations

import dataclasses
import json
import math
import random
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from herrank.checkpoint import atomic_torch_save, safe_load
from herrank.core.runtime import set_torch_threads
from herrank.errors import UsageError
from herrank.logger import RunLogger
from herrank.vision.augment import augment_batch, make_augmenter, parse_augment, sample_grid
from herrank.vision.dataset import META, ImageSet, load_split, parse_crop, parse_name
from herrank.vision.fitconfig import PRESETS as PRESETS  # re-exported: callers import it from here
from herrank.vision.fitconfig import FitConfig
from herrank.vision.model import ARCHS, CNN, HEADS, DistanceGroups, make_cnn, to_input

#: Output width of each task's CNN.
TASK_CLASSES = {"rank": 5, "handle": 2}
MODEL_FILE = "model.pt"
LAST = "last.pt"
CNN_FORMAT = 1


def make_optimizer(cfg: FitConfig, params: Any) -> torch.optim.Optimizer:
    """SGD (the paper) or Adam."""
    if cfg.optimizer == "sgd":
        return torch.optim.SGD(params, lr=cfg.lr, momentum=cfg.momentum, weight_decay=cfg.weight_decay)
    if cfg.optimizer == "adam":
        return torch.optim.Adam(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    raise UsageError(f"unknown optimizer {cfg.optimizer!r}; choose sgd or adam")


def lr_at(cfg: FitConfig, epoch: int) -> float:
    """The learning rate of epoch ``epoch`` (0-based): ``constant``, or ``cosine`` annealing from
    ``lr`` to 0 over ``epochs`` (a pure function of the epoch, so resume needs no state)."""
    if cfg.lr_schedule == "cosine":
        return 0.5 * cfg.lr * (1.0 + math.cos(math.pi * epoch / cfg.epochs))
    return cfg.lr


def balanced_accuracy(labels: np.ndarray, pred: np.ndarray, n_classes: int) -> float:
    """Mean per-class recall over the classes present in ``labels``."""
    recalls = [float(np.mean(pred[labels == k] == k)) for k in range(n_classes) if np.any(labels == k)]
    return float(np.mean(recalls)) if recalls else float("nan")


def validate(cfg: FitConfig) -> None:
    """One-line errors for out-of-range settings."""
    for name in ("epochs", "batch_size", "samples_per_epoch", "input_size", "threads"):
        if getattr(cfg, name) <= 0:
            raise UsageError(f"--{name.replace('_', '-')} must be a positive integer, got {getattr(cfg, name)}")
    if cfg.input_size < 32:
        raise UsageError(f"--input-size must be at least 32, got {cfg.input_size}")
    if cfg.lr <= 0:
        raise UsageError(f"--lr must be positive, got {cfg.lr}")
    if cfg.select not in ("accuracy", "balanced"):
        raise UsageError(f"unknown --select {cfg.select!r}; choose accuracy or balanced")
    if cfg.head not in HEADS:
        raise UsageError(f"unknown --head {cfg.head!r}; choose from {', '.join(HEADS)}")
    if cfg.distance_weight < 0:
        raise UsageError(f"--distance-weight must be >= 0, got {cfg.distance_weight}")
    if cfg.arch not in ARCHS:
        raise UsageError(f"unknown --arch {cfg.arch!r}; choose from {', '.join(ARCHS)}")
    if cfg.optimizer not in ("sgd", "adam"):
        raise UsageError(f"unknown optimizer {cfg.optimizer!r}; choose sgd or adam")
    if cfg.lr_schedule not in ("constant", "cosine"):
        raise UsageError(f"unknown --lr-schedule {cfg.lr_schedule!r}; choose constant or cosine")
    parse_crop(cfg.crop)
    if cfg.augment != "auto":
        parse_augment(cfg.augment)


def resolve_augment(cfg: FitConfig, task: str) -> str:
    """``auto`` is the paper's augmentation for the handle detector and none for the ER-CNN
    (the paper augmented only its handle photos)."""
    if cfg.augment != "auto":
        return cfg.augment
    return "paper" if task == "handle" else "none"


def load_eval_set(path: Path, input_size: int, n_classes: int,
                  crop: tuple[int, int, int] | None = None) -> ImageSet:
    """An extra evaluation set: a herrank data set's test split, or a class-per-folder photo
    folder (every readable image)."""
    path = Path(path)
    if (path / META).is_file():
        return load_split(path, "test", input_size, n_classes, crop=crop)
    from herrank.vision.handle_data import load_folder

    if n_classes != 2:
        raise UsageError(f"{path} is not a herrank data set (photo folders are for --task handle)")
    return load_folder(path, input_size, crop)


def resolve_device(device: str) -> torch.device:
    """``cpu``, ``cuda`` (an error where there is none) or ``auto`` (CUDA when present)."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise UsageError("--device cuda: this torch build sees no CUDA device; use --device cpu or auto")
    if device not in ("cpu", "cuda"):
        raise UsageError(f"unknown device {device!r}; choose cpu, cuda or auto")
    return torch.device(device)


@torch.no_grad()
def predict(model: nn.Module, images: np.ndarray, batch: int = 64) -> np.ndarray:
    """Class predictions for ``(N, S, S, 3)`` uint8 images (on the model's device)."""
    model.eval()
    dev = next(model.parameters()).device
    out = [model(to_input(torch.from_numpy(images[i:i + batch]).to(dev))).argmax(-1).cpu().numpy()
           for i in range(0, len(images), batch)]
    return np.concatenate(out) if out else np.zeros(0, np.int64)


def confusion(labels: np.ndarray, pred: np.ndarray, n: int) -> np.ndarray:
    """``(n, n)`` counts, rows = true class, columns = predicted."""
    m = np.zeros((n, n), np.int64)
    np.add.at(m, (labels, pred), 1)
    return m


def metrics(labels: np.ndarray, pred: np.ndarray, n: int) -> dict[str, Any]:
    """Accuracy beside its floor and its balanced form, per-class accuracy (recall), precision
    and the confusion matrix.

    ``majority_class_accuracy`` is what always predicting this set's most common class scores;
    ``balanced_accuracy`` is the mean per-class recall over the classes present (chance: 1/k).
    """
    m = confusion(labels, pred, n)
    support = m.sum(1)
    predicted = m.sum(0)
    recall = [float(m[k, k] / support[k]) if support[k] else None for k in range(n)]
    present = [r for r in recall if r is not None]
    out = {
        "n": int(len(labels)), "accuracy": float(np.trace(m) / max(len(labels), 1)),
        "majority_class_accuracy": float(support.max() / max(len(labels), 1)),
        "balanced_accuracy": float(np.mean(present)) if present else 0.0,
        "per_class_accuracy": recall,
        "precision": [float(m[k, k] / predicted[k]) if predicted[k] else None for k in range(n)],
        "support": support.tolist(), "confusion": m.tolist(),
        "within_one_group": float(np.mean(np.abs(labels - pred) <= 1)) if len(labels) else 0.0,
    }
    if n == 2:  # the handle detector: positive class = handle
        tp, fp, fn = int(m[1, 1]), int(m[0, 1]), int(m[1, 0])
        prec = tp / (tp + fp) if tp + fp else 0.0
        rec = tp / (tp + fn) if tp + fn else 0.0
        out.update({"handle_precision": prec, "handle_recall": rec,
                    "handle_f1": 2 * prec * rec / (prec + rec) if prec + rec else 0.0})
    return out


def plot_confusion(m: np.ndarray, path: Path, title: str) -> None:
    """Confusion matrix heat map with counts."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = m.shape[0]
    rows = m / np.maximum(m.sum(1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(1.1 * n + 2, 1.1 * n + 1.5))
    ax.imshow(rows, cmap="Blues", vmin=0, vmax=1)
    for i in range(n):
        for j in range(n):
            ax.text(j, i, f"{m[i, j]}", ha="center", va="center",
                    color="white" if rows[i, j] > 0.5 else "black")
    ax.set_xticks(range(n))
    ax.set_yticks(range(n))
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _cpu_state(model: nn.Module) -> dict[str, torch.Tensor]:
    """``model``'s weights on the CPU, whatever device it trains on."""
    return {k: v.detach().cpu() for k, v in model.state_dict().items()}


def model_payload(model: CNN, cfg: FitConfig, task: str, meta: dict[str, Any],
                  val_acc: float, epoch: int) -> dict[str, Any]:
    """What ``model.pt`` holds: weights plus everything a ranker needs to use them."""
    return {"format": CNN_FORMAT, "kind": "herrank-cnn", "task": task, "n_classes": model.n_classes,
            "batch_norm": model.batch_norm, "input_size": cfg.input_size, "arch": cfg.arch,
            "head": cfg.head,
            "input_hw": list(getattr(model, "input_hw", (cfg.input_size, cfg.input_size))),
            "image_size": int(meta.get("image_size", cfg.input_size)), "env_id": meta.get("env_id"),
            "render_quality": meta.get("render_quality", "full"), "view": meta.get("view", "scene"),
            "edges": meta.get("edges"), "state_dict": _cpu_state(model), "val_accuracy": val_acc,
            "epoch": epoch, "fit": dataclasses.asdict(cfg)}


def load_cnn(path: str | Path, task: str | None = None) -> tuple[CNN, dict[str, Any]]:
    """A fitted model from ``model.pt``; corrupt files and task mismatches are one-line errors."""
    path = Path(path)
    state = safe_load(path)
    if state.get("kind") != "herrank-cnn":
        raise UsageError(f"{path} is not a herrank CNN model (fit one with 'herrank fit-cnn')")
    n = int(state.get("n_classes", -1))
    if task is not None and n != TASK_CLASSES[task]:
        raise UsageError(f"{path} has {n} outputs; the {task} task needs {TASK_CLASSES[task]}")
    size = int(state.get("input_size", 256))
    hw = state.get("input_hw", (size, size))
    try:
        edges = state.get("edges")
        model = make_cnn(str(state.get("arch", "paper")), n, bool(state.get("batch_norm", False)),
                         (int(hw[0]), int(hw[1])), str(state.get("head", "classes")),
                         tuple(edges) if edges is not None else None)
    except ValueError as exc:
        raise UsageError(f"{path}: {exc}") from None
    try:
        model.load_state_dict(state["state_dict"])
    except (KeyError, RuntimeError) as exc:
        first = str(exc).strip().splitlines()[0][:200]
        raise UsageError(f"{path}: weights do not match the {state.get('arch', 'paper')} CNN: {first}") from None
    model.eval()
    return model, state


def _report_skipped(sets: dict[str, ImageSet]) -> list[dict[str, str]]:
    skipped = [{**s, "split": name} for name, ds in sets.items() for s in ds.skipped]
    if skipped:
        print(f"[herrank] skipped {len(skipped)} unreadable or mislabelled files "
              f"(listed in skipped.json), e.g. {skipped[0]['file']}: {skipped[0]['why']}")
    return skipped


def fit_cnn(data_dir: Path, task: str, out: Path, cfg: FitConfig, resume: bool = False,
            force: bool = False, progress: bool = True, tensorboard: bool = True,
            eval_sets: dict[str, Path] | None = None, device: str = "cpu") -> dict[str, Any]:
    """Train, keep the best model by validation accuracy, evaluate it on the test split and on
    each of ``eval_sets`` (name -> data set or class-per-folder photo folder). ``device``
    (``cpu``, ``cuda``, ``auto``) is where the CNN trains; the files it writes hold CPU
    tensors, and a fit may resume on another device."""
    dev = resolve_device(device)
    if task not in TASK_CLASSES:
        raise UsageError(f"unknown task {task!r}; choose {', '.join(TASK_CLASSES)}")
    validate(cfg)
    n_classes = TASK_CLASSES[task]
    if cfg.head == "distance" and task != "rank":
        raise UsageError("--head distance is for the rank task (its groups are distance bins)")
    data_dir, out = Path(data_dir), Path(out)
    meta_path = data_dir / META
    if not meta_path.is_file():
        raise UsageError(f"{data_dir} is not a herrank data set (no {META}); build one with 'herrank dataset'")
    meta = json.loads(meta_path.read_text())
    if meta.get("task", "rank") != task:
        raise UsageError(f"{data_dir} is a {meta.get('task')!r} data set, not {task!r}")
    last_path = out / "checkpoints" / LAST
    state = None
    if resume:
        state = safe_load(last_path)
        saved = FitConfig(**state["fit"])
        cfg = dataclasses.replace(saved, epochs=cfg.epochs)
    elif ((out / MODEL_FILE).exists() or last_path.exists()) and not force:
        raise UsageError(f"{out} already holds a fitted model; pass --resume or --force")
    set_torch_threads(cfg.threads)
    crop = parse_crop(cfg.crop)
    size = int(meta.get("image_size", 0))
    if crop is not None and size and (crop[0] + crop[2] > size or crop[1] + crop[2] > size):
        raise UsageError(f"--crop {cfg.crop} exceeds the data set's {size}x{size} images")
    sets = {s: load_split(data_dir, s, cfg.input_size, n_classes, progress, crop)
            for s in ("train", "val", "test")}
    extra = {name: load_eval_set(p, cfg.input_size, n_classes, crop)
             for name, p in (eval_sets or {}).items()}
    for name, ds in extra.items():
        if len(ds.labels) == 0:
            raise UsageError(f"evaluation set {name} ({(eval_sets or {})[name]}) has no readable images")
    skipped = _report_skipped({**sets, **{f"eval:{k}": v for k, v in extra.items()}})
    train, val, test = sets["train"], sets["val"], sets["test"]
    for name, ds in sets.items():
        if len(ds.labels) == 0:
            raise UsageError(f"{data_dir}: the {name} split has no readable images")
    missing = [k for k in range(n_classes) if not np.any(train.labels == k)]
    if missing:
        raise UsageError(f"{data_dir}: class(es) {missing} have no training examples")
    out.mkdir(parents=True, exist_ok=True)
    (out / "checkpoints").mkdir(exist_ok=True)
    (out / "skipped.json").write_text(json.dumps(skipped, indent=1) + "\n")

    torch.manual_seed(cfg.seed)
    random.seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    try:
        edges = meta.get("edges")
        model = make_cnn(cfg.arch, n_classes, cfg.batch_norm, tuple(train.images.shape[1:3]),  # type: ignore[arg-type]
                         cfg.head, tuple(edges) if edges is not None else None)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    model.to(dev)
    opt = make_optimizer(cfg, model.parameters())
    epoch, best = 0, -1.0
    if state is not None:
        try:
            model.load_state_dict(state["model"])
            opt.load_state_dict(state["optimizer"])
            epoch, best = int(state["epoch"]), float(state["best_val"])
            rng.bit_generator.state = state["rng"]
            torch.set_rng_state(state["torch_rng"])
        except (KeyError, RuntimeError, ValueError) as exc:
            raise UsageError(f"{last_path} does not match this model: {type(exc).__name__}: {exc}") from None
    train_distance = np.array([parse_name(f)[0] if cfg.head == "distance" else 0.0 for f in train.files],
                              np.float32)
    counts = np.bincount(train.labels, minlength=n_classes).astype(np.float64)
    p = (1.0 / counts[train.labels]) if cfg.balanced else np.ones(len(train.labels))
    p /= p.sum()
    loss_fn = nn.CrossEntropyLoss()
    aug_cfg = parse_augment(resolve_augment(cfg, task))
    augmenter = make_augmenter(aug_cfg) if aug_cfg is not None else None
    if augmenter is not None and not resume:
        show = np.concatenate([np.flatnonzero(train.labels == k)[:2] for k in range(n_classes)])
        sample_grid(train.images[show], augmenter, out / "augment_grid.png",
                    title=f"augmentation {resolve_augment(cfg, task)!r}: {aug_cfg}")
    logger = RunLogger(out, resume_epoch=epoch if resume else None, tensorboard=tensorboard)
    steps = -(-cfg.samples_per_epoch // cfg.batch_size)
    bar = tqdm(total=cfg.epochs * steps, initial=epoch * steps, desc="fit-cnn", unit="batch",
               disable=not progress, dynamic_ncols=True)
    try:
        while epoch < cfg.epochs:
            tic = time.perf_counter()
            lr = lr_at(cfg, epoch)
            for group in opt.param_groups:
                group["lr"] = lr
            model.train()
            losses, correct, seen = [], 0, 0
            for _ in range(steps):
                idx = rng.choice(len(train.labels), size=cfg.batch_size, p=p)
                x = (augment_batch(augmenter, train.images[idx]) if augmenter is not None
                     else to_input(torch.from_numpy(train.images[idx]))).to(dev)
                y = torch.from_numpy(train.labels[idx]).to(dev)
                if isinstance(model, DistanceGroups):  # the file name's distance as a second target
                    logits, dist_loss = model.distance_loss(x, torch.from_numpy(train_distance[idx]).to(dev))
                    loss = loss_fn(logits, y) + cfg.distance_weight * dist_loss
                else:
                    logits = model(x)
                    loss = loss_fn(logits, y)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                losses.append(loss.item())
                correct += int((logits.argmax(-1) == y).sum())
                seen += len(idx)
                bar.update(1)
            epoch += 1
            val_pred = predict(model, val.images)
            val_acc = float(np.mean(val_pred == val.labels))
            val_bal = balanced_accuracy(val.labels, val_pred, n_classes)
            row = {"epoch": epoch, "train/loss": float(np.mean(losses)), "train/accuracy": correct / seen,
                   "val/accuracy": val_acc, "val/balanced_accuracy": val_bal, "train/lr": lr,
                   "time/epoch_s": time.perf_counter() - tic}
            score = val_bal if cfg.select == "balanced" else val_acc
            if score > best:
                best = score
                atomic_torch_save(model_payload(model, cfg, task, meta, val_acc, epoch), out / MODEL_FILE)
            row["val/best_accuracy"] = best
            logger.log(row)
            atomic_torch_save({"format": CNN_FORMAT, "model": _cpu_state(model),
                               "optimizer": opt.state_dict(), "epoch": epoch, "best_val": best,
                               "rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
                               "fit": dataclasses.asdict(cfg)}, last_path)
            bar.set_postfix(loss=f"{row['train/loss']:.3f}", val=f"{val_acc:.3f}")
    finally:
        bar.close()
        logger.close()
    best_model, _ = load_cnn(out / MODEL_FILE, task)
    report: dict[str, Any] = {"task": task, "data": str(data_dir), "env_id": meta.get("env_id"),
                              "fit": dataclasses.asdict(cfg), "epochs": epoch,
                              "best_val_accuracy": best, "select": cfg.select, "skipped": len(skipped),
                              "augment": resolve_augment(cfg, task)}
    for name, ds in (("val", val), ("test", test)):
        report[name] = metrics(ds.labels, predict(best_model, ds.images), n_classes)
    for name, ds in extra.items():
        report[f"eval:{name}"] = {"path": str((eval_sets or {})[name]),
                                  **metrics(ds.labels, predict(best_model, ds.images), n_classes)}
        plot_confusion(np.asarray(report[f"eval:{name}"]["confusion"]), out / f"confusion_{name}.png",
                       f"{task} CNN on {name}, accuracy {report[f'eval:{name}']['accuracy']:.3f}")
    (out / "eval_test.json").write_text(json.dumps(report, indent=2) + "\n")
    plot_confusion(np.asarray(report["test"]["confusion"]), out / "confusion_test.png",
                   f"{task} CNN, test accuracy {report['test']['accuracy']:.3f}")
    return report
