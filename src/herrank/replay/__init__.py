"""Episode-major replay storage and the pure HER sampler."""

from herrank.replay.buffer import EpisodeBuffer
from herrank.replay.episode import Episodes
from herrank.replay.her import GoalStrategy, sample_her_transitions

__all__ = ["EpisodeBuffer", "Episodes", "GoalStrategy", "sample_her_transitions"]
