"""Which commits changed a run's numbers: the same short training run at each commit, compared.

Each commit is checked out into a temporary git worktree and ``herrank train`` runs there (the
package imported from that worktree's ``src``) with the same env, seed and schedule. A run is
deterministic at a given commit, so two commits give identical logs unless one of them changed
the computation. The script reports every logged value other than timings and memory, at every
commit, and the commits where those values change from the commit before (with the columns
that changed). A change that was meant to keep the numbers shows up here if it did not.

It also measures how far apart the two ways of running the actor when acting are: torch on a
batch of rows (the code before ``ce7d529``) and :class:`herrank.agent.networks.RowActor` (numpy,
one row at a time, since ``90be15a``), on the same weights and inputs.

    python benchmarks/archive/numbers_by_commit.py --since 1f433af --env FetchPush-v4 --epochs 1 --n-cycles 10 \\
        --out benchmarks/results/numbers_by_commit.json
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shlex
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from compare_runs import SKIP
from gitutil import cli_child, worktree

ROOT = Path(__file__).resolve().parents[2]
def src_commits(since: str) -> list[str]:
    """``since`` and every later commit (oldest first) that touched ``src/``."""
    out = subprocess.run(["git", "log", "--reverse", "--format=%h", f"{since}..HEAD", "--", "src"],
                         cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    short = subprocess.run(["git", "rev-parse", "--short", since], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout.strip()
    return [short, *out]


def run_at(commit: str, tmp: Path, train_args: list[str]) -> list[dict[str, str]]:
    """The ``progress.csv`` rows (timings and memory dropped) of a run at ``commit``."""
    with worktree(commit, tmp / f"wt-{commit}") as tree:
        run_dir = tmp / f"run-{commit}"
        env = dict(os.environ, PYTHONPATH=str(tree / "src"), MUJOCO_GL="egl")
        code = cli_child(tree / "src")
        subprocess.run([sys.executable, "-c", code, "train", *train_args, "--run-dir", str(run_dir),
                        "--no-progress", "--torch-threads", "1"],
                       env=env, capture_output=True, text=True, check=True)
    with open(run_dir / "progress.csv", newline="") as fh:
        return [{k: v for k, v in row.items() if not k.startswith(SKIP)} for row in csv.DictReader(fh)]


def changed_columns(a: list[dict[str, str]], b: list[dict[str, str]]) -> list[str]:
    """The columns both runs log whose values differ in any epoch (or ``['epochs']``)."""
    if len(a) != len(b):
        return ["epochs"]
    cols = [k for k in a[0] if k in b[0]]
    return [k for k in cols if any(x[k] != y[k] for x, y in zip(a, b, strict=True))]


def actor_rounding(reps: int = 2000, seed: int = 0) -> dict[str, float]:
    """Max and median ``|torch batch - RowActor|`` over FetchPush-sized actor outputs (2 rows a call)."""
    import torch

    from herrank.agent.networks import Actor, RowActor

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    actor = Actor(28, 4, 256, 3, 1.0)
    rows = RowActor(actor)
    diffs = []
    for _ in range(reps):
        x = np.clip(rng.standard_normal((2, 28)), -5, 5).astype(np.float32)
        with torch.inference_mode():
            batched = actor(torch.from_numpy(x)).numpy()
        diffs.append(np.abs(batched - rows(x)).max())
    d = np.asarray(diffs, dtype=np.float64)
    return {"calls": reps, "max_abs_diff": float(d.max()), "median_abs_diff": float(np.median(d)),
            "frac_calls_identical": float(np.mean(d == 0.0))}


def main() -> None:
    """Run the comparison and write the JSON."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--since", required=True, help="first commit; it and every later src commit are run")
    p.add_argument("--env", default="FetchPush-v4")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--epochs", type=int, default=1)
    p.add_argument("--n-cycles", type=int, default=10)
    p.add_argument("--parallel", type=int, default=2, help="runs at once (one torch thread each)")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "numbers_by_commit.json")
    args = p.parse_args()
    commits = src_commits(args.since)
    train_args = ["--env", args.env, "--seed", str(args.seed), "--epochs", str(args.epochs),
                  "--n-cycles", str(args.n_cycles)]
    with tempfile.TemporaryDirectory() as tmp, ThreadPoolExecutor(args.parallel) as pool:
        futures = [pool.submit(run_at, c, Path(tmp), train_args) for c in commits]
        rows = []
        for c, f in zip(commits, futures, strict=True):
            rows.append(f.result())
            print(f"{c}: {rows[-1][-1]}", flush=True)
    changes = []
    for i in range(1, len(commits)):
        cols = changed_columns(rows[i - 1], rows[i])
        if cols:
            subject = subprocess.run(["git", "log", "-1", "--format=%s", commits[i]], cwd=ROOT,
                                     capture_output=True, text=True, check=True).stdout.strip()
            changes.append({"commit": commits[i], "subject": subject[:200], "changed_columns": cols})
    result = {
        "command": shlex.join(["python", "benchmarks/archive/numbers_by_commit.py", *sys.argv[1:]]),
        "train_args": train_args,
        "commits": commits,
        "numbers": dict(zip(commits, rows, strict=True)),
        "changes": changes,
        "actor_rounding": actor_rounding(),
    }
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({"changes": changes, "actor_rounding": result["actor_rounding"]}, indent=2))


if __name__ == "__main__":
    main()
