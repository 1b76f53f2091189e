"""``herrank dataset`` and ``herrank fit-cnn``."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from herrank.errors import UsageError


def _positive(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def _fractions(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"need comma-separated fractions, got {text!r}") from None


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``dataset`` and ``fit-cnn`` to the ``herrank`` subcommands."""
    d = sub.add_parser(
        "dataset", help="render an ER-CNN data set from training logs (Algorithm 2)",
        description="Replay the episode logs of runs trained with --log-episodes, render each "
        "episode's final state from the scene camera, name the image <distance>.png or "
        "<distance>O.png (door hinge open > 0.05 rad; Fetch object moved > 2 cm), group the images "
        "0-4 from their names with the oracle ranker's bin edges, and split them train/val/test, "
        "stratified by group. Writes OUT/images/, OUT/manifest.csv and OUT/dataset.json.")
    d.add_argument("--from-run", type=Path, nargs="+", required=True, metavar="RUN_DIR",
                   help="runs trained with --log-episodes (one env)")
    d.add_argument("--out", type=Path, required=True, metavar="DIR")
    d.add_argument("--task", choices=("rank",), default="rank", help="data set kind (default: rank)")
    d.add_argument("--size", type=_positive, default=256, help="image size in pixels (default: 256)")
    d.add_argument("--max-images", type=_positive, default=None,
                   help="render at most this many (stratified by group; default: every episode)")
    d.add_argument("--per-group", type=_positive, default=None,
                   help="render at most this many per group (default: no cap)")
    d.add_argument("--splits", type=_fractions, default=(0.7, 0.15, 0.15),
                   help="train,val,test fractions (default: 0.7,0.15,0.15)")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--force", action="store_true", help="replace a data set already in OUT")
    d.add_argument("--no-progress", action="store_true")
    d.set_defaults(func=_cmd_dataset)

    from herrank.vision.fit import PRESETS, FitConfig

    f = sub.add_parser(
        "fit-cnn", help="fit the paper's CNN on a data set",
        description="Fit the paper's CNN (5 outputs for --task rank, the ER-CNN). Presets: "
        "'paper' (batch 16, SGD lr 0.001, 1000 samples/epoch, 500 epochs, 256x256) and 'cpu' "
        "(128x128, BatchNorm, Adam, class-balanced sampling, 12 epochs: minutes on 2 cores). "
        "Writes OUT/model.pt (best by validation accuracy), OUT/checkpoints/last.pt, "
        "OUT/progress.csv, OUT/tb, OUT/eval_test.json and OUT/confusion_test.png.")
    f.add_argument("--data", type=Path, required=True, metavar="DIR", help="from 'herrank dataset'")
    f.add_argument("--task", choices=("rank",), default="rank",
                   help="rank: the ER-CNN, 5 groups (default)")
    f.add_argument("--out", type=Path, default=None, metavar="DIR", help="default: DATA/fit-<preset>")
    f.add_argument("--preset", choices=tuple(PRESETS), default="cpu", help="default: cpu")
    f.add_argument("--resume", action="store_true", help="continue OUT's last checkpoint")
    f.add_argument("--force", action="store_true", help="replace a model already in OUT")
    f.add_argument("--no-progress", action="store_true")
    f.add_argument("--no-tensorboard", action="store_true")
    helps = {"epochs": "epochs", "batch_size": "images per SGD step",
             "samples_per_epoch": "images drawn per epoch", "lr": "learning rate",
             "optimizer": "sgd or adam", "momentum": "SGD momentum",
             "weight_decay": "L2 weight decay", "input_size": "CNN input size (images are resized)",
             "crop": "square 'top,left,side' (pixels) cut from each image before resizing; '' = all",
             "batch_norm": "BatchNorm after each ReLU conv",
             "balanced": "draw training images class-balanced", "threads": "torch threads",
             "seed": "seed of sampling and initialisation"}
    for field in dataclasses.fields(FitConfig):
        kind = {"int": int, "float": float, "str": str, "bool": None}[str(field.type)]
        flag = "--" + field.name.replace("_", "-")
        text = (f"{helps.get(field.name, field.name)} (paper {getattr(PRESETS['paper'], field.name)}, "
                f"cpu {getattr(PRESETS['cpu'], field.name)})")
        if kind is None:
            f.add_argument(flag, dest=field.name, action=argparse.BooleanOptionalAction,
                           default=argparse.SUPPRESS, help=text)
        else:
            f.add_argument(flag, dest=field.name, type=kind, default=argparse.SUPPRESS, help=text)
    f.set_defaults(func=_cmd_fit)


def _cmd_dataset(args: argparse.Namespace) -> int:
    from herrank.vision.dataset import build_rank_dataset, format_histogram

    meta = build_rank_dataset(args.from_run, args.out, size=args.size, max_images=args.max_images,
                              per_group=args.per_group, splits=args.splits, seed=args.seed,
                              progress=not args.no_progress, force=args.force)
    print(f"{meta['n_images']} images of {meta['env_id']} in {args.out} "
          f"(edges {meta['edges']}; {len(meta['skipped'])} skipped)")
    print(format_histogram(meta))
    return 0


def _cmd_fit(args: argparse.Namespace) -> int:
    from herrank.vision.fit import PRESETS, FitConfig, fit_cnn

    overrides = {f.name: getattr(args, f.name) for f in dataclasses.fields(FitConfig) if hasattr(args, f.name)}
    if args.resume and set(overrides) - {"epochs"}:
        raise UsageError("--resume continues a fit as configured; only --epochs may change")
    cfg = dataclasses.replace(PRESETS[args.preset], **overrides)
    out = args.out if args.out is not None else args.data / f"fit-{args.preset}"
    report = fit_cnn(args.data, args.task, out, cfg, resume=args.resume, force=args.force,
                     progress=not args.no_progress, tensorboard=not args.no_tensorboard)
    print(json.dumps({"out": str(out), "test_accuracy": report["test"]["accuracy"],
                      "per_class_accuracy": report["test"]["per_class_accuracy"]}))
    return 0
