"""Measure what the oracle rankers see in early training, to choose their defaults.

For each Fetch object task it collects episodes as epoch 1 of a run collects them (an untrained
actor with the baselines exploration: Gaussian noise 0.2 and a 0.3 chance of a uniform random
action), and optionally the stored episodes of the first epochs of existing runs
(``--from-run RUN_DIR --epochs E`` reads ``RUN_DIR/checkpoints/buffer/epoch_0000{1..E}.npz``).
It reports the distribution of the object's displacement (for the "moved it" cut of group 0)
and the quartiles of the final gripper-object distance over episodes that did not move it
(the bin edges of groups 1-4), and writes ``benchmarks/results/rank_edges.json``.

    python benchmarks/rank_edges.py --episodes 1000
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from herrank.agent.ddpg import DDPG
from herrank.config import TrainConfig
from herrank.envs.make import env_info, make_goal_env, make_vector_env
from herrank.ranking.fetch import MOVE_THRESHOLD, final_distance, object_displacement
from herrank.replay.episode import Episodes
from herrank.rollout import RolloutWorker

TASKS = ("FetchPush-v4", "FetchPickAndPlace-v4", "FetchSlide-v4")


def _concat(parts: list[Episodes]) -> Episodes:
    """One batch of the episodes of ``parts``, in order."""
    return Episodes(np.concatenate([p.observation for p in parts]), np.concatenate([p.achieved_goal for p in parts]),
                    np.concatenate([p.desired_goal for p in parts]), np.concatenate([p.action for p in parts]))


def early_episodes(env_id: str, n: int, seed: int) -> Episodes:
    """``n`` episodes from a fresh (untrained) agent with exploration, as in epoch 1."""
    torch.manual_seed(seed)
    env = make_goal_env(env_id)
    info = env_info(env)
    env.close()
    agent = DDPG(info, TrainConfig(env_id=env_id, seed=seed), 0.98)
    venv = make_vector_env(env_id, 2, "sync")
    worker = RolloutWorker(venv, info.horizon)
    rng = np.random.default_rng(seed)
    parts = []
    for _ in tqdm(range(n // 2), desc=env_id, unit="pair"):
        ep, _ = worker.generate(agent, True, rng)
        parts.append(ep)
    venv.close()
    return _concat(parts)


def run_episodes(run_dir: Path, epochs: int) -> Episodes:
    """Episodes stored in the first ``epochs`` epochs of a herrank run."""
    parts = []
    for e in range(1, epochs + 1):
        with np.load(run_dir / "checkpoints" / "buffer" / f"epoch_{e:05d}.npz") as z:
            parts.append(Episodes(z["observation"], z["achieved_goal"], z["desired_goal"], z["action"]))
    return _concat(parts)


def stats(ep: Episodes) -> dict[str, object]:
    """Displacement and final-distance statistics of a batch of episodes."""
    disp, dist = object_displacement(ep), final_distance(ep)
    still = disp <= MOVE_THRESHOLD
    q = np.quantile(dist[still], [0.25, 0.5, 0.75]) if still.any() else np.full(3, np.nan)
    return {
        "episodes": ep.n,
        "displacement_quantiles_m": dict(zip(("p50", "p75", "p90", "p95", "p99"),
                                             np.quantile(disp, [.5, .75, .9, .95, .99]).round(4).tolist(), strict=True)),
        "frac_moved_gt": {str(t): float((disp > t).mean()) for t in (0.001, 0.005, 0.01, 0.02, 0.05)},
        "final_distance_quartiles_m_not_moved": q.round(4).tolist(),
        "suggested_edges_m": (np.round(q / 0.005) * 0.005).round(3).tolist(),
        "final_distance_at_reset_median_m": float(np.median(np.linalg.norm(ep.observation[:, 0, 6:9], axis=-1))),
    }


def main() -> None:
    """Measure each task and write the JSON."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tasks", nargs="+", default=list(TASKS))
    p.add_argument("--from-run", type=Path, nargs="*", default=[], help="FetchPush run dirs to read too")
    p.add_argument("--epochs", type=int, default=5, help="epochs of --from-run to read")
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "rank_edges.json")
    args = p.parse_args()
    torch.set_num_threads(1)
    out: dict[str, object] = {"move_threshold_m": MOVE_THRESHOLD, "policy": "untrained actor + baselines exploration"}
    for env_id in args.tasks:
        out[env_id] = stats(early_episodes(env_id, args.episodes, args.seed))
        print(env_id, json.dumps(out[env_id]))
    for run in args.from_run:
        key = f"{run} epochs 1-{args.epochs}"
        out[key] = stats(run_episodes(run, args.epochs))
        print(key, json.dumps(out[key]))
    args.out.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
