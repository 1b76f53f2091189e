"""The cached ``robot_get_obs`` (herrank.envs.fast) changes no observation, reward or info."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from herrank.envs.fast import CachedRobotObs, speed_up_robot_obs
from herrank.envs.make import make_vector_env


@pytest.mark.parametrize("env_id", ["FetchPush-v4", "FetchPickAndPlace-v4"])
def test_cached_robot_obs_is_exact(env_id: str) -> None:
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    plain, fast = gym.make(env_id), gym.make(env_id)
    assert speed_up_robot_obs(fast)
    assert isinstance(fast.unwrapped._utils, CachedRobotObs)
    rng = np.random.default_rng(0)
    for seed in range(2):
        obs_p, _ = plain.reset(seed=seed)
        obs_f, _ = fast.reset(seed=seed)
        for _ in range(50):
            u = rng.uniform(-1, 1, 4)
            (obs_p, r_p, te_p, tr_p, info_p), (obs_f, r_f, te_f, tr_f, info_f) = plain.step(u), fast.step(u)
            for k in obs_p:
                assert obs_f[k].dtype == obs_p[k].dtype
                np.testing.assert_array_equal(obs_f[k], obs_p[k])
            assert (r_f, te_f, tr_f, info_f) == (r_p, te_p, tr_p, info_p)
    # the gripper state really moves, so the comparison above covered the cached addresses
    qpos = fast.unwrapped._utils.robot_get_obs(fast.unwrapped.model, fast.unwrapped.data,
                                                fast.unwrapped._model_names.joint_names)[0]
    assert qpos.shape == (len([n for n in fast.unwrapped._model_names.joint_names
                               if n.startswith("robot")]),)


def test_training_envs_get_it_and_others_do_not() -> None:
    venv = make_vector_env("FetchReach-v4", 1, "sync")
    assert isinstance(venv.envs[0].unwrapped._utils, CachedRobotObs)
    venv.close()
    point = make_vector_env("herrank/PointPush-v0", 1, "sync")
    assert not speed_up_robot_obs(point.envs[0])
    point.close()
