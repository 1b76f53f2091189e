"""Actor and critic MLPs (baselines ``her/actor_critic.py``: ReLU hidden layers, tanh actor)."""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

INITS = ("torch", "xavier")


def init_(net: nn.Module, scheme: str) -> None:
    """Re-initialise the Linear layers of ``net``.

    ``torch`` keeps PyTorch's default (uniform in +-1/sqrt(fan_in), weights and biases);
    ``xavier`` is baselines' (``xavier_initializer`` weights, zero biases).
    """
    if scheme == "torch":
        return
    if scheme != "xavier":
        raise ValueError(f"unknown init {scheme!r}; choose from {', '.join(INITS)}")
    for m in net.modules():
        if isinstance(m, nn.Linear):
            nn.init.xavier_uniform_(m.weight)
            nn.init.zeros_(m.bias)


class MLP(nn.Sequential):
    """``Linear, ReLU, ..., Linear``. Its forward calls the same ops as ``nn.Sequential``'s
    (``addmm``, in-place ``relu``) without a module call per layer, which costs more than the
    ops themselves at these sizes."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The network's output for ``x``."""
        for m in self._modules.values():
            if isinstance(m, nn.Linear):
                x = F.linear(x, m.weight, m.bias)
            elif isinstance(m, nn.ReLU):
                x = F.relu(x, inplace=m.inplace)
            else:  # pragma: no cover - mlp() builds only the two
                x = m(x)
        return x


def mlp(n_in: int, n_out: int, hidden: int, layers: int) -> MLP:
    """``layers`` hidden ReLU layers of width ``hidden``, then a linear output."""
    mods: list[nn.Module] = []
    width = n_in
    for _ in range(layers):
        mods += [nn.Linear(width, hidden), nn.ReLU(inplace=True)]
        width = hidden
    mods.append(nn.Linear(width, n_out))
    return MLP(*mods)


class Actor(nn.Module):
    """Deterministic policy ``pi(o, g) = max_u * tanh(mlp([o, g]))`` on normalised inputs."""

    def __init__(self, n_in: int, act_dim: int, hidden: int, layers: int, max_u: float) -> None:
        super().__init__()
        self.net = mlp(n_in, act_dim, hidden, layers)
        self.max_u = max_u

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Actions in ``[-max_u, max_u]`` for normalised inputs ``x = [o, g]``."""
        y = torch.tanh(self.net(x))
        return y if self.max_u == 1.0 else self.max_u * y  # 1.0 * y is y, bit for bit


class Critic(nn.Module):
    """``Q(o, g, u) = mlp([o, g, u / max_u])`` on normalised ``o, g``."""

    def __init__(self, n_in: int, act_dim: int, hidden: int, layers: int, max_u: float) -> None:
        super().__init__()
        self.net = mlp(n_in + act_dim, 1, hidden, layers)
        self.max_u = max_u

    def forward(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """Q values, shape ``(batch, 1)``, for normalised ``x = [o, g]`` and actions ``u``."""
        return self.net(torch.cat([x, u if self.max_u == 1.0 else u / self.max_u], dim=-1))


class RowActor:
    """An :class:`Actor`'s forward pass in numpy float32, one input row at a time.

    Acting runs the actor on one or two rows per env step, between MuJoCo steps that push its
    weights out of cache; there torch's per-op dispatch costs more than the arithmetic, and a
    BLAS matrix-vector product per layer is faster (``benchmarks/env_step.py`` measures
    ``act_numpy_us`` against ``act_torch_us``). The arrays are views of the actor's live
    parameters, rebuilt if a parameter's storage moves (``share_memory_``), so optimiser steps
    and ``load_state_dict`` are seen at once. It is the same float32 function as
    :meth:`Actor.forward` up to rounding, and row by row, so an env's actions do not depend on
    how many envs are acted for together.
    """

    def __init__(self, actor: Actor) -> None:
        self.actor = actor
        self._linears = [m for m in actor.net if isinstance(m, nn.Linear)]
        self._params = [t for m in self._linears for t in (m.weight, m.bias)]
        self._ptrs: list[int] = []
        self._layers: list[tuple[np.ndarray, np.ndarray]] = []

    def _views(self) -> list[tuple[np.ndarray, np.ndarray]]:
        ptrs = [t.data_ptr() for t in self._params]
        if ptrs != self._ptrs:
            self._layers = [(m.weight.detach().numpy(), m.bias.detach().numpy()) for m in self._linears]
            self._ptrs = ptrs
        return self._layers

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Actions ``(n, act_dim)`` float32 for normalised inputs ``x (n, n_in)`` (or one row
        ``(n_in,)``, giving ``(act_dim,)``)."""
        if np.ndim(x) == 1:
            return self(np.asarray(x)[None])[0]
        layers = self._views()
        out = np.empty((x.shape[0], layers[-1][1].shape[0]), np.float32)
        for i, row in enumerate(np.asarray(x, dtype=np.float32)):
            h = row
            for w, b in layers[:-1]:
                h = w @ h
                h += b
                np.maximum(h, 0.0, out=h)
            w, b = layers[-1]
            h = w @ h
            h += b
            out[i] = np.tanh(h) * np.float32(self.actor.max_u)
        return out
