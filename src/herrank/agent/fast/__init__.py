"""The fast DDPG update behind one interface, :class:`FusedUpdate`.

What is in here, and why each part exists:

- ``grads.py``: the update's forward and backward passes written out with autograd's own
  kernels and compiled by TorchScript (the per-op Python and autograd bookkeeping cost more
  than the arithmetic at these sizes); bit for bit autograd's numbers;
- ``adam.py``: ``Optimizer.step``'s fused Adam kernel called directly (the same state);
- ``parallel.py``: the actor's half of each update in a helper process (``--parallel-update``);
- ``precision.py``: the float32 modes of the updates (``--flush-denormal``, bf16 matmuls).

:meth:`herrank.agent.ddpg.DDPG.reference_update` is the readable definition of the same step;
``tests/test_agent.py`` checks that both train the same numbers.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable

import torch

from herrank.agent.batch import PreparedBatch
from herrank.agent.fast.adam import adam_step
from herrank.agent.fast.grads import (
    actor_grad_from_pi,
    actor_grad_to_pi,
    critic_grads,
    mlp_layers,
    set_grads,
    unoptimized,
)
from herrank.agent.fast.parallel import ActorProcess
from herrank.agent.networks import Actor, Critic
from herrank.config import TrainConfig

__all__ = ["FusedUpdate"]


class FusedUpdate:
    """DDPG's gradient step on the given networks and optimisers, fast.

    Both losses come from the same parameters, then both Adam steps, as baselines does. With
    ``cfg.parallel_update`` the actor's gradient and Adam step run in a helper process (started
    at the first update, after any ``load_state_dict``) while the critic's run here.
    """

    def __init__(self, actor: Actor, critic: Critic, actor_target: Actor, critic_target: Critic,
                 actor_opt: torch.optim.Adam, critic_opt: torch.optim.Adam, gamma: float,
                 clip_return: float, cfg: TrainConfig) -> None:
        self.actor, self.critic = actor, critic
        self.actor_opt, self.critic_opt = actor_opt, critic_opt
        self.gamma, self.clip_return, self.cfg = gamma, clip_return, cfg
        self.max_u = actor.max_u
        self.actor_params: list[torch.Tensor] = list(actor.parameters())
        self.critic_params: list[torch.Tensor] = list(critic.parameters())
        # The networks' layers for the written-out passes (the parameter objects stay the same
        # through optimiser steps, load_state_dict and share_memory_).
        self.layers = {name: mlp_layers(net.net) for name, net in
                       (("actor", actor), ("critic", critic), ("actor_target", actor_target),
                        ("critic_target", critic_target))}
        self.helper: ActorProcess | None = None
        #: Seconds spent waiting for the helper so far.
        self.wait_s = 0.0
        self.n_in = int(self.layers["actor"][0][0].shape[1])  # the first weight is (out, in)

    def run(self, n: int, batch: PreparedBatch, fetch: Callable[[], PreparedBatch],
            out: dict[str, list[float]]) -> None:
        """``n`` steps, the first on ``batch`` and each next on ``fetch()`` (fetched while the
        helper finishes the step, with ``parallel_update``); appends to ``out``."""
        with unoptimized():
            self._run(n, batch, fetch, out)

    def _run(self, n: int, batch: PreparedBatch, fetch: Callable[[], PreparedBatch],
             out: dict[str, list[float]]) -> None:
        if not self.cfg.parallel_update:
            for i in range(n):
                critic_loss, q = self.critic_grad(batch)
                actor_loss = self.actor_grad(batch.x)
                adam_step(self.critic_opt)
                adam_step(self.actor_opt)
                out["critic_loss"].append(critic_loss.item())
                out["actor_loss"].append(actor_loss.item())
                out["q_mean"].append(q.mean().item())
                if i + 1 < n:
                    batch = fetch()
            return
        helper = self._start_helper(max(batch.x.shape[0], self.cfg.batch_size))
        try:
            helper.start(batch.x)
            for i in range(n):
                critic_loss, q = self.critic_grad(batch)
                tic = time.perf_counter()
                helper.wait_read()  # the helper is done with the critic's (pre-step) weights
                self.wait_s += time.perf_counter() - tic
                adam_step(self.critic_opt)
                out["critic_loss"].append(critic_loss.item())
                out["q_mean"].append(q.mean().item())
                if i + 1 < n:
                    # Post the next update at once: the helper starts its actor half when it has
                    # finished this one, while this process goes on with the next critic half.
                    batch = fetch()
                    if batch.x.shape[0] > helper.rows:  # a bigger batch than the helper's buffer
                        out["actor_loss"].extend(self._drain(helper))
                        helper = self._start_helper(batch.x.shape[0])
                    # the slot's previous update (done by now: the helper has read this one)
                    out["actor_loss"].extend(self._drain(helper, keep=1))
                    helper.start(batch.x)
            out["actor_loss"].extend(self._drain(helper))
        except BaseException:
            # Let the helper finish the steps it has (it needs nothing more from here), so
            # the networks hold whole steps, then stop it; the next update starts a new one.
            with contextlib.suppress(Exception):
                self._drain(helper)
            self.close()
            raise

    def _drain(self, helper: ActorProcess, keep: int = 0) -> list[float]:
        """``helper.wait_all(keep)``, timed as waiting for the helper."""
        tic = time.perf_counter()
        losses = helper.wait_all(keep)
        self.wait_s += time.perf_counter() - tic
        return losses

    def critic_grad(self, batch: PreparedBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """Critic loss ``mean((clip(r + gamma Q'(o2, pi'(o2))) - Q(o, u))^2)`` and its gradient
        (in the critic's ``.grad``); returns the loss and ``Q(o, u)``."""
        with torch.no_grad():
            layers = self.layers
            loss, q, grads = critic_grads(layers["actor_target"], layers["critic_target"], layers["critic"],
                                          batch.x, batch.x2, batch.u, batch.r, self.gamma,
                                          self.clip_return, self.max_u, batch.d)
        set_grads(self.critic_params, grads)
        return loss, q

    def actor_grad(self, x: torch.Tensor) -> torch.Tensor:
        """Actor loss ``-mean(Q(o, pi(o))) + action_l2 mean((pi/max_u)^2)`` and its gradient
        (in the actor's ``.grad``); returns the loss."""
        with torch.no_grad():
            actor = self.layers["actor"]
            loss, acts, dt = actor_grad_to_pi(actor, self.layers["critic"], x, self.cfg.action_l2,
                                              self.max_u)
            set_grads(self.actor_params, actor_grad_from_pi(actor[0], acts, dt))
        return loss

    def _start_helper(self, rows: int) -> ActorProcess:
        """The ``parallel_update`` helper process, started on first use (or for bigger batches)."""
        if self.helper is not None and self.helper.rows < rows:
            self.close()
        if self.helper is None:
            self.helper = ActorProcess(self.actor, self.critic, self.actor_opt, self.cfg.action_l2,
                                       self.cfg.matmul_precision, self.cfg.flush_denormal, rows,
                                       self.n_in)
        return self.helper

    def close(self) -> None:
        """Stop the helper process (a later update starts a new one)."""
        if self.helper is not None:
            self.helper.close()
            self.helper = None
