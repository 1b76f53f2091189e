"""Process-wide settings that several parts need, set in one place each: torch's thread count,
MuJoCo's headless OpenGL backend and the C allocator's reuse of freed memory."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

# torch is imported where it is used: ``import herrank`` (and ``herrank --help``) stays light,
# and ``herrank train`` can start its plot process before the second it takes.


def set_torch_threads(n: int) -> None:
    """Use ``n`` intra-op threads for torch in this process (the one place herrank sets it)."""
    import torch

    torch.set_num_threads(int(n))


@contextlib.contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run the block with ``n`` torch threads, then restore the previous count."""
    import torch

    old = torch.get_num_threads()
    set_torch_threads(n)
    try:
        yield
    finally:
        set_torch_threads(old)


#: ``mallopt`` parameters (glibc's ``malloc.h``) and the values :func:`keep_freed_memory` sets.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_MMAP_THRESHOLD = 32 << 20  # glibc's largest dynamic threshold (DEFAULT_MMAP_THRESHOLD_MAX)
_TRIM_THRESHOLD = 1 << 30


def keep_freed_memory() -> bool:
    """Let glibc's ``malloc`` reuse freed memory instead of handing it back to the kernel.

    A DDPG update allocates and frees its activations and gradients (256 KB each at batch 256)
    on every step. glibc serves allocations that size with ``mmap`` until its dynamic threshold
    has adapted, and trims its heap's top whenever enough is free, so the next step's tensors
    land on fresh pages: tens of page faults per update, each a kernel zeroing a page, most of
    them inside the GEMMs' first write of their output (``benchmarks/page_faults.py``). Serving
    everything below 32 MB from the heap and never trimming it (``mallopt`` of
    ``M_MMAP_THRESHOLD`` and ``M_TRIM_THRESHOLD``) keeps those pages mapped: the resident size
    stays at its peak, and no number changes. Processes forked afterwards (the update helper,
    rollout workers) inherit the setting. Returns whether it was set (glibc only)."""
    import ctypes
    import platform

    if sys.platform != "linux" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # pragma: no cover - a libc without mallopt
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD) and mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD))


def headless_gl() -> None:
    """Let MuJoCo render without a display: ``MUJOCO_GL=egl`` unless the user chose a backend.

    MuJoCo picks its backend when it is first imported, so every path that renders calls this
    before importing mujoco (or anything that does)."""
    os.environ.setdefault("MUJOCO_GL", "egl")


def skip_dynamo_wrappers() -> int:
    """Let ``torch.optim.Optimizer``'s dynamo-disabled methods run without importing
    ``torch._dynamo`` (a few seconds of a process's start-up, for a compiler herrank never uses).

    torch wraps ``Optimizer.add_param_group``, ``zero_grad``, ``state_dict`` and
    ``load_state_dict`` in ``torch._compile._disable_dynamo``, whose wrapper imports
    ``torch._dynamo`` on its first call and caches ``torch._dynamo.disable(fn)`` as
    ``fn.__dynamo_disable``. Caching ``fn`` itself there instead runs the same function.
    Only for processes that will not ``torch.compile`` (``herrank train`` calls it); does nothing
    once ``torch._dynamo`` is imported. Returns how many methods it set."""
    if "torch._dynamo" in sys.modules:
        return 0
    import torch
    import torch._compile

    code = torch._compile._disable_dynamo(lambda: None).__code__
    n = 0
    for cls in (torch.optim.Optimizer, torch.optim.Adam):
        for value in vars(cls).values():
            fn = getattr(value, "__wrapped__", None)
            if getattr(value, "__code__", None) is code and fn is not None and getattr(fn, "__dynamo_disable", None) is None:
                fn.__dynamo_disable = fn
                n += 1
    return n
