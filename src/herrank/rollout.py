"""Collect whole episodes from a vector of goal envs."""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import dataclass
from typing import Protocol

import gymnasium as gym
import numpy as np

from herrank.replay.episode import Episodes


class Actor(Protocol):
    """Anything with ``act(o, g, explore, rng) -> actions`` (the DDPG learner or a Policy)."""

    def act(self, o: np.ndarray, g: np.ndarray, explore: bool,
            rng: np.random.Generator | None = None) -> np.ndarray:
        """Actions for observations ``o`` and goals ``g``; ``explore`` adds the training noise."""
        ...


@dataclass
class RolloutStats:
    """Per-episode outcomes of a batch."""

    success: np.ndarray
    returns: np.ndarray


class RolloutWorker:
    """Runs ``venv.num_envs`` episodes of length ``horizon`` at a time, all envs in lockstep.

    ``timers`` accumulates seconds spent in ``env`` (stepping) and ``inference`` (the actor).
    """

    def __init__(self, venv: gym.vector.VectorEnv, horizon: int, timers: defaultdict | None = None) -> None:
        self.venv = venv
        self.horizon = horizon
        self.timers: defaultdict[str, float] = timers if timers is not None else defaultdict(float)

    @property
    def num_envs(self) -> int:
        """Episodes per batch."""
        return int(self.venv.num_envs)

    def generate(
        self, agent: Actor, explore: bool, rng: np.random.Generator
    ) -> tuple[Episodes, RolloutStats]:
        """One batch of episodes; env seeds are drawn from ``rng`` (so runs are reproducible)."""
        n, T = self.num_envs, self.horizon
        seeds = [int(s) for s in rng.integers(0, 2**31 - 1, size=n)]
        tic = time.perf_counter()
        obs, _ = self.venv.reset(seed=seeds)  # type: ignore[arg-type]  # vector envs take a list
        self.timers["env"] += time.perf_counter() - tic
        o = np.empty((n, T + 1, obs["observation"].shape[-1]), np.float32)
        ag = np.empty((n, T + 1, obs["achieved_goal"].shape[-1]), np.float32)
        g = np.empty((n, T, obs["desired_goal"].shape[-1]), np.float32)
        u = np.empty((n, T, int(np.prod(self.venv.single_action_space.shape or ()))), np.float32)
        returns = np.zeros(n)
        o[:, 0], ag[:, 0] = obs["observation"], obs["achieved_goal"]
        info: dict = {}
        for t in range(T):
            g[:, t] = obs["desired_goal"]
            tic = time.perf_counter()
            action = agent.act(obs["observation"], obs["desired_goal"], explore, rng)
            toc = time.perf_counter()
            obs, reward, _, _, info = self.venv.step(action)
            self.timers["inference"] += toc - tic
            self.timers["env"] += time.perf_counter() - toc
            u[:, t] = action
            o[:, t + 1], ag[:, t + 1] = obs["observation"], obs["achieved_goal"]
            returns += reward
        final_info = {
            k: np.asarray(v) for k, v in info.items()
            if not k.startswith("_") and np.asarray(v).dtype.kind in "biuf"
        }
        success = np.asarray(final_info.get("is_success", np.zeros(n)), dtype=np.float64)
        return Episodes(o, ag, g, u, final_info), RolloutStats(success, returns)

    def evaluate(self, agent: Actor, n_episodes: int, rng: np.random.Generator) -> RolloutStats:
        """``n_episodes`` deterministic episodes (batches of ``num_envs``; extras dropped)."""
        stats = [self.generate(agent, False, rng)[1] for _ in range(-(-n_episodes // self.num_envs))]
        return RolloutStats(
            np.concatenate([s.success for s in stats])[:n_episodes],
            np.concatenate([s.returns for s in stats])[:n_episodes],
        )
