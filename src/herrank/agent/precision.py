"""oneDNN's float32 matmul precision, set for a block of code (``--matmul-precision``)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch


def bf16_supported() -> bool:
    """Whether oneDNN can run bfloat16 matmuls on this CPU (AVX512-BF16 or AMX)."""
    return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())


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
