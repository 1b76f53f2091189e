"""What skipping the optimiser's dynamo wrappers saves a fresh ``herrank train`` process.

Each repetition starts two fresh processes, alternating, that build the DDPG learner of a
FetchPush-sized run (3x256 actor and critic, fused Adam), take one update and round-trip its
state dict, as ``herrank train`` does before and during its first epoch: one with
:func:`herrank.core.runtime.skip_dynamo_wrappers` first (what the CLI does), one without.
It times that part (after ``import torch``), and records whether ``torch._dynamo`` got imported.
Writes ``benchmarks/results/startup.json``.

    python benchmarks/startup.py --reps 5
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

CHILD = """
import sys, time
import numpy as np
import torch
skip = sys.argv[1] == "skip"
t0 = time.perf_counter()
if skip:
    from herrank.core.runtime import skip_dynamo_wrappers
    skip_dynamo_wrappers()
from herrank.agent.ddpg import DDPG
from herrank.config import TrainConfig
from herrank.envs.make import EnvInfo
agent = DDPG(EnvInfo(obs_dim=25, goal_dim=3, act_dim=4, max_u=1.0, horizon=50), TrainConfig(), 0.98)
rng = np.random.default_rng(0)
b = {"observation": rng.normal(size=(256, 25)), "next_observation": rng.normal(size=(256, 25)),
     "desired_goal": rng.normal(size=(256, 3)), "action": rng.uniform(-1, 1, (256, 4)),
     "reward": -np.ones(256)}
agent.update(b)
agent.load_state_dict(agent.state_dict())
print(time.perf_counter() - t0, "torch._dynamo" in sys.modules)
"""


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/startup.json"))
    args = p.parse_args(argv)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    rows: dict[str, list[float]] = {"plain": [], "skip": []}
    dynamo: dict[str, bool] = {}
    for _ in range(args.reps):
        for mode in ("plain", "skip"):
            out = subprocess.run([sys.executable, "-c", CHILD, mode], capture_output=True, text=True, env=env, check=True)
            seconds, imported = out.stdout.split()
            rows[mode].append(float(seconds))
            dynamo[mode] = imported == "True"
    med = {k: statistics.median(v) for k, v in rows.items()}
    result = {"command": f"python benchmarks/startup.py --reps {args.reps}", "seconds": rows, "median_s": med,
              "saved_s": med["plain"] - med["skip"], "imports_dynamo": dynamo,
              "load_avg_1min": os.getloadavg()[0]}
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
