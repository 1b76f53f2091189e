"""What TorchScript buys the written-out update: each half of a DDPG update (the critic's
gradient, and the actor's through ``pi``) compiled, against the same functions run eagerly.

The eager functions are ``herrank/agent/fast/grads.py`` loaded a second time with its ``_script``
decorator replaced by the identity, so both sides run the same source on the same tensors
(batch 256, 3x256 networks, one torch thread). The script first checks that both give the same
bits, then times them interleaved, ``--reps`` times.

    python benchmarks/archive/torchscript_halves.py --reps 7

Results: ``benchmarks/results/torchscript_halves.json``.
"""

from __future__ import annotations

import argparse
import functools
import json
import shlex
import statistics
import sys
import time
import types
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

import herrank.agent.fast.grads as compiled
from herrank.agent.ddpg import DDPG
from herrank.config import TrainConfig
from herrank.envs.make import EnvInfo

B, OBS, GOAL, ACT = 256, 25, 3, 4


def eager_module() -> types.ModuleType:
    """``herrank.agent.fast.grads`` with ``_script`` as the identity: every function runs eagerly."""
    src = Path(compiled.__file__).read_text()
    head = "def _script(fn: Callable[..., Any]) -> Any:\n"
    assert head in src
    src = src.replace(head, head + "    return fn\n\n\ndef _unused(fn: Callable[..., Any]) -> Any:\n", 1)
    mod = types.ModuleType("herrank_grads_eager")
    exec(compile(src, "herrank_grads_eager", "exec"), mod.__dict__)  # noqa: S102 - our own source
    return mod


def per_call_ms(fn: Callable[[], object], n: int = 200) -> float:
    """Milliseconds per call, after 10 warm-up calls."""
    for _ in range(10):
        fn()
    tic = time.perf_counter()
    for _ in range(n):
        fn()
    return 1e3 * (time.perf_counter() - tic) / n


def main() -> None:
    """Check equality, time both, write the JSON."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--reps", type=int, default=7)
    p.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "results" / "torchscript_halves.json")
    p.add_argument("--note", default="", help="conditions to record in the JSON (e.g. what else ran)")
    args = p.parse_args()
    torch.set_num_threads(1)
    eager = eager_module()
    names = ("critic_grads", "actor_grad_to_pi", "actor_grad_from_pi")
    assert all(isinstance(getattr(compiled, n), torch.jit.ScriptFunction) for n in names)
    assert not any(isinstance(getattr(eager, n), torch.jit.ScriptFunction) for n in names)
    rng = np.random.default_rng(0)
    batch = {"observation": rng.standard_normal((B, OBS)).astype(np.float32),
             "next_observation": rng.standard_normal((B, OBS)).astype(np.float32),
             "desired_goal": rng.standard_normal((B, GOAL)).astype(np.float32),
             "action": rng.uniform(-1, 1, (B, ACT)).astype(np.float32), "reward": -np.ones(B, np.float32)}
    torch.manual_seed(0)
    agent = DDPG(EnvInfo(OBS, GOAL, ACT, 1.0, 50), TrainConfig(), 0.98)
    pb, layers = agent.prepare(batch), agent.fused.layers

    def critic(mod: types.ModuleType) -> list[torch.Tensor]:
        with torch.no_grad():
            loss, q, grads = mod.critic_grads(layers["actor_target"], layers["critic_target"], layers["critic"],
                                              pb.x, pb.x2, pb.u, pb.r, 0.98, 50.0, 1.0)
        return [loss, q, *grads]

    def actor(mod: types.ModuleType) -> list[torch.Tensor]:
        with torch.no_grad():
            loss, acts, dt = mod.actor_grad_to_pi(layers["actor"], layers["critic"], pb.x, 1.0, 1.0)
            return [loss, *mod.actor_grad_from_pi(layers["actor"][0], acts, dt)]

    same = {half: all(torch.equal(a, b) for a, b in zip(f(compiled), f(eager), strict=True))
            for half, f in (("critic", critic), ("actor", actor))}
    res: dict[str, list[float]] = {k: [] for k in ("critic_script_ms", "critic_eager_ms",
                                                   "actor_script_ms", "actor_eager_ms")}
    for _ in range(args.reps):
        for half, f in (("critic", critic), ("actor", actor)):
            res[f"{half}_script_ms"].append(per_call_ms(functools.partial(f, compiled)))
            res[f"{half}_eager_ms"].append(per_call_ms(functools.partial(f, eager)))
    ratios = {half: [e / s for s, e in zip(res[f"{half}_script_ms"], res[f"{half}_eager_ms"], strict=True)]
              for half in ("critic", "actor")}
    out = {
        "command": shlex.join(["python", "benchmarks/archive/torchscript_halves.py", *sys.argv[1:]]),
        "threads": 1, "reps": args.reps, "same_bits": same,
        "median": {k: statistics.median(v) for k, v in res.items()}, "all": res,
        "eager_over_script_per_rep": ratios,
        "eager_over_script_median": {h: statistics.median(r) for h, r in ratios.items()},
    }
    if args.note:
        out["note"] = args.note
    print(json.dumps(out, indent=2))
    args.out.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
