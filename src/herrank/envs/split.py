"""A vector env whose first env steps in-process while the others step in worker processes.

``gymnasium``'s ``AsyncVectorEnv`` moves every env to a worker and pays for its generality
(shared-memory observation spaces, per-step info merging in Python, polling): on FetchPush its
steps for two envs measured slower than ``SyncVectorEnv``'s, one env after the other
(``benchmarks/env_step.py``). :class:`SplitVectorEnv` is a ``SyncVectorEnv`` in which envs ``1..n-1``
are proxies for envs in forked workers: a step first sends their actions, then steps env 0 here
while they step there, then collects their results over a pipe. Seeds, observations, infos and
order are exactly ``SyncVectorEnv``'s, so a run gives the same numbers in either mode. Both sides
spin briefly before blocking on the pipe (:mod:`herrank.spin`).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import traceback
from collections.abc import Callable, Sequence
from multiprocessing.connection import Connection
from typing import Any

import gymnasium as gym
import numpy as np

from herrank.spin import spin


def _worker(conn: Connection, env_fn: Callable[[], gym.Env]) -> None:
    """Build one env and serve ``step``/``reset``/``close`` over ``conn``."""
    try:
        env = env_fn()
        conn.send(("ok", (env.observation_space, env.action_space, dict(env.metadata), env.render_mode)))
    except Exception:  # noqa: BLE001 - reported to the parent, which raises
        conn.send(("error", traceback.format_exc()))
        return
    while True:
        spin(conn.poll)  # the next step usually comes within a millisecond
        try:
            cmd, data = conn.recv()
        except EOFError:  # the parent is gone
            break
        try:
            if cmd == "step":
                conn.send(("ok", env.step(data)))
            elif cmd == "reset":
                conn.send(("ok", env.reset(**data)))
            else:
                break
        except Exception:  # noqa: BLE001 - reported to the parent, which raises
            conn.send(("error", traceback.format_exc()))
    env.close()
    conn.close()


class _RemoteEnv:
    """The parent's handle on a worker's env: what ``SyncVectorEnv`` reads and calls."""

    def __init__(self, env_fn: Callable[[], gym.Env]) -> None:
        ctx = mp.get_context("fork")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child, env_fn), daemon=True, name="herrank-env")
        self.proc.start()
        child.close()
        self.observation_space, self.action_space, self.metadata, self.render_mode = self._recv()
        self._pending = False

    def _recv(self) -> Any:
        spin(self.conn.poll)
        try:
            status, payload = self.conn.recv()
        except EOFError:
            raise RuntimeError(f"an env worker died (exit code {self.proc.exitcode})") from None
        if status != "ok":
            raise RuntimeError(f"an env worker failed:\n{payload}")
        return payload

    def send_step(self, action: np.ndarray) -> None:
        """Start a step in the worker; :meth:`step` collects it."""
        self.conn.send(("step", action))
        self._pending = True

    def step(self, action: np.ndarray) -> Any:
        """The result of the step :meth:`send_step` started (or a step now, if none was)."""
        if not self._pending:
            self.conn.send(("step", action))
        self._pending = False
        return self._recv()

    def reset(self, **kwargs: Any) -> Any:
        """Reset the worker's env."""
        self.conn.send(("reset", kwargs))
        return self._recv()

    def close(self) -> None:
        """Stop the worker."""
        if self.proc.is_alive():
            with contextlib.suppress(BrokenPipeError, OSError):
                self.conn.send(("close", None))
            self.proc.join(timeout=10)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join()
        self.conn.close()


class SplitVectorEnv(gym.vector.SyncVectorEnv):
    """``SyncVectorEnv`` with envs ``1..n-1`` stepping in worker processes, concurrently."""

    def __init__(self, env_fns: Sequence[Callable[[], gym.Env]], **kwargs: Any) -> None:
        fns: list[Callable[[], Any]] = [env_fns[0], *[(lambda f=f: _RemoteEnv(f)) for f in env_fns[1:]]]
        super().__init__(fns, **kwargs)  # type: ignore[arg-type]
        self._remote: list[_RemoteEnv] = [e for e in self.envs if isinstance(e, _RemoteEnv)]  # type: ignore[misc]

    def step(self, actions: Any) -> Any:
        """Send the workers their actions, then step env 0 and collect (``SyncVectorEnv.step``)."""
        for i, env in enumerate(self.envs):
            if isinstance(env, _RemoteEnv):
                env.send_step(actions[i])
        return super().step(actions)
