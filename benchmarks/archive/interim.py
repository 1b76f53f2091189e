"""The every-seed interim comparison of ``summarize.py``, with chosen runs swapped in.

``summarize.py`` writes, while seeds still run, a table over every seed of each variant cut at the
epoch all runs have reached. This prints the same table for one results tree, with any seed's run
replaced by another directory (for instance an earlier attempt of the same seed):

    python benchmarks/archive/interim.py --results benchmarks/results/fetchpickandplace \\
        --use ddpg-her-rank/seed2=benchmarks/results/fetchpickandplace/first-attempt/ddpg-her-rank/seed2
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: summarize
import summarize as s  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--results", type=Path, required=True, help="a task's results tree (variant/seedN/progress.csv)")
    p.add_argument("--use", action="append", default=[], metavar="VARIANT/SEEDN=DIR",
                   help="use DIR's progress.csv for that variant's seed (repeatable)")
    p.add_argument("--levels", type=float, nargs="+", default=[0.5, 0.9])
    args = p.parse_args(argv)
    present = [(v, name) for v, name in s.RANK_VARIANTS if s.seeds(args.results / v)]
    if not present:
        p.error(f"{args.results}: no variant with a progress.csv")
    runs = {v: s.seeds(args.results / v) for v, _ in present}
    for item in args.use:
        key, _, path = item.partition("=")
        variant, _, seed = key.partition("/")
        if (variant not in runs or seed not in {d.name for d in runs[variant]}
                or not (Path(path) / "progress.csv").exists()):
            p.error(f"--use {item}: need VARIANT/SEEDN=DIR with a variant and seed under --results "
                    "and DIR/progress.csv")
        runs[variant] = [Path(path) if d.name == seed else d for d in runs[variant]]
    table = s.interim_table(args.results, present, tuple(args.levels), runs)
    print(table or "every run has reached the same epoch: see the main table of summarize.py")
    return 0


if __name__ == "__main__":
    sys.exit(main())
