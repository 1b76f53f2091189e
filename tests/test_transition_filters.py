"""The authors' released transition filter and the goal-level filter drop exactly what they say."""

from __future__ import annotations

import numpy as np
import pytest

from herrank.config import TrainConfig
from herrank.errors import UsageError
from herrank.replay.buffer import EpisodeBuffer
from herrank.replay.episode import Episodes
from herrank.replay.her import GoalStrategy
from herrank.replay.sampler import HERSampler, SamplingScheme

T = 10


def reward(ag: np.ndarray, g: np.ndarray, info: object) -> np.ndarray:
    return -(np.linalg.norm(ag - g, axis=-1) > 0.05).astype(np.float32)


def buffer(n: int = 40, seed: int = 0) -> EpisodeBuffer:
    """Episodes whose achieved goals wander up to about 1 m, so some are 0.4 m from any goal."""
    rng = np.random.default_rng(seed)
    ag = np.cumsum(rng.normal(0, 0.12, (n, T + 1, 3)), axis=1).astype(np.float32)
    g = np.repeat(rng.uniform(-0.3, 0.3, (n, 1, 3)), T, axis=1).astype(np.float32)
    buf = EpisodeBuffer(n * T, T, 5, 3, 2)
    buf.store(Episodes(rng.normal(size=(n, T + 1, 5)).astype(np.float32), ag, g,
                       rng.uniform(-1, 1, (n, T, 2)).astype(np.float32)))
    return buf


def authors_filter(transitions: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """ExperienceRanking's her.py (baselines/baselines/her/her.py, 2018), transcribed: after the
    reward is recomputed, every transition with goal_distance(ag_2, g) <= -0.4 is deleted."""
    def goal_distance(goal_a: np.ndarray, goal_b: np.ndarray) -> float:
        return -float(np.linalg.norm(goal_a - goal_b, axis=-1))

    row_remove = [k for k in range(transitions["ag_2"].shape[0])
                  if goal_distance(transitions["ag_2"][k], transitions["g"][k]) <= -0.4]
    return {key: np.delete(v, row_remove, axis=0) for key, v in transitions.items()}


def sampler(buf: EpisodeBuffer, **kw: float) -> HERSampler:
    return HERSampler(buf, reward, GoalStrategy.FUTURE, 4, SamplingScheme(), **kw)


def test_transition_filter_removes_exactly_what_the_authors_code_removes() -> None:
    buf = buffer()
    full = sampler(buf).sample(512, np.random.default_rng(7))
    ours = sampler(buf, transition_filter=0.4)
    got = ours.sample(512, np.random.default_rng(7))  # the same draws: the filter consumes no randomness
    theirs = authors_filter({"ag_2": full["next_achieved_goal"], "g": full["desired_goal"], "r": full["reward"],
                             "u": full["action"], "o": full["observation"]})
    assert 0 < len(theirs["u"]) < 512  # the fixture makes the filter bite, but not on everything
    for mine, key in (("next_achieved_goal", "ag_2"), ("desired_goal", "g"), ("reward", "r"),
                      ("action", "u"), ("observation", "o")):
        np.testing.assert_array_equal(got[mine], theirs[key])
    assert ours.take_counts() == (len(theirs["u"]), int(got["relabelled"].sum()), 512 - len(theirs["u"]))


def test_goal_filter_drops_only_relabelled_transitions_with_far_virtual_goals() -> None:
    buf = buffer(seed=1)
    full = sampler(buf).sample(512, np.random.default_rng(3))
    got = sampler(buf, goal_filter=0.3).sample(512, np.random.default_rng(3))
    original = buf.data["desired_goal"][full["episode"], full["t"]]
    dist = np.linalg.norm(full["desired_goal"] - original, axis=-1)
    keep = ~(full["relabelled"] & (dist > 0.3))
    assert 0 < keep.sum() < 512 and (dist[~full["relabelled"]] == 0).all()
    np.testing.assert_array_equal(got["desired_goal"], full["desired_goal"][keep])
    np.testing.assert_array_equal(got["t"], full["t"][keep])


def test_filters_off_change_nothing_and_negative_thresholds_are_errors() -> None:
    buf = buffer(seed=2)
    a = sampler(buf).sample(256, np.random.default_rng(5))
    b = sampler(buf, transition_filter=0.0, goal_filter=0.0).sample(256, np.random.default_rng(5))
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    for name in ("transition_filter", "goal_filter"):
        with pytest.raises(UsageError, match=name.replace("_", "-")):
            TrainConfig(**{name: -0.1}).validate()
