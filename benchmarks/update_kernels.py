"""Where the 3x-SB3 target stands: the cost of one DDPG update against the machine's GEMM peak.

Times, interleaved in one process: a 256x256x256 matmul in float32 and bfloat16, and one full
herrank DDPG update (batch 256, 3x256 actor and critic) in float32 and under bfloat16 autocast
(this CPU has AVX512-BF16, which doubles GEMM throughput). One update is about 20 GEMMs of 256^3 (0.67 GFLOP); at the
update ratio of the baselines schedule (0.4 updates per env step) that fixes a floor on the
update time per env step. Results: ``benchmarks/results/update_kernels_t<threads>.json``.

``--parallel`` adds agents with ``--matmul-precision bf16`` (oneDNN bfloat16 GEMMs on float32
tensors) and with ``--parallel-update`` (the actor's half in a helper process), in both
precisions, timed in the same loop.

``--compile`` adds a third agent whose two gradient functions go through ``torch.compile``
(inductor, C++ kernels), timed in the same interleaved loop, and a ``torch.profiler`` split of
one eager update into GEMM time (``aten::addmm`` + ``aten::mm``) and the rest.

    python benchmarks/update_kernels.py --threads 1 --reps 5
    python benchmarks/update_kernels.py --threads 1 --reps 5 --parallel \
        --out benchmarks/results/update_kernels_parallel_t1.json
    python benchmarks/update_kernels.py --threads 1 --reps 5 --compile \
        --out benchmarks/results/update_kernels_compile_t1.json
"""

from __future__ import annotations

import argparse
import json
import shlex
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

from herrank.agent.ddpg import DDPG
from herrank.config import TrainConfig
from herrank.envs.make import EnvInfo

B, OBS, GOAL, ACT = 256, 25, 3, 4


def gemm_gflops(dtype: torch.dtype, n: int = 1000) -> float:
    """GFLOP/s of a 256^3 matmul."""
    a, b = torch.randn(256, 256).to(dtype), torch.randn(256, 256).to(dtype)
    for _ in range(50):
        a @ b
    tic = time.perf_counter()
    for _ in range(n):
        a @ b
    return 2 * 256**3 * n / (time.perf_counter() - tic) / 1e9


def update_ms(agent: DDPG, batch: dict[str, np.ndarray], bf16: bool, n: int = 120) -> float:
    """Milliseconds per update, in runs of 40 (a cycle's ``agent.update_batches``)."""
    prepared = agent.prepare(batch)
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        agent.update_batches(10, lambda: prepared)
        tic = time.perf_counter()
        for _ in range(n // 40):
            agent.update_batches(40, lambda: prepared)
        return 1e3 * (time.perf_counter() - tic) / (40 * (n // 40))


def gemm_share(agent: DDPG, batch: dict[str, np.ndarray], n: int = 50) -> dict[str, float]:
    """Profiler split of one eager update: GEMM milliseconds and everything else."""
    from torch.profiler import ProfilerActivity, profile

    for _ in range(10):
        agent.update(batch)
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(n):
            agent.update(batch)
    ev = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in ev) / 1e3 / n
    gemm = sum(e.self_cpu_time_total for e in ev if e.key in ("aten::addmm", "aten::mm")) / 1e3 / n
    return {"profiled_update_ms": total, "gemm_ms": gemm, "other_ms": total - gemm}


def fresh_agent(**cfg: object) -> DDPG:
    """A DDPG learner for the benchmark shapes, with weights from seed 0 (so two are identical)."""
    torch.manual_seed(0)
    return DDPG(EnvInfo(OBS, GOAL, ACT, 1.0, 50), TrainConfig(**cfg), 0.98)  # type: ignore[arg-type]


def main() -> None:
    """Run the interleaved measurements and write the JSON."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--compile", action="store_true",
                   help="also time a torch.compile'd update and profile the eager one")
    p.add_argument("--parallel", action="store_true",
                   help="also time --matmul-precision bf16 and --parallel-update agents")
    p.add_argument("--note", default="", help="conditions to record in the JSON (e.g. what else ran)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    batch = {"observation": rng.standard_normal((B, OBS)).astype(np.float32),
             "next_observation": rng.standard_normal((B, OBS)).astype(np.float32),
             "desired_goal": rng.standard_normal((B, GOAL)).astype(np.float32),
             "action": rng.uniform(-1, 1, (B, ACT)).astype(np.float32), "reward": -np.ones(B, np.float32)}
    agent = fresh_agent()
    keys = ["gemm_fp32_gflops", "gemm_bf16_gflops", "update_fp32_ms", "update_bf16_autocast_ms"]
    compiled = None
    compile_s = None
    same_math = None
    if args.compile:
        keys.append("update_fp32_compiled_ms")
        # The same initial weights as the (still fresh) eager agent, so the first updates compare.
        compiled = fresh_agent()
        tic = time.perf_counter()
        compiled._critic_grad = torch.compile(compiled._critic_grad, dynamic=False)  # type: ignore[method-assign]
        compiled._actor_grad = torch.compile(compiled._actor_grad, dynamic=False)  # type: ignore[method-assign]
        diffs = []
        for _ in range(3):
            a, b = compiled.update(batch), agent.update(batch)
            diffs.append(max(abs(a[k] - b[k]) / max(abs(b[k]), 1e-8) for k in b))
        compile_s = time.perf_counter() - tic
        same_math = {"max_rel_diff_of_losses_first_3_updates": max(diffs)}
    extra: dict[str, DDPG] = {}
    if args.parallel:
        extra = {"update_fp32_parallel_ms": fresh_agent(parallel_update=True),
                 "update_bf16_matmul_ms": fresh_agent(matmul_precision="bf16"),
                 "update_bf16_matmul_parallel_ms": fresh_agent(matmul_precision="bf16", parallel_update=True)}
        keys += list(extra)
    res: dict[str, list[float]] = {k: [] for k in keys}
    for _ in range(args.reps):
        res["gemm_fp32_gflops"].append(gemm_gflops(torch.float32))
        res["gemm_bf16_gflops"].append(gemm_gflops(torch.bfloat16))
        res["update_fp32_ms"].append(update_ms(agent, batch, False))
        res["update_bf16_autocast_ms"].append(update_ms(agent, batch, True))
        if compiled is not None:
            res["update_fp32_compiled_ms"].append(update_ms(compiled, batch, False))
        for k, other in extra.items():
            res[k].append(update_ms(other, batch, False))
    for other in extra.values():
        other.close()
    med = {k: statistics.median(v) for k, v in res.items()}
    flop = 20 * 2 * 256**3
    out = {
        "threads": args.threads, "reps": args.reps, "median": med, "all": res,
        "update_gflop": flop / 1e9,
        "update_floor_ms_at_fp32_gemm_peak": 1e3 * flop / (med["gemm_fp32_gflops"] * 1e9),
        "fp32_update_share_of_gemm_peak": (1e3 * flop / (med["gemm_fp32_gflops"] * 1e9)) / med["update_fp32_ms"],
        "max_steps_per_s_if_only_fp32_updates": 1e3 / (0.4 * med["update_fp32_ms"]),
        "max_steps_per_s_if_only_bf16_updates": 1e3 / (0.4 * med["update_bf16_autocast_ms"]),
    }
    out["command"] = shlex.join(["python", "benchmarks/update_kernels.py", *sys.argv[1:]])
    if extra:
        out["parallel_speedup_fp32"] = med["update_fp32_ms"] / med["update_fp32_parallel_ms"]
        out["parallel_speedup_bf16"] = med["update_bf16_matmul_ms"] / med["update_bf16_matmul_parallel_ms"]
        out["max_steps_per_s_if_only_updates"] = {k: 1e3 / (0.4 * med[k]) for k in extra}
    if compiled is not None:
        out["compile_s"] = compile_s
        out["compiled_over_eager"] = med["update_fp32_compiled_ms"] / med["update_fp32_ms"]
        out["compiled_vs_eager_same_init"] = same_math
        out["eager_profile"] = gemm_share(agent, batch)
    if args.note:
        out["note"] = args.note
    print(json.dumps(out, indent=2))
    path = args.out or Path(__file__).parent / "results" / f"update_kernels_t{args.threads}.json"
    path.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
