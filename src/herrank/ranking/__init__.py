"""Experience ranking: map finished episodes to groups 0..4 (0 best).

:func:`make_ranker` builds a ranker from its CLI name (``none``, ``oracle``, or a name a factory
passed in from above handles, such as ``cnn:PATH``) for an env id, with one-line
:class:`~herrank.errors.UsageError` messages for bad names.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

from herrank.errors import UsageError
from herrank.ranking.base import N_GROUPS, Ranker, group_by_distance
from herrank.ranking.door import DoorOracleRanker
from herrank.ranking.fetch import DEFAULT_EDGES, FetchOracleRanker, fetch_task
from herrank.ranking.point import PointPushOracleRanker

__all__ = ["N_GROUPS", "DoorOracleRanker", "FetchOracleRanker", "PointPushOracleRanker", "Ranker", "group_by_distance",
           "RankerFactory", "make_ranker", "oracle_envs"]

#: Builds a ranker from the rest of its spec (``PATH`` of ``cnn:PATH``) and the env id.
RankerFactory = Callable[[str, str], Ranker]

DOOR_ENVS = ("herrank/AuboDoor-v0",)
POINT_PUSH = "herrank/PointPush-v0"


def oracle_envs() -> list[str]:
    """Env families the oracle ranker knows."""
    return [*DEFAULT_EDGES, *DOOR_ENVS, POINT_PUSH]


def make_ranker(spec: str, env_id: str, edges: Sequence[float] | None = None,
                factories: Mapping[str, RankerFactory] | None = None) -> Ranker | None:
    """The ranker named ``spec`` for ``env_id``; None for ``none``.

    * ``oracle``: :class:`FetchOracleRanker` for FetchPush / FetchPickAndPlace / FetchSlide,
      :class:`DoorOracleRanker` for ``herrank/AuboDoor-v0``, :class:`PointPushOracleRanker`.
    * a spec that starts with a key of ``factories`` (``cnn:`` for the ER-CNN, which the trainer
      passes in from :mod:`herrank.vision`): ``factories[key](rest_of_spec, env_id)``.
    """
    if spec == "none":
        return None
    if spec == "oracle":
        task = fetch_task(env_id)
        try:
            if task is not None:
                return FetchOracleRanker(task, edges)
            if env_id == POINT_PUSH:
                return PointPushOracleRanker(edges)
            if env_id in DOOR_ENVS:
                return DoorOracleRanker(edges) if edges is not None else DoorOracleRanker()
        except ValueError as exc:
            raise UsageError(f"--rank-edges: {exc}") from None
        raise UsageError(f"no oracle ranker for env {env_id!r}; it knows {', '.join(oracle_envs())}")
    for prefix, factory in (factories or {}).items():
        if spec.startswith(prefix):
            return factory(spec[len(prefix):], env_id)
    raise UsageError(f"unknown ranker {spec!r}; choose none, oracle or cnn:PATH")
