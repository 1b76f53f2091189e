"""The Stable-Baselines3 peer at herrank's baselines schedule, shared by the SB3 benchmarks."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


def make_sb3_ddpg(env: gym.Env, seed: int, learning_starts: int):  # noqa: ANN201 - SB3 type
    """SB3 DDPG + HerReplayBuffer: 3x256 nets, batch 256, 2 episodes : 40 updates, HER future k=4,
    buffer 1e6, tau 0.05 (= 1 - polyak), gamma 0.98, Gaussian noise 0.2."""
    from stable_baselines3 import DDPG, HerReplayBuffer
    from stable_baselines3.common.noise import NormalActionNoise

    n = int(np.prod(env.action_space.shape or ()))
    return DDPG(
        "MultiInputPolicy", env, learning_rate=1e-3, buffer_size=1_000_000,
        learning_starts=learning_starts, batch_size=256, tau=0.05, gamma=0.98,
        train_freq=(2, "episode"), gradient_steps=40,
        action_noise=NormalActionNoise(np.zeros(n), 0.2 * np.ones(n)),
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        policy_kwargs={"net_arch": [256, 256, 256]}, verbose=0, seed=seed, device="cpu",
    )
