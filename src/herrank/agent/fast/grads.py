"""A DDPG update's forward and backward passes, written out and compiled with TorchScript.

An update of two 3x256 MLPs at batch 256 is about 20 GEMMs and as many small ops. Run through
``nn.Module`` calls and autograd, each of those small ops pays Python, dispatcher and autograd
bookkeeping that costs more than its arithmetic. These functions compute what autograd computes
for ``Linear``/``ReLU``/``tanh`` networks with the same kernels: the forward GEMM and then the
bias added (TorchScript itself splits ``addmm`` that way; here the add is in place), ``mm`` for
the input and weight gradients in autograd's operand order, ``sum`` for the biases,
``threshold_backward`` (in place) and ``tanh_backward``, and the loss terms' backward formulas op
for op. Each half of an update is one TorchScript graph. The results are autograd's bit for bit:
``tests/test_agent.py`` compares every loss and gradient with autograd's through the modules.

Layers are given as lists of weights ``ws`` (``out x in``) and biases ``bs``; ``acts[i]`` is the
input of layer ``i`` (post-ReLU), ``acts[-1]`` the network's output.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Callable, Sequence
from typing import Any, Optional

import torch
from torch import Tensor


def _script(fn: Callable[..., Any]) -> Any:
    """``torch.jit.script(fn)`` (deprecated in favour of ``torch.compile``, which was slower here;
    torch is pinned); ``fn`` itself, the same ops run eagerly, where TorchScript cannot take it."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        try:
            return torch.jit.script(fn)
        except Exception as e:  # pragma: no cover - a torch without TorchScript
            why = next((line.strip() for line in str(e).splitlines() if line.strip()), type(e).__name__)
    warnings.warn(f"TorchScript cannot compile {fn.__name__} ({why}); it runs eagerly (the same "
                  "numbers, slower)", RuntimeWarning, stacklevel=2)
    return fn


@_script
def mlp_forward(ws: list[Tensor], bs: list[Tensor], x: Tensor) -> list[Tensor]:
    """``Linear, ReLU, ..., Linear`` on ``x``: every layer's input, then the output."""
    acts = [x]
    h = x
    n = len(ws)
    for i in range(n):
        h = torch.mm(h, ws[i].t()).add_(bs[i])
        if i < n - 1:
            h = h.relu_()
        acts.append(h)
    return acts


@_script
def mlp_param_grads(ws: list[Tensor], acts: list[Tensor], dy: Tensor) -> list[Tensor]:
    """Gradients ``[dW0, db0, dW1, db1, ...]`` for the output gradient ``dy``."""
    n = len(ws)
    gw: list[Tensor] = []
    gb: list[Tensor] = []
    for j in range(n):
        i = n - 1 - j
        gw.append(torch.mm(dy.t(), acts[i]))
        gb.append(dy.sum(0))
        if i > 0:
            dx = torch.mm(dy, ws[i])
            dy = torch.ops.aten.threshold_backward(dx, acts[i], 0, grad_input=dx)
    out: list[Tensor] = []
    for j in range(n):
        out.append(gw[n - 1 - j])
        out.append(gb[n - 1 - j])
    return out


@_script
def mlp_input_grad(ws: list[Tensor], acts: list[Tensor], dy: Tensor) -> Tensor:
    """The gradient with respect to the network's input (no parameter gradients)."""
    n = len(ws)
    for j in range(n):
        i = n - 1 - j
        dy = torch.mm(dy, ws[i])
        if i > 0:
            dy = torch.ops.aten.threshold_backward(dy, acts[i], 0, grad_input=dy)
    return dy


@_script
def critic_grads(actor_target: tuple[list[Tensor], list[Tensor]],
                 critic_target: tuple[list[Tensor], list[Tensor]],
                 critic: tuple[list[Tensor], list[Tensor]], x: Tensor, x2: Tensor, u: Tensor,
                 r: Tensor, gamma: float, clip_return: float,
                 max_u: float, discount: Optional[Tensor] = None,  # noqa: UP045 - TorchScript
                 ) -> tuple[Tensor, Tensor, list[Tensor]]:
    """Critic loss ``mean((clip(r + gamma Q'(x2, pi'(x2)), -clip_return, 0) - Q(x, u))^2)``,
    ``Q(x, u)`` and the critic's parameter gradients. A per-transition ``discount`` (multi-step
    returns) takes ``gamma``'s place."""
    a2 = torch.tanh(mlp_forward(actor_target[0], actor_target[1], x2)[-1])
    if max_u != 1.0:
        a2 = (max_u * a2) / max_u
        u = u / max_u
    q2 = mlp_forward(critic_target[0], critic_target[1], torch.cat([x2, a2], -1))[-1]
    if discount is None:
        y = (r.unsqueeze(-1) + gamma * q2).clamp(-clip_return, 0.0)
    else:
        y = (r.unsqueeze(-1) + discount.unsqueeze(-1) * q2).clamp(-clip_return, 0.0)
    acts = mlp_forward(critic[0], critic[1], torch.cat([x, u], -1))
    q = acts[-1]
    d = y - q
    loss = torch.mean(torch.square(d))
    # autograd: mean -> 1/N, square -> g * (2 d), y - q -> -g
    dq = -((torch.ones((), dtype=d.dtype) / d.numel()) * (2.0 * d))
    return loss, q, mlp_param_grads(critic[0], acts, dq)


@_script
def actor_grad_to_pi(actor: tuple[list[Tensor], list[Tensor]],
                     critic: tuple[list[Tensor], list[Tensor]], x: Tensor, action_l2: float,
                     max_u: float) -> tuple[Tensor, list[Tensor], Tensor]:
    """Actor loss ``-mean(Q(x, pi)) + action_l2 mean((pi/max_u)^2)`` at ``pi = actor(x)``, the
    actor's layer inputs and outputs, and the loss's gradient with respect to ``tanh``'s output.
    Only the critic's weights are read."""
    acts = mlp_forward(actor[0], actor[1], x)
    t = torch.tanh(acts[-1])
    pi = t if max_u == 1.0 else max_u * t
    scaled = pi if max_u == 1.0 else pi / max_u
    c_acts = mlp_forward(critic[0], critic[1], torch.cat([x, scaled], -1))
    qv = c_acts[-1]
    loss = -qv.mean() + action_l2 * torch.mean(torch.square(scaled))
    # autograd: -mean(Q) -> -1/N into the critic; l2 * mean(s^2) -> (l2/M) * (2 s)
    dq = ((-torch.ones((), dtype=qv.dtype)) / qv.numel()).expand(qv.shape).contiguous()
    ds_q = mlp_input_grad(critic[0], c_acts, dq)[:, x.shape[1]:]
    ds_l2 = ((torch.ones((), dtype=pi.dtype) * action_l2) / scaled.numel()) * (2.0 * scaled)
    dt = ds_q + ds_l2 if max_u == 1.0 else (ds_q / max_u + ds_l2 / max_u) * max_u
    acts.append(t)
    return loss, acts, dt


@_script
def actor_grad_from_pi(actor_ws: list[Tensor], acts: list[Tensor], dt: Tensor) -> list[Tensor]:
    """The actor's parameter gradients, from :func:`actor_grad_to_pi`'s ``acts`` and ``dt``."""
    t = acts[-1]
    dz = torch.ops.aten.tanh_backward(dt, t)
    return mlp_param_grads(actor_ws, acts[:-1], dz)


def unoptimized() -> contextlib.AbstractContextManager[None]:
    """Run the functions above on TorchScript's executor without its optimisation passes
    (``torch.jit.optimized_execution(False)``). On CPU those passes fuse nothing in these graphs,
    so the ops, and every number, are the same (``tests/test_agent.py``), and each function's
    first two calls skip the profiling and compiling (once per process)."""
    return torch.jit.optimized_execution(False)  # type: ignore[no-any-return]


def mlp_layers(net: torch.nn.Module) -> tuple[list[Tensor], list[Tensor]]:
    """The weights and biases of ``net``'s ``Linear`` layers, in order (the live parameters:
    call the functions above under ``torch.no_grad()``)."""
    linears = [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
    return [m.weight for m in linears], [m.bias for m in linears]


def set_grads(params: Sequence[Tensor], grads: Sequence[Tensor]) -> None:
    """``p.grad = g`` for each pair (what ``backward()`` leaves after ``zero_grad``)."""
    for p, g in zip(params, grads, strict=True):
        p.grad = g
