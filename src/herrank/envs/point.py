"""A tiny 2-D point-mass goal env: fast enough for behavioural tests of HER."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


def sparse_reward(achieved_goal: np.ndarray, desired_goal: np.ndarray, threshold: float) -> np.ndarray:
    """0 where the achieved goal is within ``threshold`` of the desired one, else -1 (vectorised)."""
    d = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
    return -(d > threshold).astype(np.float64)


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
        return sparse_reward(achieved_goal, desired_goal, self.distance_threshold)

    def _obs(self) -> dict[str, np.ndarray]:
        return {
            "observation": self._pos.copy(),
            "achieved_goal": self._pos.copy(),
            "desired_goal": self._goal.copy(),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode (gymnasium API): random start and goal."""
        super().reset(seed=seed)
        self._pos = self.np_random.uniform(-1.0, 1.0, size=2)
        self._goal = self.np_random.uniform(-1.0, 1.0, size=2)
        return self._obs(), {"is_success": 0.0}

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        """Move by ``step_size * clip(action, -1, 1)`` (gymnasium API)."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self._pos = np.clip(self._pos + self.step_size * a, -1.0, 1.0)
        reward = float(self.compute_reward(self._pos, self._goal))
        info = {"is_success": float(reward == 0.0)}
        return self._obs(), reward, False, False, info


def _ring(rng: np.random.Generator, r_min: float, r_max: float) -> np.ndarray:
    """A 2-D offset with uniform direction and length uniform in ``[r_min, r_max]``."""
    angle = rng.uniform(0.0, 2 * np.pi)
    return rng.uniform(r_min, r_max) * np.array([np.cos(angle), np.sin(angle)])


class PointPushEnv(gym.Env):
    """A point and a puck in ``[-1, 1]^2``: bring the puck to a random goal; reward -1/0.

    The achieved goal is the puck's position, so, as in FetchPush, an episode that never
    reaches the puck relabels to goals it trivially "reached" and teaches nothing about moving
    it: the case experience ranking is meant for. The point moves by at most ``step_size`` per
    axis and step. Once it ends a step within ``contact`` of the puck, the puck sticks to it
    (``magnet``, the default: reach, then carry), or, with ``magnet=False``, is shoved out along
    the line between them to distance ``contact`` (a pusher). The point starts ``start_range``
    from the puck and the goal lies ``goal_range`` from it (uniform directions), never within
    the success threshold at reset. Observation: point position, puck position, puck relative to
    the point (the Fetch layout in 2-D).
    """

    metadata = {"render_modes": []}

    def __init__(
        self, distance_threshold: float = 0.1, step_size: float = 0.15, contact: float = 0.2,
        start_range: tuple[float, float] = (0.3, 0.6), goal_range: tuple[float, float] = (0.2, 0.4),
        magnet: bool = True,
    ) -> None:
        self.distance_threshold, self.step_size, self.contact = distance_threshold, step_size, contact
        self.magnet = magnet
        self.start_range, self.goal_range = start_range, goal_range
        box2 = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        self.observation_space = spaces.Dict({
            "observation": spaces.Box(-2.0, 2.0, shape=(6,), dtype=np.float64),
            "achieved_goal": box2, "desired_goal": box2,
        })
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._pos, self._puck, self._goal = np.zeros(2), np.zeros(2), np.zeros(2)

    def compute_reward(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any = None
    ) -> np.ndarray:
        """Vectorised sparse reward on the puck's position (as :class:`PointGoalEnv`'s)."""
        return sparse_reward(achieved_goal, desired_goal, self.distance_threshold)

    def _obs(self) -> dict[str, np.ndarray]:
        return {
            "observation": np.concatenate([self._pos, self._puck, self._puck - self._pos]),
            "achieved_goal": self._puck.copy(),
            "desired_goal": self._goal.copy(),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode (gymnasium API): random start and goal."""
        super().reset(seed=seed)
        rng = self.np_random
        self._puck = rng.uniform(-0.5, 0.5, size=2)
        self._pos = self._puck + _ring(rng, *self.start_range)
        self._goal = np.clip(self._puck + _ring(rng, *self.goal_range), -1.0, 1.0)
        return self._obs(), {"is_success": 0.0}

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        """Move by ``step_size * clip(action, -1, 1)`` (gymnasium API)."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self._pos = np.clip(self._pos + self.step_size * a, -1.0, 1.0)
        rel = self._puck - self._pos
        d = float(np.linalg.norm(rel))
        if d < self.contact:
            if self.magnet:  # the puck sticks to the pusher
                self._puck = self._pos.copy()
            else:  # the puck is shoved out to the contact radius
                direction = rel / d if d > 1e-9 else np.array([1.0, 0.0])
                self._puck = np.clip(self._pos + self.contact * direction, -1.0, 1.0)
        reward = float(self.compute_reward(self._puck, self._goal))
        return self._obs(), reward, False, False, {"is_success": float(reward == 0.0)}
