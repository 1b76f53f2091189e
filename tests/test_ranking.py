"""Rankers at their group boundaries, the Algorithm 1 filter equivalence, and EBP's energy."""

from __future__ import annotations

import numpy as np
import pytest

from herrank.errors import UsageError
from herrank.ranking import DoorOracleRanker, FetchOracleRanker, make_ranker
from herrank.replay.episode import Episodes
from herrank.replay.her import sample_her_transitions
from herrank.replay.priority import trajectory_energy
from herrank.replay.sampler import SamplingScheme, rank_filter
from herrank.train import build_ranker

T = 4


def fetch_episodes(final_rel: list[float], moved: list[float]) -> Episodes:
    """Episodes whose final gripper-object distance and object displacement are given (m)."""
    n = len(final_rel)
    obs = np.zeros((n, T + 1, 25), np.float32)
    obs[:, -1, 6] = final_rel  # object position relative to the gripper, x only
    ag = np.zeros((n, T + 1, 3), np.float32)
    ag[:, -1, 1] = moved
    return Episodes(obs, ag, np.zeros((n, T, 3), np.float32), np.zeros((n, T, 4), np.float32))


def test_fetch_oracle_boundaries() -> None:
    r = FetchOracleRanker("FetchPush", edges=(0.1, 0.2, 0.3), move_threshold=0.02)
    eps = 1e-4
    dist = [0.05, 0.1 - eps, 0.1 + eps, 0.2 - eps, 0.2 + eps, 0.3 - eps, 0.3 + eps, 0.9, 0.9, 0.01]
    moved = [0, 0, 0, 0, 0, 0, 0, 0.02 - eps, 0.02 + eps, 0.5]
    assert r.rank(fetch_episodes(dist, moved)).tolist() == [1, 1, 2, 2, 3, 3, 4, 4, 0, 0]


def test_door_oracle_boundaries() -> None:
    r = DoorOracleRanker(edges=(0.28, 0.36, 0.44), open_angle=0.05)
    n = 6
    info = {"hinge_angle": np.array([0.051, 0.049, 0.0, 0.0, 0.0, 0.0]),
            "ee_handle_distance": np.array([0.9, 0.1, 0.2799, 0.2801, 0.4399, 0.4401])}
    ep = Episodes(np.zeros((n, T + 1, 3)), np.zeros((n, T + 1, 3)), np.zeros((n, T, 3)),
                  np.zeros((n, T, 2)), info)
    assert r.rank(ep).tolist() == [0, 1, 1, 2, 3, 4]


def test_make_ranker_errors() -> None:
    assert make_ranker("none", "FetchPush-v4") is None
    assert isinstance(make_ranker("oracle", "FetchPickAndPlace-v4"), FetchOracleRanker)
    assert isinstance(make_ranker("oracle", "herrank/AuboDoor-v0"), DoorOracleRanker)
    with pytest.raises(UsageError, match="no oracle ranker"):
        make_ranker("oracle", "FetchReach-v4")
    with pytest.raises(UsageError, match="does not exist"):
        build_ranker("cnn:/no/such/model.pt", "FetchPush-v4")
    with pytest.raises(UsageError, match="unknown ranker"):  # the ranking layer alone knows no cnn:
        make_ranker("cnn:/no/such/model.pt", "FetchPush-v4")
    with pytest.raises(UsageError, match="unknown ranker"):
        make_ranker("bogus", "FetchPush-v4")
    with pytest.raises(UsageError, match="rank-edges"):
        make_ranker("oracle", "FetchPush-v4", edges=(0.3, 0.2, 0.1))


def test_filter_matches_explicit_hindsight_copies() -> None:
    """Sampling-time filter == uniform sampling from a store with k HER copies per passing step.

    The explicit construction stores, for each episode, its T real transitions, plus k hindsight
    copies of each transition if the episode passes. A uniform draw from that store has, per
    episode e, probability T (1 + k pass_e) / Z of coming from e, and, given a passing e, a
    k / (1 + k) chance of being a hindsight copy. We compare the empirical joint distribution of
    (episode, relabelled) from the sampler with the exact one from the construction. With
    N = 200,000 draws, each cell's standard error is at most sqrt(0.25 / N) = 0.0011; the test
    allows 0.005 (about 4.5 standard errors) per cell.
    """
    k, n_ep = 4, 6
    rank = np.array([0, 1, 2, 3, 4, 4])
    scheme = SamplingScheme(mode="filter", threshold=2, replay_k=k)
    passes = scheme.passes(rank)
    assert passes.tolist() == [True, True, True, False, False, False]
    # explicit store: (episode, is_copy) for every stored transition
    store = [(e, 0) for e in range(n_ep) for _ in range(T)]
    store += [(e, 1) for e in range(n_ep) if passes[e] for _ in range(T * k)]
    exact = np.zeros((n_ep, 2))
    for e, c in store:
        exact[e, c] += 1
    exact /= exact.sum()

    rng = np.random.default_rng(0)
    episodes = {"observation": np.zeros((n_ep, T + 1, 2)), "achieved_goal": rng.random((n_ep, T + 1, 2)),
                "desired_goal": np.zeros((n_ep, T, 2)), "action": np.zeros((n_ep, T, 2))}
    N = 200_000
    out = sample_her_transitions(episodes, n_ep, N, rng, lambda a, g, i: np.zeros(len(a)), "future", k,
                                 episode_p=scheme.probabilities(rank, np.ones(n_ep)),
                                 relabel_mask=scheme.passes(rank))
    emp = np.zeros((n_ep, 2))
    np.add.at(emp, (out["episode"], out["relabelled"].astype(int)), 1)
    emp /= N
    assert np.abs(emp - exact).max() < 0.005
    assert not out["relabelled"][~passes[out["episode"]]].any()  # failing: never relabelled


def test_soft_rank_and_energy_weights() -> None:
    rank = np.array([0, 1, 4, -1])
    soft = SamplingScheme(mode="soft", rank_weights=(5, 4, 3, 2, 1))
    assert soft.weights(rank, np.zeros(4)).tolist() == [5, 4, 1, 1]  # unranked: as the worst
    assert soft.passes(rank).all()  # soft priority relabels every episode
    ebp = SamplingScheme(priority="energy", temperature=0.5)
    np.testing.assert_allclose(ebp.probabilities(rank, np.array([1.0, 2.0, 0.0, 1.0])), [1 / 6, 4 / 6, 0, 1 / 6])
    # all-zero energy (nothing moved yet): fall back to uniform
    np.testing.assert_allclose(ebp.probabilities(rank, np.zeros(4)), 0.25)
    both = SamplingScheme(priority="energy", mode="filter", threshold=3, replay_k=4)
    np.testing.assert_allclose(both.weights(rank, np.array([1.0, 1.0, 1.0, 1.0])), [5, 5, 1, 1])


def test_trajectory_energy_by_hand() -> None:
    """A 3-step trajectory with dt = 0.5: rise, move sideways, fall."""
    ag = np.array([[[0, 0, 0], [0, 0, 0.01], [0.2, 0, 0.01], [0.2, 0, 0.0]]], dtype=np.float64)
    dt, g = 0.5, 9.81
    # per step: potential g*(z_t - z_0), kinetic 0.5*|v|^2 with v = delta/dt
    e1 = g * 0.01 + 0.5 * (0.01 / dt) ** 2          # 0.0981 + 0.0002
    e2 = g * 0.01 + 0.5 * (0.2 / dt) ** 2           # 0.0981 + 0.08
    e3 = 0.0 + 0.5 * (0.01 / dt) ** 2               # 0.0002
    # first step's energy, then increases clipped to [0, clip]
    expected_unclipped = e1 + max(e2 - e1, 0) + max(e3 - e2, 0)
    assert trajectory_energy(ag, dt, clip_energy=10.0)[0] == pytest.approx(expected_unclipped)
    clip = 0.05
    expected_clipped = min(e1, clip) + min(max(e2 - e1, 0), clip) + 0.0
    assert trajectory_energy(ag, dt, clip_energy=clip)[0] == pytest.approx(expected_clipped)
    # an object at rest has no energy
    assert trajectory_energy(np.zeros((2, 5, 3)), 0.04).tolist() == [0.0, 0.0]


def test_pointpush_oracle_boundaries() -> None:
    from herrank.ranking import PointPushOracleRanker

    r = PointPushOracleRanker(edges=(0.4, 0.5, 0.6), move_threshold=0.015)
    eps = 1e-4
    dist = [0.4 - eps, 0.4 + eps, 0.5 + eps, 0.6 - eps, 0.6 + eps, 0.9]
    moved = [0, 0, 0, 0, 0.015 - eps, 0.015 + eps]
    n = len(dist)
    obs = np.zeros((n, T + 1, 6))
    obs[:, -1, 5] = dist  # puck relative to the point, y only
    ag = np.zeros((n, T + 1, 2))
    ag[:, -1, 0] = moved
    ep = Episodes(obs, ag, np.zeros((n, T, 2)), np.zeros((n, T, 2)))
    assert r.rank(ep).tolist() == [1, 2, 3, 3, 4, 0]


def test_train_help_documents_ranking() -> None:
    from herrank.cli import build_parser

    sub = build_parser()._subparsers._group_actions[0].choices["train"]  # type: ignore[union-attr]
    text = sub.format_help()
    for flag in ("--ranker", "--rank-threshold", "--priority", "--rank-edges", "--rank-weights",
                 "--energy-clip"):
        assert flag in text
    assert "cnn:PATH" in text and "EBP" in text


def test_rank_filter_weights_and_mask() -> None:
    w, mask = rank_filter(np.array([0, 3, 4, -1]), threshold=3, k=4)
    assert w.tolist() == [5.0, 5.0, 1.0, 1.0] and mask.tolist() == [True, True, False, False]


def test_configs_from_before_rank_mode_read_as_they_sampled(tmp_path) -> None:
    """A config.json written before ``rank_mode`` existed: ``priority 'rank'`` was soft rank
    priority, anything else with a ranker was the filter."""
    import json

    from herrank.config import TrainConfig

    base = {k: v for k, v in json.loads(json.dumps(TrainConfig().__dict__)).items() if k != "rank_mode"}
    for priority, mode, now in (("rank", "soft", "uniform"), ("uniform", "filter", "uniform"),
                                ("energy", "filter", "energy")):
        (tmp_path / "config.json").write_text(json.dumps({**base, "ranker": "oracle", "priority": priority}))
        cfg = TrainConfig.from_json(tmp_path / "config.json")
        assert (cfg.rank_mode, cfg.priority) == (mode, now)
