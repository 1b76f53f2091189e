"""``--flush-denormal``: the updates run with denormal floats flushed to zero (as TensorFlow's
threads, so baselines, do), in the learner and in the ``--parallel-update`` helper, and the
thread's mode is restored afterwards (env steps and everything else run without it)."""

import numpy as np
import pytest
import torch

from herrank.agent.ddpg import DDPG
from herrank.agent.fast.precision import flush_denormal, flushing_denormals
from herrank.config import TrainConfig
from herrank.envs.make import EnvInfo

INFO = EnvInfo(obs_dim=3, goal_dim=2, act_dim=2, max_u=1.0, horizon=10)
TINY = torch.finfo(torch.float32).tiny  # smallest normal float32
DENORMAL = TINY / 4
#: torch.set_flush_denormal says whether this CPU has the flags (setting IEEE mode, the default)
ftz = pytest.mark.skipif(not torch.set_flush_denormal(False), reason="no FTZ/DAZ flags on this CPU")


def _is_denormal(t: torch.Tensor) -> torch.Tensor:
    return (t != 0) & (t.abs() < TINY)


@ftz
def test_flush_denormal_scopes_the_thread_mode() -> None:
    x = torch.full((8,), DENORMAL)
    assert not flushing_denormals()
    with flush_denormal(True):
        assert flushing_denormals()
        assert torch.count_nonzero(x * 1.0) == 0
        with flush_denormal(True):
            pass
        assert flushing_denormals()  # an inner block restores the outer block's mode
    assert not flushing_denormals()
    assert torch.equal(x * 1.0, x)
    with flush_denormal(False):
        assert not flushing_denormals()


def _batch(rng: np.random.Generator, n: int = 64) -> dict[str, np.ndarray]:
    o = rng.normal(size=(n, 3))
    o[:, 0] = 0.0  # input column 0 is zero, so both networks' first-layer column-0 gradients are 0
    return {"observation": o, "next_observation": rng.normal(size=(n, 3)),
            "desired_goal": rng.normal(size=(n, 2)), "action": rng.uniform(-1, 1, (n, 2)),
            "reward": -rng.integers(0, 2, n).astype(float)}


@ftz
@pytest.mark.parametrize("parallel", [False, True])
@pytest.mark.parametrize("flush", [False, True])
def test_adam_moments_that_decay_into_denormals_are_flushed(flush: bool, parallel: bool) -> None:
    """Adam's moments of a weight whose gradient is exactly 0 decay by beta each step; denormal
    ones stay denormal in IEEE arithmetic and become 0 with the flag, for the critic (stepped in
    the learner) and the actor (stepped in the helper with ``--parallel-update``)."""
    torch.manual_seed(0)
    agent = DDPG(INFO, TrainConfig(hidden=32, flush_denormal=flush, parallel_update=parallel), gamma=0.9)
    rng = np.random.default_rng(0)
    agent.update(_batch(rng))  # creates the optimisers' state
    firsts = [agent.actor.net[0].weight, agent.critic.net[0].weight]
    for opt, w in zip((agent.actor_opt, agent.critic_opt), firsts, strict=True):
        for k in ("exp_avg", "exp_avg_sq"):
            opt.state[w][k][:, 0] = DENORMAL
    agent.update_batches(3, lambda: _batch(rng))
    assert not flushing_denormals()  # the learner thread's mode is restored
    for opt, w in zip((agent.actor_opt, agent.critic_opt), firsts, strict=True):
        if w.grad is not None:  # the actor's gradient lives in the helper with parallel_update
            assert torch.count_nonzero(w.grad[:, 0]) == 0
        for k in ("exp_avg", "exp_avg_sq"):
            col = opt.state[w][k][:, 0]
            if flush:
                assert torch.count_nonzero(col) == 0, k
            else:
                assert bool(_is_denormal(col).all()), k
    agent.close()


@ftz
def test_target_update_flushes() -> None:
    torch.manual_seed(0)
    for flush in (False, True):
        agent = DDPG(INFO, TrainConfig(hidden=32, flush_denormal=flush), gamma=0.9)
        with torch.no_grad():
            agent.actor_target.net[0].weight[:, 0] = DENORMAL
            agent.actor.net[0].weight[:, 0] = 0.0
        agent.update_target()
        col = agent.actor_target.net[0].weight[:, 0]
        assert (torch.count_nonzero(col) == 0) == flush
        assert bool(_is_denormal(col).all()) == (not flush)


def test_a_config_from_before_the_flag_resumes_in_ieee_mode(tmp_path) -> None:
    """Run directories written before ``flush_denormal`` existed ran IEEE updates; their config
    reads so, and a new config records the flag."""
    import dataclasses
    import json

    new = TrainConfig()
    new.to_json(tmp_path / "new.json")
    assert TrainConfig.from_json(tmp_path / "new.json").flush_denormal is True
    old = {k: v for k, v in dataclasses.asdict(new).items() if k != "flush_denormal"}
    (tmp_path / "old.json").write_text(json.dumps(old))
    assert TrainConfig.from_json(tmp_path / "old.json").flush_denormal is False
