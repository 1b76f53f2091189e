"""Experience ranking: map finished episodes to groups 0..4 (0 best)."""

from herrank.ranking.base import N_GROUPS, Ranker, group_by_distance

__all__ = ["N_GROUPS", "Ranker", "group_by_distance"]
