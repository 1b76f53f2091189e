"""A fused Adam step without ``Optimizer.step``'s per-call Python.

``torch.optim.Adam(fused=True).step()`` ends in one ``torch._fused_adam_`` kernel, but on the way
it runs hooks, profiler records, state checks and tensor grouping in Python, on every step of
both of a DDPG update's optimisers. :func:`adam_step` calls the same two ops the fused path
does (``_foreach_add_`` on the step counts, then ``_fused_adam_``) with the same arguments, so
the parameters and the optimiser's state come out identical; anything it does not cover (the
first step, which creates the state, more than one group, amsgrad, tensor lrs, a missing grad,
hooks) goes through ``opt.step()``. torch is pinned exactly (pyproject.toml), and
``tests/test_agent.py`` checks the equality.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch


def zero_grad(params: Iterable[torch.Tensor]) -> None:
    """``opt.zero_grad(set_to_none=True)`` for these parameters."""
    for p in params:
        p.grad = None


def init_adam_state(opt: torch.optim.Adam) -> None:
    """Create each parameter's missing Adam state as a fused, non-amsgrad ``Adam.step`` does
    on its first call (``step`` a float32 zero, zero moments), without calling it."""
    for group in opt.param_groups:
        for p in group["params"]:
            st = opt.state[p]
            if not st:
                st["step"] = torch.zeros((), dtype=torch.float32, device=p.device)
                st["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                st["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)


def adam_step(opt: torch.optim.Adam) -> None:
    """``opt.step()``, by the direct fused kernel where that is the same computation."""
    if len(opt.param_groups) != 1 or opt._optimizer_step_pre_hooks or opt._optimizer_step_post_hooks:
        opt.step()
        return
    group = opt.param_groups[0]
    params = group["params"]
    lr = group["lr"]
    if (not group["fused"] or group["amsgrad"] or group["differentiable"] or group["capturable"]
            or not isinstance(lr, float) or any(p.grad is None or p.grad.is_sparse for p in params)):
        opt.step()
        return
    if any(not opt.state.get(p) for p in params):  # the first step creates the state
        init_adam_state(opt)
    states = [opt.state[p] for p in params]
    steps = [st["step"] for st in states]  # type: ignore[index]
    beta1, beta2 = group["betas"]
    torch._foreach_add_(steps, 1)
    fused = torch._fused_adamw_ if group.get("decoupled_weight_decay", False) else torch._fused_adam_
    fused(params, [p.grad for p in params], [st["exp_avg"] for st in states],  # type: ignore[index]
          [st["exp_avg_sq"] for st in states], [], steps,  # type: ignore[index]
          amsgrad=False, lr=lr, beta1=float(beta1), beta2=float(beta2),
          weight_decay=group["weight_decay"], eps=group["eps"], maximize=group["maximize"],
          grad_scale=None, found_inf=None)
