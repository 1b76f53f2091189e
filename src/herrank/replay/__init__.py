"""Episode-major replay storage, the pure HER relabelling function, and the sampler that owns
episode weights, the ranking filter (the paper's Algorithm 1) and the batches."""

from herrank.core.episode import Episodes
from herrank.replay.buffer import EpisodeBuffer
from herrank.replay.her import GoalStrategy, sample_her_transitions
from herrank.replay.sampler import HERSampler, SamplingScheme, rank_filter

__all__ = ["EpisodeBuffer", "Episodes", "GoalStrategy", "HERSampler", "SamplingScheme", "rank_filter",
           "sample_her_transitions"]
