"""Process-wide settings that several parts need, set in one place each: torch's thread count
and MuJoCo's headless OpenGL backend."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

import torch


def set_torch_threads(n: int) -> None:
    """Use ``n`` intra-op threads for torch in this process (the one place herrank sets it)."""
    torch.set_num_threads(int(n))


@contextlib.contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run the block with ``n`` torch threads, then restore the previous count."""
    old = torch.get_num_threads()
    set_torch_threads(n)
    try:
        yield
    finally:
        set_torch_threads(old)


def headless_gl() -> None:
    """Let MuJoCo render without a display: ``MUJOCO_GL=egl`` unless the user chose a backend.

    MuJoCo picks its backend when it is first imported, so every path that renders calls this
    before importing mujoco (or anything that does)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
