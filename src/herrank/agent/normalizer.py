"""Running mean/std normaliser, as in baselines ``her/normalizer.py`` (single worker)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch


class Normalizer:
    """Tracks running sums of a feature vector; normalises to ``clip((x - mean) / std)``.

    ``std = sqrt(max(eps^2, E[x^2] - E[x]^2))``. Statistics are in float64; ``mean`` and
    ``std`` are refreshed by :meth:`recompute` (baselines does it after every stored batch).
    """

    def __init__(self, size: int, eps: float = 0.01, clip: float = 5.0) -> None:
        self.size, self.eps, self.clip = size, eps, clip
        self.sum = np.zeros(size)
        self.sumsq = np.zeros(size)
        self.count = 0
        self.mean = np.zeros(size, dtype=np.float32)
        self.std = np.ones(size, dtype=np.float32)

    def update(self, x: np.ndarray) -> None:
        """Add a batch of rows ``x`` of shape ``(..., size)`` to the statistics."""
        x = np.asarray(x, dtype=np.float64).reshape(-1, self.size)
        self.sum += x.sum(0)
        self.sumsq += np.square(x).sum(0)
        self.count += x.shape[0]

    def recompute(self) -> None:
        """Refresh ``mean`` and ``std`` from the running sums (0 and 1 before any data)."""
        if self.count == 0:
            self.mean, self.std = np.zeros(self.size, np.float32), np.ones(self.size, np.float32)
            return
        n = self.count
        mean = self.sum / n
        var = np.maximum(self.eps**2, self.sumsq / n - np.square(mean))
        self.mean = mean.astype(np.float32)
        self.std = np.sqrt(var).astype(np.float32)

    def normalize(self, x: np.ndarray) -> np.ndarray:
        """Normalise a numpy array."""
        return np.clip((x - self.mean) / self.std, -self.clip, self.clip)

    def normalize_(self, x: np.ndarray) -> np.ndarray:
        """:meth:`normalize` in place, for a float32 array ``x``; returns ``x``."""
        np.subtract(x, self.mean, out=x)
        np.divide(x, self.std, out=x)
        return np.clip(x, -self.clip, self.clip, out=x)

    def normalize_t(self, x: torch.Tensor) -> torch.Tensor:
        """Normalise a torch tensor."""
        return torch.clamp((x - torch.from_numpy(self.mean)) / torch.from_numpy(self.std),
                           -self.clip, self.clip)

    def state_dict(self) -> dict[str, Any]:
        """Serialisable state."""
        return {"sum": torch.from_numpy(self.sum.copy()), "sumsq": torch.from_numpy(self.sumsq.copy()),
                "count": self.count, "eps": self.eps, "clip": self.clip}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output."""
        self.sum = state["sum"].numpy().astype(np.float64)
        self.sumsq = state["sumsq"].numpy().astype(np.float64)
        self.count = int(state["count"])
        self.eps = float(state["eps"])
        self.clip = float(state["clip"])
        self.recompute()


def actor_inputs(o: np.ndarray, g: np.ndarray, o_norm: Normalizer, g_norm: Normalizer,
                 clip_obs: float) -> np.ndarray:
    """The actor's float32 input ``[norm(clip(o)), norm(clip(g))]`` (baselines' preprocessing)."""
    c = clip_obs
    return np.concatenate([o_norm.normalize(np.clip(o, -c, c)), g_norm.normalize(np.clip(g, -c, c))],
                          axis=-1).astype(np.float32)
