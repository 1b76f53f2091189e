"""Atomic file writes: a file is written beside its target, synced and renamed, so a crash
never leaves half a file, and a stop signal that arrives during a write waits for it."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold SIGINT and SIGTERM while the block runs, then deliver them to the handlers that were
    in place (Ctrl-C's ``KeyboardInterrupt`` comes after the block, not in the middle of a write).

    Outside the main thread, or for a signal that is ignored or whose handler was set outside
    Python, nothing is held; blocks nest (an inner block hands what it held to the outer one)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        held.append(signum)

    old = {s: h for s in STOP_SIGNALS if (h := signal.getsignal(s)) is not None and h is not signal.SIG_IGN}
    for s in old:
        signal.signal(s, hold)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        for signum in dict.fromkeys(held):  # each held signal once, in arrival order
            signal.raise_signal(signum)


def atomic_torch_save(obj: Any, path: Path) -> None:
    """``torch.save`` to a temporary file, fsync, then rename over ``path``."""
    import torch

    tmp = path.with_name(path.name + ".tmp")
    with deferred_signals(), open(tmp, "wb") as fh:
        torch.save(obj, fh)
        fh.flush()
        os.fsync(fh.fileno())
        tmp.replace(path)


def atomic_savez(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez`` to a temporary file, then rename over ``path`` (creating its folder)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with deferred_signals(), open(tmp, "wb") as fh:
        np.savez(fh, **arrays)  # type: ignore[arg-type]
        fh.flush()
        os.fsync(fh.fileno())
        tmp.replace(path)
