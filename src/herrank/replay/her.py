"""Hindsight Experience Replay as a pure, vectorised sampling function.

Shape after baselines ``her/her_sampler.py::make_sample_her_transitions``, with named fields
and an explicit rng. Relabelling happens at sample time: a sampled transition's goal is
replaced, with probability ``1 - 1/(1 + replay_k)``, by an achieved goal of the same episode.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

RewardFn = Callable[[np.ndarray, np.ndarray, object], np.ndarray]


class GoalStrategy(str, Enum):  # noqa: UP042 - str() of a member stays as it was
    """Where relabelled goals come from, for a transition at step ``t`` of ``T``.

    * ``future``: the achieved goal at ``t'`` uniform in ``[t+1, T]`` (after the transition).
    * ``final``: the achieved goal at ``T``, the end of the episode.
    * ``episode``: the achieved goal at ``t'`` uniform in ``[0, T]``.
    * ``none``: no relabelling (plain DDPG with the original goals).
    """

    FUTURE = "future"
    FINAL = "final"
    EPISODE = "episode"
    NONE = "none"

    @classmethod
    def parse(cls, name: str | GoalStrategy) -> GoalStrategy:
        """Look a strategy up by its string name."""
        try:
            return cls(name)
        except ValueError:
            names = ", ".join(s.value for s in cls)
            raise ValueError(f"unknown goal strategy {name!r}; choose from {names}") from None


def relabel_probability(replay_k: int, strategy: GoalStrategy = GoalStrategy.FUTURE) -> float:
    """``1 - 1/(1 + replay_k)``, or 0 for strategy ``none``: 0.8 for ``replay_k = 4``."""
    if GoalStrategy.parse(strategy) is GoalStrategy.NONE:
        return 0.0
    return 1.0 - 1.0 / (1.0 + replay_k)


@dataclass(frozen=True)
class HERDraws:
    """The random part of a HER batch: per transition its episode, step, whether its goal is
    relabelled and the step whose achieved goal it takes (:func:`draw_her_indices`)."""

    episode: np.ndarray
    t: np.ndarray
    relabel: np.ndarray
    t_goal: np.ndarray

    @staticmethod
    def concatenate(draws: Sequence[HERDraws]) -> HERDraws:
        """Several batches' draws as one (batch after batch)."""
        return HERDraws(*(np.concatenate([getattr(d, f) for d in draws])
                          for f in ("episode", "t", "relabel", "t_goal")))


def draw_her_indices(
    n_episodes: int,
    horizon: int,
    batch_size: int,
    rng: np.random.Generator,
    strategy: GoalStrategy | str = GoalStrategy.FUTURE,
    replay_k: int = 4,
    relabel_mask: np.ndarray | None = None,
    episode_cdf: np.ndarray | None = None,
) -> HERDraws:
    """Every random draw of one HER batch, in :func:`sample_her_transitions`' order (its
    arguments' meaning); :func:`gather_her_transitions` turns them into the batch."""
    strategy = GoalStrategy.parse(strategy)
    if episode_cdf is None:
        ep = rng.integers(0, n_episodes, size=batch_size)
    else:
        u = rng.random(batch_size) * episode_cdf[n_episodes - 1]
        ep = np.minimum(np.searchsorted(episode_cdf[:n_episodes], u, side="right"), n_episodes - 1)
    t = rng.integers(0, horizon, size=batch_size)
    relabel = rng.random(batch_size) < relabel_probability(replay_k, strategy)
    if relabel_mask is not None:
        relabel &= relabel_mask[ep]
    if strategy is GoalStrategy.FUTURE:
        # floor(U * (T - t)) is uniform on {0, ..., T-t-1}, so t' is uniform on [t+1, T].
        t_goal = t + 1 + (rng.random(batch_size) * (horizon - t)).astype(np.int64)
    elif strategy is GoalStrategy.FINAL:
        t_goal = np.full(batch_size, horizon)
    else:  # EPISODE (NONE never relabels)
        t_goal = rng.integers(0, horizon + 1, size=batch_size)
    return HERDraws(ep, t, relabel, t_goal)


def sample_her_transitions(
    episodes: Mapping[str, np.ndarray],
    n_episodes: int,
    batch_size: int,
    rng: np.random.Generator,
    reward_fn: RewardFn,
    strategy: GoalStrategy | str = GoalStrategy.FUTURE,
    replay_k: int = 4,
    episode_p: np.ndarray | None = None,
    relabel_mask: np.ndarray | None = None,
    episode_cdf: np.ndarray | None = None,
    n_step: int = 1,
    gamma: float = 0.98,
) -> dict[str, np.ndarray]:
    """Sample ``batch_size`` transitions from the first ``n_episodes`` stored episodes.

    Args:
        episodes: episode-major arrays ``observation (N, T+1, o)``, ``achieved_goal (N, T+1, g)``,
            ``desired_goal (N, T, g)`` and ``action (N, T, a)``; rows ``>= n_episodes`` are ignored.
        n_episodes: number of valid rows.
        batch_size: transitions to return.
        rng: the source of all randomness.
        reward_fn: the env's vectorised ``compute_reward(achieved_goal, desired_goal, info)``.
        strategy: a :class:`GoalStrategy` or its name.
        replay_k: relabel ratio; the relabel probability is ``1 - 1/(1 + replay_k)``.
        episode_p: optional sampling probabilities over the ``n_episodes`` episodes (uniform if None).
        relabel_mask: optional per-episode booleans; episodes marked False are never relabelled.
        episode_cdf: optionally, ``np.cumsum(episode_p)`` computed once by the caller (it saves an
            O(n_episodes) pass per batch when the probabilities change less often than batches).
        n_step: steps of the return (multi-step HER, Yang et al. 2021). Above 1, ``reward`` is
            ``sum_i gamma^i r_{t+i}`` over the ``k = min(n_step, T - t)`` steps left, each
            reward recomputed for the (relabelled) goal, ``next_observation`` is the observation
            at ``t + k`` and ``discount`` is ``gamma^k``, the weight of the bootstrapped value.
            No random draw depends on it, so the batch is otherwise the one-step batch.
        gamma: the discount of the multi-step return (unused at ``n_step = 1``).

    Returns:
        ``observation, next_observation, achieved_goal, next_achieved_goal, desired_goal,
        action, reward`` plus the bookkeeping arrays ``episode``, ``t`` and ``relabelled``
        (and ``discount`` when ``n_step > 1``). ``next_achieved_goal`` is always the one at
        ``t + 1``.
    """
    if episode_cdf is None and episode_p is not None:
        episode_cdf = np.cumsum(episode_p)
    draws = draw_her_indices(n_episodes, episodes["action"].shape[1], batch_size, rng, strategy, replay_k,
                             relabel_mask, episode_cdf)
    return gather_her_transitions(episodes, draws, reward_fn, n_step, gamma)


def gather_her_transitions(
    episodes: Mapping[str, np.ndarray],
    draws: HERDraws,
    reward_fn: RewardFn,
    n_step: int = 1,
    gamma: float = 0.98,
) -> dict[str, np.ndarray]:
    """The transitions ``draws`` pick (relabelled, with rewards recomputed): what
    :func:`sample_her_transitions` returns. Every step is row by row, so the draws of several
    batches gathered at once give each batch's rows exactly."""
    horizon = episodes["action"].shape[1]
    ep, t, relabel, t_goal = draws.episode, draws.t, draws.relabel, draws.t_goal
    batch_size = len(ep)
    # Gather rows through flat (episode-major) indices: one 1-D take per array, the same values
    # as indexing [ep, t].
    obs, ag = _rows(episodes["observation"]), _rows(episodes["achieved_goal"])
    i = ep * (horizon + 1) + t  # row of (ep, t) in the (T+1)-step arrays
    j = ep * horizon + t  # and in the T-step ones
    goal = np.take(_rows(episodes["desired_goal"]), j, axis=0)
    if relabel.any():
        goal[relabel] = np.take(ag, (ep * (horizon + 1) + t_goal)[relabel], axis=0)
    next_ag = np.take(ag, i + 1, axis=0)
    reward = np.asarray(reward_fn(next_ag, goal, {}), dtype=np.float32).reshape(batch_size)
    out = {
        "observation": np.take(obs, i, axis=0),
        "next_observation": np.take(obs, i + 1, axis=0),
        "achieved_goal": np.take(ag, i, axis=0),
        "next_achieved_goal": next_ag,
        "desired_goal": goal,
        "action": np.take(_rows(episodes["action"]), j, axis=0),
        "reward": reward,
        "episode": ep,
        "t": t,
        "relabelled": relabel,
    }
    if n_step > 1:
        steps = np.minimum(n_step, horizon - t)  # k: the steps left in the episode, at most n
        ret = reward.astype(np.float64)
        for s in range(1, n_step):
            live = steps > s
            r_s = np.asarray(reward_fn(np.take(ag, np.minimum(i + 1 + s, ag.shape[0] - 1), axis=0),
                                       goal, {}), dtype=np.float64).reshape(batch_size)
            ret += np.where(live, gamma**s * r_s, 0.0)
        out["reward"] = ret.astype(np.float32)
        out["next_observation"] = np.take(obs, i + steps, axis=0)
        out["discount"] = np.power(gamma, steps).astype(np.float32)
    return out


def _rows(a: np.ndarray) -> np.ndarray:
    """``a (N, T, d)`` as ``(N * T, d)`` rows: a view of a contiguous (episode-major) buffer."""
    return np.ascontiguousarray(a).reshape(-1, a.shape[-1])
