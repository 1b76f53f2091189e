"""The paper's "perfect classifier" for the door task: ranks episodes from the true final state."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from herrank.core.episode import Episodes
from herrank.ranking.base import FinalMeasures, group_by_distance

#: Hinge angle (rad) above which an episode counts as "door opened" (group 0), as in the paper.
OPEN_ANGLE = 0.05

#: Default bin edges (m) of the final end-effector-to-handle distance for groups 1-4. They are
#: the quartiles (0.283, 0.360, 0.435 m) of the final distance over the random-policy episodes of
#: herrank/AuboDoor-v0 that left the door closed (400 episodes, seeds 10000-10399, uniform actions;
#: benchmarks/door_env.py, "random" in benchmarks/results/door_env.json), rounded,
#: so a random policy fills groups 1-4 about equally. For scale, the distance at reset is
#: 0.16-0.48 m (median 0.31 m); group 4 (>= 0.44 m) means the tool ended farther from the handle
#: than almost every start, i.e. it never went near the door.
DEFAULT_EDGES: tuple[float, float, float] = (0.28, 0.36, 0.44)


class DoorOracleRanker:
    """Group 0 if the final hinge angle exceeds ``open_angle``, else 1-4 by final ee-handle distance.

    Reads ``episodes.final_info["hinge_angle"]`` and ``episodes.final_info["ee_handle_distance"]``
    (the last step's ``info`` of ``herrank/AuboDoor-v0``).

    Args:
        edges: three increasing distance bin edges (m) for groups 1-4 (see ``DEFAULT_EDGES``).
        open_angle: hinge angle (rad) above which the door counts as opened.
    """

    name = "door_oracle"

    def __init__(
        self, edges: Sequence[float] = DEFAULT_EDGES, open_angle: float = OPEN_ANGLE
    ) -> None:
        edges = tuple(float(e) for e in edges)
        if len(edges) != 3 or any(b <= a for a, b in zip(edges, edges[1:], strict=False)):
            raise ValueError(f"need 3 increasing bin edges, got {list(edges)}")
        self.edges = edges
        self.open_angle = float(open_angle)

    def measure(self, episodes: Episodes) -> FinalMeasures:
        """Final ee-handle distance, hinge angle and door-opened flag per episode."""
        info = episodes.final_info
        missing = [k for k in ("hinge_angle", "ee_handle_distance") if k not in info]
        if missing:
            raise KeyError(
                f"DoorOracleRanker needs final_info keys {missing}; "
                "were these episodes collected on herrank/AuboDoor-v0?"
            )
        hinge = np.asarray(info["hinge_angle"], dtype=np.float64).reshape(episodes.n)
        dist = np.asarray(info["ee_handle_distance"], dtype=np.float64).reshape(episodes.n)
        return FinalMeasures(dist, hinge, hinge > self.open_angle)

    def rank(self, episodes: Episodes) -> np.ndarray:
        """Return an ``int64`` group in 0..4 per episode."""
        m = self.measure(episodes)
        return group_by_distance(m.opened, m.distance, self.edges)
