"""The unit of storage: a batch of whole episodes, episode-major."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Episodes:
    """A batch of ``n`` finished episodes of length ``T``.

    Attributes:
        observation: ``(n, T+1, obs_dim)``, the observations including the final one.
        achieved_goal: ``(n, T+1, goal_dim)``.
        desired_goal: ``(n, T, goal_dim)``, the goal the agent was asked for (constant per episode).
        action: ``(n, T, act_dim)``.
        final_info: per-episode values from the ``info`` dict of the last step, each of shape
            ``(n, ...)`` (for example ``is_success``, or the door's ``hinge_angle``).
    """

    observation: np.ndarray
    achieved_goal: np.ndarray
    desired_goal: np.ndarray
    action: np.ndarray
    final_info: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of episodes."""
        return int(self.action.shape[0])

    @property
    def horizon(self) -> int:
        """Episode length ``T``."""
        return int(self.action.shape[1])

    def __getitem__(self, idx: slice | np.ndarray) -> Episodes:
        return Episodes(
            self.observation[idx],
            self.achieved_goal[idx],
            self.desired_goal[idx],
            self.action[idx],
            {k: v[idx] for k, v in self.final_info.items()},
        )
