"""How often an exploring, untrained policy moves the object, from stock and from near-object starts.

The ranking diagnosis (docs/ranking.md) puts the time a Fetch run takes down to how late its
policy starts to push. This measures what ``--near-starts`` changes about that at the start of
training: episodes of the baselines exploration around a zero action (the untrained actor's
output is close to zero; with probability ``random_eps`` = 0.3 a uniform random action, else
Gaussian noise of std ``noise_eps`` = 0.2, clipped), from the env's own starts (``p = 0``) and
from starts beside the object (``p = 1``). An episode "moves the object" when the object ends
more than 0.02 m from where it started (the oracle's group 0). Writes
``benchmarks/results/near_starts_contact.json``.

    python benchmarks/near_starts_contact.py --episodes 200
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from herrank.envs.assist import FETCH_RADIUS, OPTION_KEY
from herrank.envs.make import make_env_fns

TASKS = ("FetchPush-v4", "FetchSlide-v4", "FetchPickAndPlace-v4")
OUT = Path(__file__).parent / "results" / "near_starts_contact.json"


def moved(env_id: str, p: float, episodes: int, seed: int) -> tuple[int, float]:
    """Episodes (of ``episodes``) that moved the object, and seconds per reset."""
    env = make_env_fns(env_id, 1, near_starts=True)[0]()
    rng = np.random.default_rng(seed)
    count, reset_s = 0, 0.0
    try:
        for ep in range(episodes):
            tic = time.perf_counter()
            obs, _ = env.reset(seed=seed * 100_000 + ep, options={OPTION_KEY: p})
            reset_s += time.perf_counter() - tic
            start = np.array(obs["achieved_goal"])
            for _ in range(int(env.spec.max_episode_steps)):  # type: ignore[union-attr,arg-type]
                if rng.random() < 0.3:
                    action = rng.uniform(-1.0, 1.0, 4)
                else:
                    action = np.clip(rng.normal(0.0, 0.2, 4), -1.0, 1.0)
                obs, *_ = env.step(action.astype(np.float32))
            count += int(np.linalg.norm(np.array(obs["achieved_goal"]) - start) > 0.02)
    finally:
        env.close()
    return count, reset_s / episodes


def main() -> None:
    """Measure every task at p = 0 and p = 1 and write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rows = []
    for env_id in TASKS:
        for p in (0.0, 1.0):
            n, reset_s = moved(env_id, p, args.episodes, args.seed)
            rows.append({"env": env_id, "near_start_prob": p, "episodes": args.episodes, "moved": n,
                         "reset_ms": 1e3 * reset_s})
            print(rows[-1], flush=True)
    OUT.write_text(json.dumps({"command": f"python benchmarks/near_starts_contact.py --episodes {args.episodes}",
                               "radius_m": list(FETCH_RADIUS), "seed": args.seed, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
