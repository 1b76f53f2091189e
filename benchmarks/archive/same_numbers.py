"""Does a refactor change a number? Short runs of each sampling variant at an earlier commit and at
the working tree, compared epoch by epoch (``compare_runs.first_difference``: every logged value
but timings and memory).

Each variant names its flags at the earlier commit and now (a flag may have been renamed, as
``--priority rank`` became ``--rank-mode soft``). Runs go one after another, one torch thread.

    python benchmarks/archive/same_numbers.py --commit 1a2b3c4 --epochs 2 --n-cycles 10 \\
        --out benchmarks/results/same_numbers.json
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

from compare_runs import first_difference
from gitutil import cli_child, head_label, worktree

ROOT = Path(__file__).resolve().parents[2]
#: name -> (flags at the earlier commit, flags now)
VARIANTS = {
    "ddpg-her": ([], []),
    "rank-filter": (["--ranker", "oracle"], ["--ranker", "oracle"]),
    "rank-soft": (["--ranker", "oracle", "--priority", "rank"], ["--ranker", "oracle", "--rank-mode", "soft"]),
    "ebp": (["--priority", "energy"], ["--priority", "energy"]),
    "rank-filter-ebp": (["--ranker", "oracle", "--priority", "energy"], ["--ranker", "oracle", "--priority", "energy"]),
}


def main() -> None:
    """Run every variant at both commits, compare, write the JSON."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--commit", required=True, help="the earlier commit")
    p.add_argument("--env", default="FetchPush-v4")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--epochs", type=int, default=2)
    p.add_argument("--n-cycles", type=int, default=10)
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    train = ["train", "--env", args.env, "--seed", str(args.seed), "--epochs", str(args.epochs),
             "--n-cycles", str(args.n_cycles), "--no-progress", "--no-tensorboard", "--torch-threads", "1"]
    results = {}
    with tempfile.TemporaryDirectory() as tmp_, worktree(args.commit, Path(tmp_) / "old") as tree:
        tmp = Path(tmp_)
        for v in args.variants:
            for side, src, flags in (("old", tree / "src", VARIANTS[v][0]), ("new", ROOT / "src", VARIANTS[v][1])):
                env = dict(os.environ, PYTHONPATH=str(src), MUJOCO_GL="egl", OMP_NUM_THREADS="1")
                proc = subprocess.run([sys.executable, "-c", cli_child(src), *train, *flags,
                                       "--run-dir", str(tmp / v / side)],
                                      env=env, capture_output=True, text=True)
                if proc.returncode != 0:
                    raise SystemExit(f"{v} at {side} failed:\n{proc.stdout}{proc.stderr}")
            results[v] = {"flags_old": VARIANTS[v][0], "flags_new": VARIANTS[v][1],
                          **first_difference(tmp / v / "old", tmp / v / "new")}
            print(v, results[v], flush=True)
    out = {"command": shlex.join(["python", "benchmarks/archive/same_numbers.py", *sys.argv[1:]]),
           "old_commit": args.commit, "new_commit": head_label(), "env": args.env,
           "epochs": args.epochs, "n_cycles": args.n_cycles, "variants": results,
           "all_identical": all(r["first_different_epoch"] is None for r in results.values())}
    text = json.dumps(out, indent=2)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
