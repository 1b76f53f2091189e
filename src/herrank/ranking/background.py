"""Rank episodes in a forked process, so a costly ranker (the ER-CNN's render and inference)
runs beside the learner instead of on its critical path."""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import time
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from herrank.core.episode import Episodes
from herrank.core.pipe import receive, serve
from herrank.core.runtime import set_torch_threads
from herrank.ranking.base import Ranker

#: Whether :class:`BackgroundRanker` runs its process at :func:`idle_priority` by default.
IDLE_BY_DEFAULT = True


def idle_priority() -> str:
    """Make this process (and the threads it starts later, software OpenGL's included) run only
    when a core would otherwise idle: Linux ``SCHED_IDLE``, else the lowest nice level. The
    learner's processes hand work to each other by spinning briefly (:mod:`herrank.spin`), and a
    ranker at their priority that takes a core from one of them costs the learner more than the
    ranker's own CPU time. Returns what it set (``"idle"``, ``"nice"`` or ``"none"``)."""
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
        return "idle"
    except (AttributeError, OSError):
        try:
            os.nice(19)
            return "nice"
        except OSError:
            return "none"


def _serve(conn: Connection, ranker: Ranker, threads: int, parent: int, idle: bool) -> None:
    """The forked process: ranks each batch it receives, in order, until told to stop."""
    set_torch_threads(threads)
    if idle:
        idle_priority()

    def rank(episodes: Episodes) -> tuple[np.ndarray, float]:
        tic = time.process_time()  # every thread of this process (software OpenGL's included)
        groups = np.asarray(ranker.rank(episodes), dtype=np.int64)
        return groups, time.process_time() - tic

    try:
        serve(conn, parent, "rank", rank)
    finally:
        close = getattr(ranker, "close", None)
        if callable(close):
            close()
        conn.close()


class BackgroundRanker:
    """Runs ``ranker.rank`` in a forked process.

    :meth:`submit` sends a batch of episodes and returns at once; :meth:`take` returns the groups
    of every submitted batch, in submission order, waiting for those not done yet. The process
    is forked when this object is built and holds the ranker as it is then (a CNN ranker's
    model; its renderer and OpenGL context are created in the child, on first use).

    :attr:`cpu_s` adds up the CPU seconds the process spent ranking the batches taken so far
    (all its threads). It does not bound what the ranker costs the learner: preempting the
    learner's spinning hand-offs can cost more than the CPU time taken (:func:`idle_priority`).

    Args:
        ranker: any :class:`~herrank.ranking.base.Ranker` (forked with the process, never
            pickled); later changes to it in the parent are not seen by the child.
        threads: torch threads of the child.
        idle: run the child at :func:`idle_priority` (the groups and their one-cycle lag are
            the same either way; only who yields a core changes).
    """

    def __init__(self, ranker: Ranker, threads: int = 1, idle: bool = IDLE_BY_DEFAULT) -> None:
        self.name = ranker.name
        self.ranker = ranker
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc: Any = ctx.Process(target=_serve, args=(child, ranker, threads, os.getpid(), idle),
                                      daemon=True, name="herrank-ranker")
        self._proc.start()
        child.close()
        self._pending = 0
        self.cpu_s = 0.0

    @property
    def pending(self) -> int:
        """Batches submitted and not yet taken."""
        return self._pending

    def submit(self, episodes: Episodes) -> None:
        """Send ``episodes`` to be ranked (returns at once)."""
        try:
            self._conn.send(("rank", episodes))
        except OSError:  # BrokenPipeError: the child is gone
            raise RuntimeError(f"the ranker process died (exit code {self._proc.exitcode})") from None
        self._pending += 1

    def take(self) -> list[np.ndarray]:
        """The ``int64`` groups of every pending batch, in submission order (waits for them)."""
        out = []
        while self._pending:
            try:
                groups, cpu_s = receive(self._conn, self._proc, "the ranker process")
            finally:
                self._pending -= 1
            out.append(groups)
            self.cpu_s += cpu_s
        return out

    def rank(self, episodes: Episodes) -> np.ndarray:
        """Rank ``episodes`` now (submit and wait): the :class:`Ranker` protocol."""
        if self._pending:
            raise RuntimeError("take() the pending batches before ranking synchronously")
        self.submit(episodes)
        return self.take()[0]

    def close(self) -> None:
        """Stop the process (pending batches are dropped)."""
        if self._proc.is_alive():
            with contextlib.suppress(BrokenPipeError, OSError):
                self._conn.send(("close", None))
            self._proc.join(timeout=10)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join()
        self._conn.close()
        self._pending = 0
