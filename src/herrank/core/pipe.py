"""The request-reply loop of herrank's forked helpers (episode workers, the background ranker)
over a :class:`multiprocessing.connection.Connection`: the child's serving loop and the parent's
wait for a reply, with the same liveness checks on both sides."""

from __future__ import annotations

import os
import traceback
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

#: Seconds between a waiting side's checks that the other side is still alive.
POLL_S = 1.0


def serve(conn: Connection, parent: int, command: str, handle: Callable[[Any], Any]) -> None:
    """Child side: answer each ``(command, data)`` request with ``("ok", handle(data))``, or
    ``("error", traceback)`` if it raises, until another command arrives, the pipe closes or
    the parent process ``parent`` is gone. No spinning: it waits in ``poll``."""
    while True:
        while not conn.poll(POLL_S):
            if os.getppid() != parent:  # the parent died without closing us
                return
        try:
            cmd, data = conn.recv()
        except EOFError:  # the parent is gone
            return
        if cmd != command:
            return
        try:
            conn.send(("ok", handle(data)))
        except Exception:  # noqa: BLE001 - reported to the parent, which raises
            conn.send(("error", traceback.format_exc()))


def receive(conn: Connection, proc: Any, what: str, ready: bool = False) -> Any:
    """Parent side: the payload of the next ``("ok", payload)`` reply from ``proc``.

    Raises :class:`RuntimeError` naming ``what`` (``"a rollout worker"``) if ``proc`` dies or
    replies with an error (whose traceback the message carries). ``ready``: the caller already
    knows a reply is waiting (it polled, or spun on ``conn.poll``)."""
    if not ready:
        while not conn.poll(POLL_S):
            if not proc.is_alive():
                raise RuntimeError(f"{what} died (exit code {proc.exitcode})")
    try:
        status, payload = conn.recv()
    except EOFError:
        raise RuntimeError(f"{what} died (exit code {proc.exitcode})") from None
    if status != "ok":
        raise RuntimeError(f"{what} failed:\n{payload}")
    return payload
