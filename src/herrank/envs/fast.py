"""A faster, exact ``robot_get_obs`` for gymnasium-robotics' MuJoCo robot envs (the Fetch tasks).

Every Fetch step builds its observation with ``mujoco_utils.robot_get_obs``, which looks up each
of the robot's joints by name (``mj_name2id``) and slices ``qpos``/``qvel`` one joint at a time,
only for the Fetch env to keep the last two (the gripper); ``benchmarks/env_step.py`` times a
FetchPush step with and without the cache. :func:`speed_up_robot_obs` gives one env a proxy
for the ``mujoco_utils`` module whose ``robot_get_obs`` reads the same addresses, resolved once,
with one fancy index: the same float64 values in the same shape. Everything else is the module's.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np


class CachedRobotObs:
    """Stands in for ``gymnasium_robotics.utils.mujoco_utils`` in one env (``env._utils``)."""

    def __init__(self, utils: ModuleType, model: Any, joint_names: Sequence[str]) -> None:
        import mujoco

        self._utils = utils
        self._names = tuple(joint_names)
        robot = [n for n in joint_names if n.startswith("robot")]
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot]
        one_dof = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
        # robot_get_obs squeezes a (n, 1) array: for n >= 2 one-dof joints that is shape (n,).
        self.exact = len(ids) >= 2 and all(i >= 0 and model.jnt_type[i] in one_dof for i in ids)
        self._qpos = np.asarray(model.jnt_qposadr[ids] if ids else [], dtype=np.intp)
        self._qvel = np.asarray(model.jnt_dofadr[ids] if ids else [], dtype=np.intp)

    def robot_get_obs(self, model: Any, data: Any, joint_names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """``mujoco_utils.robot_get_obs``: the robot joints' positions and velocities."""
        if self.exact and data.qpos is not None and tuple(joint_names) == self._names:
            return data.qpos[self._qpos], data.qvel[self._qvel]
        return self._utils.robot_get_obs(model, data, joint_names)  # type: ignore[no-any-return]

    def __getattr__(self, name: str) -> Any:
        return getattr(self._utils, name)


def speed_up_robot_obs(env: gym.Env) -> bool:
    """Install :class:`CachedRobotObs` in ``env`` if it is a gymnasium-robotics MuJoCo robot env.

    Returns whether it did. Envs of other kinds (herrank's own, mujoco-py ones) are left as
    they are.
    """
    base = env.unwrapped
    utils = getattr(base, "_utils", None)
    names = getattr(getattr(base, "_model_names", None), "joint_names", None)
    if not isinstance(utils, ModuleType) or utils.__name__ != "gymnasium_robotics.utils.mujoco_utils":
        return False
    if names is None or not hasattr(base, "model"):
        return False
    proxy = CachedRobotObs(utils, base.model, names)
    if not proxy.exact:
        return False
    base._utils = proxy  # type: ignore[attr-defined]
    return True
