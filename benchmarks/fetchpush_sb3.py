"""Stable-Baselines3 DDPG + HerReplayBuffer on FetchPush-v4 at herrank's baselines schedule.

Same networks (3x256), batch 256, 2 episodes then 40 gradient steps, HER future k=4, buffer 1e6,
tau 0.05, gamma 0.98, Gaussian noise 0.2, one env, one torch thread. Every 5,000 env steps
(one herrank epoch of 100 episodes) it runs 10 deterministic test episodes and appends a row to
``RUN_DIR/progress.csv`` in herrank's format, so ``herrank plot`` draws it beside herrank runs.

    python benchmarks/fetchpush_sb3.py --steps 750000 --seed 0 --run-dir runs/fetchpush/sb3-ddpg-her/seed0
    python benchmarks/fetchpush_sb3.py --steps 750000 --run-dir runs/fetchpush/sb3-ddpg-her/seed0 --resume

Every ``--checkpoint-every`` epochs it saves the model, the replay buffer and the evaluation
state, so a run of 150 epochs can be spread over several sessions (exploration noise and
SB3's own RNG are not restored bit for bit on resume).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import gymnasium_robotics
import numpy as np
import torch
from sb3_peer import make_sb3_ddpg
from stable_baselines3.common.callbacks import BaseCallback

from herrank.config import TrainConfig
from herrank.logger import RunLogger

EPOCH_STEPS = 5000


class EpochEval(BaseCallback):
    """Deterministic test episodes every ``EPOCH_STEPS`` env steps, logged like herrank."""

    def __init__(self, env_id: str, logger: RunLogger, n_test: int, seed: int, run_dir: Path,
                 every: int, state: dict | None = None) -> None:
        super().__init__()
        self.test_env = gym.make(env_id)
        self.run_logger, self.n_test, self.rng = logger, n_test, np.random.default_rng(seed + 10_000)
        self.run_dir, self.every = run_dir, every
        self.wall0 = 0.0
        if state is not None:
            self.rng.bit_generator.state = state["eval_rng"]
            self.wall0 = state["wall_s"]
        self.t0 = time.perf_counter()

    def checkpoint(self, epoch: int, wall: float) -> None:
        """Model, replay buffer and this callback's state; the state file is written last."""
        model_tmp = self.run_dir / "sb3_model.tmp.zip"
        self.model.save(model_tmp)
        self.model.save_replay_buffer(self.run_dir / "sb3_buffer.tmp.pkl")
        model_tmp.replace(self.run_dir / "sb3_model.zip")
        (self.run_dir / "sb3_buffer.tmp.pkl").replace(self.run_dir / "sb3_buffer.pkl")
        state = {"epoch": epoch, "num_timesteps": self.num_timesteps, "wall_s": wall,
                 "eval_rng": self.rng.bit_generator.state}
        tmp = self.run_dir / "sb3_state.json.tmp"
        tmp.write_text(json.dumps(state))
        tmp.replace(self.run_dir / "sb3_state.json")

    def _on_step(self) -> bool:
        if self.num_timesteps % EPOCH_STEPS:
            return True
        succ, rets = [], []
        for _ in range(self.n_test):
            obs, _ = self.test_env.reset(seed=int(self.rng.integers(2**31 - 1)))
            ret, info = 0.0, {}
            for _ in range(50):
                action, _ = self.model.predict(obs, deterministic=True)
                obs, r, _, _, info = self.test_env.step(action)
                ret += float(r)
            succ.append(float(info["is_success"]))
            rets.append(ret)
        epoch = self.num_timesteps // EPOCH_STEPS
        wall = self.wall0 + time.perf_counter() - self.t0
        self.run_logger.log({"epoch": epoch, "episodes": epoch * 100, "env_steps": self.num_timesteps,
                             "test/success_rate": float(np.mean(succ)), "test/mean_return": float(np.mean(rets)),
                             "time/wall_s": wall})
        if self.every and epoch % self.every == 0:
            self.checkpoint(epoch, wall)
        return True


def main() -> None:
    """Train SB3 and log test success per 5,000 steps."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=300_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--run-dir", type=Path, required=True)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--checkpoint-every", type=int, default=10,
                   help="save model, replay buffer and eval state every N epochs (0: never)")
    p.add_argument("--resume", action="store_true",
                   help="continue from RUN_DIR's last checkpoint (CSV rows after it are dropped)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    gym.register_envs(gymnasium_robotics)
    args.run_dir.mkdir(parents=True, exist_ok=True)
    env = gym.make("FetchPush-v4")
    state_file = args.run_dir / "sb3_state.json"
    if args.resume:
        from stable_baselines3 import DDPG

        if not state_file.exists():
            raise SystemExit(f"fetchpush_sb3: error: no checkpoint in {args.run_dir} to resume")
        state = json.loads(state_file.read_text())
        model = DDPG.load(args.run_dir / "sb3_model.zip", env=env, device="cpu")
        model.load_replay_buffer(args.run_dir / "sb3_buffer.pkl")
        model.num_timesteps = state["num_timesteps"]
        logger = RunLogger(args.run_dir, resume_epoch=state["epoch"], tensorboard=False)
    else:
        state = None
        TrainConfig(env_id="FetchPush-v4", seed=args.seed, label="sb3-ddpg-her",
                    epochs=args.steps // EPOCH_STEPS).to_json(args.run_dir / "config.json")
        (args.run_dir / "sb3_settings.json").write_text(json.dumps(vars(args), default=str, indent=2))
        model = make_sb3_ddpg(env, seed=args.seed, learning_starts=100)
        logger = RunLogger(args.run_dir, tensorboard=False)
    callback = EpochEval("FetchPush-v4", logger, 10, args.seed, args.run_dir, args.checkpoint_every, state)
    remaining = args.steps - model.num_timesteps
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=callback, reset_num_timesteps=state is None)
    logger.close()


if __name__ == "__main__":
    main()
