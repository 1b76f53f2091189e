"""The paper's Figure 4: door, FetchPickAndPlace, FetchPush and FetchSlide, DDPG+HER against
ranking, as one figure and one table.

    python -m experiments.figure4                      # sweep every panel's spec, then report
    python -m experiments.figure4 --backend ray --address auto   # the same on a Ray cluster
    python -m experiments.figure4 --report-only        # the report of whatever runs exist

The specs in ``specs/figure4-*.toml`` list the seeds that are not committed yet (10 per variant
in all); their finished runs land in ``benchmarks/results/sweeps/figure4-*``. The report reads
those and the committed runs of earlier sweeps, and writes ``benchmarks/results/figure4/``
(``results.md``, ``summary.json``, one PNG per env and ``panels.png``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from herrank.cli import main as herrank

ROOT = Path(__file__).resolve().parent.parent
RES = ROOT / "benchmarks" / "results"
PANELS = ("door", "pickandplace", "push", "slide")
#: Committed runs of each panel, and the variants of the figure.
ROOTS = (RES / "ercnn" / "door" / "rl", RES / "fetchpickandplace" / "ddpg-her",
         RES / "fetchpickandplace" / "ddpg-her-rank", RES / "fetchpush" / "ddpg-her",
         RES / "fetchpush" / "ddpg-her-rank", *(RES / "sweeps" / f"figure4-{p}" for p in PANELS))
VARIANTS = ("ddpg-her", "ddpg-her-rank", "ddpg-her-ercnn")
OUT = RES / "figure4"


def report_args(out: Path = OUT) -> list[str]:
    """``herrank report``'s arguments for the figure (the roots that exist)."""
    return ["report", *(str(r) for r in ROOTS if r.exists()), "--out", str(out), "--variants", *VARIANTS]


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--report-only", action="store_true", help="skip the sweeps")
    p.add_argument("--runs", type=Path, default=Path("runs/figure4"), help="root of the run directories")
    p.add_argument("--panels", nargs="+", choices=PANELS, default=list(PANELS))
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--address", default=None)
    p.add_argument("--workers", type=int, default=None)
    args = p.parse_args(argv)
    if not args.report_only:
        for panel in args.panels:
            extra = ["--backend", args.backend] + (["--address", args.address] if args.address else []) + (
                ["--workers", str(args.workers)] if args.workers else [])
            rc = herrank(["sweep", str(ROOT / "specs" / f"figure4-{panel}.toml"), "--out", str(args.runs),
                          "--results", str(RES / "sweeps" / f"figure4-{panel}"), *extra])
            if rc:
                return rc
    return herrank(report_args())


if __name__ == "__main__":
    sys.exit(main())
