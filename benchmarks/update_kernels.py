"""Where the 3x-SB3 target stands: the cost of one DDPG update against the machine's GEMM peak.

Times, interleaved in one process: a 256x256x256 matmul in float32 and bfloat16, and herrank DDPG
updates (batch 256, 3x256 actor and critic) in runs of 40 (``DDPG.update_batches``, as a
training cycle runs them) in float32 and with ``--matmul-precision bf16`` (oneDNN bfloat16 GEMMs
on float32 tensors; this CPU has AVX512-BF16). One update is about 20 GEMMs of 256^3
(0.67 GFLOP); at the update ratio of the baselines schedule (0.4 updates per env step) that
fixes a floor on the update time per env step. A ``torch.profiler`` split of the one-process
float32 update gives its GEMM time (``aten::addmm`` + ``aten::mm``) and the rest.
Results: ``benchmarks/results/update_kernels_t<threads>.json``.

``--parallel`` adds agents with ``--parallel-update`` (the actor's half and its Adam step in a
helper process), in both precisions, timed in the same loop.

    python benchmarks/update_kernels.py --threads 1 --reps 5
    python benchmarks/update_kernels.py --threads 1 --reps 5 --parallel \
        --out benchmarks/results/update_kernels_parallel_t1.json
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


def update_ms(agent: DDPG, batch: dict[str, np.ndarray], n: int = 120) -> float:
    """Milliseconds per update, in runs of 40 (a cycle's ``agent.update_batches``)."""
    prepared = agent.prepare(batch)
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


def fixed_batch(seed: int = 0) -> dict[str, np.ndarray]:
    """One random float32 transition batch of the benchmark shapes (the same for the same seed)."""
    rng = np.random.default_rng(seed)
    return {"observation": rng.standard_normal((B, OBS)).astype(np.float32),
            "next_observation": rng.standard_normal((B, OBS)).astype(np.float32),
            "desired_goal": rng.standard_normal((B, GOAL)).astype(np.float32),
            "action": rng.uniform(-1, 1, (B, ACT)).astype(np.float32), "reward": -np.ones(B, np.float32)}


def main() -> None:
    """Run the interleaved measurements and write the JSON."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--parallel", action="store_true",
                   help="also time --parallel-update agents (float32 and bf16)")
    p.add_argument("--note", default="", help="conditions to record in the JSON (e.g. what else ran)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    batch = fixed_batch()
    agents = {"update_fp32_ms": fresh_agent(), "update_bf16_matmul_ms": fresh_agent(matmul_precision="bf16")}
    if args.parallel:
        agents.update({"update_fp32_parallel_ms": fresh_agent(parallel_update=True),
                       "update_bf16_matmul_parallel_ms": fresh_agent(matmul_precision="bf16",
                                                                     parallel_update=True)})
    res: dict[str, list[float]] = {k: [] for k in ["gemm_fp32_gflops", "gemm_bf16_gflops", *agents]}
    for _ in range(args.reps):
        res["gemm_fp32_gflops"].append(gemm_gflops(torch.float32))
        res["gemm_bf16_gflops"].append(gemm_gflops(torch.bfloat16))
        for k, agent in agents.items():
            res[k].append(update_ms(agent, batch))
    profile = gemm_share(agents["update_fp32_ms"], batch)
    extra = {k: a for k, a in agents.items() if "parallel" in k}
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
        "max_steps_per_s_if_only_bf16_updates": 1e3 / (0.4 * med["update_bf16_matmul_ms"]),
        "profile": profile,
    }
    out["command"] = shlex.join(["python", "benchmarks/update_kernels.py", *sys.argv[1:]])
    if extra:
        out["parallel_speedup_fp32"] = med["update_fp32_ms"] / med["update_fp32_parallel_ms"]
        out["parallel_speedup_bf16"] = med["update_bf16_matmul_ms"] / med["update_bf16_matmul_parallel_ms"]
        out["max_steps_per_s_if_only_updates"] = {k: 1e3 / (0.4 * med[k]) for k in extra}
    if args.note:
        out["note"] = args.note
    print(json.dumps(out, indent=2))
    path = args.out or Path(__file__).parent / "results" / f"update_kernels_t{args.threads}.json"
    path.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
