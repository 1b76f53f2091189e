"""The one-env sweep front end of the experiment scripts: ``herrank.sweep`` with flags in place of
a spec file, and the ``RUNS/<variant>/seed<S>/`` layout their committed results use.

Example (the FetchPush benchmark)::

    python -m experiments.sweep --env FetchPush-v4 --epochs 150 --seeds 0 1 2 \\
        --variant her= --runs runs/fetchpush --results benchmarks/results/fetchpush

For new sweeps use ``herrank sweep SPEC.toml`` (several envs, Ray clusters).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from herrank.sweep import Spec, collect, run_done, run_sweep

__all__ = ["collect", "main", "parse_variant", "run_done"]


def parse_variant(text: str) -> tuple[str, list[str]]:
    """``name=--flag value ...`` -> (name, extra train args)."""
    name, _, args = text.partition("=")
    return name, shlex.split(args)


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
    variants = dict(parse_variant(v) for v in (args.variant or ["her="]))
    spec = Spec(envs=(args.env,), seeds=tuple(args.seeds), epochs=args.epochs,
                variants={k: tuple(v) for k, v in variants.items()}, env_in_path=False,
                seed_major=args.seed_major)
    tally = run_sweep(spec, args.runs, args.results, workers=args.parallel, threads=args.torch_threads,
                      progress=False)
    for line in tally.failed:
        print(f"[sweep] FAILED {line}", flush=True)
    print(f"[sweep] {tally.total} runs: {tally.skipped} already done, {tally.done} finished now, "
          f"{len(tally.failed)} failed", flush=True)
    return 1 if tally.failed else 0


if __name__ == "__main__":
    sys.exit(main())
