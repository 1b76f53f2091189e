"""Process-wide settings that several parts need, set in one place each: torch's thread count
and MuJoCo's headless OpenGL backend."""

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
