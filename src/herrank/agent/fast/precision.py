"""Float32 settings of the gradient updates, set for a block of code: oneDNN's matmul precision
(``--matmul-precision``) and flushing denormals to zero (``--flush-denormal``)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import numpy as np
import torch


def bf16_supported() -> bool:
    """Whether oneDNN *reports* bfloat16 support on this CPU (AVX512-BF16 or AMX).

    The report is not the behaviour: some CPUs report support while the float32 matmul knob
    changes nothing. Decide with :func:`bf16_effective`.
    """
    return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())


def bf16_effective() -> bool:
    """Whether ``--matmul-precision bf16`` changes float32 matmuls on this CPU, by trying it.

    Multiplies two fixed random 64x64 float32 matrices with the knob on and off. bfloat16-rounded
    inputs move the product by about 1e-3 relative; exact float32 moves it by nothing. A CPU on
    which oneDNN ignores the knob (whatever it reports) gives identical products.
    """
    g = torch.Generator().manual_seed(0)
    x = torch.randn(64, 64, generator=g)
    w = torch.randn(64, 64, generator=g)
    exact = x @ w
    with matmul_precision("bf16"):
        low = x @ w
    return bool((low - exact).abs().max() > 1e-5 * exact.abs().max())


@contextlib.contextmanager
def matmul_precision(precision: str) -> Iterator[None]:
    """Run the block with oneDNN's float32 matmul precision set to ``precision``, then restore it.

    ``ieee`` leaves torch's setting alone (exact float32). ``bf16`` lets oneDNN compute float32
    matmuls from bfloat16-rounded inputs with float32 accumulation (the CPU analogue of TF32):
    tensors stay float32, only the GEMMs' inner products lose precision (about 3e-3 relative).
    """
    if precision == "ieee":
        yield
        return
    knob = torch.backends.mkldnn.matmul  # type: ignore[attr-defined]  # not in the stubs
    old = knob.fp32_precision
    knob.fp32_precision = precision
    try:
        yield
    finally:
        knob.fp32_precision = old


def flushing_denormals() -> bool:
    """Whether this thread flushes denormal floats to zero (the x86 FTZ/DAZ flags) right now."""
    tiny = np.finfo(np.float32).tiny
    return bool(np.float32(tiny) * np.float32(0.25) == 0)


@contextlib.contextmanager
def flush_denormal(enabled: bool) -> Iterator[None]:
    """Run the block with denormal floats flushed to zero in this thread (if ``enabled``), then
    restore the thread's previous mode.

    TensorFlow runs its kernels so (``ScopedFlushDenormal`` in its compute threads), and with it
    baselines' updates. Values below ``float32``'s smallest normal (1.2e-38) become zero; Adam's
    moments of gradients that stay near zero decay into that range, and arithmetic on denormals
    is many times slower on x86. The flags are per thread: torch's extra worker threads (with
    ``--torch-threads`` above 1) keep their own.
    """
    if not enabled:
        yield
        return
    was = flushing_denormals()
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(was)
