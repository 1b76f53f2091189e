"""DDPG pieces: normaliser statistics, exploration bounds, target clipping and polyak."""

import copy

import numpy as np
import pytest
import torch

from herrank.agent.ddpg import DDPG
from herrank.agent.normalizer import Normalizer
from herrank.config import TrainConfig
from herrank.envs.make import EnvInfo

INFO = EnvInfo(obs_dim=3, goal_dim=2, act_dim=2, max_u=1.0, horizon=10)


def test_normalizer_matches_numpy() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(3.0, 2.0, size=(1000, 4))
    x[:, 3] = 1.0  # constant feature: std floored at eps
    n = Normalizer(4, eps=0.01, clip=5.0)
    n.update(x[:500])
    n.update(x[500:])
    n.recompute()
    np.testing.assert_allclose(n.mean, x.mean(0), rtol=1e-5)
    np.testing.assert_allclose(n.std[:3], x.std(0)[:3], rtol=1e-4)
    assert n.std[3] == pytest.approx(0.01)
    z = n.normalize(x)
    assert z.max() <= 5.0 and z.min() >= -5.0
    np.testing.assert_allclose(n.normalize_t(torch.tensor(x, dtype=torch.float32)).numpy(), z, atol=1e-4)


def test_exploration_bounds_and_random_eps() -> None:
    agent = DDPG(INFO, TrainConfig(hidden=16, random_eps=1.0), gamma=0.9)
    rng = np.random.default_rng(0)
    o, g = np.zeros((500, 3)), np.zeros((500, 2))
    u = agent.act(o, g, explore=True, rng=rng)
    assert u.shape == (500, 2) and np.all(np.abs(u) <= 1.0)
    assert u.std() > 0.5  # uniform random actions on [-1, 1] have std 0.577
    det = agent.act(o, g, explore=False)
    np.testing.assert_array_equal(det, agent.act(o, g, explore=False))


def test_update_returns_metrics_and_polyak() -> None:
    cfg = TrainConfig(hidden=16, polyak=0.9)
    agent = DDPG(INFO, cfg, gamma=0.9)
    rng = np.random.default_rng(0)
    batch = {"observation": rng.normal(size=(32, 3)), "next_observation": rng.normal(size=(32, 3)),
             "desired_goal": rng.normal(size=(32, 2)), "action": rng.uniform(-1, 1, (32, 2)),
             "reward": -np.ones(32)}
    before = [p.detach().clone() for p in agent.actor_target.parameters()]
    metrics = agent.update(batch)
    assert set(metrics) == {"critic_loss", "actor_loss", "q_mean"}
    main = [p.detach().clone() for p in agent.actor.parameters()]
    agent.update_target()
    for b, m, t in zip(before, main, agent.actor_target.parameters(), strict=True):
        torch.testing.assert_close(t, 0.9 * b + 0.1 * m)
    assert agent.clip_return == pytest.approx(10.0)


def test_target_is_clipped() -> None:
    agent = DDPG(INFO, TrainConfig(hidden=16), gamma=0.98)
    with torch.no_grad():  # a critic that predicts +1000 everywhere
        agent.critic_target.net[-1].bias.fill_(1000.0)
        agent.critic_target.net[-1].weight.zero_()
        agent.critic.net[-1].bias.fill_(0.0)
        agent.critic.net[-1].weight.zero_()
    batch = {"observation": np.zeros((8, 3)), "next_observation": np.zeros((8, 3)),
             "desired_goal": np.zeros((8, 2)), "action": np.zeros((8, 2)), "reward": -np.ones(8)}
    m = agent.update(batch)
    # target clipped to 0 (not -1 + 0.98*1000); critic predicted 0, so the loss is 0
    assert m["critic_loss"] == pytest.approx(0.0, abs=1e-8)


def test_xavier_init_matches_baselines() -> None:
    """``--init xavier``: Xavier-uniform weights within their bound, zero biases."""
    import math

    agent = DDPG(EnvInfo(10, 3, 4, 1.0, 50), TrainConfig(init="xavier"), 0.98)
    for net in (agent.actor, agent.critic):
        for m in net.modules():
            if isinstance(m, torch.nn.Linear):
                bound = math.sqrt(6.0 / (m.in_features + m.out_features))
                assert float(m.weight.abs().max()) <= bound
                assert float(m.weight.std()) > 0.5 * bound / math.sqrt(3)
                assert float(m.bias.abs().max()) == 0.0
    default = DDPG(EnvInfo(10, 3, 4, 1.0, 50), TrainConfig(), 0.98)
    assert float(default.actor.net[0].bias.abs().max()) > 0.0  # torch default keeps random biases


@pytest.mark.parametrize("weight_decay", [0.0, 0.01])
def test_direct_fused_adam_step_is_optimizer_step(weight_decay: float) -> None:
    from herrank.agent.fast.adam import adam_step, zero_grad

    torch.manual_seed(0)
    nets = [torch.nn.Sequential(torch.nn.Linear(5, 16), torch.nn.ReLU(), torch.nn.Linear(16, 2))
            for _ in range(2)]
    nets[1].load_state_dict(nets[0].state_dict())
    opts = [torch.optim.Adam(n.parameters(), lr=1e-2, weight_decay=weight_decay, fused=True) for n in nets]
    x = torch.randn(32, 5)
    def no_fallback() -> None:
        raise AssertionError("adam_step fell back to Optimizer.step")

    opts[1].step = no_fallback  # type: ignore[method-assign]
    for _ in range(4):  # the first step creates the state (opt.step / init_adam_state), the rest step it
        for i, (net, opt) in enumerate(zip(nets, opts, strict=True)):
            zero_grad(list(net.parameters()))
            net(x).square().mean().backward()
            opt.step() if i == 0 else adam_step(opt)
    for a, b in zip(nets[0].parameters(), nets[1].parameters(), strict=True):
        assert torch.equal(a, b)
        sa, sb = opts[0].state[a], opts[1].state[b]
        assert all(torch.equal(sa[k], sb[k]) for k in ("step", "exp_avg", "exp_avg_sq"))
    assert float(opts[1].state[next(nets[1].parameters())]["step"]) == 4.0


def test_mlp_forward_and_gradients_are_sequentials_bit_for_bit() -> None:
    from torch import nn

    from herrank.agent.networks import Actor, Critic, mlp

    torch.manual_seed(0)
    net = mlp(7, 3, 16, 3)
    x = torch.randn(33, 7)
    grads = []
    for forward in (net.forward, lambda t: nn.Sequential.forward(net, t)):
        net.zero_grad(set_to_none=True)
        y = forward(x)
        y.square().sum().backward()
        grads.append((y.detach(), [p.grad.clone() for p in net.parameters()]))
    assert torch.equal(grads[0][0], grads[1][0])
    for a, b in zip(grads[0][1], grads[1][1], strict=True):
        assert torch.equal(a, b)
    # max_u = 1 skips the identity multiply and divide: the same bits as doing them
    actor, critic = Actor(5, 2, 16, 2, 1.0), Critic(5, 2, 16, 2, 1.0)
    x, u = torch.randn(9, 5), torch.rand(9, 2)
    assert torch.equal(actor(x), 1.0 * torch.tanh(actor.net(x)))
    assert torch.equal(critic(x, u), critic.net(torch.cat([x, u / 1.0], dim=-1)))
    big = Actor(5, 2, 16, 2, 2.5)
    assert torch.equal(big(x), 2.5 * torch.tanh(big.net(x)))


def test_written_out_update_is_compiled() -> None:
    """Each function of herrank.agent.fast.grads compiles with TorchScript (on the pinned torch): a
    construct TorchScript rejects would silently run the update eagerly, slower."""
    from herrank.agent.fast import grads

    for name in ("mlp_forward", "mlp_param_grads", "mlp_input_grad", "critic_grads",
                 "actor_grad_to_pi", "actor_grad_from_pi"):
        assert isinstance(getattr(grads, name), torch.jit.ScriptFunction), name


@pytest.mark.parametrize(("max_u", "action_l2", "rows"), [(1.0, 1.0, 256), (2.5, 0.3, 37)])
def test_written_out_gradients_are_autograds_bit_for_bit(max_u: float, action_l2: float,
                                                         rows: int) -> None:
    """herrank.agent.fast.grads against autograd through the modules: losses, Q and every gradient."""
    from herrank.agent.networks import Actor, Critic

    torch.manual_seed(0)
    info = EnvInfo(obs_dim=25, goal_dim=3, act_dim=4, max_u=max_u, horizon=50)
    agent = DDPG(info, TrainConfig(hidden=64, action_l2=action_l2), gamma=0.98)
    with torch.no_grad():  # targets unlike the main networks
        for p in [*agent.actor_target.parameters(), *agent.critic_target.parameters()]:
            p.add_(0.05 * torch.randn_like(p))
    x, x2 = torch.randn(rows, 28), torch.randn(rows, 28)
    u, r = max_u * (2 * torch.rand(rows, 4) - 1), -(torch.rand(rows) < 0.7).float()
    from herrank.agent.ddpg import PreparedBatch

    loss, q = agent.fused.critic_grad(PreparedBatch(x, x2, u, r))
    ours = [p.grad for p in agent.critic.parameters()]
    actor_loss = agent.fused.actor_grad(x)
    ours_actor = [p.grad for p in agent.actor.parameters()]

    def reference_critic(actor_t: Actor, critic_t: Critic, critic: Critic):
        with torch.no_grad():
            y = (r.unsqueeze(-1) + 0.98 * critic_t(x2, actor_t(x2))).clamp(-agent.clip_return, 0.0)
        q = critic(x, u)
        loss = torch.mean(torch.square(y - q))
        return loss, q, torch.autograd.grad(loss, list(critic.parameters())), y

    ref_loss, ref_q, ref, y = reference_critic(agent.actor_target, agent.critic_target, agent.critic)
    assert torch.equal(loss, ref_loss) and torch.equal(q, ref_q)
    assert (y == 0).any() and (y < 0).any()  # the clip at 0 is active for some rows
    for a, b in zip(ours, ref, strict=True):
        assert torch.equal(a, b)
    pi = agent.actor(x)
    scaled = pi / max_u
    ref_actor_loss = -agent.critic(x, pi).mean() + action_l2 * torch.mean(torch.square(scaled))
    assert torch.equal(actor_loss, ref_actor_loss.detach())
    ref_actor = torch.autograd.grad(ref_actor_loss, list(agent.actor.parameters()))
    for a, b in zip(ours_actor, ref_actor, strict=True):
        assert torch.equal(a, b)


def test_row_actor_follows_the_live_weights_row_by_row() -> None:
    from herrank.agent.networks import RowActor

    torch.manual_seed(0)
    agent = DDPG(INFO, TrainConfig(hidden=32), gamma=0.9)
    rows = RowActor(agent.actor)
    x = np.random.default_rng(0).normal(size=(4, 5)).astype(np.float32)
    with torch.no_grad():
        ref = agent.actor(torch.from_numpy(x)).numpy()
    out = rows(x)
    assert out.dtype == np.float32 and out.shape == (4, 2)
    np.testing.assert_allclose(out, ref, atol=1e-6)
    np.testing.assert_array_equal(rows(x[2:3]), out[2:3])  # a row's result does not depend on the others
    np.testing.assert_array_equal(rows(x[2]), out[2])  # one 1-D row
    with torch.no_grad():  # in-place steps are seen at once
        for p in agent.actor.parameters():
            p.mul_(1.5)
        ref = agent.actor(torch.from_numpy(x)).numpy()
    np.testing.assert_allclose(rows(x), ref, atol=1e-6)
    agent.share_policy()  # storage moves to shared memory: the views follow
    with torch.no_grad():
        for p in agent.actor.parameters():
            p.mul_(0.5)
        ref = agent.actor(torch.from_numpy(x)).numpy()
    np.testing.assert_allclose(rows(x), ref, atol=1e-6)


def test_load_state_dict_copies_another_agents_state() -> None:
    """An agent loaded from a live agent's ``state_dict`` shares no tensor with it: stepping one
    leaves the other's weights and Adam moments as they were."""
    rng = np.random.default_rng(0)

    def batch() -> dict[str, np.ndarray]:
        return {"observation": rng.normal(size=(16, 3)), "next_observation": rng.normal(size=(16, 3)),
                "desired_goal": rng.normal(size=(16, 2)), "action": rng.uniform(-1, 1, (16, 2)),
                "reward": -np.ones(16)}

    torch.manual_seed(0)
    a = DDPG(INFO, TrainConfig(hidden=16, batch_size=16), gamma=0.9)
    b = DDPG(INFO, TrainConfig(hidden=16, batch_size=16), gamma=0.9)
    a.update(batch())
    b.load_state_dict(a.state_dict())
    before = copy.deepcopy(a.state_dict())
    b.update(batch())
    after = a.state_dict()
    for key in ("actor", "critic"):
        for name, value in before[key].items():
            assert torch.equal(value, after[key][name])
    for opt in ("actor_opt", "critic_opt"):
        for x, y in zip(before[opt]["state"].values(), after[opt]["state"].values(), strict=True):
            assert all(torch.equal(x[k], y[k]) for k in ("step", "exp_avg", "exp_avg_sq"))


@pytest.mark.parametrize("max_u", [1.0, 0.5])
def test_reference_update_gives_the_fused_kernels_numbers(max_u: float) -> None:
    """``--update-kernel reference`` (plain autograd, Optimizer.step) and the fused kernels
    train the same networks: 100 updates from one state, the same batches, every loss and
    weight equal to float32 rounding."""
    info = EnvInfo(obs_dim=3, goal_dim=2, act_dim=2, max_u=max_u, horizon=10)
    torch.manual_seed(0)
    fused = DDPG(info, TrainConfig(hidden=32), gamma=0.9)
    ref = DDPG(info, TrainConfig(hidden=32, update_kernel="reference"), gamma=0.9)
    ref.load_state_dict(fused.state_dict())
    rng = np.random.default_rng(0)
    batches = [{"observation": rng.normal(size=(64, 3)), "next_observation": rng.normal(size=(64, 3)),
                "desired_goal": rng.normal(size=(64, 2)), "action": rng.uniform(-max_u, max_u, (64, 2)),
                "reward": -rng.integers(0, 2, 64).astype(float)} for _ in range(100)]
    a = fused.update_batches(100, iter(batches).__next__)
    b = ref.update_batches(100, iter(batches).__next__)
    for key in a:
        np.testing.assert_allclose(a[key], b[key], rtol=1e-4, atol=1e-6)
    for name in ("actor", "critic"):
        for (k, x), y in zip(fused.state_dict()[name].items(), ref.state_dict()[name].values(), strict=True):
            torch.testing.assert_close(x, y, rtol=1e-4, atol=1e-5, msg=f"{name}.{k}")


def test_reference_update_refuses_the_helper_process() -> None:
    from herrank.errors import UsageError

    with pytest.raises(UsageError, match="parallel-update"):
        TrainConfig(update_kernel="reference", parallel_update=True).validate()


def test_skipping_the_dynamo_wrappers_keeps_adam_and_imports_no_dynamo() -> None:
    """In a fresh process, ``skip_dynamo_wrappers`` lets the optimiser methods run without
    importing ``torch._dynamo``, and an Adam step and its state round trip are unchanged."""
    import subprocess
    import sys

    code = ("import sys, torch\n"
            "from herrank.core.runtime import skip_dynamo_wrappers\n"
            "assert skip_dynamo_wrappers() >= 4\n"
            "torch.manual_seed(0)\n"
            "m = torch.nn.Linear(3, 2)\n"
            "opt = torch.optim.Adam(m.parameters(), lr=1e-2, fused=True)\n"
            "from herrank.agent.fast.adam import adam_step\n"
            "for _ in range(3):\n"
            "    opt.zero_grad(); m(torch.ones(4, 3)).square().sum().backward(); adam_step(opt)\n"
            "opt.load_state_dict(opt.state_dict())\n"
            "from herrank.agent.ddpg import DDPG\n"
            "from herrank.config import TrainConfig\n"
            "from herrank.envs.make import EnvInfo\n"
            "a = DDPG(EnvInfo(obs_dim=3, goal_dim=2, act_dim=2, max_u=1.0, horizon=10), TrainConfig(hidden=8), 0.9)\n"
            "b = {'observation': torch.ones(4, 3).numpy(), 'next_observation': torch.ones(4, 3).numpy(),\n"
            "     'desired_goal': torch.ones(4, 2).numpy(), 'action': torch.zeros(4, 2).numpy(), 'reward': -torch.ones(4).numpy()}\n"
            "a.update(b); a.load_state_dict(a.state_dict()); a.update(b)\n"
            "assert 'torch._dynamo' not in sys.modules\n"
            "print(repr(m.weight.detach().sum().item()), repr(a.critic.state_dict()['net.0.weight'].sum().item()))\n")
    skipped = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert skipped.returncode == 0, skipped.stderr
    plain = subprocess.run([sys.executable, "-c", code.replace("assert skip_dynamo_wrappers() >= 4\n", "")
                            .replace("assert 'torch._dynamo' not in sys.modules\n", "")],
                           capture_output=True, text=True, timeout=120)
    assert plain.returncode == 0, plain.stderr
    assert skipped.stdout == plain.stdout
