"""The learner's input: a transition batch as float32 tensors."""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class PreparedBatch:
    """A transition batch ready for :meth:`DDPG.update` (see :meth:`DDPG.prepare`): the
    normalised inputs ``x = [o, g]`` and ``x2 = [o2, g]``, actions ``u`` and rewards ``r``."""

    x: torch.Tensor
    x2: torch.Tensor
    u: torch.Tensor
    r: torch.Tensor
