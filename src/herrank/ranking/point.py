"""Oracle ranker for the tiny ``herrank/PointPush-v0`` (the Fetch rule in 2-D)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from herrank.core.episode import Episodes
from herrank.ranking.base import group_by_distance

#: Puck displacement that counts as "moved" (an untouched puck does not move at all).
MOVE_THRESHOLD = 0.015
#: Bin edges of the final point-puck distance for groups 1-4: the quartiles (0.442, 0.574,
#: 0.714) over 1000 episodes of an untrained actor with baselines exploration that did not move
#: the puck (21 % did), rounded (``benchmarks/pointpush_ranking.py --edges`` re-measures them).
DEFAULT_EDGES: tuple[float, float, float] = (0.44, 0.57, 0.71)


class PointPushOracleRanker:
    """Group 0 if the puck moved, else 1-4 by the final point-puck distance."""

    name = "oracle:PointPush"

    def __init__(self, edges: Sequence[float] | None = None, move_threshold: float = MOVE_THRESHOLD) -> None:
        self.edges = tuple(float(e) for e in (DEFAULT_EDGES if edges is None else edges))
        if len(self.edges) != 3 or any(b <= a for a, b in zip(self.edges, self.edges[1:], strict=False)):
            raise ValueError(f"need 3 increasing bin edges, got {list(self.edges)}")
        self.move_threshold = float(move_threshold)

    def rank(self, episodes: Episodes) -> np.ndarray:
        """Return an ``int64`` group in 0..4 per episode."""
        ag = episodes.achieved_goal.astype(np.float64)
        moved = np.linalg.norm(ag[:, -1] - ag[:, 0], axis=-1) > self.move_threshold
        dist = np.linalg.norm(episodes.observation[:, -1, 4:6].astype(np.float64), axis=-1)
        return group_by_distance(moved, dist, self.edges)
