"""The Ranker protocol shared by the oracle rankers, energy priorities and the ER-CNN."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from herrank.core.episode import Episodes

#: Number of rank groups; group 0 is the best, group ``N_GROUPS - 1`` the worst.
N_GROUPS = 5


@runtime_checkable
class Ranker(Protocol):
    """Maps a batch of finished episodes to integer groups in ``0..N_GROUPS-1``."""

    name: str

    def rank(self, episodes: Episodes) -> np.ndarray:
        """Return an ``int64`` array of shape ``(episodes.n,)`` with a group per episode."""
        ...


@dataclass(frozen=True)
class FinalMeasures:
    """What an oracle ranks from, per episode: the paper's two inputs of Algorithm 2.

    Attributes:
        distance: final end-effector-to-handle (or gripper-to-object) distance (m), ``(n,)``.
        opening: final hinge angle (rad) for the door, object displacement (m) for Fetch, ``(n,)``.
        opened: ``opening`` above the ranker's threshold (group 0), ``(n,)`` bool.
    """

    distance: np.ndarray
    opening: np.ndarray
    opened: np.ndarray


def group_by_distance(
    success: np.ndarray, distance: np.ndarray, edges: Sequence[float]
) -> np.ndarray:
    """Paper's rule: group 0 where ``success``, else 1..4 by ``distance`` against 3 bin ``edges``.

    ``distance < edges[0]`` gives group 1, ``edges[0] <= distance < edges[1]`` group 2, and so on;
    ``distance >= edges[-1]`` gives group 4.
    """
    e = np.asarray(edges, dtype=np.float64)
    if e.shape != (N_GROUPS - 2,) or np.any(np.diff(e) <= 0):
        raise ValueError(f"need {N_GROUPS - 2} increasing bin edges, got {e.tolist()}")
    groups = 1 + np.searchsorted(e, np.asarray(distance, dtype=np.float64), side="right")
    return np.where(np.asarray(success, dtype=bool), 0, groups).astype(np.int64)
