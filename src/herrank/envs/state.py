"""Save and restore the simulator state of an episode's end, so it can be rendered later.

A *sim state* is one flat float64 vector per episode: enough to put a fresh copy of the env back
into the final state of a training episode and render it (the ER-CNN data set, Algorithm 2 of
the paper, and the CNN ranker both do this). Layouts:

* ``herrank/AuboDoor-v0``: ``qpos, qvel, door frame position (3), desired goal (3),
  achieved goal at reset (3)`` (the door frame moves every reset, so it is part of the state).
* gymnasium-robotics Fetch: ``qpos, qvel, mocap pos (3 per mocap), mocap quat (4 per mocap),
  desired goal (3), achieved goal at reset (3)`` (the object's start position lets a renderer
  show where the object began, so "moved the object" is visible in one image).

:class:`SimStateInfo` adds the vector to the ``info`` of an episode's last step, so rollouts from
any vector env (worker processes included) carry it home in ``Episodes.final_info["sim_state"]``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

#: ``info`` key (and ``Episodes.final_info`` key) of the sim state.
SIM_STATE_KEY = "sim_state"


def _model_data(env: gym.Env) -> tuple[Any, Any]:
    u = env.unwrapped
    model, data = getattr(u, "model", None), getattr(u, "data", None)
    if not isinstance(model, mujoco.MjModel) or not isinstance(data, mujoco.MjData):
        raise TypeError(f"{type(u).__name__} is not a MuJoCo env with model and data")
    return model, data


def _is_door(env: gym.Env) -> bool:
    from herrank.envs.door import AuboDoorEnv

    return isinstance(env.unwrapped, AuboDoorEnv)


def supports_sim_state(env: gym.Env) -> bool:
    """True for the door env and MuJoCo robot envs with a ``goal`` (the Fetch tasks)."""
    try:
        _model_data(env)
    except TypeError:
        return False
    return _is_door(env) or hasattr(env.unwrapped, "goal")


def get_sim_state(env: gym.Env, start_goal: np.ndarray) -> np.ndarray:
    """The flat state of ``env`` now; ``start_goal`` is the achieved goal at the episode's reset."""
    model, data = _model_data(env)
    u = env.unwrapped
    if _is_door(env):
        extra = [model.body_pos[u._frame_body], u._goal]  # type: ignore[attr-defined]
    else:
        extra = [data.mocap_pos.ravel(), data.mocap_quat.ravel(), np.asarray(u.goal)]  # type: ignore[attr-defined]
    return np.concatenate([data.qpos, data.qvel, *extra, np.asarray(start_goal, np.float64).ravel()])


def sim_state_size(env: gym.Env) -> int:
    """Length of :func:`get_sim_state`'s vector for ``env``."""
    model, _ = _model_data(env)
    extra = 6 if _is_door(env) else 7 * model.nmocap + 3
    return int(model.nq + model.nv + extra + 3)


def set_sim_state(env: gym.Env, state: np.ndarray) -> np.ndarray:
    """Put ``env`` into ``state`` (from :func:`get_sim_state`); returns the start achieved goal."""
    model, data = _model_data(env)
    state = np.asarray(state, dtype=np.float64).ravel()
    if state.size != sim_state_size(env):
        raise ValueError(f"sim state has {state.size} values, {type(env.unwrapped).__name__} "
                         f"needs {sim_state_size(env)}")
    nq, nv = model.nq, model.nv
    data.qpos[:] = state[:nq]
    data.qvel[:] = state[nq:nq + nv]
    rest = state[nq + nv:]
    u = env.unwrapped
    if _is_door(env):
        model.body_pos[u._frame_body] = rest[0:3]  # type: ignore[attr-defined]
        u._goal = rest[3:6].copy()  # type: ignore[attr-defined]
        mujoco.mj_forward(model, data)
    else:
        k = model.nmocap
        data.mocap_pos[:] = rest[:3 * k].reshape(k, 3)
        data.mocap_quat[:] = rest[3 * k:7 * k].reshape(k, 4)
        u.goal = rest[7 * k:7 * k + 3].copy()  # type: ignore[attr-defined]
        mujoco.mj_forward(model, data)
        render_callback = getattr(u, "_render_callback", None)
        if callable(render_callback):
            render_callback()  # moves the target marker to the goal
    return rest[-3:].copy()


class SimStateInfo(gym.Wrapper):
    """Adds ``info["sim_state"]`` (see the module docstring) on steps that end an episode.

    Put it outside ``TimeLimit`` so it sees the truncation.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        if not supports_sim_state(env):
            raise TypeError(f"{type(env.unwrapped).__name__} has no sim state herrank can save")
        self._start_goal = np.zeros(3)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Reset and remember the starting achieved goal."""
        obs, info = self.env.reset(**kwargs)
        self._start_goal = np.asarray(obs["achieved_goal"], dtype=np.float64).copy()
        return obs, info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        """Step; on the last step add the sim state to ``info``."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            info = {**info, SIM_STATE_KEY: get_sim_state(self.env, self._start_goal)}
        return obs, reward, terminated, truncated, info
