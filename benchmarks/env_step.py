"""Milliseconds per vector step of two FetchPush-v4 envs: sync, gymnasium async, and split;
and per step of whole rollouts with the actor, in those modes and in ``episodes``.

Interleaved in one process (each repetition times every mode once), medians over repetitions.
``median_ms_per_vector_step``: random actions, 10 episodes of 50 steps per mode and repetition,
resets not timed. ``median_rollout_ms_per_step``: ``RolloutWorker`` / ``EpisodeRollouts``
batches of exploring episodes with a FetchPush-sized DDPG actor (what a training cycle's rollout
costs), resets included, per step of the batch. Also times one raw ``env.unwrapped.step`` of the
stock env and of one with herrank's faster Fetch step (:mod:`herrank.envs.fast`), their
20 ``mj_step`` calls, the floor of any mode; one-row actions between MuJoCo steps, as a rollout
computes them, with herrank's numpy ``RowActor`` and with the torch forward it replaced
(``act_us``); and the round trip of a pipe message to a process
that sat idle for a millisecond, when both sides block and when they spin first
(:mod:`herrank.spin`): on this VM the blocking one pays the vCPU wake-up.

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
import torch

from herrank.agent.ddpg import DDPG
from herrank.config import VECTOR_MODES, TrainConfig
from herrank.envs.fast import speed_up_fetch
from herrank.envs.make import env_info, make_env_fns, make_goal_env, make_vector_env
from herrank.rollout import EpisodeRollouts, Rollouts, RolloutWorker
from herrank.spin import spin

ENV = "FetchPush-v4"


def vector_ms(venv: gym.vector.VectorEnv, rng: np.random.Generator, episodes: int = 10) -> float:
    """Milliseconds per ``venv.step`` over ``episodes`` episodes of 50 steps."""
    total = 0.0
    for _ in range(episodes):
        venv.reset(seed=[int(s) for s in rng.integers(0, 2**31 - 1, venv.num_envs)])  # type: ignore[arg-type]  # a list per env is allowed
        tic = time.perf_counter()
        for _ in range(50):
            venv.step(rng.uniform(-1, 1, (venv.num_envs, 4)))
        total += time.perf_counter() - tic
    return 1e3 * total / (50 * episodes)


def rollout_ms(worker: Rollouts, agent: DDPG, rng: np.random.Generator, batches: int = 5) -> float:
    """Milliseconds per step of ``batches`` batches of exploring episodes, resets included."""
    tic = time.perf_counter()
    for _ in range(batches):
        worker.generate(agent, True, rng)
    return 1e3 * (time.perf_counter() - tic) / (batches * worker.horizon)


def raw_ms(n: int = 500) -> dict[str, float]:
    """One env's ``unwrapped.step``, stock and with herrank's faster Fetch step, and the 20
    ``mj_step`` calls inside the latter, in milliseconds.

    Both envs start from the same seed and get the same actions, alternating step by step, so
    (the fast step being exact) they pass through the same states.
    """
    env, fast = make_goal_env(ENV), make_goal_env(ENV)
    speed_up_fetch(fast)
    u = fast.unwrapped
    physics = [0.0]
    mujoco_step = u._mujoco_step  # type: ignore[attr-defined]

    def timed_mujoco_step(action: np.ndarray) -> None:
        tic = time.perf_counter()
        mujoco_step(action)
        physics[0] += time.perf_counter() - tic

    u._mujoco_step = timed_mujoco_step  # type: ignore[attr-defined]
    actions = np.random.default_rng(0).uniform(-1, 1, (n, 4))
    times = {"stock": 0.0, "fast": 0.0}
    for e in (env, fast):
        e.reset(seed=0)
    for i, a in enumerate(actions):
        if i % 50 == 0:
            for e in (env, fast):
                e.reset(seed=i)
        for k, e in (("stock", env), ("fast", fast)):
            tic = time.perf_counter()
            e.unwrapped.step(a)
            times[k] += time.perf_counter() - tic
    env.close()
    fast.close()
    return {"unwrapped_step_ms": 1e3 * times["stock"] / n, "unwrapped_step_fast_ms": 1e3 * times["fast"] / n,
            "mj_step_x_substeps_ms": 1e3 * physics[0] / n}


def act_us(agent: DDPG, n: int = 300) -> dict[str, float]:
    """Microseconds per one-row action, each computed right after 20 ``mj_step`` calls (as in a
    rollout, where MuJoCo has pushed the actor's weights out of cache): ``agent.act`` (numpy,
    :class:`~herrank.agent.networks.RowActor`) and the torch forward it replaced, alternated."""
    env = make_goal_env(ENV)
    u = env.unwrapped
    obs, _ = env.reset(seed=0)
    o, g = obs["observation"][None], obs["desired_goal"][None]

    def torch_act() -> np.ndarray:
        with torch.inference_mode():
            return agent.actor(torch.from_numpy(agent._prep_np(o, g))).numpy().astype(np.float64)

    def numpy_act() -> np.ndarray:
        return agent.act(o, g, False)

    total = {"torch": 0.0, "numpy": 0.0}
    for _ in range(n):
        for k, f in (("torch", torch_act), ("numpy", numpy_act)):
            mujoco.mj_step(u.model, u.data, nstep=20)  # type: ignore[attr-defined]
            tic = time.perf_counter()
            f()
            total[k] += time.perf_counter() - tic
    env.close()
    return {f"act_{k}_us": 1e6 * t / n for k, t in total.items()}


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
    torch.set_num_threads(1)  # as in training: a second OpenMP thread would fight the env workers
    rng = np.random.default_rng(0)
    venvs = {m: make_vector_env(ENV, args.envs, m) for m in VECTOR_MODES if m != "episodes"}
    runs: dict[str, list[float]] = {m: [] for m in venvs}
    probe = make_goal_env(ENV)
    info = env_info(probe)
    probe.close()
    agent = DDPG(info, TrainConfig(env_id=ENV), gamma=0.98)
    workers: dict[str, Rollouts] = {m: RolloutWorker(make_vector_env(ENV, args.envs, m), info.horizon)
                                         for m in venvs}
    workers["episodes"] = EpisodeRollouts(make_env_fns(ENV, args.envs), info.horizon, agent)
    rollouts: dict[str, list[float]] = {m: [] for m in workers}
    raw: list[dict[str, float]] = []
    wake: dict[str, list[float]] = {"blocking": [], "spinning": []}
    try:
        for rep in range(args.reps):
            for m, v in venvs.items():
                runs[m].append(vector_ms(v, rng))
            for m, w in workers.items():
                rollouts[m].append(rollout_ms(w, agent, rng))
            raw.append(raw_ms() | act_us(agent))
            for k in wake:
                wake[k].append(wakeup_us(k == "spinning"))
            print(f"rep {rep}: " + ", ".join(f"{m} {r[-1]:.2f} ms" for m, r in runs.items())
                  + "; rollouts " + ", ".join(f"{m} {r[-1]:.2f} ms" for m, r in rollouts.items()), flush=True)
    finally:
        for v in venvs.values():
            v.close()
        for w in workers.values():
            w.close()
    med = {m: statistics.median(r) for m, r in runs.items()}
    med_roll = {m: statistics.median(r) for m, r in rollouts.items()}
    out = {
        "command": shlex.join(["python", "benchmarks/env_step.py", *sys.argv[1:]]),
        "env": ENV, "envs": args.envs, "reps": args.reps,
        "median_ms_per_vector_step": med,
        "speedup_over_sync": {m: med["sync"] / v for m, v in med.items()},
        "runs": runs,
        "median_rollout_ms_per_step": med_roll,
        "rollout_speedup_over_sync": {m: med_roll["sync"] / v for m, v in med_roll.items()},
        "rollout_runs": rollouts,
        "raw_median": {k: statistics.median(r[k] for r in raw) for k in raw[0]},
        "pipe_round_trip_after_1ms_idle_us": {k: statistics.median(v) for k, v in wake.items()},
    }
    if args.note:
        out["note"] = args.note
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps({"median_ms_per_vector_step": med, "median_rollout_ms_per_step": med_roll, "raw": out["raw_median"],
                      "wake_us": out["pipe_round_trip_after_1ms_idle_us"]}))


if __name__ == "__main__":
    main()
