"""How often an exploring, untrained policy moves the object, from stock and from near-object starts.

The ranking diagnosis (docs/ranking.md) puts the time a Fetch run takes down to how late its
policy starts to push. This measures what ``--near-starts`` changes about that at the start of
training: episodes of the baselines exploration around a zero action (the untrained actor's
output is close to zero; with probability ``random_eps`` = 0.3 a uniform random action, else
Gaussian noise of std ``noise_eps`` = 0.2, clipped), from the env's own starts (``p = 0``), from starts beside the object (``p = 1``) and, on
FetchPickAndPlace, from grasped starts (``--grasp-starts``: ``p = 1, q = 1``). An episode "moves
the object" when the object ends more than 0.02 m from where it started (the oracle's group 0).
An episode's "air" steps are those after its first whose achieved goal (the object) is more
than 0.03 m above its resting height on the table (the env's ``height_offset``): only those give
HER's relabelling goals in the air, where half of PickAndPlace's goals are. Writes
``benchmarks/results/near_starts_contact.json``.

    python benchmarks/near_starts_contact.py --episodes 200
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from herrank.envs.assist import FETCH_RADIUS, GRASP_OPTION_KEY, OPTION_KEY, supports_grasp_starts
from herrank.envs.make import make_env_fns

TASKS = ("FetchPush-v4", "FetchSlide-v4", "FetchPickAndPlace-v4")
OUT = Path(__file__).parent / "results" / "near_starts_contact.json"


#: An achieved goal this far (m) above the object's resting height counts as in the air.
AIR_M = 0.03


def moved(env_id: str, p: float, episodes: int, seed: int, q: float = 0.0) -> dict[str, float]:
    """Episodes (of ``episodes``) that moved the object, air steps and episodes, ms per reset."""
    env = make_env_fns(env_id, 1, near_starts=True)[0]()
    rng = np.random.default_rng(seed)
    count, air_steps, air_episodes, reset_s, steps = 0, 0, 0, 0.0, 0
    options = {OPTION_KEY: p, GRASP_OPTION_KEY: q}  # q = 0 draws nothing: near starts bit for bit
    try:
        for ep in range(episodes):
            tic = time.perf_counter()
            obs, _ = env.reset(seed=seed * 100_000 + ep, options=options)
            reset_s += time.perf_counter() - tic
            table = float(env.unwrapped.height_offset)  # type: ignore[attr-defined]
            start = np.array(obs["achieved_goal"])
            up = 0
            for _ in range(int(env.spec.max_episode_steps)):  # type: ignore[union-attr,arg-type]
                if rng.random() < 0.3:
                    action = rng.uniform(-1.0, 1.0, 4)
                else:
                    action = np.clip(rng.normal(0.0, 0.2, 4), -1.0, 1.0)
                obs, *_ = env.step(action.astype(np.float32))
                up += int(float(obs["achieved_goal"][2]) - table > AIR_M)
                steps += 1
            count += int(np.linalg.norm(np.array(obs["achieved_goal"]) - start) > 0.02)
            air_steps += up
            air_episodes += int(up > 0)
    finally:
        env.close()
    return {"moved": count, "air_episodes": air_episodes, "air_step_frac": air_steps / max(steps, 1),
            "reset_ms": 1e3 * reset_s / episodes}


def main() -> None:
    """Measure every task at p = 0 and p = 1 and write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=OUT, help=f"the JSON to write (default: {OUT})")
    args = ap.parse_args()
    rows = []
    for env_id in TASKS:
        probe = make_env_fns(env_id, 1, near_starts=True)[0]()
        grasp = supports_grasp_starts(probe)
        probe.close()
        for p, q in ((0.0, 0.0), (1.0, 0.0), *(((1.0, 1.0),) if grasp else ())):
            rows.append({"env": env_id, "near_start_prob": p, "grasp_start_prob": q, "episodes": args.episodes,
                         **moved(env_id, p, args.episodes, args.seed, q)})
            print(rows[-1], flush=True)
    args.out.write_text(json.dumps({"command": f"python benchmarks/near_starts_contact.py --episodes {args.episodes}",
                               "radius_m": list(FETCH_RADIUS), "seed": args.seed, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
