"""DDPG with the OpenAI baselines HER details (``baselines/her/ddpg.py``), in PyTorch.

Faithful points: both losses are computed from the same parameters before either optimiser
steps; the critic target is clipped to ``[-1/(1-gamma), 0]``; the actor loss adds
``action_l2 * mean((pi/max_u)^2)``; targets move by polyak averaging once per cycle;
exploration is Gaussian noise plus a ``random_eps`` chance of a uniform random action.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from herrank.agent.batch import PreparedBatch
from herrank.agent.fast import FusedUpdate
from herrank.agent.fast.precision import bf16_effective, flush_denormal, matmul_precision
from herrank.agent.networks import Actor, Critic, RowActor, init_
from herrank.agent.noise import Exploration
from herrank.agent.normalizer import Normalizer, actor_inputs
from herrank.config import TrainConfig
from herrank.core.envinfo import EnvInfo


class DDPG:
    """The learner: ``act(o, g, explore)``, ``update(batch) -> metrics``, ``update_target()``."""

    def __init__(self, info: EnvInfo, cfg: TrainConfig, gamma: float) -> None:
        self.info, self.cfg, self.gamma = info, cfg, gamma
        self.max_u = info.max_u
        #: Whether the bf16 matmul knob really changes the GEMMs here (decided by trying it).
        self.bf16_active = cfg.matmul_precision == "bf16" and bf16_effective()
        self.clip_return = 1.0 / (1.0 - gamma) if cfg.clip_return else float("inf")
        n_in = info.obs_dim + info.goal_dim
        self.o_norm = Normalizer(info.obs_dim, cfg.norm_eps, cfg.norm_clip)
        self.g_norm = Normalizer(info.goal_dim, cfg.norm_eps, cfg.norm_clip)
        self.actor = Actor(n_in, info.act_dim, cfg.hidden, cfg.layers, info.max_u)
        self.critic = Critic(n_in, info.act_dim, cfg.hidden, cfg.layers, info.max_u)
        init_(self.actor, cfg.init)
        init_(self.critic, cfg.init)
        self._act_rows = RowActor(self.actor)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr_actor, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.lr_critic, fused=True)
        self._actor_params: list[torch.Tensor] = list(self.actor.parameters())
        self._critic_params: list[torch.Tensor] = list(self.critic.parameters())
        self._main = self._actor_params + self._critic_params
        self._target: list[torch.Tensor] = [*self.actor_target.parameters(),
                                            *self.critic_target.parameters()]
        #: The fast update (``--update-kernel fused``): written-out passes, the direct fused Adam
        #: call and, with ``parallel_update``, the actor's half in a helper process.
        self.fused = FusedUpdate(self.actor, self.critic, self.actor_target, self.critic_target,
                                 self.actor_opt, self.critic_opt, gamma, self.clip_return, cfg)

    # ----------------------------------------------------------------- inputs
    def _prep_np(self, o: np.ndarray, g: np.ndarray) -> np.ndarray:
        return actor_inputs(o, g, self.o_norm, self.g_norm, self.cfg.clip_obs)

    def update_normalizers(self, o: np.ndarray, g: np.ndarray) -> None:
        """Add clipped observations and goals to the running statistics, then recompute."""
        c = self.cfg.clip_obs
        self.o_norm.update(np.clip(o, -c, c))
        self.g_norm.update(np.clip(g, -c, c))
        self.o_norm.recompute()
        self.g_norm.recompute()

    # ----------------------------------------------------------------- acting
    @property
    def exploration(self) -> Exploration:
        """The training noise (``noise_eps``, ``random_eps``)."""
        return Exploration(self.cfg.noise_eps, self.cfg.random_eps, self.max_u)

    def act(
        self, o: np.ndarray, g: np.ndarray, explore: bool, rng: np.random.Generator | None = None
    ) -> np.ndarray:
        """Actions for a batch ``o (n, obs_dim)``, ``g (n, goal_dim)``; exploration needs ``rng``.

        The actor runs in numpy on one row at a time (:class:`~herrank.agent.networks.RowActor`):
        that is faster than torch at one row, and a matmul's rounding can depend on how many
        rows it has, so this way an env's actions are the same bits whether its rollout runs
        alone (in a worker of ``--vector-mode episodes``) or beside others.
        """
        u = self._act_rows(self._prep_np(o, g)).astype(np.float64)
        if explore:
            assert rng is not None, "exploration needs an rng"
            ex = self.exploration
            u = ex.apply(u, ex.draw(rng, 1, u.shape[0], u.shape[1]), 0)
        return u

    def share_policy(self) -> None:
        """Move the actor's weights to shared memory, so processes forked from now on read every
        later update (``--vector-mode episodes``). The tensors stay the same objects."""
        self.actor.share_memory()

    def inputs_state(self) -> tuple[np.ndarray, ...]:
        """The normalisers' current mean and std: what :meth:`act` needs besides the actor."""
        return (self.o_norm.mean, self.o_norm.std, self.g_norm.mean, self.g_norm.std)

    def load_inputs_state(self, state: tuple[np.ndarray, ...]) -> None:
        """Use :meth:`inputs_state` output (of another copy of this agent) in :meth:`act`."""
        self.o_norm.mean, self.o_norm.std, self.g_norm.mean, self.g_norm.std = state

    # --------------------------------------------------------------- learning
    def prepare(self, batch: dict[str, np.ndarray]) -> PreparedBatch:
        """The float32 tensors an update needs from ``batch`` (the other keys are ignored).
        Valid until the normalisers change (the next stored episodes)."""
        n = len(batch["reward"])
        c = self.cfg.clip_obs
        # o and o2 are normalised in one pass and g once, in place: the same float32 ops, element
        # by element, as normalising each input on its own.
        o = np.concatenate([batch["observation"], batch["next_observation"]]).astype(np.float32, copy=False)
        g = np.array(batch["desired_goal"], dtype=np.float32)
        self.o_norm.normalize_(np.clip(o, -c, c, out=o))
        self.g_norm.normalize_(np.clip(g, -c, c, out=g))
        x = np.concatenate([o[:n], g], axis=-1)
        x2 = np.concatenate([o[n:], g], axis=-1)
        d = batch.get("discount")
        return PreparedBatch(torch.from_numpy(x), torch.from_numpy(x2),
                             torch.from_numpy(np.ascontiguousarray(batch["action"], dtype=np.float32)),
                             torch.from_numpy(np.ascontiguousarray(batch["reward"], dtype=np.float32)),
                             None if d is None else torch.from_numpy(np.ascontiguousarray(d, dtype=np.float32)))

    def update(self, batch: dict[str, np.ndarray] | PreparedBatch) -> dict[str, float]:
        """One gradient step of critic and actor on a transition batch.

        ``batch`` holds ``observation, next_observation, desired_goal, action, reward`` arrays,
        or is their :meth:`prepare` output. Returns ``critic_loss``, ``actor_loss`` and
        ``q_mean``. (:meth:`update_batches` runs several steps.)
        """
        return {k: v[0] for k, v in self.update_batches(1, lambda: batch).items()}

    def update_batches(
        self, n: int, next_batch: Callable[[], dict[str, np.ndarray] | PreparedBatch]
    ) -> dict[str, list[float]]:
        """``n`` gradient steps, each on the next batch of ``next_batch()`` (called ``n`` times,
        in order, and never inside a step's math, so it may sample with the trainer's rng).

        With ``parallel_update``, the actor's half of each step runs in the helper and batch
        ``i + 1`` is fetched while it finishes step ``i`` (:mod:`herrank.agent.fast.parallel`). Returns each step's ``critic_loss``, ``actor_loss`` and
        ``q_mean``.
        """
        out: dict[str, list[float]] = {"critic_loss": [], "actor_loss": [], "q_mean": []}
        if n <= 0:
            return out

        def fetch() -> PreparedBatch:
            b = next_batch()
            return b if isinstance(b, PreparedBatch) else self.prepare(b)

        with matmul_precision(self.cfg.matmul_precision), flush_denormal(self.cfg.flush_denormal):
            batch = fetch()
            if self.cfg.update_kernel == "reference":
                for i in range(n):
                    for key, value in zip(out, self.reference_update(batch), strict=True):
                        out[key].append(value)
                    if i + 1 < n:
                        batch = fetch()
                return out
            self.fused.run(n, batch, fetch, out)
        return out

    def reference_update(self, b: PreparedBatch) -> tuple[float, float, float]:
        """One DDPG step by plain autograd (``--update-kernel reference``, CleanRL-style).

        The definition the fused kernels reproduce: both losses from the same parameters, then
        both Adam steps, as baselines does. Returns ``critic_loss``, ``actor_loss``, ``q_mean``.
        """
        with torch.no_grad():  # the TD target from the target networks, clipped like baselines'
            q2 = self.critic_target(b.x2, self.actor_target(b.x2))
            disc = self.gamma if b.d is None else b.d.unsqueeze(-1)
            y = (b.r.unsqueeze(-1) + disc * q2).clamp(-self.clip_return, 0.0)
        q = self.critic(b.x, b.u)
        critic_loss = (y - q).pow(2).mean()
        pi = self.actor(b.x)
        actor_loss = -self.critic(b.x, pi).mean() + self.cfg.action_l2 * (pi / self.max_u).pow(2).mean()
        self.critic_opt.zero_grad(set_to_none=True)
        self.actor_opt.zero_grad(set_to_none=True)
        critic_loss.backward(inputs=self._critic_params)
        actor_loss.backward(inputs=self._actor_params)  # the critic's gradient is left as it was
        self.critic_opt.step()
        self.actor_opt.step()
        return critic_loss.item(), actor_loss.item(), q.mean().item()

    def close(self) -> None:
        """Stop the helper process of ``parallel_update``."""
        self.fused.close()

    @property
    def helper_wait_s(self) -> float:
        """Seconds this process has waited for the ``parallel_update`` helper so far."""
        return self.fused.wait_s

    @torch.no_grad()
    def update_target(self) -> None:
        """``target <- polyak * target + (1 - polyak) * main`` for actor and critic."""
        with flush_denormal(self.cfg.flush_denormal):
            torch._foreach_mul_(self._target, self.cfg.polyak)
            torch._foreach_add_(self._target, self._main, alpha=1.0 - self.cfg.polyak)

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume learning."""
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "o_norm": self.o_norm.state_dict(),
            "g_norm": self.g_norm.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (copied: another live agent's state stays its own;
        ``Optimizer.load_state_dict`` alone would keep the very tensors of its Adam moments)."""
        self.close()  # a new helper (sharing the loaded weights) starts at the next update
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.actor_target.load_state_dict(state["actor_target"])
        self.critic_target.load_state_dict(state["critic_target"])
        self.actor_opt.load_state_dict(copy.deepcopy(state["actor_opt"]))
        self.critic_opt.load_state_dict(copy.deepcopy(state["critic_opt"]))
        self.o_norm.load_state_dict(state["o_norm"])
        self.g_norm.load_state_dict(state["g_norm"])

    def policy_state(self) -> dict[str, Any]:
        """The part a deterministic policy needs: actor weights and normalisers."""
        return {"actor": self.actor.state_dict(), "o_norm": self.o_norm.state_dict(),
                "g_norm": self.g_norm.state_dict()}
