"""The faster Fetch step (herrank.envs.fast) changes no observation, reward or info."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from herrank.envs.fast import FastMujocoUtils, mat2euler, speed_up_fetch
from herrank.envs.make import make_vector_env


@pytest.mark.parametrize("env_id", ["FetchPush-v4", "FetchPickAndPlace-v4", "FetchReach-v4",
                                    "FetchSlide-v4"])
def test_fast_fetch_step_is_exact(env_id: str) -> None:
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    plain, fast = gym.make(env_id), gym.make(env_id)
    assert speed_up_fetch(fast)
    assert isinstance(fast.unwrapped._utils, FastMujocoUtils)
    assert "generate_mujoco_observations" in vars(fast.unwrapped)
    rng = np.random.default_rng(0)
    moved = False
    for seed in range(2):
        obs_p, _ = plain.reset(seed=seed)
        obs_f, _ = fast.reset(seed=seed)
        first = obs_f["observation"].copy()
        for k in obs_p:
            np.testing.assert_array_equal(obs_f[k], obs_p[k])
        for _ in range(50):
            u = rng.uniform(-1, 1, 4)
            (obs_p, r_p, te_p, tr_p, info_p), (obs_f, r_f, te_f, tr_f, info_f) = plain.step(u), fast.step(u)
            for k in obs_p:
                assert obs_f[k].dtype == obs_p[k].dtype
                np.testing.assert_array_equal(obs_f[k], obs_p[k])
            assert (r_f, te_f, tr_f, info_f) == (r_p, te_p, tr_p, info_p)
        moved |= not np.array_equal(first, obs_f["observation"])
        # the sim state itself, not only what the observation shows
        for field in ("qpos", "qvel", "mocap_pos", "mocap_quat", "ctrl"):
            np.testing.assert_array_equal(getattr(fast.unwrapped.data, field),
                                          getattr(plain.unwrapped.data, field))
    assert moved
    # the robot_get_obs cache covers every robot joint
    qpos = fast.unwrapped._utils.robot_get_obs(fast.unwrapped.model, fast.unwrapped.data,
                                                fast.unwrapped._model_names.joint_names)[0]
    assert qpos.shape == (len([n for n in fast.unwrapped._model_names.joint_names
                               if n.startswith("robot")]),)


def test_mat2euler_matches_gymnasium_robotics_bit_for_bit() -> None:
    from gymnasium_robotics.utils import rotations

    rng = np.random.default_rng(0)
    mats = [rotations.quat2mat(q / np.linalg.norm(q)) for q in rng.normal(size=(2000, 4))]
    # gimbal lock (cy <= eps) takes the other branch
    mats += [rotations.euler2mat(np.array([a, s * np.pi / 2, b]))
             for a, b in rng.uniform(-3, 3, (50, 2)) for s in (-1, 1)]
    mats += [np.eye(3), -np.eye(3), np.zeros((3, 3))]
    for m in mats:
        ref = rotations.mat2euler(m)
        out = mat2euler(m)
        assert out.dtype == ref.dtype and out.shape == ref.shape
        np.testing.assert_array_equal(out.view(np.int64), ref.view(np.int64))  # bits, signed zeros too
    batch = np.stack(mats[:5])  # anything but one matrix goes to the stock function
    np.testing.assert_array_equal(mat2euler(batch), rotations.mat2euler(batch))


def test_training_envs_get_it_and_others_do_not() -> None:
    venv = make_vector_env("FetchReach-v4", 1, "sync")
    assert isinstance(venv.envs[0].unwrapped._utils, FastMujocoUtils)
    venv.close()
    point = make_vector_env("herrank/PointPush-v0", 1, "sync")
    assert not speed_up_fetch(point.envs[0])
    point.close()


def test_no_fast_env_switch_trains_the_same_numbers(tmp_path) -> None:
    """``--no-fast-env`` (the stock gymnasium-robotics step) against the default: every logged
    value but timings is the same."""
    from herrank.config import TrainConfig
    from herrank.logger import read_progress
    from herrank.train import Trainer

    rows = {}
    for fast in (True, False):
        cfg = TrainConfig(env_id="FetchPush-v4", epochs=1, n_cycles=2, n_batches=5, batch_size=64,
                          hidden=32, n_test_rollouts=2, fast_env=fast)
        tr = Trainer(cfg, tmp_path / str(fast), progress=False, tensorboard=False)
        try:
            assert tr.worker is not None
            tr.run()
        finally:
            tr.close()
        rows[fast] = [{k: v for k, v in r.items() if not k.startswith(("time/", "sys/"))}
                      for r in read_progress(tmp_path / str(fast) / "progress.csv")]
    assert rows[True] == rows[False]
