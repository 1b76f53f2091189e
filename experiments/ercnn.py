"""The ER-CNN pipeline: logs -> data set -> fitted CNN -> RL with the CNN as ranker.

Every step skips what is already done, so the command can be re-run until it is complete::

    python -m experiments.ercnn logs --task door            # DDPG+HER seed 0 with --log-episodes
    python -m experiments.ercnn data --task door            # herrank dataset (Algorithm 2)
    python -m experiments.ercnn fit --task door             # herrank fit-cnn --preset cpu
    python -m experiments.ercnn rl --task door --seeds 0 1 2 3 4   # HER vs oracle vs ER-CNN
    python -m experiments.ercnn rl --task door --variants ddpg-her-ercnn-keypoint   # one run at a time
    python -m experiments.ercnn rl --task door --variants ddpg-her-ercnn-focus      # focus renders, async

``--task fetchpush`` does the same for FetchPush-v4 (a 20-epoch logging run, data and fit). Its
keypoint ER-CNN against oracle ranking, 3 seeds of 40 epochs, one run at a time on both cores::

    python -m experiments.ercnn rl --task fetchpush --seeds 0 1 2 --epochs 40 --both-cores \
        --variants ddpg-her-rank ddpg-her-ercnn-keypoint

Runs live under ``runs/<task>-er`` and ``runs/ercnn/<task>``; the manifest, data set
statistics, fit logs, confusion matrices and RL CSVs are copied to ``benchmarks/results/ercnn/``.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

from experiments import sweep

TASKS = {
    # env id, epochs of the logging run, epochs of the RL comparison
    "door": ("herrank/AuboDoor-v0", 30, 30),
    "fetchpush": ("FetchPush-v4", 20, 150),
}
#: Settings on top of ``fit-cnn --preset cpu`` per task: 30 epochs (the 12-epoch preset was still
#: improving on the door data), and for the door a 216-pixel square around the arm and every door
#: position the 30 cm cube allows (1.2x finer pixels at 128x128 input than the whole frame).
FIT_ARGS = {"door": ["--epochs", "30", "--crop", "32,32,216"], "fetchpush": ["--epochs", "30"]}
RUNS = Path("runs/ercnn")
#: The keypoint ER-CNN of each task, fitted on unseen-run splits by ``python -m experiments.heldout
#: rank --view side+top --render flat --fit-preset keypoint --more`` (the door).
KEYPOINT_MODELS = {"door": Path("runs/heldout/door-rank-fit-flat-sidetop-keypoint-more/model.pt"),
                   "fetchpush": Path("runs/heldout/fetchpush-rank-fit-flat-sidetopnear-keypoint-more-150ep/model.pt")}
#: The same models fitted on ``focus`` renders (only the bodies the groups are read from), the
#: cheapest to rank with: ``python -m experiments.heldout rank --view side+top --render focus
#: --fit-preset keypoint --more`` (the door; FetchPush: ``--task fetchpush --view side+top+near
#: --fit-epochs 150``).
#: Committed (``experiments.heldout`` copies a keypoint fit's model beside its report).
FOCUS_MODELS = {"door": Path("benchmarks/results/ercnn/door/fit-runsplit-focus-sidetop-keypoint-more/model.pt"),
                "fetchpush": Path("benchmarks/results/ercnn/fetchpush/"
                                  "fit-runsplit-focus-sidetopnear-keypoint-more-150ep/model.pt")}
#: What ``--both-cores`` adds to a variant: the helper process and the episode worker, which give
#: the same numbers as the sync run (tests/test_parallel.py), sooner on one run at a time.
BOTH_CORES = "--parallel-update --vector-mode episodes"
RESULTS = Path("benchmarks/results/ercnn")


def paths(task: str) -> dict[str, Path]:
    """Where each step of ``task`` writes (RL runs in ``runs/<task>-er``)."""
    rl = Path(f"runs/{task}-er")
    return {"runs": rl, "log_run": rl / "ddpg-her" / "seed0", "data": RUNS / task / "data",
            "fit": RUNS / task / "fit-cpu", "results": RESULTS / task}


def herrank(*args: str) -> None:
    """Run a herrank subcommand; stop on failure."""
    cmd = [sys.executable, "-m", "herrank.cli", *args]
    print("[ercnn] " + " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def step_logs(task: str, parallel: int) -> int:
    """The DDPG+HER run whose episode logs become the data set (also RL seed 0 for the door)."""
    env, log_epochs, _ = TASKS[task]
    p = paths(task)
    return sweep.main(["--env", env, "--epochs", str(log_epochs), "--seeds", "0", "--runs",
                       str(p["runs"]), "--results", str(p["results"] / "rl"), "--parallel",
                       str(parallel), "--variant", "ddpg-her=--log-episodes"])


def step_data(task: str, extra: list[str]) -> None:
    """``herrank dataset`` from the logging run, unless it is built already."""
    p = paths(task)
    if not (p["data"] / "manifest.csv").exists():
        herrank("dataset", "--from-run", str(p["log_run"]), "--out", str(p["data"]), *extra)
    p["results"].mkdir(parents=True, exist_ok=True)
    for name in ("manifest.csv", "dataset.json"):
        shutil.copy2(p["data"] / name, p["results"] / name)


def step_fit(task: str, extra: list[str]) -> None:
    """``herrank fit-cnn --preset cpu`` (resumed if a checkpoint exists)."""
    p = paths(task)
    if not (p["fit"] / "eval_test.json").exists():
        resume = ["--resume"] if (p["fit"] / "checkpoints" / "last.pt").exists() else []
        settings = [] if resume else FIT_ARGS[task]
        herrank("fit-cnn", "--data", str(p["data"]), "--task", "rank", "--preset", "cpu",
                "--out", str(p["fit"]), *resume, *settings, *extra)
    dest = p["results"] / "fit-cpu"
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("eval_test.json", "confusion_test.png", "progress.csv", "skipped.json"):
        if (p["fit"] / name).exists():
            shutil.copy2(p["fit"] / name, dest / name)


def step_rl(task: str, seeds: list[int], parallel: int, variants: list[str], epochs: int | None = None,
            both_cores: bool = False) -> int:
    """DDPG+HER vs + oracle ranking vs + ER-CNN ranking, same schedule and seeds; ``epochs``: the
    runs' epochs if not the task's (runs and results in ``...-<epochs>ep`` folders);
    ``both_cores``: every variant with :data:`BOTH_CORES`."""
    env, _, task_epochs = TASKS[task]
    epochs = task_epochs if epochs is None else epochs
    p = paths(task)
    model = p["fit"] / "model.pt"
    table = {"ddpg-her": "--log-episodes", "ddpg-her-rank": "--ranker oracle",
             "ddpg-her-ercnn": f"--ranker cnn:{model}",
             # one run at a time on both cores: the helper process and the episode worker give
             # the same numbers as the sync runs beside it (tests/test_parallel.py), sooner
             "ddpg-her-ercnn-keypoint": f"--ranker cnn:{KEYPOINT_MODELS.get(task)} {BOTH_CORES}",
             # the focus model ranked in the background process, as a user after speed runs it
             "ddpg-her-ercnn-focus": f"--ranker cnn:{FOCUS_MODELS.get(task)} --rank-async {BOTH_CORES}"}
    if both_cores:
        table = {v: flags if BOTH_CORES in flags else f"{flags} {BOTH_CORES}" for v, flags in table.items()}
    needed = {"ddpg-her-ercnn": model, "ddpg-her-ercnn-keypoint": KEYPOINT_MODELS.get(task),
              "ddpg-her-ercnn-focus": FOCUS_MODELS.get(task)}
    for v, path in needed.items():
        if v in variants and (path is None or not path.exists()):
            print(f"[ercnn] no fitted model at {path} for {v}; fit it first", file=sys.stderr)
            return 2
    # A horizon other than the task's gets its own run and results folders (``rl-<epochs>ep``).
    sub = "" if epochs == task_epochs else f"-{epochs}ep"
    cmd = ["--env", env, "--epochs", str(epochs), "--seeds", *map(str, seeds), "--runs",
           str(p["runs"]) + sub, "--results", str(p["results"] / f"rl{sub}"), "--parallel", str(parallel),
           "--seed-major"]
    for v in variants:
        cmd += ["--variant", f"{v}={table[v]}"]
    return sweep.main(cmd)


def main(argv: list[str] | None = None) -> int:
    """Parse the step and run it."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("step", choices=("logs", "data", "fit", "rl"))
    ap.add_argument("--task", choices=sorted(TASKS), default="door")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--variants", nargs="+", default=["ddpg-her", "ddpg-her-rank", "ddpg-her-ercnn"],
                    choices=["ddpg-her", "ddpg-her-rank", "ddpg-her-ercnn", "ddpg-her-ercnn-keypoint",
                             "ddpg-her-ercnn-focus"])
    ap.add_argument("--parallel", type=int, default=1, help="runs at a time (one per core)")
    ap.add_argument("--epochs", type=int, default=None, help="rl: epochs per run (default: the task's)")
    ap.add_argument("--both-cores", action="store_true",
                    help=f"rl: run every variant with {BOTH_CORES} (the same numbers, one run at a time)")
    args, extra = ap.parse_known_args(argv)
    if args.step == "logs":
        return step_logs(args.task, args.parallel)
    if args.step == "data":
        step_data(args.task, extra)
    elif args.step == "fit":
        step_fit(args.task, extra)
    else:
        return step_rl(args.task, args.seeds, args.parallel, args.variants, args.epochs, args.both_cores)
    return 0


if __name__ == "__main__":
    sys.exit(main())
