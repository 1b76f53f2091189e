"""The actor's half of each DDPG update, and the actor's Adam step, in a second process
(``--parallel-update``).

Baselines computes the critic's and the actor's gradients from the same parameters, then steps
both optimisers. The two gradients are independent, so they can run at once on two cores. Python
threads cannot do that for small networks (every op takes the GIL), so the actor's half runs in
a helper process that shares memory with the learner:

* the actor's and critic's parameters and the actor's Adam state live in shared memory, so the
  learner's ``state_dict``, ``act`` and target updates see every step the helper made;
* for update ``i`` the learner writes the normalised inputs ``x`` to one of two shared input
  slots and posts ``go``. The helper computes ``-Q(x, pi(x)) + l2`` and its gradient with respect
  to ``pi`` (:mod:`herrank.agent.fast.grads`), posts ``read`` (it no longer needs the critic's
  weights), back-propagates through the actor, steps the actor's Adam, writes the loss to the
  slot and posts ``done``;
* meanwhile the learner computes the critic's gradient from the same (pre-step) critic, waits
  for ``read``, steps the critic's Adam, fetches the next batch and posts update ``i + 1`` into
  the other slot at once: the critic's gradient never reads the actor, so the learner does not
  wait for update ``i``'s actor half, and the helper starts update ``i + 1`` as soon as it has
  finished ``i`` (it needs the stepped critic, which ``go`` implies). The two halves overlap
  across updates instead of meeting at every one; a slot is reused only after its update's
  ``done``.

The math, and so every number, is the one-process update's: the same ops on the same tensors in
the same order, with the same floating-point mode (``--matmul-precision``, ``--flush-denormal``).
"""

from __future__ import annotations

import contextlib
import os
from typing import Any

import torch
import torch.multiprocessing as mp

from herrank.agent.fast.adam import adam_step, init_adam_state
from herrank.agent.fast.grads import (
    actor_grad_from_pi,
    actor_grad_to_pi,
    mlp_layers,
    set_grads,
    unoptimized,
)
from herrank.agent.fast.precision import flush_denormal, matmul_precision
from herrank.agent.networks import Actor, Critic
from herrank.core.runtime import set_torch_threads
from herrank.spin import spin

#: Seconds the helper waits for work before it checks that the learner is still alive.
POLL_S = 1.0


def share_adam_state(opt: torch.optim.Adam) -> None:
    """Create ``opt``'s per-parameter state now (as its first step would) in shared memory."""
    init_adam_state(opt)
    for group in opt.param_groups:
        for p in group["params"]:
            for t in opt.state[p].values():
                t.share_memory_()


def _helper_main(actor: Actor, critic: Critic, opt: torch.optim.Adam, action_l2: float,
                 precision: str, flush: bool, x_buf: torch.Tensor, meta: torch.Tensor, go: Any,
                 read: Any, done: Any, parent: int) -> None:
    """The helper's loop (runs in the forked process)."""
    set_torch_threads(1)
    with matmul_precision(precision), flush_denormal(flush), unoptimized():
        _serve(actor, critic, opt, action_l2, x_buf, meta, go, read, done, parent)


def _serve(actor: Actor, critic: Critic, opt: torch.optim.Adam, action_l2: float,
           x_buf: torch.Tensor, meta: torch.Tensor, go: Any, read: Any, done: Any,
           parent: int) -> None:
    """Run the actor's half of updates until told to stop (rows ``< 0``) or the learner dies.

    ``opt`` is the forked copy of the learner's actor optimiser: its state tensors are the
    learner's, in shared memory."""
    params = list(actor.parameters())
    layers, critic_layers = mlp_layers(actor.net), mlp_layers(critic.net)
    step = 0
    while True:
        if not spin(lambda: go.acquire(False)) and not go.acquire(timeout=POLL_S):
            if os.getppid() != parent:  # the learner died without closing us
                return
            continue
        slot = step % 2
        step += 1
        n = int(meta[slot, 0])
        if n < 0:
            return
        x = x_buf[slot, :n]
        with torch.no_grad():
            # The backward pass in two parts: through the critic to the actions, after which
            # the learner may step the critic, then through the actor (the same ops as
            # DDPG._actor_grad, which runs them back to back).
            loss, acts, dt = actor_grad_to_pi(layers, critic_layers, x, action_l2, actor.max_u)
            read.release()
            set_grads(params, actor_grad_from_pi(layers[0], acts, dt))
        adam_step(opt)
        meta[slot, 1] = loss
        done.release()


class ActorProcess:
    """Runs the actor's half of each update (gradient and Adam step) in a helper process."""

    def __init__(self, actor: Actor, critic: Critic, opt: torch.optim.Adam, action_l2: float,
                 precision: str, flush: bool, rows: int, n_in: int) -> None:
        # fork: the helper gets the shared tensors without pickling, and no script has to guard
        # its main module (spawn re-imports it). It uses one torch thread, so no OpenMP pool
        # of the parent is ever touched in the child.
        ctx = mp.get_context("fork")
        actor.share_memory()
        critic.share_memory()
        share_adam_state(opt)
        self.rows = rows
        # Two input slots, used by updates in turn: [slot, rows, inputs].
        self.x_buf = torch.zeros(2, rows, n_in).share_memory_()
        # Per slot: [rows of the update (-1: stop), its actor loss].
        self.meta = torch.zeros(2, 2).share_memory_()
        #: Updates posted to the helper, and those whose ``done`` was collected.
        self.posted = 0
        self.finished = 0
        self.go, self.read, self.done = ctx.Semaphore(0), ctx.Semaphore(0), ctx.Semaphore(0)
        self.proc = ctx.Process(
            target=_helper_main, daemon=True, name="herrank-actor",
            args=(actor, critic, opt, action_l2, precision, flush, self.x_buf, self.meta,
                  self.go, self.read, self.done, os.getpid()))
        self.proc.start()

    def start(self, x: torch.Tensor) -> None:
        """Hand the helper the next update's inputs; it starts on that update's actor half
        once it has finished the ones before. Call it only after the critic's Adam step of the
        previous update (the helper reads the stepped critic), and with at most one update in
        flight (:meth:`wait_all` with ``keep=1``): the other slot is still that update's."""
        if self.in_flight >= 2:
            raise RuntimeError("both input slots are in use: wait_all(keep=1) first")
        slot = self.posted % 2
        n = x.shape[0]
        self.x_buf[slot, :n].copy_(x)
        self.meta[slot, 0] = n
        self.go.release()
        self.posted += 1

    @property
    def in_flight(self) -> int:
        """Updates posted whose ``done`` has not been collected."""
        return self.posted - self.finished

    def wait_read(self) -> None:
        """Block until the helper no longer reads the critic's weights for the oldest update
        whose ``read`` has not been waited for (updates are read in the order posted)."""
        self._wait(self.read)

    def wait_done(self) -> float:
        """Block until the oldest update in flight has its actor's Adam step done; returns that
        update's actor loss."""
        self._wait(self.done)
        loss = float(self.meta[self.finished % 2, 1])
        self.finished += 1
        return loss

    def wait_all(self, keep: int = 0) -> list[float]:
        """:meth:`wait_done` until at most ``keep`` updates are in flight; their actor losses,
        in order."""
        return [self.wait_done() for _ in range(self.in_flight - keep)]

    def _wait(self, sem: Any) -> None:
        if spin(lambda: sem.acquire(False)):
            return
        while not sem.acquire(timeout=POLL_S):
            if not self.proc.is_alive():
                raise RuntimeError(f"the actor helper process died (exit code {self.proc.exitcode})")

    def close(self) -> None:
        """Stop the helper process (between updates)."""
        if self.proc.is_alive():
            with contextlib.suppress(RuntimeError):  # it may have died meanwhile
                self.wait_all()  # then the helper reads the stop marker from the next slot
            self.meta[:, 0] = -1  # both slots: whichever it reads next says stop
            self.go.release()
            self.proc.join(timeout=10)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join()
