"""How far apart HER and plain DDPG land on PointGoal across seeds: the margin of the test.

``tests/test_train.py::test_her_solves_point_env_and_plain_ddpg_does_not`` asserts that HER
learns the tiny ``herrank/PointGoal-v0`` and plain DDPG (no relabelling) does not. Runs on other
hosts diverge like fresh seeds, so this script runs the test's configuration for many seeds,
records each seed's mean test success over its last 5 epochs, and estimates the chance that a
random draw of the test's seeds fails the test's rule (see ``--test-seeds``).

    python benchmarks/pointgoal_spread.py --seeds 20 --out benchmarks/results/pointgoal_spread.json
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import tempfile
from pathlib import Path

import numpy as np

from herrank.config import TrainConfig, preset
from herrank.train import Trainer

ENV = "herrank/PointGoal-v0"
#: The test's configuration (the ``fast`` preset, 30 epochs, 20 test episodes an epoch).
SETTINGS = {"epochs": 30, "n_test_rollouts": 20, "torch_threads": 1}
VARIANTS = {"her": {}, "plain": {"replay_strategy": "none"}}


def final_success(variant: str, seed: int) -> float:
    """Mean test success over the last 5 of the run's epochs."""
    cfg = TrainConfig(**{**preset("smoke", ENV), "env_id": ENV, "seed": seed, **SETTINGS, **VARIANTS[variant]})
    with tempfile.TemporaryDirectory() as d:
        tr = Trainer(cfg, Path(d) / "run", progress=False, tensorboard=False)
        try:
            rows = [tr.train_epoch() for _ in range(cfg.epochs)]
        finally:
            tr.close()
    return float(np.mean([r["test/success_rate"] for r in rows[-5:]]))


def main() -> None:
    """Run the seeds (skipping those already in ``--out``) and write the estimate."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--test-seeds", type=int, default=3, help="seeds the test averages over")
    p.add_argument("--her-min", type=float, default=0.4, help="the test's floor on HER's mean")
    p.add_argument("--gap", type=float, default=0.25, help="the test's floor on HER's lead")
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "pointgoal_spread.json")
    args = p.parse_args()
    done = json.loads(args.out.read_text()) if args.out.exists() else {"final": {v: {} for v in VARIANTS}}
    for s in range(args.seeds):
        for v in VARIANTS:
            if str(s) not in done["final"][v]:
                done["final"][v][str(s)] = final_success(v, s)
                args.out.write_text(json.dumps(done, indent=1) + "\n")
                print(f"seed {s} {v}: {done['final'][v][str(s)]:.2f}", flush=True)
    seeds = sorted(set(done["final"]["her"]) & set(done["final"]["plain"]), key=int)
    her = np.array([done["final"]["her"][s] for s in seeds])
    plain = np.array([done["final"]["plain"][s] for s in seeds])
    n = args.test_seeds
    fails = [not (her[list(c)].mean() >= args.her_min and (her[list(c)] - plain[list(c)]).mean() >= args.gap)
             for c in itertools.combinations(range(len(seeds)), n)]
    gap = her - plain

    def tail(x: np.ndarray, floor: float) -> float:
        z = (floor - x.mean()) / (x.std(ddof=1) / math.sqrt(n))
        return 0.5 * math.erfc(-z / math.sqrt(2))

    done.update({
        "command": f"python benchmarks/pointgoal_spread.py --seeds {args.seeds} --test-seeds {n} "
                   f"--her-min {args.her_min} --gap {args.gap}",
        "seeds": [int(s) for s in seeds], "settings": SETTINGS,
        "her": {"mean": float(her.mean()), "sd": float(her.std(ddof=1)), "min": float(her.min())},
        "plain": {"mean": float(plain.mean()), "sd": float(plain.std(ddof=1)), "max": float(plain.max())},
        "test_rule": f"over {n} seeds: mean HER success >= {args.her_min} and mean lead over plain >= {args.gap}",
        "false_failure_normal_approx": tail(her, args.her_min) + tail(gap, args.gap),
        "false_failure_over_all_subsets": float(np.mean(fails)), "subsets": len(fails),
    })
    args.out.write_text(json.dumps(done, indent=1) + "\n")
    print(json.dumps({k: done[k] for k in ("her", "plain", "test_rule", "false_failure_normal_approx",
                                           "false_failure_over_all_subsets")}, indent=1))


if __name__ == "__main__":
    main()
