"""The learner's input: a transition batch as float32 tensors."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class PreparedBatch:
    """A transition batch ready for :meth:`DDPG.update` (see :meth:`DDPG.prepare`): the
    normalised inputs ``x = [o, g]`` and ``x2 = [o2, g]``, actions ``u``, rewards ``r`` and,
    for multi-step returns, the per-transition discount ``d`` of the bootstrapped value (None:
    the agent's ``gamma`` for every transition)."""

    x: torch.Tensor
    x2: torch.Tensor
    u: torch.Tensor
    r: torch.Tensor
    d: torch.Tensor | None = None

    def split(self, sizes: Sequence[int]) -> list[PreparedBatch]:
        """Consecutive blocks of ``sizes`` rows, as batches of their own (views of this one)."""
        sizes = list(sizes)
        parts = [t.split(sizes) if t is not None else [None] * len(sizes)
                 for t in (self.x, self.x2, self.u, self.r, self.d)]
        return [PreparedBatch(*fields) for fields in zip(*parts, strict=True)]

