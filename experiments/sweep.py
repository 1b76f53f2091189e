"""Run ``herrank train`` over variants x seeds, skipping finished runs and resuming partial ones.

Each run is its own process with one torch thread, ``--parallel`` at a time (one per core).
When a run finishes, its ``progress.csv`` and ``config.json`` are copied to
``RESULTS/<variant>/seed<S>/`` so they can be committed while the rest of the sweep goes on.

Example (the FetchPush benchmark)::

    python -m experiments.sweep --env FetchPush-v4 --epochs 150 --seeds 0 1 2 \
        --variant her= --runs runs/fetchpush --results benchmarks/results/fetchpush
"""

from __future__ import annotations

import argparse
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

from herrank.logger import read_progress


def parse_variant(text: str) -> tuple[str, list[str]]:
    """``name=--flag value ...`` -> (name, extra train args)."""
    name, _, args = text.partition("=")
    return name, shlex.split(args)


def run_done(run_dir: Path, epochs: int) -> bool:
    """True when the run has logged ``epochs`` epochs."""
    rows = read_progress(run_dir / "progress.csv")
    return bool(rows) and int(rows[-1]["epoch"]) >= epochs


def train_cmd(env: str, epochs: int, seed: int, run_dir: Path, extra: list[str],
              threads: int = 1) -> list[str]:
    """The ``herrank train`` command for one run (``--resume`` when a checkpoint exists)."""
    base = [sys.executable, "-m", "herrank.cli", "train", "--no-progress", "--torch-threads", str(threads)]
    if (run_dir / "checkpoints" / "state.pt").exists():
        return [*base, "--resume", str(run_dir), "--epochs", str(epochs)]
    return [*base, "--env", env, "--epochs", str(epochs), "--seed", str(seed),
            "--run-dir", str(run_dir), "--force", *extra]


def collect(run_dir: Path, dest: Path) -> None:
    """Copy a run's CSV and config to the results tree, never replacing a longer CSV there.

    (If ``runs/`` was lost and a run restarted, its young CSV must not overwrite the committed
    result of the earlier, longer run.)
    """
    src_rows, dest_rows = read_progress(run_dir / "progress.csv"), read_progress(dest / "progress.csv")
    if dest_rows and len(src_rows) < len(dest_rows):
        print(f"[sweep] keep {dest}/progress.csv ({len(dest_rows)} epochs > {len(src_rows)} in {run_dir})",
              flush=True)
        return
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("progress.csv", "config.json"):
        if (run_dir / name).exists():
            shutil.copy2(run_dir / name, dest / name)


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", required=True)
    p.add_argument("--epochs", type=int, required=True)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--variant", action="append", default=[],
                   help="NAME=EXTRA TRAIN ARGS (repeatable); e.g. 'her=' or 'none=--replay-strategy none'")
    p.add_argument("--runs", type=Path, required=True, help="root of the run directories")
    p.add_argument("--results", type=Path, required=True, help="where finished CSVs are copied")
    p.add_argument("--parallel", type=int, default=2)
    p.add_argument("--torch-threads", type=int, default=1,
                   help="torch threads per run (default 1: one run per core; with --parallel 1 on "
                   "two idle cores, 2 finishes a run sooner). May change when a run is resumed")
    p.add_argument("--seed-major", action="store_true",
                   help="run every variant of a seed before the next seed (default: variant by variant)")
    args = p.parse_args(argv)
    variants = [parse_variant(v) for v in (args.variant or ["her="])]
    todo = []
    pairs = [(n, e, s) for n, e in variants for s in args.seeds]
    if args.seed_major:
        pairs.sort(key=lambda x: args.seeds.index(x[2]))
    for name, extra, seed in pairs:
        run_dir = args.runs / name / f"seed{seed}"
        result = args.results / name / f"seed{seed}"
        if not run_dir.exists() and run_done(result, args.epochs):
            print(f"[sweep] skip {run_dir}: its finished result is already in {result}", flush=True)
            continue
        if run_done(run_dir, args.epochs):
            collect(run_dir, args.results / name / f"seed{seed}")
            print(f"[sweep] skip finished {run_dir}", flush=True)
            continue
        extra_l = [*extra, "--label", name]
        todo.append((run_dir, train_cmd(args.env, args.epochs, seed, run_dir, extra_l, args.torch_threads),
                     args.results / name / f"seed{seed}"))
    running: list[tuple[subprocess.Popen, Path, Path]] = []
    failed = polls = 0
    while todo or running:
        while todo and len(running) < args.parallel:
            run_dir, cmd, dest = todo.pop(0)
            run_dir.mkdir(parents=True, exist_ok=True)
            log = open(run_dir / "train.log", "a")  # noqa: SIM115 - closed with the process
            print(f"[sweep] start {' '.join(cmd)}", flush=True)
            running.append((subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT), run_dir, dest))
        time.sleep(5)
        polls += 1
        for item in list(running):
            if polls % 12 == 0:  # about once a minute: partial CSVs can be committed too
                collect(item[1], item[2])
            proc, run_dir, dest = item
            if proc.poll() is None:
                continue
            running.remove(item)
            collect(run_dir, dest)
            status = "done" if proc.returncode == 0 else f"FAILED rc={proc.returncode}"
            failed += proc.returncode != 0
            print(f"[sweep] {status} {run_dir}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
