"""``--update-kernel reference`` (plain autograd) against ``fused`` (the default), side by side.

Both learners start from one state (FetchPush-sized: 3x256 networks, 25 + 3 inputs, 4 actions,
batch 256) and take the same batches. Reports updates per second of each, interleaved over
repetitions in this one process, and the largest difference in any weight after 100 updates.

    python benchmarks/update_reference.py --reps 5 --updates 200 --out benchmarks/results/update_reference.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from herrank.agent.ddpg import DDPG
from herrank.config import TrainConfig
from herrank.envs.make import EnvInfo

INFO = EnvInfo(obs_dim=25, goal_dim=3, act_dim=4, max_u=1.0, horizon=50)


def batches(n: int, seed: int) -> list[dict[str, np.ndarray]]:
    """``n`` random FetchPush-shaped transition batches of 256."""
    rng = np.random.default_rng(seed)
    return [{"observation": rng.normal(size=(256, 25)), "next_observation": rng.normal(size=(256, 25)),
             "desired_goal": rng.normal(size=(256, 3)), "action": rng.uniform(-1, 1, (256, 4)),
             "reward": -rng.integers(0, 2, 256).astype(float)} for _ in range(n)]


def main() -> None:
    """Time both kernels and compare their weights."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--updates", type=int, default=200, help="timed updates per repetition and kernel")
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "update_reference.json")
    args = p.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    learners = {k: DDPG(INFO, TrainConfig(update_kernel=k), gamma=0.98) for k in ("fused", "reference")}
    learners["reference"].load_state_dict(learners["fused"].state_dict())
    same = batches(100, 0)
    for d in learners.values():
        d.update_batches(100, iter(same).__next__)
    sd = {k: d.state_dict() for k, d in learners.items()}
    diff = max(float((a - b).abs().max()) for net in ("actor", "critic")
               for a, b in zip(sd["fused"][net].values(), sd["reference"][net].values(), strict=True))
    scale = max(float(a.abs().max()) for net in ("actor", "critic") for a in sd["fused"][net].values())
    timed = batches(args.updates, 1)
    rates: dict[str, list[float]] = {k: [] for k in learners}
    for _ in range(args.reps):
        for k, d in learners.items():
            tic = time.perf_counter()
            d.update_batches(args.updates, iter(timed).__next__)
            rates[k].append(args.updates / (time.perf_counter() - tic))
    med = {k: statistics.median(v) for k, v in rates.items()}
    result = {
        "command": f"python benchmarks/update_reference.py --reps {args.reps} --updates {args.updates}"
                   + (f" --out {args.out}" if args.out else ""),
        "threads": 1, "network": "3x256, batch 256", "updates_per_s": rates, "median_updates_per_s": med,
        "fused_over_reference": med["fused"] / med["reference"],
        "max_abs_weight_difference_after_100_updates": diff, "max_abs_weight": scale,
        "weights_equal_bit_for_bit": diff == 0.0,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: result[k] for k in ("median_updates_per_s", "fused_over_reference",
                                             "max_abs_weight_difference_after_100_updates")}, indent=1))


if __name__ == "__main__":
    main()
