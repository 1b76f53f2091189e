"""Throughput on FetchPush-v4: herrank vs a Stable-Baselines3 peer, side by side in one process.

The default peer is the fair SB3 DDPG + HerReplayBuffer (``sb3_peer.FAIR_PEER_TABLE``): the
baselines single-worker schedule (3x256 networks, batch 256, 2 episodes then 40 updates, HER
future k=4, buffer 1e6), baselines' polyak as a per-step tau, and ``VecNormalize`` on the
observation keys. ``--peer tqc`` times rl-baselines3-zoo's tuned FetchPush TQC entry instead.
Each repetition times herrank then the peer, so both see the same machine state; the result is
the median steps/s over repetitions (env steps per second *including* training) and the ratio.
Results go to ``benchmarks/results/throughput_{fair,tqc}_t<threads>...json``.

    python benchmarks/throughput.py --reps 5 --cycles 10 --threads 1     # one core each
    python benchmarks/throughput.py --reps 5 --cycles 10 --threads 1 --parallel-update \
        --vector-mode episodes --sb3-threads 2                           # on two idle cores
    python benchmarks/throughput.py --reps 3 --cycles 5 --threads 1 --peer tqc --tqc-steps 200

herrank's breakdown (env step, actor inference, HER sampling, update) comes from its timers.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import tempfile
import time
from pathlib import Path

import torch

import herrank
from herrank.agent.ddpg import matmul_precision
from herrank.config import MATMUL_PRECISIONS, VECTOR_MODES, TrainConfig
from herrank.train import Trainer

ENV = "FetchPush-v4"


def bench_herrank(cycles: int, threads: int, vector_mode: str, parallel_update: bool,
                  precision: str = "ieee") -> dict[str, float]:
    """Steps/s of herrank's training phase over ``cycles`` cycles (after 5 warm-up cycles)."""
    with tempfile.TemporaryDirectory() as d:
        cfg = TrainConfig(env_id=ENV, n_cycles=5, epochs=2, n_test_rollouts=1, torch_threads=threads,
                          save_buffer=False, vector_mode=vector_mode, parallel_update=parallel_update,
                          matmul_precision=precision)
        tr = Trainer(cfg, Path(d) / "run", progress=False, tensorboard=False)
        try:
            tr.train_epoch()  # warm-up: fill the buffer and the allocator
            tr.cfg = cfg.replace(n_cycles=cycles)
            row = tr.train_epoch()
        finally:
            tr.close()
    steps = cycles * cfg.rollout_batch_size * 50
    t = row["time/train_s"]
    return {"steps_per_s": steps / t, "updates_per_s": cycles * cfg.n_batches / t,
            "update_ms": 1e3 * row["time/update_s"] / (cycles * cfg.n_batches),
            "share_env": row["time/env_s"] / t, "share_inference": row["time/inference_s"] / t,
            "share_sample": row["time/sample_s"] / t, "share_update": row["time/update_s"] / t,
            "share_store": row["time/store_s"] / t,
            "share_helper_wait": row.get("time/helper_wait_s", 0.0) / t}


def bench_sb3(cycles: int, threads: int, precision: str = "ieee", fast_env: bool = False,
              peer: str = "ddpg", tqc_steps: int = 200) -> dict[str, float]:
    """Steps/s of an SB3 peer (``sb3_peer``) over ``cycles * 100`` steps (after a warm-up).

    ``peer`` ``ddpg``: the fair DDPG + HerReplayBuffer peer (per-step tau matched to baselines'
    polyak, ``VecNormalize`` on the observation keys; ``sb3_peer.FAIR_PEER_TABLE``). ``tqc``:
    rl-baselines3-zoo's tuned FetchPush TQC entry, timed over ``tqc_steps`` steps (one update of
    batch 2048 per step). ``precision`` ``bf16`` runs SB3's learning under oneDNN's bfloat16
    float32-matmul mode, the knob herrank's ``--matmul-precision bf16`` turns. ``fast_env`` gives
    SB3's env herrank's exact, faster Fetch step (:mod:`herrank.envs.fast`).
    """
    from sb3_peer import make_sb3_ddpg, make_vec_env, make_zoo_tqc

    torch.set_num_threads(threads)
    venv = make_vec_env(ENV, seed=0, normalize=peer == "ddpg")
    if fast_env:
        from herrank.envs.fast import speed_up_fetch

        assert speed_up_fetch(venv.unwrapped.envs[0] if hasattr(venv, "venv") else venv.envs[0])
    if peer == "ddpg":
        model = make_sb3_ddpg(venv, seed=0, learning_starts=500)
        model.learn(total_timesteps=1000)  # warm-up, includes learning_starts
        steps = cycles * 100
    else:
        model = make_zoo_tqc(venv, seed=0, learning_starts=500)
        model.learn(total_timesteps=600)  # warm-up, includes learning_starts and a few updates
        steps = tqc_steps
    with matmul_precision(precision):
        tic = time.perf_counter()
        model.learn(total_timesteps=steps, reset_num_timesteps=False)
        dt = time.perf_counter() - tic
    venv.close()
    return {"steps_per_s": steps / dt, "updates_per_s": steps * (0.4 if peer == "ddpg" else 1.0) / dt}


def main() -> None:
    """Run the interleaved benchmark and write ``benchmarks/results/throughput_t<threads>.json``."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--cycles", type=int, default=20, help="timed cycles of 100 env steps each")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--vector-mode", default="sync", choices=VECTOR_MODES)
    p.add_argument("--parallel-update", action="store_true",
                   help="herrank computes the actor's half of each update in a helper process")
    p.add_argument("--sb3-threads", type=int, default=None, help="SB3's torch threads (default: --threads)")
    p.add_argument("--matmul-precision", default="ieee", choices=MATMUL_PRECISIONS,
                   help="herrank's float32 matmul precision in the updates")
    p.add_argument("--sb3-matmul-precision", default=None, choices=MATMUL_PRECISIONS,
                   help="the same knob around SB3's learn() (default: --matmul-precision)")
    p.add_argument("--sb3-fast-env", action="store_true",
                   help="give SB3's env herrank's faster Fetch step too (exact)")
    p.add_argument("--peer", choices=("ddpg", "tqc"), default="ddpg",
                   help="ddpg: the fair SB3 DDPG+HER peer; tqc: RL-Zoo's tuned FetchPush TQC entry")
    p.add_argument("--tqc-steps", type=int, default=200, help="timed steps of the TQC peer")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    sb3_precision = args.sb3_matmul_precision or args.matmul_precision
    ours, sb3 = [], []
    for rep in range(args.reps):
        ours.append(bench_herrank(args.cycles, args.threads, args.vector_mode, args.parallel_update,
                                  args.matmul_precision))
        sb3.append(bench_sb3(args.cycles, args.sb3_threads or args.threads, sb3_precision,
                             args.sb3_fast_env, args.peer, args.tqc_steps))
        print(f"rep {rep}: herrank {ours[-1]['steps_per_s']:.0f} steps/s, SB3 {sb3[-1]['steps_per_s']:.0f} steps/s",
              flush=True)
    med = {k: statistics.median(r[k] for r in ours) for k in ours[0]}
    sb3_med = statistics.median(r["steps_per_s"] for r in sb3)
    ratios = [o["steps_per_s"] / s["steps_per_s"] for o, s in zip(ours, sb3, strict=True)]
    result = {
        "command": f"python benchmarks/throughput.py --reps {args.reps} --cycles {args.cycles} "
                   f"--threads {args.threads} --vector-mode {args.vector_mode}"
                   + (" --parallel-update" if args.parallel_update else "")
                   + (f" --sb3-threads {args.sb3_threads}" if args.sb3_threads else "")
                   + (f" --matmul-precision {args.matmul_precision}" if args.matmul_precision != "ieee" else "")
                   + (f" --sb3-matmul-precision {args.sb3_matmul_precision}" if args.sb3_matmul_precision else "")
                   + (" --sb3-fast-env" if args.sb3_fast_env else "")
                   + (f" --peer tqc --tqc-steps {args.tqc_steps}" if args.peer == "tqc" else "")
                   + (f" --out {args.out}" if args.out else ""),
        "peer": args.peer, "peer_config": "sb3_peer.FAIR_PEER_TABLE" if args.peer == "ddpg" else "sb3_peer.make_zoo_tqc",
        "cpus_allowed": len(__import__("os").sched_getaffinity(0)),
        "env": ENV, "threads": args.threads, "vector_mode": args.vector_mode,
        "parallel_update": args.parallel_update, "sb3_threads": args.sb3_threads or args.threads,
        "matmul_precision": args.matmul_precision, "sb3_matmul_precision": sb3_precision,
        "herrank_fast_env": True, "sb3_fast_env": args.sb3_fast_env,
        "schedule": "2 episodes : 40 updates of batch 256, 3x256 networks, HER future k=4",
        "machine": {"cpus": torch.get_num_threads() and __import__("os").cpu_count(),
                    "platform": platform.platform()},
        "versions": {"herrank": herrank.__version__, "torch": torch.__version__,
                     "stable_baselines3": __import__("stable_baselines3").__version__},
        "herrank": {"median": med, "runs": ours},
        "sb3": {"median_steps_per_s": sb3_med, "runs": sb3},
        "ratio_per_rep": ratios,
        "ratio_median": statistics.median(ratios),
    }
    name = ("throughput_fair" if args.peer == "ddpg" else "throughput_tqc") + f"_t{args.threads}" + ("_par" if args.parallel_update else "") + (
        f"_{args.vector_mode}" if args.vector_mode != "sync" else "") + (
        f"_{args.matmul_precision}" if args.matmul_precision != "ieee" else "") + (
        f"_sb3{sb3_precision}" if sb3_precision != args.matmul_precision else "") + (
        "_sb3fastenv" if args.sb3_fast_env else "")
    out = args.out or Path(__file__).parent / "results" / f"{name}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({"herrank_steps_per_s": med["steps_per_s"], "sb3_steps_per_s": sb3_med,
                      "ratio_median": result["ratio_median"]}))


if __name__ == "__main__":
    main()
