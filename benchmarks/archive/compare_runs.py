"""Where two runs' logs part: the first epoch at which any logged value other than timings and
memory differs between two ``progress.csv`` files (over the epochs both have).

Used to show that a setting changes no number (or from when on it does), e.g. a run with
``--no-flush-denormal`` against the same seed with the default:

    python benchmarks/archive/compare_runs.py benchmarks/results/fetchpush/ddpg-her-flush/seed1 \
        benchmarks/results/fetchpush/ieee-check/seed1 --out benchmarks/results/fetchpush/ieee-check/seed1/compare.json
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from herrank.logger import read_progress

SKIP = ("time/", "sys/")


def first_difference(a: Path, b: Path) -> dict[str, object]:
    """``epochs_compared``, ``columns`` and the first differing ``epoch`` with its columns (or None)."""
    ra, rb = read_progress(a / "progress.csv"), read_progress(b / "progress.csv")
    if not ra or not rb:
        raise SystemExit(f"no progress rows in {a if not ra else b}")
    cols = [k for k in ra[0] if k in rb[0] and not k.startswith(SKIP)]
    n = min(len(ra), len(rb))
    for i in range(n):
        diff = [k for k in cols if ra[i][k] != rb[i][k]]
        if diff:
            return {"epochs_compared": n, "columns": len(cols), "first_different_epoch": int(ra[i]["epoch"]),
                    "different_columns": diff}
    return {"epochs_compared": n, "columns": len(cols), "first_different_epoch": None, "different_columns": []}


def main() -> None:
    """Compare two run directories and print (and optionally write) the JSON."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("a", type=Path, help="run directory (with progress.csv)")
    p.add_argument("b", type=Path, help="run directory (with progress.csv)")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    out = {"command": shlex.join(["python", "benchmarks/archive/compare_runs.py", *sys.argv[1:]]),
           "a": str(args.a), "b": str(args.b), **first_difference(args.a, args.b)}
    print(json.dumps(out, indent=2))
    if args.out:
        args.out.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
