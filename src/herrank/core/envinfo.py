"""What the learner needs to know about a goal env."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class EnvInfo:
    """What the learner needs to know about a goal env."""

    obs_dim: int
    goal_dim: int
    act_dim: int
    max_u: float
    horizon: int
