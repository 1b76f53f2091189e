"""The handle-detector pipeline: data -> fit -> online fine-tuning in RL -> gated pushing.

Every step skips what is already done, so the command can be re-run until it is complete::

    python -m experiments.handle data     # simulated and domain-randomised ("outside") frames
    python -m experiments.handle fit      # herrank fit-cnn --task handle, cpu preset, each set
    python -m experiments.handle online   # door RL with --detector-online (two start detectors)
    python -m experiments.handle gate     # herrank run: ungated vs oracle gate vs detector gates

Runs live under ``runs/handle``; manifests, data set statistics, fit reports, confusion matrices,
augmentation grids, RL CSVs and gate results are copied to ``benchmarks/results/handle/``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

RUNS = Path("runs/handle")
RESULTS = Path("benchmarks/results/handle")
#: The trained door policy whose approaches are one of the data sources: the ER-CNN pipeline's DDPG+HER
#: logging run (seed 0, 30 epochs).
DATA_POLICY = Path("runs/door-er/ddpg-her/seed0")
#: The policy that pushes behind the gate: the ER-CNN pipeline's oracle-ranked door run, seed 0.
POLICY = Path("runs/door-er/ddpg-her-rank/seed0")
DATA = {"sim": ["--seed", "0"], "outside": ["--randomize", "--seed", "1"]}
#: Online fine-tuning runs: name -> detector it starts from (a DDPG+HER door run, 6 epochs: with
#: frames every 5 steps and 2 SGD steps per cycle an epoch costs about 3x a plain one here).
ONLINE = {"from-sim": "sim", "from-outside": "outside"}
ONLINE_EPOCHS = 6
#: On top of ``fit-cnn --preset cpu``: 20 epochs (12 still improved on the first data sets).
FIT_ARGS = ["--epochs", "20"]
#: Further fits from scratch: name -> (training set, flags on top of the cpu preset). ``sim-cos``:
#: 40 epochs with the learning rate annealed to 0 (cosine); the constant-lr 40-epoch fit still
#: oscillated at the end (validation 96.7-98.4 % over its last 3 epochs).
FIT_VARIANTS: dict[str, tuple[str, list[str]]] = {
    "sim-cos": ("sim", ["--epochs", "40", "--lr-schedule", "cosine"]),
}


def herrank(*args: str) -> None:
    """Run a herrank subcommand; stop on failure."""
    cmd = [sys.executable, "-m", "herrank.cli", *args]
    print("[handle] " + " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def copy(src: Path, dest: Path) -> None:
    """Copy a file into the results tree (creating folders)."""
    if src.exists():
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dest)


def step_data(only: str | None = None) -> None:
    """The plain simulated and the domain-randomised data sets (1484 / 1500 frames each)."""
    for name, extra in DATA.items():
        if only is not None and name != only:
            continue
        out = RUNS / f"data-{name}"
        if not (out / "manifest.csv").exists():
            herrank("dataset", "--task", "handle", "--out", str(out), "--policy", str(DATA_POLICY),
                    "--no-progress", "--force", *extra)
        for f in ("manifest.csv", "dataset.json"):
            copy(out / f, RESULTS / f"data-{name}" / f)


def step_fit(only: str | None = None) -> None:
    """A detector per training set, each also evaluated on the other set's test split.

    The simulated detector was then fitted on to 40 epochs (it was still improving at 20) in
    ``fit-sim-e40``: a copy of ``fit-sim`` resumed with
    ``herrank fit-cnn --task handle --data runs/handle/data-sim --out runs/handle/fit-sim-e40
    --resume --epochs 40 --eval-data outside=runs/handle/data-outside``.
    """
    for name in DATA:
        if only is not None and name != only:
            continue
        out = RUNS / f"fit-{name}"
        other = [o for o in DATA if o != name][0]
        if not (out / "eval_test.json").exists():
            resume = ["--resume"] if (out / "checkpoints" / "last.pt").exists() else FIT_ARGS
            herrank("fit-cnn", "--task", "handle", "--data", str(RUNS / f"data-{name}"), "--preset", "cpu",
                    "--out", str(out), "--eval-data", f"{other}={RUNS / f'data-{other}'}",
                    "--no-progress", *resume)
    e40 = RUNS / "fit-sim-e40"
    if only in (None, "sim") and not (e40 / "eval_test.json").exists():
        if not (e40 / "checkpoints" / "last.pt").exists():
            shutil.copytree(RUNS / "fit-sim", e40, dirs_exist_ok=True)
        herrank("fit-cnn", "--task", "handle", "--data", str(RUNS / "data-sim"), "--out", str(e40),
                "--resume", "--epochs", "40", "--eval-data", f"outside={RUNS / 'data-outside'}", "--no-progress")
    for name, (data, extra) in FIT_VARIANTS.items():
        out = RUNS / f"fit-{name}"
        if only in (None, data) and not (out / "eval_test.json").exists():
            other = [o for o in DATA if o != data][0]
            resume = ["--resume"] if (out / "checkpoints" / "last.pt").exists() else ["--force", *extra]
            herrank("fit-cnn", "--task", "handle", "--data", str(RUNS / f"data-{data}"), "--preset", "cpu",
                    "--out", str(out), "--eval-data", f"{other}={RUNS / f'data-{other}'}",
                    "--no-progress", *resume)
    for name in ("sim", "outside", "sim-e40", *FIT_VARIANTS):
        out = RUNS / f"fit-{name}"
        other = "sim" if name.startswith("outside") else "outside"
        for f in ("eval_test.json", "progress.csv", "confusion_test.png", f"confusion_{other}.png",
                  "augment_grid.png", "skipped.json"):
            copy(out / f, RESULTS / f"fit-{name}" / f)


def step_online() -> None:
    """Door DDPG+HER runs that fine-tune a detector online on the end-effector stream."""
    for name, start in ONLINE.items():
        run = RUNS / "online" / name
        csv_path = run / "progress.csv"
        done = csv_path.exists() and len(csv_path.read_text().splitlines()) > ONLINE_EPOCHS
        if not done:
            if (run / "checkpoints" / "state.pt").exists():
                herrank("train", "--resume", str(run), "--epochs", str(ONLINE_EPOCHS), "--no-progress")
            else:
                herrank("train", "--env", "herrank/AuboDoor-v0", "--epochs", str(ONLINE_EPOCHS), "--seed", "0",
                        "--run-dir", str(run), "--force", "--no-progress", "--label", f"online-{name}",
                        "--handle-detector", str(RUNS / f"fit-{start}" / "model.pt"), "--detector-online")
        for f in ("progress.csv", "config.json"):
            copy(run / f, RESULTS / "online" / name / f)
    subprocess.run([sys.executable, "benchmarks/handle_online_eval.py", "--runs",
                    *(str(RUNS / "online" / n) for n in ONLINE), "--sim-data", str(RUNS / "data-sim"),
                    "--out", str(RESULTS / "online_eval.json")], check=True)


def step_gate(episodes: int) -> None:
    """Ungated vs oracle gate vs the fitted and the fine-tuned detectors, same 100 episodes."""
    out = RUNS / "gate"
    fitted = [RUNS / f"fit-{n}" / "model.pt" for n in ("sim-e40", "sim-cos", "outside")]
    tuned = [RUNS / "online" / n / "handle_detector.pt" for n in ONLINE]  # fine-tuned online
    gates = ["none", "oracle", *(str(p) for p in fitted + tuned if p.exists())]
    summary = out / "summary.json"
    done = summary.exists() and [r["gate"] for r in json.loads(summary.read_text())] == gates
    if not done:
        herrank("run", "--policy", str(POLICY), "--gate", *gates, "--episodes", str(episodes),
                "--out", str(out), "--no-progress")
    for p in out.glob("*"):
        copy(p, RESULTS / "gate" / p.name)


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("step", choices=("data", "fit", "online", "gate", "all"))
    ap.add_argument("--episodes", type=int, default=100, help="gate: seeded episodes per gate")
    ap.add_argument("--only", choices=tuple(DATA), default=None, help="data, fit: just this set")
    args = ap.parse_args(argv)
    steps = ["data", "fit", "online", "gate"] if args.step == "all" else [args.step]
    for s in steps:
        if s == "data":
            step_data(args.only)
        elif s == "fit":
            step_fit(args.only)
        elif s == "online":
            step_online()
        else:
            step_gate(args.episodes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
