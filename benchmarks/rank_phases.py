"""Oracle group shares by training phase for each variant of a Fetch sweep, and how they relate to speed.

For each variant and seed, the fraction of stored episodes in oracle group 0 (the cube moved)
and group 4 (what the default filter drops) is averaged over phases of training. It is read
from the run's own ``rank/group_*`` columns, or, for runs that predate that logging, from the
histogram that ``benchmarks/rank_histogram.py`` recomputed from their replay chunks. Then, over
all runs, the rank correlation between the group-0 share in epochs 41-70 (how early a policy
started pushing) and the episodes it needed to reach success 0.9 (given 3 runs or more).

    python benchmarks/rank_phases.py
    python benchmarks/rank_phases.py --results benchmarks/results/fetchpickandplace --epochs 200 \
        --phases 1-10,11-40,41-70,71-100,101-150,151-200

writes ``rank_phases.json`` and ``rank_phases.md`` in the results folder, or in ``--out``. An
interim table over runs still in progress (``--epochs`` below their final count) goes to its own
folder; crossings are counted within the first ``--epochs`` epochs of every run.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np
from summarize import RES  # benchmarks/summarize.py, beside this script

from herrank import stats
from herrank.logger import read_progress

PHASES = "1-10,11-40,41-70,71-90,91-150"
CORR_PHASE = "41-70"
COLUMNS = ("group_0", "group_4", "test_success")  # per-epoch values averaged over each phase
VARIANTS = (("ddpg-her", "DDPG+HER"), ("ddpg-her-rank", "ranking (oracle)"), ("ddpg-her-ebp", "EBP"))


def parse_phases(text: str) -> list[tuple[int, int]]:
    """'1-10,11-40' -> [(1, 10), (11, 40)]; exits with a clear message on a malformed list."""
    try:
        out = [(int(a), int(b)) for a, b in (part.split("-") for part in text.split(","))]
    except ValueError:
        raise SystemExit(f"--phases: expected a list like 1-10,11-40, got {text!r}") from None
    if any(lo > hi for lo, hi in out):
        raise SystemExit(f"--phases: a phase runs backwards in {text!r}")
    return out


def groups_by_epoch(seed_dir: Path, rows: list[dict[str, float]],
                    recomputed: dict[tuple[str, int], dict[str, float]]) -> dict[int, dict[str, float]]:
    """epoch -> {'group_0', 'group_4', 'test_success'}; groups from the run's CSV rows, else from the recomputed histogram."""
    if rows and "rank/group_0" in rows[0]:
        return {int(r["epoch"]): {"group_0": r["rank/group_0"], "group_4": r["rank/group_4"],
                                  "test_success": r["test/success_rate"]} for r in rows}
    test = {int(r["epoch"]): r["test/success_rate"] for r in rows}
    key = f"{seed_dir.parent.name}/{seed_dir.name}"
    out = {ep: {**g, "test_success": test[ep]} for (run, ep), g in recomputed.items()
           if run.endswith("/" + key) and ep in test}
    if not out:
        raise SystemExit(f"no oracle groups for {seed_dir}: neither rank/ columns nor a recomputed histogram")
    return out


def episodes_needed(seed_dir: Path, levels: tuple[float, ...], epochs: int) -> dict[float, int | None]:
    """Episodes to a 5-epoch mean test success of each level within the first ``epochs`` epochs
    (:func:`herrank.stats.first_reach` on the exact integer counts; None where not reached).
    The mean is trailing, so cutting the curve at ``epochs`` gives what the run showed at that
    epoch, and runs of unequal length compare fairly."""
    run = stats.load_run(seed_dir).truncated(epochs)
    out: dict[float, int | None] = {}
    for lv in levels:
        r = stats.first_reach(run, lv)
        out[lv] = None if r.censored else r.episodes
    return out


def spearman(x: list[float], y: list[float]) -> float:
    """Spearman rank correlation (scipy's, average ranks for ties)."""
    from scipy.stats import spearmanr

    return float(spearmanr(x, y).statistic)


def main() -> None:
    """Compute the phase table and the correlation; write JSON and markdown."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--results", type=Path, default=RES / "fetchpush")
    p.add_argument("--epochs", type=int, default=150, help="only runs that reached this epoch count; crossings of 0.5 and 0.9 "
                   "are counted within it")
    p.add_argument("--phases", default=PHASES, help=f"epoch ranges to average over (default {PHASES}); "
                   f"must include {CORR_PHASE}, the phase the correlation uses")
    p.add_argument("--out", type=Path, default=None, help="folder for the JSON and markdown (default: --results)")
    args = p.parse_args()
    out_dir = args.out if args.out is not None else args.results
    out_dir.mkdir(parents=True, exist_ok=True)
    phases = parse_phases(args.phases)
    if CORR_PHASE not in {f"{lo}-{hi}" for lo, hi in phases}:
        raise SystemExit(f"--phases must include {CORR_PHASE}")
    recomputed: dict[tuple[str, int], dict[str, float]] = {}
    hist = args.results / "oracle_groups_ddpg-her.csv"
    if hist.exists():
        with open(hist, newline="") as fh:
            for r in csv.DictReader(fh):
                recomputed[(r["run"], int(r["epoch"]))] = {"group_0": float(r["group_0"]),
                                                           "group_4": float(r["group_4"])}
    runs = []
    for v, name in VARIANTS:
        for d in sorted((args.results / v).glob("seed*")):
            rows = read_progress(d / "progress.csv")
            if len(rows) < args.epochs:
                continue
            g = groups_by_epoch(d, rows, recomputed)
            phase = {}
            for lo, hi in phases:
                eps = [e for e in range(lo, hi + 1) if e in g]
                phase[f"{lo}-{hi}"] = {k: float(np.mean([g[e][k] for e in eps]))
                                       for k in COLUMNS}
            needed = episodes_needed(d, (0.5, 0.9), args.epochs)
            runs.append({"variant": v, "name": name, "seed": d.name, "phases": phase, "epochs_logged": len(rows),
                         "episodes_to_0.5": needed[0.5], "episodes_to_0.9": needed[0.9]})
    pairs = [(r["phases"][CORR_PHASE]["group_0"], r["episodes_to_0.9"]) for r in runs if r["episodes_to_0.9"]]
    rho = spearman([a for a, _ in pairs], [float(b) for _, b in pairs]) if len(pairs) >= 3 else None
    out = {"runs": runs, "spearman_group0_41_70_vs_episodes_to_0.9": rho, "n_runs": len(pairs)}
    (out_dir / "rank_phases.json").write_text(json.dumps(out, indent=1))

    lines = ["Oracle group shares of stored episodes, and mean test success, by phase: median over seeds "
             "(per seed in brackets).", "",
             "| epochs | " + " | ".join(f"group 0, {n}" for _, n in VARIANTS) + " | "
             + " | ".join(f"group 4, {n}" for _, n in VARIANTS) + " | "
             + " | ".join(f"test success, {n}" for _, n in VARIANTS) + " |",
             "|---|" + "---|" * (3 * len(VARIANTS))]
    for lo, hi in phases:
        cells = []
        for k in COLUMNS:
            for v, _ in VARIANTS:
                vals = [r["phases"][f"{lo}-{hi}"][k] for r in runs if r["variant"] == v]
                cells.append(f"{np.median(vals):.2f} ({', '.join(f'{x:.2f}' for x in vals)})" if vals else "-")
        lines.append(f"| {lo}-{hi} | " + " | ".join(cells) + " |")
    corr = (f"{rho:.2f}" if rho is not None else "not computed (fewer than 3 runs reached 0.9)")
    lines += ["", f"Spearman correlation over {len(pairs)} runs between the group-0 share in epochs {CORR_PHASE} "
              f"and the episodes to success 0.9 (by epoch {args.epochs}): {corr}.", "",
              f"| variant | seed | group 0, epochs {CORR_PHASE} | episodes to 0.9 |", "|---|---|---|---|"]
    for r in sorted(runs, key=lambda r: r["phases"][CORR_PHASE]["group_0"]):
        reach = f"{r['episodes_to_0.9']:,}" if r["episodes_to_0.9"] else f"not reached by epoch {args.epochs}"
        lines.append(f"| {r['name']} | {r['seed']} | {r['phases'][CORR_PHASE]['group_0']:.2f} | {reach} |")
    (out_dir / "rank_phases.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
