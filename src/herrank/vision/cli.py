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
        "dataset", help="render an ER-CNN (rank) or handle-detector (handle) data set",
        description="--task rank (Algorithm 2): replay the episode logs of runs trained with "
        "--log-episodes, render each episode's final state from the scene camera, name the image "
        "<distance>.png or <distance>O.png (door hinge open > 0.05 rad; Fetch object moved > 2 cm), "
        "group the images 0-4 from their names with the oracle ranker's bin edges, and split them "
        "train/val/test, stratified by group. --task handle: render the door env's end-effector "
        "camera during random, scripted and (--policy) trained approaches from random starts, "
        "label each frame handle / no_handle by segmentation (visible handle pixels and the "
        "unoccluded fraction; partly visible frames are dropped), until each class has its quota; "
        "--randomize renders the domain-randomised 'outside' scene instead; --from-photos imports a "
        "class-per-folder photo set (handle/, no_handle/). Writes OUT/images/, OUT/manifest.csv "
        "(with the labelling evidence) and OUT/dataset.json.")
    d.add_argument("--from-run", type=Path, nargs="+", default=None, metavar="RUN_DIR",
                   help="rank: runs trained with --log-episodes (one env)")
    d.add_argument("--out", type=Path, required=True, metavar="DIR")
    d.add_argument("--task", choices=("rank", "handle"), default="rank",
                   help="data set kind (default: rank)")
    d.add_argument("--env", default="herrank/AuboDoor-v0", help="handle: the door env id")
    d.add_argument("--camera", default="ee_cam", help="handle: camera to render (default: ee_cam)")
    d.add_argument("--per-class", type=_positive, nargs=2, default=(1484, 1500),
                   metavar=("NO_HANDLE", "HANDLE"),
                   help="handle: frames per class (default: 1484 1500, the paper's counts)")
    d.add_argument("--randomize", action="store_true",
                   help="handle: domain-randomised scene (the 'outside' stand-in set)")
    d.add_argument("--policy", type=Path, default=None, metavar="RUN_DIR",
                   help="handle: also approach with this run's trained policy")
    d.add_argument("--from-photos", type=Path, default=None, metavar="DIR",
                   help="handle: import a class-per-folder photo set instead of rendering")
    d.add_argument("--size", type=_positive, default=256, help="image size in pixels (default: 256)")
    d.add_argument("--render", choices=("full", "lean", "flat", "focus"), default="full",
                   help="rank: render quality. full: shadows and 4x multisampling, as the model file "
                   "says (the committed data sets; default); lean: neither, much cheaper on "
                   "software OpenGL, so the CNN ranker that uses the fitted model costs less in RL "
                   "(it renders as its data set did); flat: lean without reflections, skybox or "
                   "floor, with coarser round geoms, cheaper again; focus: flat, drawing only what "
                   "the groups are read from (the tool or gripper, the door leaf or the object), "
                   "the cheapest")
    d.add_argument("--view", choices=("scene", "side+top", "side+top+near"), default="scene",
                   help="rank: what the image shows. scene: the fixed scene camera (the paper's "
                   "view; default); side+top: the reach from the side and from above, side "
                   "by side in one size x 2 size image, so the end-effector-to-handle distance is "
                   "visible along every axis; side+top+near (Fetch): and a close top view centred "
                   "where the object started, so a 2 cm push is several pixels (the CNN ranker "
                   "renders as its data set did)")
    d.add_argument("--max-images", type=_positive, default=None,
                   help="render at most this many (stratified by group; default: every episode)")
    d.add_argument("--per-group", type=_positive, default=None,
                   help="render at most this many per group (default: no cap)")
    d.add_argument("--splits", type=_fractions, default=(0.7, 0.15, 0.15),
                   help="train,val,test fractions (default: 0.7,0.15,0.15)")
    d.add_argument("--split-by", choices=("episode", "frame"), default="episode",
                   help="handle: give each approach episode (with its own env seed) one split, so "
                   "no test frame comes from a training episode (default), or split the frames "
                   "(test frames then sit a few steps from training frames)")
    d.add_argument("--test-run", type=Path, nargs="+", default=(), metavar="RUN_DIR",
                   help="rank: runs (among --from-run) whose images are all test images; the "
                   "others are split train/val, so the test set shares no run or episode with "
                   "training (default: split every run's images)")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--force", action="store_true", help="replace a data set already in OUT")
    d.add_argument("--no-progress", action="store_true")
    d.set_defaults(func=_cmd_dataset)

    from herrank.vision.fitconfig import PRESETS, FitConfig

    f = sub.add_parser(
        "fit-cnn", help="fit the paper's CNN on a data set",
        description="Fit the paper's CNN (5 outputs for --task rank, the ER-CNN). Presets: "
        "'paper' (batch 16, SGD lr 0.001, 1000 samples/epoch, 500 epochs, 256x256) and 'cpu' "
        "(128x128, BatchNorm, Adam, class-balanced sampling, 12 epochs: minutes on 2 cores). "
        "Writes OUT/model.pt (best by validation accuracy), OUT/checkpoints/last.pt, "
        "OUT/progress.csv, OUT/tb, OUT/eval_test.json and OUT/confusion_test.png.")
    f.add_argument("--data", type=Path, required=True, metavar="DIR", help="from 'herrank dataset'")
    f.add_argument("--task", choices=("rank", "handle"), default="rank",
                   help="rank: the ER-CNN, 5 groups (default); handle: the handle detector, 2 classes")
    f.add_argument("--eval-data", action="append", default=[], metavar="NAME=DIR",
                   help="also evaluate on this data set's test split (or photo folder), reported "
                   "as eval:NAME; repeatable (e.g. outside=runs/handle/data-outside)")
    f.add_argument("--real", type=Path, default=None, metavar="DIR",
                   help="handle: also evaluate on a folder of real photos (DIR/handle/, "
                   "DIR/no_handle/), reported as eval:real")
    f.add_argument("--out", type=Path, default=None, metavar="DIR", help="default: DATA/fit-<preset>")
    f.add_argument("--preset", choices=tuple(PRESETS), default="cpu",
                   help="paper: the paper's table and training; cpu: minutes on a CPU (default); "
                   "keypoint: the keypoint CNN with the distance head at 64 pixels per view, "
                   "cheap inside RL")
    f.add_argument("--device", choices=("cpu", "cuda", "auto"), default="cpu",
                   help="where the CNN trains: cpu (default), cuda, or auto (CUDA when this torch "
                   "build sees a GPU). The paper preset's 500,000 images at 256x256 take about 12 "
                   "CPU hours here and minutes on a GPU; model.pt is the same either way (CPU "
                   "tensors), and --resume may switch devices")
    f.add_argument("--resume", action="store_true", help="continue OUT's last checkpoint")
    f.add_argument("--force", action="store_true", help="replace a model already in OUT")
    f.add_argument("--no-progress", action="store_true")
    f.add_argument("--no-tensorboard", action="store_true")
    helps = {"epochs": "epochs", "batch_size": "images per SGD step",
             "samples_per_epoch": "images drawn per epoch", "lr": "learning rate",
             "lr_schedule": "constant, or cosine (anneal lr to 0 over --epochs)",
             "optimizer": "sgd or adam", "momentum": "SGD momentum",
             "weight_decay": "L2 weight decay", "input_size": "CNN input size (images are resized)",
             "crop": "square 'top,left,side' (pixels) cut from each image before resizing; '' = all",
             "batch_norm": "BatchNorm after each ReLU conv",
             "balanced": "draw training images class-balanced", "threads": "torch threads",
             "augment": "augmentation: auto (paper for handle, none for rank), none, paper, or "
             "overrides like 'paper,rotation=10' (keys flip rotation translate brightness "
             "contrast saturation hue color_p)",
             "seed": "seed of sampling and initialisation",
             "select": "which validation score picks the kept epoch: accuracy, or balanced (mean "
             "per-class recall)",
             "head": "rank: classes (5 logits, the paper) or distance (the groups read off a predicted "
             "'opened' probability and distance distribution; neighbouring groups cost less)",
             "distance_weight": "distance head: weight of the distance's regression (Huber) loss",
             "arch": "CNN: paper (the paper's table, any input size) or keypoint (four convs, a "
             "spatial soft-argmax per map and view, an MLP on the keypoint coordinates; for one "
             "input shape, cheap inside RL)"}
    for field in dataclasses.fields(FitConfig):
        kind = {"int": int, "float": float, "str": str, "bool": None}[str(field.type)]
        flag = "--" + field.name.replace("_", "-")
        text = (f"{helps.get(field.name, field.name)} ("
                + ", ".join(f"{name} {getattr(preset, field.name)}" for name, preset in PRESETS.items()) + ")")
        if kind is None:
            f.add_argument(flag, dest=field.name, action=argparse.BooleanOptionalAction,
                           default=argparse.SUPPRESS, help=text)
        else:
            f.add_argument(flag, dest=field.name, type=kind, default=argparse.SUPPRESS, help=text)
    f.set_defaults(func=_cmd_fit)

    r = sub.add_parser(
        "run", help="run a door policy behind a handle-detection gate; prints JSON",
        description="Detection-gated pushing: each of --episodes seeded episodes starts the tool at "
        "a random point in front of the door; the controller scans a fixed serpentine around the "
        "door's nominal handle position until the gate fires on the end-effector camera, then "
        "hands over to the policy for --push-steps steps. Success needs the door at its goal and a "
        "hand-over while the handle really was in view (a false positive counts as a failure). "
        "Gates: 'none' (the policy acts from the start for the whole scan+push budget), 'oracle' "
        "(the simulator's label) or a handle detector model.pt. Give several to compare them on "
        "the same episodes.")
    r.add_argument("--env", default="herrank/AuboDoor-v0")
    r.add_argument("--policy", type=Path, required=True, metavar="RUN_DIR", help="a trained door run")
    r.add_argument("--gate", nargs="+", required=True, metavar="GATE", help="none, oracle or PATH")
    r.add_argument("--episodes", type=_positive, default=100)
    r.add_argument("--seed", type=int, default=0, help="episode i uses seed SEED + i")
    r.add_argument("--scan-steps", type=_positive, default=60, help="longest scan (steps)")
    r.add_argument("--push-steps", type=_positive, default=50, help="policy steps after hand-over")
    r.add_argument("--threshold", type=float, default=0.5, help="detector probability that fires")
    r.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="write summary.json and episodes_<gate>.csv here")
    r.add_argument("--no-progress", action="store_true")
    r.set_defaults(func=_cmd_run)


def _cmd_dataset(args: argparse.Namespace) -> int:
    from herrank.vision.dataset import build_rank_dataset, format_histogram

    if args.task == "handle":
        return _cmd_handle_dataset(args)
    if not args.from_run:
        raise UsageError("--task rank needs --from-run RUN_DIR...")

    meta = build_rank_dataset(args.from_run, args.out, size=args.size, max_images=args.max_images,
                              per_group=args.per_group, splits=args.splits, seed=args.seed,
                              progress=not args.no_progress, force=args.force,
                              test_runs=args.test_run, quality=args.render, view=args.view)
    print(f"{meta['n_images']} images of {meta['env_id']} in {args.out} "
          f"(edges {meta['edges']}; {len(meta['skipped'])} skipped)")
    print(format_histogram(meta))
    return 0


def _cmd_handle_dataset(args: argparse.Namespace) -> int:
    from herrank.vision.handle_data import build_handle_dataset, import_folder

    if args.from_photos is not None:
        meta = import_folder(args.from_photos, args.out, args.splits, args.seed, args.size, args.force)
    else:
        meta = build_handle_dataset(args.out, args.env, tuple(args.per_class), args.randomize,
                                    args.policy, size=args.size, splits=args.splits, seed=args.seed,
                                    camera=args.camera, progress=not args.no_progress,
                                    force=args.force, split_by=args.split_by)
    print(f"{meta['n_images']} handle-detector images in {args.out}: "
          f"no_handle {meta['histogram'][0]}, handle {meta['histogram'][1]}"
          + (f"; {meta['ambiguous_dropped']} partly visible frames dropped" if "ambiguous_dropped" in meta else "")
          + (f"; {len(meta['skipped'])} unreadable files skipped" if meta.get("skipped") else ""))
    for split, c in meta["splits"].items():
        print(f"  {split:5s} no_handle {c[0]:5d}  handle {c[1]:5d}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from herrank.vision.gate import run_gated, write_results

    for g in args.gate:  # every gate is checked before any episode runs
        if g not in ("none", "oracle"):
            from herrank.vision.gate import CNNGate

            CNNGate(g)
    summaries = []
    for g in args.gate:
        summary, results = run_gated(args.policy, g, args.episodes, args.seed, args.scan_steps,
                                     args.push_steps, args.env, args.threshold,
                                     progress=not args.no_progress)
        summaries.append(summary)
        if args.out is not None:
            name = g if g in ("none", "oracle") else "cnn-" + Path(g).parent.name
            write_results(results, args.out / f"episodes_{name}.csv")
    if args.out is not None:
        (args.out / "summary.json").write_text(json.dumps(summaries, indent=2) + "\n")
    print(json.dumps(summaries, indent=1))
    return 0


def _cmd_fit(args: argparse.Namespace) -> int:
    from herrank.vision.fit import PRESETS, FitConfig, fit_cnn

    overrides = {f.name: getattr(args, f.name) for f in dataclasses.fields(FitConfig) if hasattr(args, f.name)}
    if args.resume and set(overrides) - {"epochs"}:
        raise UsageError("--resume continues a fit as configured; only --epochs may change")
    cfg = dataclasses.replace(PRESETS[args.preset], **overrides)
    out = args.out if args.out is not None else args.data / f"fit-{args.preset}"
    evals: dict[str, Path] = {}
    for item in args.eval_data:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise UsageError(f"--eval-data needs NAME=DIR, got {item!r}")
        evals[name] = Path(path)
    if args.real is not None:
        if args.task != "handle":
            raise UsageError("--real is for --task handle")
        evals["real"] = args.real
    report = fit_cnn(args.data, args.task, out, cfg, resume=args.resume, force=args.force,
                     progress=not args.no_progress, tensorboard=not args.no_tensorboard,
                     eval_sets=evals, device=args.device)
    summary = {"out": str(out), "test_accuracy": report["test"]["accuracy"],
               "per_class_accuracy": report["test"]["per_class_accuracy"]}
    summary.update({k: v["accuracy"] for k, v in report.items() if k.startswith("eval:")})
    print(json.dumps(summary))
    return 0
