"""Oracle ("perfect classifier") rankers for the object tasks of gymnasium-robotics Fetch.

The paper's rule, transferred from the door to an object: group 0 when the episode moved the
object meaningfully, else groups 1-4 by the final gripper-to-object distance (4: never came near).
Both quantities come from the true final state in the stored observations, whose layout is
``0-2`` gripper position, ``3-5`` object position, ``6-8`` object position relative to the gripper.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from herrank.core.episode import Episodes
from herrank.ranking.base import FinalMeasures, group_by_distance

#: Object displacement (m) from the first to the last step above which an episode counts as
#: "moved the object" (group 0). A cube that is not touched moves < 1 mm after reset (it settles),
#: so 0.02 m (0.8 of the cube's 0.025 m half-size) is clearly a push, a slide or a lift.
#: The measurement is in docs/ranking.md (``benchmarks/rank_edges.py``).
MOVE_THRESHOLD = 0.02

#: Default bin edges (m) of the final gripper-object distance for groups 1-4, per task: the
#: quartiles, rounded to 5 mm, of that distance over epoch-1-like episodes that did not move the
#: object (an untrained actor with baselines exploration, 1000 episodes; ``benchmarks/rank_edges.py``,
#: table in docs/ranking.md). A group 4 episode ended farther away than three quarters of them.
DEFAULT_EDGES: dict[str, tuple[float, float, float]] = {
    "FetchPush": (0.165, 0.22, 0.275),
    "FetchPickAndPlace": (0.215, 0.27, 0.325),
    "FetchSlide": (0.16, 0.205, 0.26),
}


def fetch_task(env_id: str) -> str | None:
    """``FetchPush`` for ``FetchPush-v4`` (and so on); None if the id is not an object task."""
    for task in DEFAULT_EDGES:
        if env_id == task or env_id.startswith(task + "-") or env_id.startswith(task + "Dense-"):
            return task
    return None


def final_distance(episodes: Episodes) -> np.ndarray:
    """Gripper-to-object distance at the end of each episode, ``(n,)``."""
    return np.linalg.norm(episodes.observation[:, -1, 6:9].astype(np.float64), axis=-1)


def object_displacement(episodes: Episodes) -> np.ndarray:
    """How far the object (the achieved goal) ended from where it started, ``(n,)``."""
    ag = episodes.achieved_goal.astype(np.float64)
    return np.linalg.norm(ag[:, -1] - ag[:, 0], axis=-1)


class FetchOracleRanker:
    """Group 0 if the object moved more than ``move_threshold``, else 1-4 by final distance.

    Args:
        task: ``FetchPush``, ``FetchPickAndPlace`` or ``FetchSlide`` (selects the default edges).
        edges: three increasing distance bin edges (m) for groups 1-4; default per task.
        move_threshold: object displacement (m) that counts as moving it.
    """

    def __init__(
        self, task: str, edges: Sequence[float] | None = None, move_threshold: float = MOVE_THRESHOLD
    ) -> None:
        if task not in DEFAULT_EDGES:
            raise ValueError(f"no oracle ranker for {task!r}; known: {', '.join(DEFAULT_EDGES)}")
        edges = tuple(float(e) for e in (DEFAULT_EDGES[task] if edges is None else edges))
        if len(edges) != 3 or any(b <= a for a, b in zip(edges, edges[1:], strict=False)):
            raise ValueError(f"need 3 increasing bin edges, got {list(edges)}")
        self.name = f"oracle:{task}"
        self.edges = edges
        self.move_threshold = float(move_threshold)

    def measure(self, episodes: Episodes) -> FinalMeasures:
        """Final gripper-object distance, object displacement and moved flag per episode."""
        if episodes.observation.shape[-1] < 9:
            raise ValueError("FetchOracleRanker needs the Fetch object observation (>= 9 dims)")
        moved = object_displacement(episodes)
        return FinalMeasures(final_distance(episodes), moved, moved > self.move_threshold)

    def rank(self, episodes: Episodes) -> np.ndarray:
        """Return an ``int64`` group in 0..4 per episode."""
        m = self.measure(episodes)
        return group_by_distance(m.opened, m.distance, self.edges)
