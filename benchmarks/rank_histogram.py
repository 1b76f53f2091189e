"""Oracle group histograms per epoch, recomputed from the replay chunks that runs checkpoint.

For runs without a ranker (DDPG+HER) this shows what the paper's filter would have seen and
dropped; for ranked runs it cross-checks their ``rank/`` logs. Reads
``RUN_DIR/checkpoints/buffer/epoch_*.npz`` and writes one CSV row per run and epoch.

    python benchmarks/rank_histogram.py --env FetchPush-v4 --runs runs/fetchpush/ddpg-her/seed* \\
        --out benchmarks/results/fetchpush/oracle_groups_ddpg-her.csv
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Any

import numpy as np

from herrank.ranking import N_GROUPS, make_ranker
from herrank.ranking.fetch import final_distance, object_displacement
from herrank.replay.episode import Episodes


def main() -> None:
    """Rank every stored chunk and write the CSV."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", required=True)
    p.add_argument("--runs", type=Path, nargs="+", required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--threshold", type=int, default=3, help="the filter's worst passing group")
    args = p.parse_args()
    ranker = make_ranker("oracle", args.env)
    assert ranker is not None
    fields = ["run", "epoch", *(f"group_{g}" for g in range(N_GROUPS)), "filtered_frac",
              "final_distance_median_m", "moved_frac"]
    rows: list[dict[str, Any]] = []
    for run in args.runs:
        for chunk in sorted((run / "checkpoints" / "buffer").glob("epoch_*.npz")):
            with np.load(chunk) as z:
                ep = Episodes(z["observation"], z["achieved_goal"], z["desired_goal"], z["action"])
            g = ranker.rank(ep)
            hist = np.bincount(g, minlength=N_GROUPS) / ep.n
            rows.append({"run": str(run), "epoch": int(chunk.stem.split("_")[1]),
                         **{f"group_{i}": round(float(h), 4) for i, h in enumerate(hist)},
                         "filtered_frac": round(float((g > args.threshold).mean()), 4),
                         "final_distance_median_m": round(float(np.median(final_distance(ep))), 4),
                         "moved_frac": round(float((object_displacement(ep) > 0.02).mean()), 4)})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    by_epoch: dict[int, list[float]] = {}
    for r in rows:
        by_epoch.setdefault(r["epoch"], []).append(r["filtered_frac"])
    for e in sorted(by_epoch)[::10]:
        print(f"epoch {e:4d}: filtered (group > {args.threshold}) {np.mean(by_epoch[e]):.2f}")
    print(f"wrote {len(rows)} rows to {args.out}")


if __name__ == "__main__":
    main()
