"""A tiny 2-D point-mass goal env: fast enough for behavioural tests of HER."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class PointGoalEnv(gym.Env):
    """Move a point in ``[-1, 1]^2`` to a random goal; sparse reward -1/0.

    The action is a displacement of at most ``0.15`` per axis and step. Success means the
    point is within ``distance_threshold`` of the goal. Without hindsight relabelling a random
    policy almost never sees a reward, which makes the value of HER easy to measure.
    """

    metadata = {"render_modes": []}

    def __init__(self, distance_threshold: float = 0.08, step_size: float = 0.15) -> None:
        self.distance_threshold = distance_threshold
        self.step_size = step_size
        box = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        self.observation_space = spaces.Dict(
            {"observation": box, "achieved_goal": box, "desired_goal": box}
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._pos = np.zeros(2)
        self._goal = np.zeros(2)

    def compute_reward(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any = None
    ) -> np.ndarray:
        """Vectorised sparse reward: 0 within the threshold, else -1."""
        d = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
        return -(d > self.distance_threshold).astype(np.float64)

    def _obs(self) -> dict[str, np.ndarray]:
        return {
            "observation": self._pos.copy(),
            "achieved_goal": self._pos.copy(),
            "desired_goal": self._goal.copy(),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        self._pos = self.np_random.uniform(-1.0, 1.0, size=2)
        self._goal = self.np_random.uniform(-1.0, 1.0, size=2)
        return self._obs(), {"is_success": 0.0}

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self._pos = np.clip(self._pos + self.step_size * a, -1.0, 1.0)
        reward = float(self.compute_reward(self._pos, self._goal))
        info = {"is_success": float(reward == 0.0)}
        return self._obs(), reward, False, False, info
