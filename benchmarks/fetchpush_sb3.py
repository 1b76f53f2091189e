"""Stable-Baselines3 peers learning FetchPush-v4, logged like a herrank run.

``--algo ddpg`` (default): the fair peer, SB3 DDPG + HerReplayBuffer at herrank's baselines
schedule with the matched per-step tau and ``VecNormalize`` on the observation keys
(``sb3_peer.FAIR_PEER_TABLE`` says what is the same and what differs). ``--algo tqc``:
rl-baselines3-zoo's tuned FetchPush entry (TQC + HER, 3x512, batch 2048, one update per step).

Every 5,000 env steps (one herrank epoch of 100 episodes) it runs 10 deterministic test
episodes and appends a row to ``RUN_DIR/progress.csv`` in herrank's format, so ``herrank plot``
and the statistics draw it beside herrank runs.

    python benchmarks/fetchpush_sb3.py --steps 750000 --seed 0 --run-dir runs/fetchpush/sb3-fair/seed0 --threads 1
    python benchmarks/fetchpush_sb3.py --algo tqc --steps 1000000 --seed 0 --run-dir runs/fetchpush/sb3-tqc/seed0 \
        --threads 1 --eval-every 1000 --max-hours 2

A second invocation on a run directory with a checkpoint resumes it: every
``--checkpoint-every`` epochs it saves the model, the replay buffer, the normaliser and the
evaluation state, so a run can be spread over several sessions (exploration noise and SB3's own
RNG are not restored bit for bit). ``--max-hours`` stops a run after that much wall-clock, at
an epoch's end, with a checkpoint.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import gymnasium_robotics
import numpy as np
import torch
from sb3_peer import make_sb3_ddpg, make_vec_env, make_zoo_tqc
from stable_baselines3.common.callbacks import BaseCallback

from herrank.config import TrainConfig
from herrank.logger import RunLogger

EPOCH_STEPS = 5000
ALGOS = {"ddpg": ("stable_baselines3", "DDPG"), "tqc": ("sb3_contrib", "TQC")}


class EpochEval(BaseCallback):
    """Deterministic test episodes every ``eval_every`` env steps (herrank's epoch: 5,000),
    logged like herrank; the wall-clock cap is checked after every step."""

    def __init__(self, env_id: str, logger: RunLogger, n_test: int, seed: int, run_dir: Path,
                 every: int, state: dict | None, max_s: float, eval_every: int = EPOCH_STEPS) -> None:
        super().__init__()
        self.eval_every = eval_every
        self.test_env = gym.make(env_id)
        self.run_logger, self.n_test, self.rng = logger, n_test, np.random.default_rng(seed + 10_000)
        self.run_dir, self.every, self.max_s = run_dir, every, max_s
        self.wall0 = 0.0
        if state is not None:
            self.rng.bit_generator.state = state["eval_rng"]
            self.wall0 = state["wall_s"]
        self.t0 = time.perf_counter()
        self.stopped_early = False

    def checkpoint(self, epoch: int, wall: float) -> None:
        """Model, replay buffer, normaliser and this callback's state; the state file is last."""
        from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

        d = self.run_dir
        assert isinstance(self.model, OffPolicyAlgorithm)
        self.model.save(d / "sb3_model.tmp.zip")
        self.model.save_replay_buffer(d / "sb3_buffer.tmp.pkl")
        venv = self.model.get_vec_normalize_env()
        if venv is not None:
            venv.save(str(d / "sb3_vecnormalize.tmp.pkl"))
            (d / "sb3_vecnormalize.tmp.pkl").replace(d / "sb3_vecnormalize.pkl")
        (d / "sb3_model.tmp.zip").replace(d / "sb3_model.zip")
        (d / "sb3_buffer.tmp.pkl").replace(d / "sb3_buffer.pkl")
        state = {"epoch": epoch, "num_timesteps": self.num_timesteps, "wall_s": wall,
                 "eval_rng": self.rng.bit_generator.state}
        tmp = d / "sb3_state.json.tmp"
        tmp.write_text(json.dumps(state))
        tmp.replace(d / "sb3_state.json")

    def _on_step(self) -> bool:
        wall = self.wall0 + time.perf_counter() - self.t0
        over = self.max_s > 0 and wall >= self.max_s
        if self.num_timesteps % self.eval_every and not over:
            return True
        if over and self.num_timesteps % self.eval_every:
            self.checkpoint(self.num_timesteps // self.eval_every, wall)
            self.stopped_early = True
            return False
        venv = self.model.get_vec_normalize_env()
        succ, rets = [], []
        for _ in range(self.n_test):
            obs, _ = self.test_env.reset(seed=int(self.rng.integers(2**31 - 1)))
            ret, info = 0.0, dict[str, Any]()
            for _ in range(50):
                x = venv.normalize_obs(obs) if venv is not None else obs
                action, _ = self.model.predict(x, deterministic=True)
                obs, r, _, _, info = self.test_env.step(action)
                ret += float(r)
            succ.append(int(info["is_success"]))
            rets.append(ret)
        epoch = self.num_timesteps // self.eval_every
        wall = self.wall0 + time.perf_counter() - self.t0
        self.run_logger.log({"epoch": epoch, "episodes": self.num_timesteps // 50, "env_steps": self.num_timesteps,
                             "test/success_rate": sum(succ) / len(succ),
                             "test/successes": sum(succ), "test/episodes": len(succ),
                             "test/mean_return": float(np.mean(rets)), "time/wall_s": wall})
        over = self.max_s > 0 and wall >= self.max_s
        if over or (self.every and epoch % self.every == 0):
            self.checkpoint(epoch, wall)
        if over:
            self.stopped_early = True
            return False
        return True


def main() -> None:
    """Train an SB3 peer and log test success per 5,000 steps."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algo", choices=sorted(ALGOS), default="ddpg",
                   help="ddpg: the fair peer at baselines' schedule; tqc: RL-Zoo's tuned entry")
    p.add_argument("--env", default="FetchPush-v4")
    p.add_argument("--steps", type=int, default=750_000, help="total env steps of the run")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--run-dir", type=Path, required=True)
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--checkpoint-every", type=int, default=10,
                   help="save model, replay buffer and eval state every N epochs (0: never)")
    p.add_argument("--eval-every", type=int, default=EPOCH_STEPS,
                   help="env steps between evaluations (default: herrank's epoch of 5,000)")
    p.add_argument("--max-hours", type=float, default=0.0,
                   help="stop (with a checkpoint) once the run's wall-clock passes this (0: no cap)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    gym.register_envs(gymnasium_robotics)
    args.run_dir.mkdir(parents=True, exist_ok=True)
    venv = make_vec_env(args.env, args.seed, normalize=args.algo == "ddpg")
    state_file = args.run_dir / "sb3_state.json"
    module, cls_name = ALGOS[args.algo]
    if state_file.exists():  # resume
        cls = getattr(__import__(module), cls_name)
        state = json.loads(state_file.read_text())
        vn = args.run_dir / "sb3_vecnormalize.pkl"
        if vn.exists():
            from stable_baselines3.common.vec_env import VecNormalize

            venv = VecNormalize.load(str(vn), venv.venv)
        model = cls.load(args.run_dir / "sb3_model.zip", env=venv, device="cpu")
        model.load_replay_buffer(args.run_dir / "sb3_buffer.pkl")
        model.num_timesteps = state["num_timesteps"]
        logger = RunLogger(args.run_dir, resume_epoch=state["epoch"], tensorboard=False)
        print(f"resuming {args.run_dir} at epoch {state['epoch']} ({state['num_timesteps']} steps)")
    else:
        state = None
        TrainConfig(env_id=args.env, seed=args.seed, label=f"sb3-{args.algo}",
                    epochs=args.steps // args.eval_every).to_json(args.run_dir / "config.json")
        (args.run_dir / "sb3_settings.json").write_text(json.dumps(vars(args), default=str, indent=2))
        make = make_sb3_ddpg if args.algo == "ddpg" else make_zoo_tqc
        model = make(venv, seed=args.seed, learning_starts=100 if args.algo == "ddpg" else 1000)
        logger = RunLogger(args.run_dir, tensorboard=False)
    callback = EpochEval(args.env, logger, 10, args.seed, args.run_dir, args.checkpoint_every, state,
                         3600 * args.max_hours, args.eval_every)
    remaining = args.steps - model.num_timesteps
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=callback, reset_num_timesteps=state is None)
    if not callback.stopped_early and model.num_timesteps >= args.steps:
        (args.run_dir / "DONE").write_text(f"{model.num_timesteps}\n")
    logger.close()


if __name__ == "__main__":
    main()
