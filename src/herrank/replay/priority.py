"""Episode sampling weights: the paper's ranking filter, soft rank priority, and EBP.

All three act at sampling time on per-episode metadata stored in the buffer (``rank``, and the
energy in ``priority``), so they are switches on one trainer and one HER sampler:

* **filter** (Algorithm 1 of the paper). The paper stores every real transition and, for an
  episode whose group passes the threshold, ``k`` hindsight copies of each. Sampling uniformly
  from that store is the same as sampling a passing episode ``1 + k`` times as often as a failing
  one, relabelling a passing episode's transitions with probability ``k / (1 + k)``, and never
  relabelling a failing episode's (``tests/test_ranking.py`` checks the equivalence).
* **rank** (soft rank priority): episode weights per group, every episode relabelled as in HER.
* **energy** (Zhao & Tresp 2018): weights ``E^(1/temperature)`` from the trajectory energy of
  the achieved goal; combined with a ranker, the filter's weights multiply the energy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from herrank.config import PRIORITIES

__all__ = ["DEFAULT_RANK_WEIGHTS", "PRIORITIES", "SamplingScheme", "trajectory_energy"]

#: Default soft-priority weights of groups 0..4 (group 0 sampled 5x as often as group 4).
DEFAULT_RANK_WEIGHTS: tuple[float, ...] = (5.0, 4.0, 3.0, 2.0, 1.0)


def trajectory_energy(
    achieved_goal: np.ndarray, dt: float, clip_energy: float = 0.5, g: float = 9.81, m: float = 1.0
) -> np.ndarray:
    """EBP trajectory energy of each episode's achieved goal, ``(n,)``.

    As in Zhao & Tresp's ``energy_transition``: per step the potential energy
    ``m g (z_t - z_0)`` plus the kinetic energy ``0.5 m |v_t|^2`` with ``v_t = (ag_t - ag_{t-1})/dt``;
    the first step's energy and every later step's increase are clipped to ``[0, clip_energy]``
    and summed over the episode.

    Args:
        achieved_goal: ``(n, T+1, goal_dim)``; the last axis is xyz (z is up), or xy.
        dt: seconds between steps (0.04 for Fetch: 20 substeps of 0.002 s).
        clip_energy: upper clip of each step's energy increase.
    """
    ag = np.asarray(achieved_goal, dtype=np.float64)
    # planar goals (the 2-D toy envs) have no height and so no potential energy
    height = ag[:, 1:, 2] - ag[:, :1, 2] if ag.shape[-1] >= 3 else np.zeros(ag[:, 1:, 0].shape)
    velocity = np.diff(ag, axis=1) / dt
    total = m * g * height + 0.5 * m * np.sum(velocity**2, axis=-1)  # (n, T)
    transition = total.copy()
    transition[:, 1:] = np.diff(total, axis=1)
    return np.clip(transition, 0.0, clip_energy).sum(axis=1)


@dataclass(frozen=True)
class SamplingScheme:
    """How episodes are weighted and which may be relabelled.

    Attributes:
        priority: ``uniform``, ``rank`` or ``energy``.
        filter: apply the ranking filter (a ranker is set and ``priority != "rank"``).
        threshold: worst group that still gets hindsight transitions (the filter's cut).
        replay_k: HER ratio ``k``; a passing episode weighs ``1 + k`` against a failing one.
        rank_weights: soft-priority weight per group (``priority == "rank"``).
        temperature: EBP's ``p ~ E^(1/temperature)``.
    """

    priority: str = "uniform"
    filter: bool = False
    threshold: int = 3
    replay_k: int = 4
    rank_weights: Sequence[float] = DEFAULT_RANK_WEIGHTS
    temperature: float = 1.0

    @property
    def active(self) -> bool:
        """False for plain HER (uniform episodes, all relabelled): the sampler's fast path."""
        return self.filter or self.priority != "uniform"

    def passes(self, rank: np.ndarray) -> np.ndarray:
        """Episodes whose group gets hindsight transitions (all of them without the filter)."""
        rank = np.asarray(rank)
        if not self.filter:
            return np.ones(rank.shape, dtype=bool)
        return (rank >= 0) & (rank <= self.threshold)

    def weights(self, rank: np.ndarray, energy: np.ndarray) -> np.ndarray:
        """Unnormalised sampling weight per episode (float64)."""
        rank = np.asarray(rank)
        if self.priority == "rank":
            last = len(self.rank_weights) - 1  # an unranked episode (-1) counts as the worst group
            w = np.asarray(self.rank_weights, dtype=np.float64)[np.where(rank < 0, last, np.minimum(rank, last))]
        elif self.priority == "energy":
            e = np.asarray(energy, dtype=np.float64)
            w = np.power(e, 1.0 / self.temperature) if e.any() else np.ones(e.shape)
        else:
            w = np.ones(rank.shape, dtype=np.float64)
        if self.filter:
            w = w * np.where(self.passes(rank), 1.0 + self.replay_k, 1.0)
        return w

    def probabilities(self, rank: np.ndarray, energy: np.ndarray) -> np.ndarray:
        """Episode sampling probabilities (uniform if every weight is zero)."""
        w = self.weights(rank, energy)
        s = w.sum()
        return w / s if s > 0 else np.full(w.shape, 1.0 / max(len(w), 1))
