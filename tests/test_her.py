"""HER sampler semantics pinned on a handmade episode whose achieved goal at step t is t."""

import numpy as np
import pytest
import torch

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


# --------------------------------------------------------------------------- many batches at once

def _fetch_like_buffer(n: int = 30, horizon: int = 10, seed: int = 0):
    """A buffer of random-walk episodes (float32, as stored) with ranks and energies."""
    from herrank.replay.buffer import EpisodeBuffer
    from herrank.replay.episode import Episodes

    rng = np.random.default_rng(seed)
    ag = np.cumsum(rng.normal(0, 0.12, (n, horizon + 1, 3)), axis=1).astype(np.float32)
    g = np.repeat(rng.uniform(-0.3, 0.3, (n, 1, 3)), horizon, axis=1).astype(np.float32)
    buf = EpisodeBuffer(n * horizon, horizon, 6, 3, 2)
    buf.store(Episodes(rng.normal(size=(n, horizon + 1, 6)).astype(np.float32), ag, g,
                       rng.uniform(-1, 1, (n, horizon, 2)).astype(np.float32)),
              rank=rng.integers(0, 5, n), priority=rng.uniform(0, 2, n).astype(np.float32))
    return buf


def _fetch_reward(ag: np.ndarray, g: np.ndarray, info: object) -> np.ndarray:
    """gymnasium-robotics Fetch's compute_reward: -(||ag - g|| > 0.05) as float32."""
    return -(np.linalg.norm(ag - g, axis=-1) > 0.05).astype(np.float32)


@pytest.mark.parametrize("kw", [
    {}, {"transition_filter": 0.4}, {"goal_filter": 0.3}, {"n_step": 3},
    {"scheme": "filter"}, {"scheme": "energy"}, {"strategy": "final"}, {"strategy": "episode"},
], ids=lambda kw: "-".join(f"{k}={v}" for k, v in kw.items()) or "plain")
def test_sample_many_gives_the_batches_of_one_call_after_another(kw: dict) -> None:
    """The trainer samples a cycle's batches in one pass: the same rows, bit for bit, the same
    rng state after, and the same counts as one ``sample`` call per batch."""
    from herrank.agent.ddpg import DDPG
    from herrank.config import TrainConfig
    from herrank.envs.make import EnvInfo
    from herrank.replay.sampler import HERSampler, SamplingScheme

    kw = dict(kw)
    scheme = {"filter": SamplingScheme(mode="filter", threshold=2), "energy": SamplingScheme(priority="energy"),
              None: SamplingScheme()}[kw.pop("scheme", None)]
    strategy = GoalStrategy.parse(kw.pop("strategy", "future"))
    buf = _fetch_like_buffer()

    def make() -> HERSampler:
        s = HERSampler(buf, _fetch_reward, strategy, 4, scheme, **kw)
        s.refresh()
        return s

    one, many = make(), make()
    rng_one, rng_many = np.random.default_rng(3), np.random.default_rng(3)
    singles = [one.sample(64, rng_one) for _ in range(5)]
    rows, sizes = many.sample_many(5, 64, rng_many)
    assert sizes == [len(b["reward"]) for b in singles]
    if kw.get("transition_filter") or kw.get("goal_filter"):
        assert min(sizes) < 64  # the fixture makes the filter bite
    assert rng_one.random() == rng_many.random()
    assert one.take_counts() == many.take_counts()
    edges = np.cumsum([0, *sizes])
    for i, b in enumerate(singles):
        assert set(b) == set(rows)
        for k in b:
            np.testing.assert_array_equal(rows[k][edges[i]:edges[i + 1]], b[k], err_msg=k)
    # ... and prepared in one pass, then split, they are the batches prepared one by one
    agent = DDPG(EnvInfo(obs_dim=6, goal_dim=3, act_dim=2, max_u=1.0, horizon=10), TrainConfig(hidden=16), 0.9)
    agent.update_normalizers(buf.data["observation"][:5].reshape(-1, 6), buf.data["desired_goal"][:5].reshape(-1, 3))
    for b, p in zip(singles, agent.prepare(rows).split(sizes), strict=True):
        q = agent.prepare(b)
        for f in ("x", "x2", "u", "r", "d"):
            a, c = getattr(p, f), getattr(q, f)
            assert (a is None) == (c is None)
            if a is not None:
                assert a.is_contiguous() and torch.equal(a, c), f
