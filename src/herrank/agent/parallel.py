"""The actor's gradient of a DDPG update in a second process (``--parallel-update``).

Baselines computes the critic's and the actor's gradients from the same parameters, then steps
both optimisers. The two gradients are independent, so they can run at once on two cores. Python
threads cannot do that for small networks (every op takes the GIL), so the actor's gradient runs
in a helper process that shares memory with the learner:

* the actor's and critic's parameters, and the buffers the helper writes the actor's gradient
  to, live in shared memory, so the learner's ``state_dict``, ``act`` and target updates see
  every step, and the learner's actor optimiser steps on the helper's gradient;
* each update, the learner writes the normalised inputs ``x`` to a shared buffer and posts
  ``go``; the helper computes ``-Q(x, pi(x)) + l2`` and its gradient with respect to ``pi``,
  posts ``read`` (it no longer needs the critic's weights), back-propagates through the actor,
  writes the actor's gradient and the loss and posts ``done``. Meanwhile the learner computes
  the critic's gradient, waits for ``read``, steps the critic's Adam, waits for ``done`` and
  steps the actor's. (Both Adam steps run in the learner: the helper's half is the longer one.)

The math, and so every number, is the one-process update's: the same ops on the same tensors.
"""

from __future__ import annotations

import os
from typing import Any

import torch
import torch.multiprocessing as mp

from herrank.agent.networks import Actor, Critic, policy_loss
from herrank.agent.precision import matmul_precision
from herrank.spin import spin

#: Seconds the helper waits for work before it checks that the learner is still alive.
POLL_S = 1.0


def _helper_main(actor: Actor, critic: Critic, grads: list[torch.Tensor], action_l2: float,
                 precision: str, x_buf: torch.Tensor, meta: torch.Tensor, go: Any, read: Any,
                 done: Any, parent: int) -> None:
    """The helper's loop (runs in the forked process)."""
    torch.set_num_threads(1)
    with matmul_precision(precision):
        _serve(actor, critic, grads, action_l2, x_buf, meta, go, read, done, parent)


def _serve(actor: Actor, critic: Critic, grads: list[torch.Tensor], action_l2: float,
           x_buf: torch.Tensor, meta: torch.Tensor, go: Any, read: Any, done: Any,
           parent: int) -> None:
    """Compute actor gradients until told to stop (``meta[0] < 0``) or the learner dies."""
    critic.requires_grad_(False)  # only d/d(input) flows through the critic here
    params = list(actor.parameters())
    while True:
        if not spin(lambda: go.acquire(False)) and not go.acquire(timeout=POLL_S):
            if os.getppid() != parent:  # the learner died without closing us
                return
            continue
        n = int(meta[0])
        if n < 0:
            return
        x = x_buf[:n]
        pi = actor(x)
        loss = policy_loss(critic, x, pi, action_l2, actor.max_u)
        # The backward pass in two parts: through the critic to the actions, after which the
        # learner may step the critic, then through the actor. The same ops on the same values
        # as one loss.backward(): the two terms' gradients meet at pi either way.
        (grad_pi,) = torch.autograd.grad(loss, pi)
        read.release()
        for buf, g in zip(grads, torch.autograd.grad(pi, params, grad_pi), strict=True):
            buf.copy_(g)
        meta[1] = loss.detach()
        done.release()


class ActorProcess:
    """Computes the actor's gradient of each update in a helper process."""

    def __init__(self, actor: Actor, critic: Critic, action_l2: float, precision: str, rows: int,
                 n_in: int) -> None:
        # fork: the helper gets the shared tensors without pickling, and no script has to guard
        # its main module (spawn re-imports it). It uses one torch thread, so no OpenMP pool
        # of the parent is ever touched in the child.
        ctx = mp.get_context("fork")
        actor.share_memory()
        critic.share_memory()
        self.params = list(actor.parameters())
        self.grads = [torch.zeros_like(p).share_memory_() for p in self.params]
        self.rows = rows
        self.x_buf = torch.zeros(rows, n_in).share_memory_()
        self.meta = torch.zeros(2).share_memory_()  # [rows of this update (-1: stop), actor loss]
        self.go, self.read, self.done = ctx.Semaphore(0), ctx.Semaphore(0), ctx.Semaphore(0)
        self.proc = ctx.Process(
            target=_helper_main, daemon=True, name="herrank-actor",
            args=(actor, critic, self.grads, action_l2, precision, self.x_buf, self.meta,
                  self.go, self.read, self.done, os.getpid()))
        self.proc.start()

    def start(self, x: torch.Tensor) -> None:
        """Hand the helper this update's inputs; it starts on the actor's gradient."""
        n = x.shape[0]
        self.x_buf[:n].copy_(x)
        self.meta[0] = n
        self.go.release()

    def wait_read(self) -> None:
        """Block until the helper no longer reads the critic's weights."""
        self._wait(self.read)

    def wait_done(self) -> torch.Tensor:
        """Block until the actor's gradient is in its parameters' ``.grad``; returns the loss."""
        self._wait(self.done)
        for p, g in zip(self.params, self.grads, strict=True):
            p.grad = g
        return self.meta[1].clone()

    def _wait(self, sem: Any) -> None:
        if spin(lambda: sem.acquire(False)):
            return
        while not sem.acquire(timeout=POLL_S):
            if not self.proc.is_alive():
                raise RuntimeError(f"the actor helper process died (exit code {self.proc.exitcode})")

    def close(self) -> None:
        """Stop the helper process."""
        if self.proc.is_alive():
            self.meta[0] = -1
            self.go.release()
            self.proc.join(timeout=10)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join()
