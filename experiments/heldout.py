"""Accuracies on data the model has not seen: the ER-CNN on unseen runs, the handle detector on
unseen episodes, and the gated push with that detector.

Every step skips what is already done, so the command can be re-run until it is complete::

    python -m experiments.heldout logs     # door DDPG+HER seeds 0-2 with --log-episodes (12 epochs)
    python -m experiments.heldout logs --more   # and training-only seeds 3-6
    python -m experiments.heldout rank     # ER-CNN data set (the last seed held out for test) and fit
    python -m experiments.heldout handle   # handle data set split by episode, and its fit
    python -m experiments.heldout gate     # gated pushing: none, oracle, the episode-split detector
    python -m experiments.heldout logs --task fetchpush   # FetchPush seeds 0-1, 20 epochs (--more: 2-3)
    python -m experiments.heldout rank --task fetchpush   # seed 1 held out
    python -m experiments.heldout rank --render lean      # the same from lean renders (-lean folders)
    python -m experiments.heldout rank --view side+top    # two views (-sidetop folders)
    python -m experiments.heldout rank --view side+top --render flat --fit-preset keypoint --more
    python -m experiments.heldout logs --task fetchpush --more
    python -m experiments.heldout rank --task fetchpush --view side+top+near --render flat \
        --fit-preset keypoint --more --fit-epochs 150     # the FetchPush keypoint ER-CNN
    python -m experiments.heldout rank --view side+top --render focus --fit-preset keypoint --more
    python -m experiments.heldout rank --task fetchpush --view side+top+near --render focus \
        --fit-preset keypoint --more --fit-epochs 150     # the same from focus renders
    python -m experiments.heldout rank --fit-preset paper --fit-epochs 30
        # the paper's preset (its CNN, 256x256 scene camera, SGD) for its first 30 of 500 epochs;
        # the whole preset: --fit-preset paper (about 12 CPU hours; --fit-device cuda: minutes)

Runs live under ``runs/heldout``; data set statistics, manifests, fit reports (with the model of a
``keypoint`` fit) and gate results are copied to ``benchmarks/results/ercnn/<task>/``
(``data-runsplit``, ``fit-runsplit``; the logging runs with their episode logs under ``logs``,
which ``logs`` restores into ``runs/heldout`` instead of re-running them) and
``benchmarks/results/handle/`` (``data-episodesplit``, ``fit-episodesplit``, ``gate-episodesplit``).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from experiments import sweep

RUNS = Path("runs/heldout")
DOOR = "herrank/AuboDoor-v0"


@dataclass(frozen=True)
class Task:
    """An ER-CNN task: its env, logging seeds (the last one's images are the test set), logging
    epochs, and fit flags (the cpu preset plus what ``experiments.ercnn`` uses)."""

    env_id: str
    seeds: tuple[int, ...]
    epochs: int
    fit: tuple[str, ...]
    #: Training-only logging seeds that ``--more`` adds (the test run stays ``seeds[-1]``).
    more_seeds: tuple[int, ...] = ()


TASKS = {
    "door": Task(DOOR, (0, 1, 2), 12, ("--preset", "cpu", "--epochs", "30", "--crop", "32,32,216"),
                 more_seeds=(3, 4, 5, 6)),
    "fetchpush": Task("FetchPush-v4", (0, 1), 20, ("--preset", "cpu"),  # the preset's 12 epochs
                      more_seeds=(2, 3)),
}
#: Pixels of each camera of a multi-view data set (``--view side+top``); a 64-pixel fit input is
#: an area average of 2x2 rendered pixels (flat renders cost about the same at 64 or 128).
VIEW_SIZE = 128
#: The handle detector fit: the cpu preset, 20 epochs (as ``experiments.handle``).
HANDLE_FIT = ["--preset", "cpu", "--epochs", "20"]
HANDLE_RESULTS = Path("benchmarks/results/handle")


def herrank(*args: str) -> None:
    """Run a herrank subcommand; stop on failure."""
    cmd = [sys.executable, "-m", "herrank.cli", *args]
    print("[heldout] " + " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def copy(src: Path, dest: Path) -> None:
    """Copy a file into the results tree (creating folders)."""
    if src.exists():
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dest)


def log_run(task: str, seed: int) -> Path:
    """The logging run of one seed of ``task``."""
    return RUNS / task / "ddpg-her" / f"seed{seed}"


def results(task: str) -> Path:
    """Where ``task``'s ER-CNN results are committed."""
    return Path("benchmarks/results/ercnn") / task


def step_logs(task: str, more: bool = False) -> int:
    """DDPG+HER runs whose episode logs become the ER-CNN data (door seed 0: the handle policy);
    ``more``: the task's extra training seeds too."""
    t = TASKS[task]
    seeds = (*t.seeds, *t.more_seeds) if more else t.seeds
    for s in seeds:  # committed logs (episodes included) stand in for a run this checkout lacks
        committed, run = results(task) / "logs" / "ddpg-her" / f"seed{s}", RUNS / task / "ddpg-her" / f"seed{s}"
        if (committed / "episodes").is_dir() and not (run / "progress.csv").exists():
            shutil.copytree(committed, run, dirs_exist_ok=True)
    # The sweep's own results folder sits under runs/: a committed CSV must not stand in for the
    # episode logs, which only the run directory holds (they are copied beside it below).
    local = RUNS / task / "results"
    rc = sweep.main(["--env", t.env_id, "--epochs", str(t.epochs), "--seeds", *map(str, seeds),
                     "--runs", str(RUNS / task), "--results", str(local),
                     "--parallel", "2" if more else "1", "--variant", "ddpg-her=--log-episodes"])
    for f in local.rglob("*"):
        if f.is_file():
            copy(f, results(task) / "logs" / f.relative_to(local))
    for s in seeds:  # the episode logs (sim states and groups, about 0.3-1 MB a run)
        for f in sorted((RUNS / task / "ddpg-her" / f"seed{s}" / "episodes").glob("*.npz")):
            copy(f, results(task) / "logs" / "ddpg-her" / f"seed{s}" / "episodes" / f.name)
    return rc


def step_rank(task: str, render: str = "full", input_size: int | None = None, view: str = "scene",
              preset: str = "cpu", more: bool = False, epochs: int | None = None,
              threads: int | None = None, device: str | None = None) -> None:
    """The ER-CNN data set with the last seed's run held out, and the fit; ``render`` is the
    data set's render quality (``lean``: folders and results end in ``-lean``), ``input_size``
    the CNN's input if not the preset's (the fit's folders end in ``-<size>``), ``view`` its
    cameras (``side+top``: folders end in ``-sidetop``; each view rendered at :data:`VIEW_SIZE`
    and fitted without the scene camera's crop), ``preset`` the fit preset (``keypoint``:
    folders end in ``-keypoint``; its own settings),
    ``more``: the extra training runs of ``logs --more`` join the training runs (``-more``),
    ``epochs`` the fit's epochs if not the preset's (``-<epochs>ep``), ``threads`` the fit's torch
    threads and ``device`` (neither in the folder name). ``preset`` ``paper`` fits the cpu preset's data set (the
    scene camera, 256x256; folders end in ``-paper``). An interrupted fit resumes."""
    t = TASKS[task]
    fit_flags = list(t.fit) if preset == "cpu" else ["--preset", preset]
    if view != "scene":
        fit_flags = without_crop(tuple(fit_flags))
    view_args = [] if view == "scene" else ["--view", view, "--size", str(VIEW_SIZE)]
    seeds = (*t.seeds, *t.more_seeds) if more else t.seeds
    tag, fit_tag = rank_tags(render, view, preset, more, input_size, epochs)
    data, fit = RUNS / f"{task}-rank-data{tag}", RUNS / f"{task}-rank-fit{fit_tag}"
    if not (data / "manifest.csv").exists():
        herrank("dataset", "--from-run", *(str(log_run(task, s)) for s in seeds), "--test-run",
                str(log_run(task, t.seeds[-1])), "--out", str(data), "--render", render, *view_args,
                "--no-progress", "--force")
    for f in ("manifest.csv", "dataset.json"):
        copy(data / f, results(task) / f"data-runsplit{tag}" / f)
    if not (fit / "eval_test.json").exists():
        size_flag = ["--input-size", str(input_size)] if input_size else []
        epoch_flag = ["--epochs", str(epochs)] if epochs else []
        resume = (["--resume", *epoch_flag] if (fit / "checkpoints" / "last.pt").exists()
                  else [*fit_flags, *size_flag, *epoch_flag])
        # a resumed fit keeps its threads (fit-cnn lets only --epochs and --device change)
        thread_flag = (["--threads", str(threads)] if threads and "--resume" not in resume else []) + (
            ["--device", device] if device else [])
        herrank("fit-cnn", "--data", str(data), "--task", "rank", "--out", str(fit), "--no-progress", *resume,
                *thread_flag)
    keep = ("eval_test.json", "confusion_test.png", "progress.csv", "skipped.json")
    for f in keep + (("model.pt",) if preset == "keypoint" else ()):  # a keypoint model is ~130 KB
        copy(fit / f, results(task) / f"fit-runsplit{fit_tag}" / f)
    copy(data / "dataset.json", results(task) / f"fit-runsplit{fit_tag}" / "dataset.json")  # what it was fitted on


def rank_tags(render: str = "full", view: str = "scene", preset: str = "cpu", more: bool = False,
              input_size: int | None = None, epochs: int | None = None) -> tuple[str, str]:
    """The suffixes of :func:`step_rank`'s data set and fit folders (and their results folders)."""
    tag = ("" if render == "full" else f"-{render}") + ("" if view == "scene" else "-" + view.replace("+", ""))
    # the paper preset reads the cpu preset's data set (the scene camera at 256x256)
    tag += ("" if preset in ("cpu", "paper") else f"-{preset}") + ("-more" if more else "")
    fit_tag = (tag + ("-paper" if preset == "paper" else "") + (f"-{input_size}" if input_size else "")
               + (f"-{epochs}ep" if epochs else ""))
    return tag, fit_tag


def without_crop(flags: tuple[str, ...]) -> list[str]:
    """Fit flags without ``--crop VALUE`` (a crop is for the single scene view)."""
    out, skip = [], False
    for f in flags:
        if skip:
            skip = False
        elif f == "--crop":
            skip = True
        else:
            out.append(f)
    return out


def step_handle() -> None:
    """The handle data set split by episode (approaches include the seed-0 policy's), and the fit."""
    data, fit = RUNS / "handle-data", RUNS / "handle-fit"
    if not (data / "manifest.csv").exists():
        herrank("dataset", "--task", "handle", "--split-by", "episode", "--out", str(data), "--policy",
                str(log_run("door", 0)), "--seed", "0", "--no-progress", "--force")
    for f in ("manifest.csv", "dataset.json"):
        copy(data / f, HANDLE_RESULTS / "data-episodesplit" / f)
    if not (fit / "eval_test.json").exists():
        resume = ["--resume"] if (fit / "checkpoints" / "last.pt").exists() else HANDLE_FIT
        herrank("fit-cnn", "--task", "handle", "--data", str(data), "--out", str(fit), "--no-progress", *resume)
    for f in ("eval_test.json", "confusion_test.png", "progress.csv", "skipped.json"):
        copy(fit / f, HANDLE_RESULTS / "fit-episodesplit" / f)


def step_gate(episodes: int) -> None:
    """Ungated vs oracle gate vs the episode-split detector, the same seeded episodes each."""
    out = RUNS / "gate"
    gates = ["none", "oracle", str(RUNS / "handle-fit" / "model.pt")]
    summary = out / "summary.json"
    if not (summary.exists() and [r["gate"] for r in json.loads(summary.read_text())] == gates):
        herrank("run", "--policy", str(log_run("door", 0)), "--gate", *gates, "--episodes", str(episodes),
                "--out", str(out), "--no-progress")
    for p in out.glob("*"):
        copy(p, HANDLE_RESULTS / "gate-episodesplit" / p.name)


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("step", choices=("logs", "rank", "handle", "gate", "all"))
    ap.add_argument("--task", choices=sorted(TASKS), default="door", help="logs, rank: the ER-CNN task")
    ap.add_argument("--episodes", type=int, default=100, help="gate: seeded episodes per gate")
    ap.add_argument("--render", choices=("full", "lean", "flat", "focus"), default="full", help="rank: the data set's render quality")
    ap.add_argument("--input-size", type=int, default=None, help="rank: the CNN's input size (default: the preset's)")
    ap.add_argument("--view", choices=("scene", "side+top", "side+top+near"), default="scene",
                    help="rank: the data set's cameras")
    ap.add_argument("--more", action="store_true",
                    help="logs: also log the task's extra training seeds; rank: train on them too")
    ap.add_argument("--fit-preset", choices=("cpu", "keypoint", "paper"), default="cpu",
                    help="rank: the fit preset (keypoint: the keypoint CNN with the distance head; "
                         "paper: the paper's table, 256x256, SGD; about 12 CPU hours at its 500 epochs)")
    ap.add_argument("--fit-epochs", type=int, default=None,
                    help="rank: the fit's epochs (default: the preset's; folders end in -<N>ep)")
    ap.add_argument("--fit-threads", type=int, default=None,
                    help="rank: torch threads of the fit (default: fit-cnn's)")
    ap.add_argument("--fit-device", choices=("cpu", "cuda", "auto"), default=None,
                    help="rank: where the fit runs (default: fit-cnn's; cuda makes the paper preset minutes)")
    args = ap.parse_args(argv)
    for s in (["logs", "rank", "handle", "gate"] if args.step == "all" else [args.step]):
        if s == "logs" and step_logs(args.task, args.more):
            return 1
        if s == "rank":
            step_rank(args.task, args.render, args.input_size, args.view, args.fit_preset, args.more,
                      args.fit_epochs, args.fit_threads, args.fit_device)
        elif s == "handle":
            step_handle()
        elif s == "gate":
            step_gate(args.episodes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
