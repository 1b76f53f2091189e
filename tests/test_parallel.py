"""Two-core modes: the actor helper process, the split vector env, episode workers and bf16 matmuls.

Each is a speed setting; all but bf16 must not change a single number.
"""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from herrank.agent.ddpg import DDPG
from herrank.agent.fast.precision import bf16_effective, matmul_precision
from herrank.config import TrainConfig, preset
from herrank.envs.make import EnvInfo, make_env_fns, make_vector_env
from herrank.logger import read_progress
from herrank.rollout import EpisodeRollouts, RolloutWorker
from herrank.train import Trainer

INFO = EnvInfo(obs_dim=3, goal_dim=2, act_dim=2, max_u=1.0, horizon=10)
# Decided by what the CPU does: oneDNN may report bf16 support and still compute exact float32.
bf16 = pytest.mark.skipif(not bf16_effective(), reason="the bf16 matmul knob has no effect here")


def _batch(rng: np.random.Generator, n: int = 64) -> dict[str, np.ndarray]:
    return {"observation": rng.normal(size=(n, 3)), "next_observation": rng.normal(size=(n, 3)),
            "desired_goal": rng.normal(size=(n, 2)), "action": rng.uniform(-1, 1, (n, 2)),
            "reward": -rng.integers(0, 2, n).astype(float)}


@pytest.mark.parametrize("precision", ["ieee", pytest.param("bf16", marks=bf16)])
def test_helper_process_update_is_the_same_update(precision: str) -> None:
    """Losses, weights and the actor's Adam state (stepped on the helper's gradient) match one
    process."""
    torch.manual_seed(0)
    seq = DDPG(INFO, TrainConfig(hidden=32, matmul_precision=precision), gamma=0.9)
    par = DDPG(INFO, TrainConfig(hidden=32, parallel_update=True, matmul_precision=precision), gamma=0.9)
    par.load_state_dict(seq.state_dict())
    rng = np.random.default_rng(0)
    for i in range(4):
        batch = _batch(rng, 64 if i < 2 else 300)  # a batch above batch_size restarts the helper
        assert seq.update(batch) == pytest.approx(par.update(batch), rel=1e-6)
    seq.update_target()
    par.update_target()
    s, p = seq.state_dict(), par.state_dict()
    for key in ("actor", "critic", "actor_target", "critic_target"):
        for name in s[key]:
            torch.testing.assert_close(s[key][name], p[key][name])
    for a, b in zip(s["actor_opt"]["state"].values(), p["actor_opt"]["state"].values(), strict=True):
        for k in ("step", "exp_avg", "exp_avg_sq"):
            torch.testing.assert_close(a[k], b[k])
    # a reload hands the helper the new state: the next updates still match
    par.load_state_dict(seq.state_dict())
    batch = _batch(rng)
    assert seq.update(batch) == pytest.approx(par.update(batch), rel=1e-6)
    par.close()
    assert par.fused.helper is None


@pytest.mark.parametrize("precision", ["ieee", pytest.param("bf16", marks=bf16)])
def test_overlapped_updates_are_the_same_updates(precision: str) -> None:
    """Runs of updates with the actor's half and its Adam step in the helper (and the next batch
    fetched meanwhile): every loss, weight and Adam moment is the one-process learner's, bit for
    bit."""
    torch.manual_seed(1)
    seq = DDPG(INFO, TrainConfig(hidden=32, batch_size=64, matmul_precision=precision), gamma=0.9)
    par = DDPG(INFO, TrainConfig(hidden=32, batch_size=64, parallel_update=True,
                                 matmul_precision=precision), gamma=0.9)
    par.load_state_dict(seq.state_dict())
    for n, sizes in ((7, [64] * 7), (5, [64, 64, 300, 64, 64])):  # 300 rows restart the helper
        batches = [_batch(np.random.default_rng(n), k) for k in sizes]
        calls: list[int] = []

        def nxt(bs=batches, calls=calls):
            calls.append(len(calls))
            return bs[len(calls) - 1]

        a = seq.update_batches(n, iter(batches).__next__)
        b = par.update_batches(n, nxt)
        assert calls == list(range(n))
        assert a == b and len(b["actor_loss"]) == n  # floats compared exactly
        s, p = seq.state_dict(), par.state_dict()
        for key in ("actor", "critic"):
            for name in s[key]:
                assert torch.equal(s[key][name], p[key][name]), (key, name)
        for opt in ("actor_opt", "critic_opt"):
            for x, y in zip(s[opt]["state"].values(), p[opt]["state"].values(), strict=True):
                for k in ("step", "exp_avg", "exp_avg_sq"):
                    assert torch.equal(x[k], y[k]), (opt, k)
    assert par.update_batches(0, nxt) == {"critic_loss": [], "actor_loss": [], "q_mean": []}
    par.close()


def test_an_error_between_updates_stops_the_helper() -> None:
    """A failing batch source mid-run raises, the helper is stopped after its step (the same
    weights as a one-process learner after those steps), and the next run starts a new one."""
    agent = DDPG(INFO, TrainConfig(hidden=16, batch_size=8, parallel_update=True), gamma=0.9)
    rng = np.random.default_rng(0)
    calls = []

    def flaky():
        calls.append(1)
        if len(calls) == 3:
            raise ValueError("no batch")
        return _batch(rng, 8)

    seq = DDPG(INFO, TrainConfig(hidden=16, batch_size=8), gamma=0.9)
    seq.load_state_dict(agent.state_dict())
    batches: list[dict[str, np.ndarray]] = []

    def flaky_and_kept():
        b = flaky()
        batches.append(b)
        return b

    with pytest.raises(ValueError, match="no batch"):
        agent.update_batches(5, flaky_and_kept)
    assert agent.fused.helper is None
    seq.update_batches(2, iter(batches).__next__)  # the two steps that ran before the error
    for key in ("actor", "critic"):
        for name, value in seq.state_dict()[key].items():
            assert torch.equal(value, agent.state_dict()[key][name]), (key, name)
    out = agent.update_batches(2, lambda: _batch(rng, 8))
    assert len(out["actor_loss"]) == 2 and agent.fused.helper is not None and agent.fused.helper.proc.is_alive()
    agent.close()


@pytest.mark.slow
def test_helper_exits_when_the_learner_is_killed(tmp_path) -> None:
    code = (
        "import os, numpy as np\n"
        "from herrank.agent.ddpg import DDPG\nfrom herrank.config import TrainConfig\n"
        "from herrank.envs.make import EnvInfo\n"
        "a = DDPG(EnvInfo(3, 2, 2, 1.0, 10), TrainConfig(hidden=16, parallel_update=True), 0.9)\n"
        "b = {k: np.zeros((8, d)) for k, d in [('observation', 3), ('next_observation', 3), "
        "('desired_goal', 2), ('action', 2)]}\nb['reward'] = np.zeros(8)\na.update(b)\n"
        "print(a.fused.helper.proc.pid, flush=True)\nos.kill(os.getpid(), 9)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == -signal.SIGKILL, out.stderr
    helper = int(out.stdout.split()[0])
    deadline = time.time() + 10
    while time.time() < deadline:
        try:
            os.kill(helper, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    os.kill(helper, signal.SIGKILL)
    pytest.fail("the helper process outlived its killed learner")


def test_split_vector_env_steps_like_sync() -> None:
    sync, split = (make_vector_env("herrank/PointPush-v0", 3, m) for m in ("sync", "split"))
    try:
        rng = np.random.default_rng(0)
        a, b = sync.reset(seed=[1, 2, 3]), split.reset(seed=[1, 2, 3])
        for _ in range(20):
            for k in a[0]:
                np.testing.assert_array_equal(a[0][k], b[0][k])
            np.testing.assert_array_equal(a[1].get("is_success", 0), b[1].get("is_success", 0))
            act = rng.uniform(-1, 1, (3, *sync.single_action_space.shape))
            a, b = sync.step(act)[::4], split.step(act)[::4]  # (obs, info)
    finally:
        sync.close()
        split.close()


def _same_batches(a, b) -> None:
    (ea, sa), (eb, sb) = a, b
    for f in ("observation", "achieved_goal", "desired_goal", "action"):
        np.testing.assert_array_equal(getattr(ea, f), getattr(eb, f))
    assert ea.final_info.keys() == eb.final_info.keys() and "is_success" in ea.final_info
    for k in ea.final_info:
        assert ea.final_info[k].dtype == eb.final_info[k].dtype
        np.testing.assert_array_equal(ea.final_info[k], eb.final_info[k])
    np.testing.assert_array_equal(sa.success, sb.success)
    np.testing.assert_array_equal(sa.returns, sb.returns)


def test_episode_workers_roll_out_like_sync() -> None:
    """Same episodes, noise and infos; the workers see in-place weight and normaliser changes."""
    env_id, n = "herrank/PointPush-v0", 3
    info = EnvInfo(6, 2, 2, 1.0, 20)
    torch.manual_seed(0)
    agent = DDPG(info, TrainConfig(hidden=32), gamma=0.9)
    sync = RolloutWorker(make_vector_env(env_id, n, "sync"), info.horizon)
    episodes = EpisodeRollouts(make_env_fns(env_id, n), info.horizon, agent)
    try:
        assert episodes.num_envs == n and len(episodes.procs) == n - 1
        for explore in (True, False, True):
            r1, r2 = np.random.default_rng(7), np.random.default_rng(7)
            _same_batches(sync.generate(agent, explore, r1), episodes.generate(agent, explore, r2))
            assert r1.integers(2**30) == r2.integers(2**30)  # both used the rng alike
            agent.update_normalizers(np.random.default_rng(1).normal(2.0, 3.0, (50, 6)),
                                     np.zeros((50, 2)))
            with torch.no_grad():  # as an update would: in place, in the trainer process
                for p in agent.actor.parameters():
                    p.mul_(1.5)
        r1, r2 = np.random.default_rng(8), np.random.default_rng(8)
        assert np.array_equal(sync.evaluate(agent, 5, r1).returns, episodes.evaluate(agent, 5, r2).returns)
    finally:
        sync.close()
        episodes.close()
    assert not any(p.is_alive() for p in episodes.procs)


def test_episode_worker_errors_reach_the_trainer() -> None:
    info = EnvInfo(6, 2, 2, 1.0, 20)
    agent = DDPG(info, TrainConfig(hidden=16), gamma=0.9)
    episodes = EpisodeRollouts(make_env_fns("herrank/PointPush-v0", 2), info.horizon, agent)
    try:
        other = DDPG(info, TrainConfig(hidden=16), gamma=0.9)
        with pytest.raises(ValueError, match="built with"):  # the workers hold the first agent
            episodes.generate(other, True, np.random.default_rng(0))
        episodes.procs[0].kill()
        episodes.procs[0].join()
        with pytest.raises(RuntimeError, match="rollout worker"):
            episodes.generate(agent, True, np.random.default_rng(0))
    finally:
        episodes.close()


def _epochs(tmp_path, name: str, **kw) -> list[dict[str, float]]:
    cfg = TrainConfig(**{**preset("smoke", "herrank/PointGoal-v0"), "env_id": "herrank/PointGoal-v0",
                         "torch_threads": 1, "epochs": 2, **kw})
    tr = Trainer(cfg, tmp_path / name, progress=False, tensorboard=False)
    try:
        tr.run()
    finally:
        tr.close()
    return [{k: v for k, v in r.items() if not k.startswith(("time/", "sys/"))}
            for r in read_progress(tmp_path / name / "progress.csv")]


def test_two_core_modes_train_the_same_numbers(tmp_path) -> None:
    ref = _epochs(tmp_path, "ref")
    assert _epochs(tmp_path, "split", vector_mode="split", parallel_update=True) == ref
    assert _epochs(tmp_path, "episodes", vector_mode="episodes", parallel_update=True) == ref


@bf16
def test_bf16_matmuls_are_close_to_ieee_and_scoped() -> None:
    torch.manual_seed(0)
    x, w = torch.randn(256, 256), torch.randn(256, 256)
    exact = x.double() @ w.double()
    with matmul_precision("bf16"):
        low = x @ w
    err = float((low.double() - exact).abs().max() / exact.abs().max())
    assert 1e-5 < err < 1e-2  # really rounded to bfloat16 inputs, and only that much
    assert float(((x @ w).double() - exact).abs().max() / exact.abs().max()) < 1e-5  # restored


def test_bf16_request_warns_exactly_where_it_has_no_effect(tmp_path) -> None:
    """A bf16 run warns (once) where the knob changes nothing, and then trains ieee's numbers;
    where the knob works it does not warn."""
    cfg = TrainConfig(**{**preset("smoke", "herrank/PointGoal-v0"), "env_id": "herrank/PointGoal-v0",
                         "epochs": 1, "matmul_precision": "bf16"})
    tr = Trainer(cfg, tmp_path / "run", progress=False, tensorboard=False)
    try:
        warned = [m for m in tr.messages if "bf16 has no effect" in m]
        assert len(warned) == (0 if bf16_effective() else 1)
        assert tr.agent.bf16_active == bf16_effective()
    finally:
        tr.close()
    if not bf16_effective():
        assert _epochs(tmp_path, "bf16", epochs=1, matmul_precision="bf16") == \
            _epochs(tmp_path, "ieee", epochs=1)


def test_resume_may_switch_to_the_two_core_modes(tmp_path) -> None:
    ref = _epochs(tmp_path, "ref", epochs=3)
    _epochs(tmp_path, "run", epochs=2)
    cfg = TrainConfig(**{**preset("smoke", "herrank/PointGoal-v0"), "env_id": "herrank/PointGoal-v0",
                         "epochs": 3, "parallel_update": True, "vector_mode": "episodes"})
    tr = Trainer(cfg, tmp_path / "run", resume=True, progress=False, tensorboard=False)
    try:
        assert tr.cfg.parallel_update and tr.cfg.vector_mode == "episodes"
        tr.run()
    finally:
        tr.close()
    rows = [{k: v for k, v in r.items() if not k.startswith(("time/", "sys/"))}
            for r in read_progress(tmp_path / "run" / "progress.csv")]
    assert rows == ref
