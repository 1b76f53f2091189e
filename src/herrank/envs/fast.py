"""A faster, exact step for gymnasium-robotics' MuJoCo Fetch envs.

A stock Fetch step spends a large part of its time outside MuJoCo's substeps
(``benchmarks/env_step.py`` times both), much of it in Python helpers that look objects up by
name on every call (``mj_name2id``) and in ``rotations.mat2euler``, which evaluates both
branches of its formula with a dozen numpy calls on 0-d arrays. For one env,
:func:`speed_up_fetch` installs

* :class:`FastMujocoUtils`, a proxy for the ``mujoco_utils`` module (``env._utils``) whose
  helpers resolve each name once. ``robot_get_obs`` reads the robot joints' addresses with one
  fancy index (it looked up 15 joints by name and sliced ``qpos``/``qvel`` one by one, for the
  env to keep two values);
* a ``generate_mujoco_observations`` that is the env's own, line for line, except that it calls
  :func:`mat2euler`, which evaluates only the branch it returns.

Every number is the stock env's: the same float64 operations on the same values, in the same
order; ``tests/test_fast_env.py`` steps stock and patched envs side by side and compares
observations, rewards and infos exactly, and ``benchmarks/env_step.py`` times both.
"""

from __future__ import annotations

import types
from collections.abc import Sequence
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np

_EPS4 = np.finfo(float).eps * 4.0  # gymnasium_robotics.utils.rotations._EPS4


def mat2euler(mat: np.ndarray) -> np.ndarray:
    """``gymnasium_robotics.utils.rotations.mat2euler`` for one 3x3 matrix: the same values.

    The stock function computes both branches of each angle and picks one with ``np.where``;
    this one computes the branch it keeps, with the same ufuncs on the same float64 scalars.
    """
    m = np.asarray(mat, dtype=np.float64)
    if m.shape != (3, 3):
        from gymnasium_robotics.utils import rotations

        return rotations.mat2euler(m)  # type: ignore[no-any-return]
    cy = np.sqrt(m[2, 2] * m[2, 2] + m[1, 2] * m[1, 2])
    if cy > _EPS4:
        return np.array([-np.arctan2(m[1, 2], m[2, 2]), -np.arctan2(-m[0, 2], cy),
                         -np.arctan2(m[0, 1], m[0, 0])])
    return np.array([0.0, -np.arctan2(-m[0, 2], cy), -np.arctan2(-m[1, 0], m[1, 1])])


class FastMujocoUtils:
    """Stands in for ``gymnasium_robotics.utils.mujoco_utils`` in one env (``env._utils``).

    Helpers that look a site or joint up by name keep the id after the first call; anything
    asked of another model goes to the module. Everything not defined here is the module's.
    """

    def __init__(self, utils: ModuleType, model: Any, joint_names: Sequence[str]) -> None:
        import mujoco

        self._utils = utils
        self._model = model
        self._names = tuple(joint_names)
        robot = [n for n in joint_names if n.startswith("robot")]
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot]
        one_dof = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
        # robot_get_obs squeezes a (n, 1) array: for n >= 2 one-dof joints that is shape (n,).
        self.exact = len(ids) >= 2 and all(i >= 0 and model.jnt_type[i] in one_dof for i in ids)
        self._qpos = np.asarray(model.jnt_qposadr[ids] if ids else [], dtype=np.intp)
        self._qvel = np.asarray(model.jnt_dofadr[ids] if ids else [], dtype=np.intp)
        self._sites: dict[str, int] = {}
        self._joints: dict[str, tuple[int, int]] = {}
        self._welds = self._weld_pairs(model)

    @staticmethod
    def _weld_pairs(model: Any) -> list[tuple[int, int]] | None:
        """``(mocap id, welded body)`` per weld constraint, as ``reset_mocap2body_xpos`` finds them."""
        import mujoco

        if model.eq_type is None or model.eq_obj1id is None or model.eq_obj2id is None:
            return []
        pairs = []
        for eq_type, obj1, obj2 in zip(model.eq_type, model.eq_obj1id, model.eq_obj2id, strict=True):
            if eq_type != mujoco.mjtEq.mjEQ_WELD:
                continue
            mocap, body = model.body_mocapid[obj1], obj2
            if mocap == -1:
                mocap, body = model.body_mocapid[obj2], obj1
            if mocap == -1:
                return None  # the module asserts here; let it
            pairs.append((int(mocap), int(body)))
        return pairs

    def _site(self, name: str) -> int:
        sid = self._sites.get(name)
        if sid is None:
            import mujoco

            sid = mujoco.mj_name2id(self._model, mujoco.mjtObj.mjOBJ_SITE, name)
            assert sid != -1, f"Site with name '{name}' is not part of the model!"
            self._sites[name] = sid
        return sid

    def robot_get_obs(self, model: Any, data: Any, joint_names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """``mujoco_utils.robot_get_obs``: the robot joints' positions and velocities."""
        if model is self._model and self.exact and data.qpos is not None and tuple(joint_names) == self._names:
            return data.qpos[self._qpos], data.qvel[self._qvel]
        return self._utils.robot_get_obs(model, data, joint_names)  # type: ignore[no-any-return]

    def get_site_xpos(self, model: Any, data: Any, name: str) -> np.ndarray:
        """``mujoco_utils.get_site_xpos`` (a view of ``data.site_xpos``)."""
        if model is not self._model:
            return self._utils.get_site_xpos(model, data, name)  # type: ignore[no-any-return]
        return data.site_xpos[self._site(name)]  # type: ignore[no-any-return]

    def get_site_xmat(self, model: Any, data: Any, name: str) -> np.ndarray:
        """``mujoco_utils.get_site_xmat``."""
        if model is not self._model:
            return self._utils.get_site_xmat(model, data, name)  # type: ignore[no-any-return]
        return data.site_xmat[self._site(name)].reshape(3, 3)  # type: ignore[no-any-return]

    def get_site_xvelp(self, model: Any, data: Any, name: str) -> np.ndarray:
        """``mujoco_utils.get_site_xvelp``: the site Jacobian's translational part times qvel."""
        if model is not self._model:
            return self._utils.get_site_xvelp(model, data, name)  # type: ignore[no-any-return]
        return self._utils.get_site_jacp(model, data, self._site(name)) @ data.qvel  # type: ignore[no-any-return]

    def get_site_xvelr(self, model: Any, data: Any, name: str) -> np.ndarray:
        """``mujoco_utils.get_site_xvelr``: the site Jacobian's rotational part times qvel."""
        if model is not self._model:
            return self._utils.get_site_xvelr(model, data, name)  # type: ignore[no-any-return]
        return self._utils.get_site_jacr(model, data, self._site(name)) @ data.qvel  # type: ignore[no-any-return]

    def set_joint_qpos(self, model: Any, data: Any, name: str, value: Any) -> None:
        """``mujoco_utils.set_joint_qpos``."""
        if model is not self._model:
            self._utils.set_joint_qpos(model, data, name, value)
            return
        joint = self._joints.get(name)
        if joint is None:
            import mujoco

            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            assert jid != -1, f"Joint with name '{name}' is not part of the model!"
            kind = model.jnt_type[jid]
            ndim = {mujoco.mjtJoint.mjJNT_FREE: 7, mujoco.mjtJoint.mjJNT_BALL: 4}.get(kind, 1)
            assert ndim > 1 or kind in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
            joint = self._joints[name] = (int(model.jnt_qposadr[jid]), ndim)
        addr, ndim = joint
        value = np.array(value)
        if ndim > 1:
            assert value.shape == (ndim,), f"Value has incorrect shape {name}: {value}"
        data.qpos[addr:addr + ndim] = value

    def reset_mocap2body_xpos(self, model: Any, data: Any) -> None:
        """``mujoco_utils.reset_mocap2body_xpos``: mocap bodies onto the bodies welded to them."""
        if model is not self._model or self._welds is None:
            self._utils.reset_mocap2body_xpos(model, data)
            return
        for mocap, body in self._welds:
            data.mocap_pos[mocap][:] = data.xpos[body]
            data.mocap_quat[mocap][:] = data.xquat[body]

    def ctrl_set_action(self, model: Any, data: Any, action: np.ndarray) -> None:
        """``mujoco_utils.ctrl_set_action``: the actuators' part of the action into ``ctrl``."""
        if model is not self._model:
            self._utils.ctrl_set_action(model, data, action)
            return
        if model.nmocap > 0:
            action = action[model.nmocap * 7:]
        if len(data.ctrl) > 0:
            for i in range(action.shape[0]):
                if model.actuator_biastype[i] == 0:
                    data.ctrl[i] = action[i]
                else:
                    idx = model.jnt_qposadr[model.actuator_trnid[i, 0]]
                    data.ctrl[i] = data.qpos[idx] + action[i]

    def mocap_set_action(self, model: Any, data: Any, action: np.ndarray) -> None:
        """``mujoco_utils.mocap_set_action``: move the mocap bodies by the action's deltas."""
        if model is not self._model:
            self._utils.mocap_set_action(model, data, action)
            return
        if model.nmocap > 0:
            action = action[:model.nmocap * 7].reshape(model.nmocap, 7)
            self.reset_mocap2body_xpos(model, data)
            data.mocap_pos[:] = data.mocap_pos + action[:, :3]
            data.mocap_quat[:] = data.mocap_quat + action[:, 3:]

    def __getattr__(self, name: str) -> Any:
        return getattr(self._utils, name)


def _fetch_observations(self: Any) -> tuple[np.ndarray, ...]:
    """``MujocoFetchEnv.generate_mujoco_observations`` with :func:`mat2euler` (gymnasium-robotics
    1.4.2, ``envs/fetch/fetch_env.py``), bound to one env by :func:`speed_up_fetch`."""
    utils, model, data = self._utils, self.model, self.data
    grip_pos = utils.get_site_xpos(model, data, "robot0:grip")
    dt = self.n_substeps * model.opt.timestep
    grip_velp = utils.get_site_xvelp(model, data, "robot0:grip") * dt
    robot_qpos, robot_qvel = utils.robot_get_obs(model, data, self._model_names.joint_names)
    if self.has_object:
        object_pos = utils.get_site_xpos(model, data, "object0")
        object_rot = mat2euler(utils.get_site_xmat(model, data, "object0"))
        object_velp = utils.get_site_xvelp(model, data, "object0") * dt
        object_velr = utils.get_site_xvelr(model, data, "object0") * dt
        object_rel_pos = object_pos - grip_pos
        object_velp -= grip_velp
    else:
        object_pos = object_rot = object_velp = object_velr = object_rel_pos = np.zeros(0)
    gripper_state = robot_qpos[-2:]
    gripper_vel = robot_qvel[-2:] * dt
    return (grip_pos, object_pos, object_rel_pos, gripper_state, object_rot, object_velp,
            object_velr, grip_velp, gripper_vel)


def speed_up_fetch(env: gym.Env) -> bool:
    """Install :class:`FastMujocoUtils` (and, in a Fetch env, the faster observation) in ``env``.

    Returns whether it did: only for gymnasium-robotics MuJoCo robot envs. Envs of other kinds
    (herrank's own, mujoco-py ones) are left as they are, and so is a Fetch subclass that
    overrides ``generate_mujoco_observations``.
    """
    base = env.unwrapped
    utils = getattr(base, "_utils", None)
    names = getattr(getattr(base, "_model_names", None), "joint_names", None)
    if not isinstance(utils, ModuleType) or utils.__name__ != "gymnasium_robotics.utils.mujoco_utils":
        return False
    if names is None or not hasattr(base, "model"):
        return False
    proxy = FastMujocoUtils(utils, base.model, names)
    if not proxy.exact:
        return False
    base._utils = proxy  # type: ignore[attr-defined]
    from gymnasium_robotics.envs.fetch.fetch_env import MujocoFetchEnv
    from gymnasium_robotics.utils import rotations

    stock = MujocoFetchEnv.generate_mujoco_observations
    if (isinstance(base, MujocoFetchEnv) and type(base).generate_mujoco_observations is stock
            and stock.__module__ == "gymnasium_robotics.envs.fetch.fetch_env"
            and rotations.mat2euler.__module__ == "gymnasium_robotics.utils.rotations"):
        base.generate_mujoco_observations = types.MethodType(_fetch_observations, base)  # type: ignore[attr-defined]
    return True
