"""Environment registration and construction helpers."""

from __future__ import annotations

import gymnasium as gym


def register_envs() -> None:
    """Register herrank's environments with gymnasium (idempotent)."""
    specs = {
        "herrank/PointGoal-v0": ("herrank.envs.point:PointGoalEnv", 20),
        "herrank/PointPush-v0": ("herrank.envs.point:PointPushEnv", 20),
        "herrank/AuboDoor-v0": ("herrank.envs.door:AuboDoorEnv", 50),
    }
    for env_id, (entry_point, steps) in specs.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=entry_point, max_episode_steps=steps)
