"""The actor's half of each DDPG update in a second process (``--parallel-update``).

Baselines computes the critic's and the actor's gradients from the same parameters, then steps
both optimisers. The two halves are independent, so they can run at once on two cores. Python
threads cannot do that for small networks (every op takes the GIL), so the actor's half runs in
a helper process that shares memory with the learner:

* the actor's and critic's parameters and the actor's Adam state live in shared memory, so the
  learner's ``state_dict``, ``act`` and target updates see every step the helper made;
* for update ``i`` the learner writes the normalised inputs ``x`` to slot ``i % 2`` of a shared
  buffer and posts ``go``. The helper computes ``-Q(x, pi(x)) + l2`` and its gradient with
  respect to ``pi`` (:mod:`herrank.agent.grads`), posts ``read`` (it no longer needs the critic's weights), back-propagates
  through the actor, steps the actor's Adam, writes the loss to the slot and posts ``done``;
* meanwhile the learner computes the critic's gradient, waits for ``read``, steps the critic's
  Adam, and fetches the next batch. It does not wait for ``done``: nothing it computes reads
  the actor (the critic's target uses the target networks), so it posts update ``i + 1`` at
  once, and the helper starts on it when it has finished update ``i``. The two slots keep
  update ``i``'s inputs intact while update ``i + 1``'s are written. The learner waits for every
  ``done`` at the end of a run of updates (:meth:`ActorProcess.drain`), before anything reads
  the actor again.

Update ``i + 1``'s actor half starts from the actor after step ``i`` (the helper's own previous
step) and the critic after step ``i`` (posted after the learner's step), so the math, and every
number, is the one-process update's: the same ops on the same tensors in the same order.
"""

from __future__ import annotations

import contextlib
import os
from typing import Any

import torch
import torch.multiprocessing as mp

from herrank.agent.adam import adam_step
from herrank.agent.grads import actor_grad_from_pi, actor_grad_to_pi, mlp_layers, set_grads
from herrank.agent.networks import Actor, Critic
from herrank.agent.precision import matmul_precision
from herrank.spin import spin

#: Seconds the helper waits for work before it checks that the learner is still alive.
POLL_S = 1.0
#: Input slots: update ``i`` uses slot ``i % SLOTS``.
SLOTS = 2


def share_adam_state(opt: torch.optim.Adam) -> list[dict[str, torch.Tensor]]:
    """Create ``opt``'s per-parameter state now (as its first step would) in shared memory."""
    states = []
    for group in opt.param_groups:
        for p in group["params"]:
            st = opt.state[p]
            if not st:
                st["step"] = torch.zeros((), dtype=torch.float32)
                st["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                st["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
            for t in st.values():
                t.share_memory_()
            states.append(st)
    return states


def _helper_main(actor: Actor, critic: Critic, opt: torch.optim.Adam, action_l2: float,
                 precision: str, x_buf: torch.Tensor, meta: torch.Tensor, go: Any, read: Any,
                 done: Any, parent: int) -> None:
    """The helper's loop (runs in the forked process)."""
    torch.set_num_threads(1)
    with matmul_precision(precision):
        _serve(actor, critic, opt, action_l2, x_buf, meta, go, read, done, parent)


def _serve(actor: Actor, critic: Critic, opt: torch.optim.Adam, action_l2: float,
           x_buf: torch.Tensor, meta: torch.Tensor, go: Any, read: Any, done: Any,
           parent: int) -> None:
    """Run the actor's half of updates until told to stop (rows ``< 0``) or the learner dies.

    ``opt`` is the forked copy of the learner's actor optimiser: its state tensors are the
    learner's, in shared memory."""
    params = list(actor.parameters())
    k = 0
    while True:
        if not spin(lambda: go.acquire(False)) and not go.acquire(timeout=POLL_S):
            if os.getppid() != parent:  # the learner died without closing us
                return
            continue
        slot = k % SLOTS
        k += 1
        n = int(meta[slot, 0])
        if n < 0:
            return
        x = x_buf[slot, :n]
        with torch.no_grad():
            # The backward pass in two parts: through the critic to the actions, after which
            # the learner may step the critic, then through the actor (the same ops as
            # DDPG._actor_grad, which runs them back to back).
            layers = mlp_layers(actor.net)
            loss, acts, dt = actor_grad_to_pi(layers, mlp_layers(critic.net), x, action_l2, actor.max_u)
            read.release()
            set_grads(params, actor_grad_from_pi(layers[0], acts, dt))
        adam_step(opt)
        meta[slot, 1] = loss
        done.release()


class ActorProcess:
    """Runs the actor's half of each update (gradient and Adam step) in a helper process."""

    def __init__(self, actor: Actor, critic: Critic, opt: torch.optim.Adam, action_l2: float,
                 precision: str, rows: int, n_in: int) -> None:
        # fork: the helper gets the shared tensors without pickling, and no script has to guard
        # its main module (spawn re-imports it). It uses one torch thread, so no OpenMP pool
        # of the parent is ever touched in the child.
        ctx = mp.get_context("fork")
        actor.share_memory()
        critic.share_memory()
        share_adam_state(opt)
        self.rows = rows
        self.x_buf = torch.zeros(SLOTS, rows, n_in).share_memory_()
        # per slot: [rows of the update (-1: stop), its actor loss]
        self.meta = torch.zeros(SLOTS, 2).share_memory_()
        self.go, self.read, self.done = ctx.Semaphore(0), ctx.Semaphore(0), ctx.Semaphore(0)
        self._posted = 0  # updates handed to the helper
        self._finished = 0  # of them, those whose ``done`` this process has taken
        self._losses: list[float] = []
        self.proc = ctx.Process(
            target=_helper_main, daemon=True, name="herrank-actor",
            args=(actor, critic, opt, action_l2, precision, self.x_buf, self.meta,
                  self.go, self.read, self.done, os.getpid()))
        self.proc.start()

    def start(self, x: torch.Tensor) -> None:
        """Hand the helper the next update's inputs. The update before the previous one must be
        finished (its slot is reused): :meth:`wait_read` of the previous update ensures that."""
        slot = self._posted % SLOTS
        if self._posted - self._finished >= SLOTS:
            self._take_done()
        n = x.shape[0]
        self.x_buf[slot, :n].copy_(x)
        self.meta[slot, 0] = n
        self._posted += 1
        self.go.release()

    def wait_read(self) -> None:
        """Block until the helper no longer reads the critic's weights of the latest update.
        By then every earlier update is done; their losses are collected."""
        self._wait(self.read)
        while self._finished < self._posted - 1:
            self._take_done()

    def drain(self) -> list[float]:
        """Block until every posted update is done; their actor losses, oldest first, since the
        last drain."""
        while self._finished < self._posted:
            self._take_done()
        out, self._losses = self._losses, []
        return out

    def _take_done(self) -> None:
        self._wait(self.done)
        self._losses.append(float(self.meta[self._finished % SLOTS, 1]))
        self._finished += 1

    def _wait(self, sem: Any) -> None:
        if spin(lambda: sem.acquire(False)):
            return
        while not sem.acquire(timeout=POLL_S):
            if not self.proc.is_alive():
                raise RuntimeError(f"the actor helper process died (exit code {self.proc.exitcode})")

    def close(self) -> None:
        """Stop the helper process (after the updates it was given)."""
        if self.proc.is_alive():
            with contextlib.suppress(RuntimeError):  # it died meanwhile
                self.drain()
            self.meta[self._posted % SLOTS, 0] = -1
            self.go.release()
            self.proc.join(timeout=10)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join()
