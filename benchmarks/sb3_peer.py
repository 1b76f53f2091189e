"""The Stable-Baselines3 peers of herrank, shared by the SB3 benchmarks.

Two peers:

- :func:`make_sb3_ddpg`: SB3 DDPG + HerReplayBuffer at herrank's ``baselines`` schedule, with
  the same semantics where SB3 offers them (the fair peer). See :data:`FAIR_PEER_TABLE`.
- :func:`make_zoo_tqc`: rl-baselines3-zoo's tuned FetchPush entry (TQC + HER), the peer a user
  would pick instead.

Both take an environment made by :func:`make_vec_env` (a ``DummyVecEnv`` of one env, wrapped in
``VecNormalize`` for DDPG).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

#: baselines' target update: ``target = 0.95 target + 0.05 main`` once per cycle of 40 updates.
POLYAK = 0.95
UPDATES_PER_CYCLE = 40
#: SB3 applies ``tau`` after every gradient step: the same decay per cycle needs this per step.
SB3_TAU = 1.0 - POLYAK ** (1.0 / UPDATES_PER_CYCLE)
#: The goal-env keys that SB3's ``MultiInputPolicy`` feeds its networks; all are normalised.
NORM_KEYS = ["observation", "achieved_goal", "desired_goal"]

#: What the fair SB3 DDPG peer gets, against herrank's ``baselines`` preset (one row a setting).
FAIR_PEER_TABLE: list[tuple[str, str, str]] = [
    ("networks", "3x256 ReLU actor and critic", "same (net_arch [256, 256, 256])"),
    ("batch, schedule", "256; 2 episodes then 40 updates", "same (train_freq 2 episodes, gradient_steps 40)"),
    ("HER", "future, k = 4 (t' > t)", "future, n_sampled_goal 4 (t' >= t, SB3's inclusive future)"),
    ("target update", "polyak 0.95 once per 40 updates", f"tau {SB3_TAU:.5f} after every update (same decay per cycle)"),
    ("normaliser", "running mean/std of obs and goal, clip 5", "VecNormalize(norm_obs, not reward) on the three obs keys, clip 5"),
    ("gamma, lr", "0.98, Adam 1e-3", "same"),
    ("exploration", "Gaussian 0.2 + 30 % uniform random actions", "Gaussian 0.2 only (SB3 has no random_eps): differs"),
    ("actor loss", "-Q + 1.0 * mean((pi/max_u)^2)", "-Q only (no action L2): differs"),
    ("target clip", "TD target clipped to [-50, 0]", "not clipped: differs"),
    ("threads", "as the run sets", "as the script sets (torch threads)"),
]


def make_vec_env(env_id: str, seed: int, normalize: bool) -> Any:  # noqa: ANN401 - SB3 type
    """One ``env_id`` env in a ``DummyVecEnv``, with SB3's observation normaliser if asked."""
    import gymnasium_robotics
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize

    gym.register_envs(gymnasium_robotics)
    venv: VecEnv = DummyVecEnv([lambda: gym.make(env_id)])
    venv.seed(seed)
    if normalize:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False, norm_obs_keys=NORM_KEYS,
                            clip_obs=5.0, gamma=0.98)
    return venv


def make_sb3_ddpg(env: Any, seed: int, learning_starts: int) -> Any:  # noqa: ANN401 - SB3 type
    """SB3 DDPG + HerReplayBuffer at baselines' single-worker schedule (:data:`FAIR_PEER_TABLE`).

    3x256 networks, batch 256, 2 episodes : 40 updates, HER future k=4, buffer 1e6, per-step
    ``tau`` = :data:`SB3_TAU`, gamma 0.98, Gaussian noise 0.2.
    """
    from stable_baselines3 import DDPG, HerReplayBuffer
    from stable_baselines3.common.noise import NormalActionNoise

    n = int(np.prod(env.action_space.shape or ()))
    return DDPG(
        "MultiInputPolicy", env, learning_rate=1e-3, buffer_size=1_000_000,
        learning_starts=learning_starts, batch_size=256, tau=SB3_TAU, gamma=0.98,
        train_freq=(2, "episode"), gradient_steps=UPDATES_PER_CYCLE,
        action_noise=NormalActionNoise(np.zeros(n), 0.2 * np.ones(n)),
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        policy_kwargs={"net_arch": [256, 256, 256]}, verbose=0, seed=seed, device="cpu",
    )


def make_zoo_tqc(env: Any, seed: int, learning_starts: int = 1000) -> Any:  # noqa: ANN401
    """rl-baselines3-zoo's ``FetchPush`` TQC + HER entry (``hyperparams/tqc.yml``).

    TQC (sb3-contrib), buffer 1e6, batch 2048, gamma 0.95, lr 1e-3, tau 0.05, HER future with
    4 sampled goals, 3x512 networks, 2 critics, one gradient step per env step.
    """
    from sb3_contrib import TQC
    from stable_baselines3 import HerReplayBuffer

    return TQC(
        "MultiInputPolicy", env, learning_rate=1e-3, buffer_size=1_000_000,
        learning_starts=learning_starts, batch_size=2048, tau=0.05, gamma=0.95,
        train_freq=1, gradient_steps=1,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        policy_kwargs={"net_arch": [512, 512, 512], "n_critics": 2}, verbose=0, seed=seed,
        device="cpu",
    )
