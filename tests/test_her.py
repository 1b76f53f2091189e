"""HER sampler semantics pinned on a handmade episode whose achieved goal at step t is t."""

import numpy as np
import pytest

from herrank.replay.her import GoalStrategy, relabel_probability, sample_her_transitions

T = 5
N = 40_000
# Binomial tolerance for the relabel fraction: 5 standard deviations at p = 0.8.
TOL = 5 * np.sqrt(0.8 * 0.2 / N)


def handmade(n_ep: int = 3) -> dict[str, np.ndarray]:
    """Episode e has achieved_goal[t] = (t, e) and a desired goal (100, e) it never reaches."""
    ag = np.zeros((n_ep, T + 1, 2), np.float32)
    ag[:, :, 0] = np.arange(T + 1)
    ag[:, :, 1] = np.arange(n_ep)[:, None]
    g = np.zeros((n_ep, T, 2), np.float32)
    g[:, :, 0] = 100.0
    g[:, :, 1] = np.arange(n_ep)[:, None]
    obs = np.concatenate([ag, 10 * ag], axis=-1)
    return {"observation": obs, "achieved_goal": ag, "desired_goal": g,
            "action": np.zeros((n_ep, T, 1), np.float32)}


def reward(ag: np.ndarray, g: np.ndarray, info: object) -> np.ndarray:
    """Sparse reward: 0 when the first coordinates agree within 0.5."""
    return -(np.abs(ag[..., 0] - g[..., 0]) > 0.5).astype(np.float32)


def sample(strategy: str, **kw):
    return sample_her_transitions(handmade(), 3, N, np.random.default_rng(0), reward, strategy, 4, **kw)


def test_relabel_probability() -> None:
    assert relabel_probability(4) == pytest.approx(0.8)
    assert relabel_probability(0) == 0.0
    assert relabel_probability(4, GoalStrategy.NONE) == 0.0
    assert GoalStrategy.parse("future") is GoalStrategy.FUTURE
    with pytest.raises(ValueError, match="unknown goal strategy"):
        GoalStrategy.parse("later")


@pytest.mark.parametrize("strategy", ["future", "final", "episode"])
def test_relabel_fraction_and_rewards(strategy: str) -> None:
    b = sample(strategy)
    frac = b["relabelled"].mean()
    assert abs(frac - 0.8) < TOL, frac
    # unrelabelled transitions keep the original goal; relabelled ones take an achieved goal
    assert np.all(b["desired_goal"][~b["relabelled"], 0] == 100.0)
    assert np.all(b["desired_goal"][b["relabelled"], 0] <= T)
    # the goal comes from the same episode
    assert np.all(b["desired_goal"][:, 1] == b["episode"])
    # reward is compute_reward(next achieved goal, relabelled goal)
    np.testing.assert_array_equal(b["reward"], reward(b["next_achieved_goal"], b["desired_goal"], None))
    np.testing.assert_array_equal(b["next_achieved_goal"][:, 0], b["t"] + 1)
    np.testing.assert_array_equal(b["next_observation"][:, 0], b["t"] + 1)
    assert b["t"].min() == 0 and b["t"].max() == T - 1


def test_future_index_range_is_t_plus_1_to_T_uniform() -> None:
    b = sample("future")
    r = b["relabelled"]
    t, tg = b["t"][r], b["desired_goal"][r, 0].astype(int)
    assert np.all(tg >= t + 1) and np.all(tg <= T)
    for t0 in range(T):
        choices = tg[t == t0]
        counts = np.bincount(choices - (t0 + 1), minlength=T - t0)
        assert len(counts) == T - t0  # every t' in [t+1, T] occurs, nothing else
        expected = len(choices) / (T - t0)
        assert np.all(np.abs(counts - expected) < 5 * np.sqrt(expected)), (t0, counts)
    # t = T-1 can only look at the final achieved goal, so its relabelled reward is always 0
    assert np.all(b["reward"][r & (b["t"] == T - 1)] == 0.0)


def test_final_and_episode_ranges() -> None:
    b = sample("final")
    assert np.all(b["desired_goal"][b["relabelled"], 0] == T)
    b = sample("episode")
    tg = b["desired_goal"][b["relabelled"], 0].astype(int)
    assert tg.min() == 0 and tg.max() == T


def test_none_never_relabels() -> None:
    b = sample("none")
    assert not b["relabelled"].any()
    assert np.all(b["reward"] == -1.0)


def test_relabel_mask_and_episode_weights() -> None:
    b = sample("future", relabel_mask=np.array([True, False, True]))
    assert not b["relabelled"][b["episode"] == 1].any()
    assert abs(b["relabelled"][b["episode"] != 1].mean() - 0.8) < 2 * TOL
    p = np.array([0.5, 0.0, 0.5])
    b = sample("future", episode_p=p)
    assert not np.any(b["episode"] == 1)
