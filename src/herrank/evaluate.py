"""Evaluate a saved policy on fresh seeded episodes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from herrank.checkpoint import _PolicyActor, load_policy
from herrank.config import TrainConfig
from herrank.envs.make import env_info, make_goal_env, make_vector_env
from herrank.errors import UsageError
from herrank.rollout import RolloutWorker


def evaluate_run(run_dir: str | Path, episodes: int, seed: int = 0, which: str = "best",
                 n_envs: int = 1) -> dict[str, float | int | str]:
    """Run ``episodes`` deterministic episodes of a run's policy; success rate and mean return."""
    run_dir = Path(run_dir)
    if episodes <= 0:
        raise UsageError(f"--episodes must be a positive integer, got {episodes}")
    if not (run_dir / "config.json").is_file():
        raise UsageError(f"{run_dir} holds no herrank run (no config.json)")
    cfg = TrainConfig.from_json(run_dir / "config.json")
    policy = load_policy(run_dir, which=which)
    probe = make_goal_env(cfg.env_id)
    horizon = env_info(probe).horizon
    probe.close()
    venv = make_vector_env(cfg.env_id, n_envs, "sync")
    try:
        stats = RolloutWorker(venv, horizon).evaluate(_PolicyActor(policy), episodes,
                                                      np.random.default_rng(seed))
    finally:
        venv.close()
    return {"run_dir": str(run_dir), "env_id": cfg.env_id, "checkpoint": which,
            "checkpoint_epoch": policy.epoch, "episodes": episodes, "seed": seed,
            "success_rate": float(stats.success.mean()), "mean_return": float(stats.returns.mean())}


def main_json(run_dir: str, episodes: int, seed: int, which: str) -> str:
    """The JSON line ``herrank eval`` prints."""
    return json.dumps(evaluate_run(run_dir, episodes, seed, which))
