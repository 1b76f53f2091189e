"""Baselines' exploration: Gaussian noise on the action, and a ``random_eps`` chance of a uniform one.

The noise never depends on the observations, so a rollout can draw a whole episode's worth at
its start (:meth:`Exploration.draw`) and hand each env its rows: the draws, in the order a
step-by-step rollout makes them, are the same numbers however the envs are then stepped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Noise:
    """Draws for ``steps`` steps of ``n`` envs: ``gauss`` and ``uniform`` ``(steps, n, act_dim)``,
    ``pick`` ``(steps, n, 1)`` (whether the uniform action replaces the policy's)."""

    gauss: np.ndarray
    uniform: np.ndarray
    pick: np.ndarray

    def env(self, i: int) -> Noise:
        """The draws of env ``i`` alone, shaped for one env (``n = 1``)."""
        return Noise(self.gauss[:, i:i + 1], self.uniform[:, i:i + 1], self.pick[:, i:i + 1])


@dataclass(frozen=True)
class Exploration:
    """``u <- clip(u + noise_eps * max_u * N(0, 1), -max_u, max_u)``, then with probability
    ``random_eps`` a uniform action in ``[-max_u, max_u]`` instead (baselines ``her/ddpg.py``)."""

    noise_eps: float
    random_eps: float
    max_u: float

    def draw(self, rng: np.random.Generator, steps: int, n: int, act_dim: int) -> Noise:
        """The draws for ``steps`` steps, step by step in baselines' order."""
        m = self.max_u
        gauss = np.empty((steps, n, act_dim))
        uniform = np.empty((steps, n, act_dim))
        pick = np.empty((steps, n, 1), dtype=bool)
        for t in range(steps):
            gauss[t] = rng.standard_normal((n, act_dim))
            uniform[t] = rng.uniform(-m, m, size=(n, act_dim))
            pick[t] = rng.binomial(1, self.random_eps, size=(n, 1)).astype(bool)
        return Noise(gauss, uniform, pick)

    def apply(self, u: np.ndarray, noise: Noise, t: int) -> np.ndarray:
        """The exploratory actions of step ``t`` for the policy's actions ``u`` ``(n, act_dim)``."""
        m = self.max_u
        u = np.clip(u + self.noise_eps * m * noise.gauss[t], -m, m)
        return np.where(noise.pick[t], noise.uniform[t], u)
