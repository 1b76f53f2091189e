"""Milliseconds per vector step of two FetchPush-v4 envs: sync, gymnasium async, and split.

Interleaved in one process (each repetition times every mode once), random actions, 10 episodes
of 50 steps per mode and repetition, resets not timed; medians over repetitions. Also times one
raw ``env.unwrapped.step`` and its 20 ``mj_step`` calls, the floor of any mode, and the round
trip of a pipe message to a process that sat idle for a millisecond, when both sides block and
when they spin first (:mod:`herrank.spin`): on this VM the blocking one pays the vCPU wake-up.

    python benchmarks/env_step.py --reps 5
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import shlex
import statistics
import sys
import time
from multiprocessing.connection import Connection
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

from herrank.config import VECTOR_MODES
from herrank.envs.make import make_goal_env, make_vector_env
from herrank.spin import spin

ENV = "FetchPush-v4"


def vector_ms(venv: gym.vector.VectorEnv, rng: np.random.Generator, episodes: int = 10) -> float:
    """Milliseconds per ``venv.step`` over ``episodes`` episodes of 50 steps."""
    total = 0.0
    for _ in range(episodes):
        venv.reset(seed=[int(s) for s in rng.integers(0, 2**31 - 1, venv.num_envs)])
        tic = time.perf_counter()
        for _ in range(50):
            venv.step(rng.uniform(-1, 1, (venv.num_envs, 4)))
        total += time.perf_counter() - tic
    return 1e3 * total / (50 * episodes)


def raw_ms(n: int = 500) -> dict[str, float]:
    """One env's ``unwrapped.step`` and its ``mj_step`` x n_substeps, in milliseconds."""
    env = make_goal_env(ENV)
    env.reset(seed=0)
    u = env.unwrapped
    rng = np.random.default_rng(0)
    tic = time.perf_counter()
    for _ in range(n):
        u.step(rng.uniform(-1, 1, 4))
    step = 1e3 * (time.perf_counter() - tic) / n
    substeps = int(getattr(u, "n_substeps", 20))
    tic = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(u.model, u.data, nstep=substeps)  # type: ignore[attr-defined]
    physics = 1e3 * (time.perf_counter() - tic) / n
    env.close()
    return {"unwrapped_step_ms": step, "mj_step_x_substeps_ms": physics}


def _echo(conn: Connection, spinning: bool) -> None:
    """Answer every message at once; wait for the next by blocking or by spinning first."""
    while True:
        if spinning:
            spin(conn.poll)
        msg = conn.recv()
        if msg is None:
            return
        conn.send(msg)


def wakeup_us(spinning: bool, n: int = 300, idle_s: float = 1e-3) -> float:
    """Microseconds per pipe round trip to a process that sat idle ``idle_s`` before it.

    The parent works (busy-waits) ``idle_s`` between round trips, as the learner does between
    env steps, so the child's wait is a real idle period.
    """
    ctx = mp.get_context("fork")
    a, b = ctx.Pipe()
    proc = ctx.Process(target=_echo, args=(b, spinning), daemon=True)
    proc.start()
    total = 0.0
    for i in range(n + 20):
        end = time.perf_counter() + idle_s
        while time.perf_counter() < end:
            pass
        tic = time.perf_counter()
        a.send(i)
        if spinning:
            spin(a.poll)
        a.recv()
        if i >= 20:
            total += time.perf_counter() - tic
    a.send(None)
    proc.join()
    return 1e6 * total / n


def main() -> None:
    """Run the interleaved timings and write ``benchmarks/results/env_step.json``."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--envs", type=int, default=2)
    p.add_argument("--note", default="", help="conditions to record in the JSON")
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "env_step.json")
    args = p.parse_args()
    rng = np.random.default_rng(0)
    venvs = {m: make_vector_env(ENV, args.envs, m) for m in VECTOR_MODES}
    runs: dict[str, list[float]] = {m: [] for m in venvs}
    raw: list[dict[str, float]] = []
    wake: dict[str, list[float]] = {"blocking": [], "spinning": []}
    try:
        for rep in range(args.reps):
            for m, v in venvs.items():
                runs[m].append(vector_ms(v, rng))
            raw.append(raw_ms())
            for k in wake:
                wake[k].append(wakeup_us(k == "spinning"))
            print(f"rep {rep}: " + ", ".join(f"{m} {r[-1]:.2f} ms" for m, r in runs.items()), flush=True)
    finally:
        for v in venvs.values():
            v.close()
    med = {m: statistics.median(r) for m, r in runs.items()}
    out = {
        "command": shlex.join(["python", "benchmarks/env_step.py", *sys.argv[1:]]),
        "env": ENV, "envs": args.envs, "reps": args.reps,
        "median_ms_per_vector_step": med,
        "speedup_over_sync": {m: med["sync"] / v for m, v in med.items()},
        "runs": runs,
        "raw_median": {k: statistics.median(r[k] for r in raw) for k in raw[0]},
        "pipe_round_trip_after_1ms_idle_us": {k: statistics.median(v) for k, v in wake.items()},
    }
    if args.note:
        out["note"] = args.note
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps({"median_ms_per_vector_step": med, "raw": out["raw_median"],
                      "wake_us": out["pipe_round_trip_after_1ms_idle_us"]}))


if __name__ == "__main__":
    main()
