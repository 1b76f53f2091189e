"""The sampling side of replay: episode weights, the relabel mask, and the batches.

:class:`HERSampler` owns everything between the episode buffer and the learner: the episode
sampling probabilities and the per-episode relabel mask (recomputed by :meth:`HERSampler.refresh`
when the buffer changes), training batches (:meth:`HERSampler.sample`), and the transitions
of newly stored episodes that update the normalisers (:meth:`HERSampler.normalizer_batch`).
The paper's Algorithm 1 is :func:`rank_filter`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from herrank.core.episode import Episodes
from herrank.replay.buffer import EpisodeBuffer
from herrank.replay.her import (
    GoalStrategy,
    HERDraws,
    draw_her_indices,
    gather_her_transitions,
    sample_her_transitions,
)

RewardFn = Callable[..., np.ndarray]
#: What a ranker's groups do to sampling: nothing, the paper's filter, or soft per-group weights.
RANK_MODES = ("none", "filter", "soft")
#: Default soft-priority weights of groups 0..4 (group 0 sampled 5x as often as group 4).
DEFAULT_RANK_WEIGHTS: tuple[float, ...] = (5.0, 4.0, 3.0, 2.0, 1.0)


def rank_filter(rank: np.ndarray, threshold: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The paper's Algorithm 1 as sampling weights and a relabel mask.

    Algorithm 1 stores every real transition and, for an episode whose group is at most
    ``threshold`` (0 best), also ``k`` hindsight copies of each; other episodes give none.
    Drawing uniformly from that store is the same as drawing a passing episode ``1 + k`` times
    as often as a failing one, relabelling a passing episode's transition with probability
    ``k / (1 + k)`` (HER's own rate) and never relabelling a failing one's. So this returns
    per-episode weights ``1 + k`` (passing) or ``1`` (failing, and unranked ``-1``) and the mask
    of passing episodes. ``tests/test_ranking.py`` checks the equivalence against explicit copies.
    """
    rank = np.asarray(rank)
    passes = (rank >= 0) & (rank <= threshold)
    return np.where(passes, 1.0 + k, 1.0), passes


@dataclass(frozen=True)
class SamplingScheme:
    """How episodes are weighted and which may be relabelled.

    Attributes:
        mode: what the episodes' rank groups do: ``none``, ``filter`` (:func:`rank_filter`,
            the paper's Algorithm 1) or ``soft`` (weights per group, every episode relabelled).
        priority: episode weights apart from ranks: ``uniform`` or ``energy`` (EBP), multiplied
            by the filter's weights.
        threshold: the filter's worst passing group.
        replay_k: HER ratio ``k``; a passing episode weighs ``1 + k`` against a failing one.
        rank_weights: weight per group (``soft``).
        temperature: EBP's ``p ~ E^(1/temperature)``.
    """

    mode: str = "none"
    priority: str = "uniform"
    threshold: int = 3
    replay_k: int = 4
    rank_weights: Sequence[float] = DEFAULT_RANK_WEIGHTS
    temperature: float = 1.0

    def __post_init__(self) -> None:
        if self.mode not in RANK_MODES:
            raise ValueError(f"unknown rank mode {self.mode!r}; choose from {', '.join(RANK_MODES)}")

    @property
    def active(self) -> bool:
        """False for plain HER (uniform episodes, all relabelled): the sampler's fast path."""
        return self.mode != "none" or self.priority != "uniform"

    def passes(self, rank: np.ndarray) -> np.ndarray:
        """Episodes whose group gets hindsight transitions (all of them without the filter)."""
        if self.mode != "filter":
            return np.ones(np.shape(rank), dtype=bool)
        return rank_filter(rank, self.threshold, self.replay_k)[1]

    def weights(self, rank: np.ndarray, energy: np.ndarray) -> np.ndarray:
        """Unnormalised sampling weight per episode (float64)."""
        rank = np.asarray(rank)
        if self.mode == "soft":
            last = len(self.rank_weights) - 1  # an unranked episode (-1) counts as the worst group
            w = np.asarray(self.rank_weights, dtype=np.float64)[np.where(rank < 0, last, np.minimum(rank, last))]
        else:
            w = np.ones(rank.shape, dtype=np.float64)
        if self.priority == "energy":
            e = np.asarray(energy, dtype=np.float64)
            ew = np.power(e, 1.0 / self.temperature) if e.any() else np.ones(e.shape)
            w = ew if self.mode != "soft" else w * ew
        if self.mode == "filter":
            w = w * rank_filter(rank, self.threshold, self.replay_k)[0]
        return w

    def probabilities(self, rank: np.ndarray, energy: np.ndarray) -> np.ndarray:
        """Episode sampling probabilities (uniform if every weight is zero)."""
        w = self.weights(rank, energy)
        s = w.sum()
        return w / s if s > 0 else np.full(w.shape, 1.0 / max(len(w), 1))


class HERSampler:
    """HER batches from an :class:`EpisodeBuffer` under a :class:`SamplingScheme`.

    Args:
        buffer: the episode buffer (read, never written).
        reward_fn: the env's vectorised ``compute_reward``.
        strategy: the HER goal strategy.
        replay_k: HER's ratio ``k``.
        scheme: how episodes are weighted and which are relabelled.
        transition_filter: drop transitions whose next achieved goal is this far from the goal.
        goal_filter: drop relabelled transitions whose goal is this far from the episode's.
        n_step: steps of the return the critic learns from (1: one-step TD).
        gamma: the discount of that return.
    """

    def __init__(self, buffer: EpisodeBuffer, reward_fn: RewardFn, strategy: GoalStrategy,
                 replay_k: int, scheme: SamplingScheme, transition_filter: float = 0.0,
                 goal_filter: float = 0.0, n_step: int = 1, gamma: float = 0.98) -> None:
        self.buffer, self.reward_fn, self.strategy = buffer, reward_fn, strategy
        #: Steps of the critic's return and its discount (:func:`sample_her_transitions`).
        self.n_step, self.gamma = n_step, gamma
        self.replay_k, self.scheme = replay_k, scheme
        #: Drop transitions whose next achieved goal is this far from their goal (0: off).
        self.transition_filter = transition_filter
        #: Drop relabelled transitions whose goal is this far from the episode's goal (0: off).
        self.goal_filter = goal_filter
        #: Transitions the two filters dropped since the last :meth:`take_counts`.
        self.dropped = 0
        #: Episode sampling probabilities over the stored episodes (None: uniform).
        self.episode_p: np.ndarray | None = None
        #: Per stored episode, whether it may be relabelled (None: all of them).
        self.relabel_mask: np.ndarray | None = None
        self._cdf: np.ndarray | None = None
        #: Transitions sampled and relabelled since the last :meth:`take_counts`.
        self.sampled = 0
        self.relabelled = 0

    def refresh(self) -> None:
        """Recompute the probabilities and the relabel mask after the buffer changed."""
        if not self.scheme.active:
            return
        size = self.buffer.size
        rank, energy = self.buffer.rank[:size], self.buffer.priority[:size]
        self.episode_p = self.scheme.probabilities(rank, energy)
        self._cdf = np.cumsum(self.episode_p)
        self.relabel_mask = self.scheme.passes(rank) if self.scheme.mode == "filter" else None

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """A training batch of ``batch_size`` transitions (with HER relabelling)."""
        batch, _ = self.sample_many(1, batch_size, rng)
        return batch

    def sample_many(self, n: int, batch_size: int,
                    rng: np.random.Generator) -> tuple[dict[str, np.ndarray], list[int]]:
        """``n`` training batches as :meth:`sample` gives them one call after another (the same
        draws in the same order, the same rows), gathered in one pass: their rows end to end,
        and each batch's size (smaller than ``batch_size`` where a filter dropped rows)."""
        draws = HERDraws.concatenate([
            draw_her_indices(self.buffer.size, self.buffer.horizon, batch_size, rng, self.strategy,
                             self.replay_k, self.relabel_mask, self._cdf) for _ in range(n)])
        rows = gather_her_transitions(self.buffer.data, draws, self.reward_fn, self.n_step, self.gamma)
        sizes = [batch_size] * n
        if self.transition_filter or self.goal_filter:
            parts = [self._filtered({k: v[i * batch_size:(i + 1) * batch_size] for k, v in rows.items()})
                     for i in range(n)]
            sizes = [len(b["reward"]) for b in parts]
            rows = {k: np.concatenate([b[k] for b in parts]) for k in rows}
        self.sampled += rows["relabelled"].size
        self.relabelled += int(rows["relabelled"].sum())
        return rows, sizes

    def _filtered(self, batch: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``batch`` without the transitions the transition and goal filters drop."""
        keep = np.ones(batch["reward"].shape[0], bool)
        if self.transition_filter:  # as ExperienceRanking's her.py: drop ||ag_2 - g|| >= D
            keep &= np.linalg.norm(batch["next_achieved_goal"] - batch["desired_goal"], axis=-1) < self.transition_filter
        if self.goal_filter:
            original = self.buffer.data["desired_goal"][batch["episode"], batch["t"]]
            far = np.linalg.norm(batch["desired_goal"] - original, axis=-1) > self.goal_filter
            keep &= ~(far & batch["relabelled"])
        self.dropped += int((~keep).sum())
        if keep.all():
            return batch
        if not keep.any():  # the authors' code would pass an empty batch on (a NaN loss): keep one
            keep[0] = True
        return {k: v[keep] for k, v in batch.items()}

    def normalizer_batch(self, episodes: Episodes, rank: np.ndarray | None,
                         rng: np.random.Generator) -> dict[str, np.ndarray]:
        """HER-sampled transitions of newly stored ``episodes`` (as many as they hold), for the
        normalisers as baselines does; under the filter only passing episodes are relabelled."""
        mask = self.scheme.passes(rank) if (self.scheme.mode == "filter" and rank is not None) else None
        arrays = {"observation": episodes.observation, "achieved_goal": episodes.achieved_goal,
                  "desired_goal": episodes.desired_goal, "action": episodes.action}
        return sample_her_transitions(arrays, episodes.n, episodes.n * episodes.horizon, rng,
                                      self.reward_fn, self.strategy, self.replay_k, relabel_mask=mask)

    def take_counts(self) -> tuple[int, int, int]:
        """(sampled, relabelled, dropped by the filters) transitions since the last call; resets them."""
        out = (self.sampled, self.relabelled, self.dropped)
        self.sampled = self.relabelled = self.dropped = 0
        return out
