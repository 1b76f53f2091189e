"""Multi-step HER returns (``--n-step``): the sampler's sums and the critic's bootstrap."""

import numpy as np
import pytest
import torch

from herrank.agent.ddpg import DDPG
from herrank.config import TrainConfig
from herrank.envs.make import EnvInfo
from herrank.replay.her import sample_her_transitions

T = 6


def episodes(n_ep: int = 4) -> dict[str, np.ndarray]:
    """Episode e's achieved goal at step t is (t, e); the desired goal (3, e) is reached at t = 3."""
    ag = np.zeros((n_ep, T + 1, 2), np.float32)
    ag[:, :, 0] = np.arange(T + 1)
    ag[:, :, 1] = np.arange(n_ep)[:, None]
    g = np.zeros((n_ep, T, 2), np.float32)
    g[:, :, 0] = 3.0
    g[:, :, 1] = np.arange(n_ep)[:, None]
    return {"observation": np.concatenate([ag, -ag], -1), "achieved_goal": ag, "desired_goal": g,
            "action": np.ones((n_ep, T, 1), np.float32)}


def reward(ag: np.ndarray, g: np.ndarray, info: object) -> np.ndarray:
    return -(np.abs(ag[..., 0] - g[..., 0]) > 0.5).astype(np.float32)


@pytest.mark.parametrize("n", [2, 3, 10])
def test_n_step_sums_relabelled_rewards_and_bootstraps_n_steps_on(n: int) -> None:
    gamma = 0.9
    one = sample_her_transitions(episodes(), 4, 2_000, np.random.default_rng(1), reward, "future", 4)
    b = sample_her_transitions(episodes(), 4, 2_000, np.random.default_rng(1), reward, "future", 4,
                               n_step=n, gamma=gamma)
    assert "discount" not in one
    for key in ("episode", "t", "relabelled", "desired_goal", "observation", "action", "next_achieved_goal"):
        np.testing.assert_array_equal(b[key], one[key])  # the same draws as the one-step batch
    for row in range(2_000):
        t, goal = b["t"][row], b["desired_goal"][row]
        k = min(n, T - t)
        expected = sum(gamma**s * (0.0 if abs((t + 1 + s) - goal[0]) <= 0.5 else -1.0) for s in range(k))
        assert b["reward"][row] == pytest.approx(expected, abs=1e-6)
        assert b["discount"][row] == pytest.approx(gamma**k, rel=1e-6)
        assert b["next_observation"][row, 0] == t + k  # the observation k steps on
    assert set(np.minimum(n, T - b["t"])) == set(range(1, min(n, T) + 1))  # truncation was exercised


def test_a_discount_of_gamma_everywhere_is_the_one_step_update() -> None:
    """A batch with ``discount = gamma`` for every transition trains as the one-step batch, in
    the fused kernels and the reference update alike."""
    info = EnvInfo(obs_dim=3, goal_dim=2, act_dim=2, max_u=1.0, horizon=10)
    rng = np.random.default_rng(0)
    batches = [{"observation": rng.normal(size=(64, 3)), "next_observation": rng.normal(size=(64, 3)),
                "desired_goal": rng.normal(size=(64, 2)), "action": rng.uniform(-1, 1, (64, 2)),
                "reward": -rng.integers(0, 2, 64).astype(float)} for _ in range(20)]
    with_d = [{**b, "discount": np.full(64, 0.9)} for b in batches]
    for kernel in ("fused", "reference"):
        torch.manual_seed(0)
        a = DDPG(info, TrainConfig(hidden=32, update_kernel=kernel), gamma=0.9)
        b = DDPG(info, TrainConfig(hidden=32, update_kernel=kernel), gamma=0.9)
        b.load_state_dict(a.state_dict())
        la = a.update_batches(20, iter(batches).__next__)
        lb = b.update_batches(20, iter(with_d).__next__)
        np.testing.assert_allclose(la["critic_loss"], lb["critic_loss"], rtol=1e-5)
        for x, y in zip(a.critic.parameters(), b.critic.parameters(), strict=True):
            torch.testing.assert_close(x, y, rtol=1e-5, atol=1e-6)


def test_the_discount_weights_the_bootstrap() -> None:
    """With the reward 0 and a discount of 0 the target is 0; with discount 1 it is Q'(x2)."""
    info = EnvInfo(obs_dim=3, goal_dim=2, act_dim=2, max_u=1.0, horizon=10)
    torch.manual_seed(0)
    agent = DDPG(info, TrainConfig(hidden=16, update_kernel="fused", clip_return=False), gamma=0.5)
    rng = np.random.default_rng(0)
    b = {"observation": rng.normal(size=(8, 3)), "next_observation": rng.normal(size=(8, 3)),
         "desired_goal": rng.normal(size=(8, 2)), "action": rng.uniform(-1, 1, (8, 2)),
         "reward": np.zeros(8)}
    prep0 = agent.prepare({**b, "discount": np.zeros(8)})
    loss0, q = agent.fused.critic_grad(prep0)
    torch.testing.assert_close(loss0, (q**2).mean())
    prep1 = agent.prepare({**b, "discount": np.ones(8)})
    with torch.no_grad():
        q2 = agent.critic_target(prep1.x2, agent.actor_target(prep1.x2))
    loss1, q = agent.fused.critic_grad(prep1)
    torch.testing.assert_close(loss1, ((q2 - q) ** 2).mean(), rtol=1e-5, atol=1e-7)


def test_trainer_samples_n_step_batches(tmp_path) -> None:
    from herrank.config import preset
    from herrank.logger import read_progress
    from herrank.train import Trainer

    cfg = TrainConfig(**{**preset("smoke", "herrank/PointGoal-v0"), "env_id": "herrank/PointGoal-v0",
                         "torch_threads": 1, "epochs": 2, "n_step": 3})
    trainer = Trainer(cfg, tmp_path / "run", progress=False, tensorboard=False)
    trainer.run()
    batch = trainer.sampler.sample(32, np.random.default_rng(0))
    steps = np.minimum(3, trainer.info.horizon - batch["t"])
    np.testing.assert_allclose(batch["discount"], trainer.gamma**steps, rtol=1e-6)
    rows = read_progress(tmp_path / "run" / "progress.csv")
    assert len(rows) == 2 and all(np.isfinite(r["train/critic_loss"]) for r in rows)


def test_the_fast_preset_is_baselines_with_near_starts_or_three_step_returns() -> None:
    from herrank.cli import _new_config
    from herrank.config import preset

    for env_id in ("FetchPush-v4", "FetchSlide-v4", "FetchPickAndPlace-v4"):
        assert preset("fast", env_id) == {**preset("baselines", env_id), "near_starts": 0.5}
    cfg = _new_config("fast", {"env_id": "FetchPush-v4", "n_batches": 20})
    assert cfg.n_step == 1 and cfg.n_batches == 20 and cfg.n_cycles == TrainConfig().n_cycles
    assert cfg.near_starts == 0.5
    reach = _new_config("fast", {"env_id": "FetchReach-v4"})  # no object: no near starts
    assert reach.n_cycles == 10 and reach.n_step == 3 and reach.near_starts == 0.0
    assert _new_config("fast", {"env_id": "herrank/AuboDoor-v0"}).near_starts == 0.0
