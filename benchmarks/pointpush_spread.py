"""How far apart ranking and HER land on PointPush across seeds: the margin of the test.

``tests/test_ranking_learning.py`` asserts that the oracle ranking filter (threshold 0) learns
PointPush faster than DDPG+HER over the first epochs. Runs on other hosts differ in the last
bits and then diverge like fresh seeds, so the test's false-failure rate is the chance that a
random draw of its seeds fails it. This script runs many seeds of both variants (the test's
schedule), records each seed's test successes, and estimates that chance for the test's rule:
"the mean over N seeds of the paired difference in mean test success exceeds MARGIN".

    python benchmarks/pointpush_spread.py --seeds 20 --epochs 10 --out benchmarks/results/pointpush/spread.json
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
from pathlib import Path

import numpy as np
from pointpush_ranking import SCHEDULE, run

VARIANTS = ("ddpg-her", "ddpg-her-rank0")


def main() -> None:
    """Run the seeds (skipping those already in ``--out``) and write the estimate."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1 of each variant")
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--test-seeds", type=int, default=5, help="seeds the test uses")
    p.add_argument("--margin", type=float, default=0.0, help="the test's margin on the mean difference")
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "pointpush" / "spread.json")
    args = p.parse_args()
    done = json.loads(args.out.read_text()) if args.out.exists() else {"successes": {v: {} for v in VARIANTS}}
    n_test = SCHEDULE["n_test_rollouts"]
    for s in range(args.seeds):
        for v in VARIANTS:
            if str(s) in done["successes"][v]:
                continue
            rows = run(v, s, args.epochs)
            done["successes"][v][str(s)] = [round(r["test/success_rate"] * n_test) for r in rows]
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(json.dumps(done, indent=1) + "\n")  # after every run: resumable
            print(f"seed {s} {v}: {sum(done['successes'][v][str(s)])} successes", flush=True)
    seeds = sorted(set(done["successes"][VARIANTS[0]]) & set(done["successes"][VARIANTS[1]]), key=int)
    auc = {v: np.array([sum(done["successes"][v][s][:args.epochs]) / (n_test * args.epochs) for s in seeds])
           for v in VARIANTS}
    d = auc[VARIANTS[1]] - auc[VARIANTS[0]]
    n, margin = args.test_seeds, args.margin
    mu, sd = float(d.mean()), float(d.std(ddof=1))
    z = (margin - mu) / (sd / math.sqrt(n))
    subsets = [np.mean(d[list(c)]) for c in itertools.combinations(range(len(d)), n)]
    done.update({
        "command": f"python benchmarks/pointpush_spread.py --seeds {args.seeds} --epochs {args.epochs} "
                   f"--test-seeds {n} --margin {margin}",
        "epochs": args.epochs, "n_test_per_epoch": n_test, "seeds": [int(s) for s in seeds],
        "mean_success": {v: auc[v].tolist() for v in VARIANTS},
        "paired_difference": {"mean": mu, "sd": sd, "min": float(d.min()), "max": float(d.max()),
                              "seeds_where_ranking_is_ahead": int((d > 0).sum())},
        "test_rule": f"mean over {n} seeds of the paired difference > {margin}",
        "false_failure_normal_approx": 0.5 * math.erfc(-z / math.sqrt(2)),
        "false_failure_over_all_subsets": float(np.mean(np.array(subsets) <= margin)),
        "subsets": len(subsets),
    })
    args.out.write_text(json.dumps(done, indent=1) + "\n")
    print(json.dumps({k: done[k] for k in ("paired_difference", "test_rule", "false_failure_normal_approx",
                                           "false_failure_over_all_subsets")}, indent=1))


if __name__ == "__main__":
    main()
