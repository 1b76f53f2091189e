"""AUBO-i5 door pushing: the paper's own task as a gymnasium GoalEnv (``herrank/AuboDoor-v0``).

A 6-DoF AUBO-i5 arm (kinematic chain from AUBO's URDF, see ``assets/aubo_door.xml``) on a static
mobile base pushes open a hinged door. Every reset moves the whole door frame so that the handle
lies uniformly in a 30 cm cube around a fixed centre, as in the paper.

Goal design (why HER relabelling means something here):
    ``achieved_goal`` is the current world position of the door handle and ``desired_goal`` is
    where the handle would be with the door opened to ``target_angle`` (0.3 rad, robosuite's
    success angle). The handle only moves when the arm pushes the door, so an episode's achieved
    goals trace the arc the door actually swept: relabelling with a later achieved goal teaches
    "push the door open by this much", and episodes that never touched the door relabel to the
    trivial "leave the door closed" goal (which is why the paper ranks and filters them). Success
    is ``||achieved - desired|| < distance_threshold`` (5 cm, as Fetch); with the handle 0.37 m
    from the hinge this is a hinge angle of roughly 0.16-0.44 rad, so every success is also
    "open by more than 0.05 rad" (the paper's group 0).

Control (Fetch-like): ``action[:3]`` in [-1, 1] is an end-effector displacement of at most 5 cm
per step (``action[3]`` is unused, kept so the action has Fetch's 4 dims). The displacement is
turned into joint targets by damped-least-squares IK on ``mj_jacSite`` (position first; holding the
tool pointing at the door is a secondary task in the position task's null space), scaled to 90 %
of the AUBO's joint speed limits, clipped to the +-3.05 rad joint ranges, and tracked by
per-joint position + velocity servos. One step is 20 physics steps of 2 ms (0.04 s, as Fetch).
See docs/door_env.md for the calibration and measured numbers.
"""

from __future__ import annotations

from herrank.core.runtime import headless_gl

headless_gl()  # before anything imports mujoco

import os  # noqa: E402
from collections.abc import Mapping  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium import spaces  # noqa: E402
from gymnasium_robotics.core import GoalEnv  # noqa: E402

#: The MJCF model of the arm, base and door.
ASSET_PATH = Path(__file__).resolve().parent / "assets" / "aubo_door.xml"

#: Arm joints, base to tool.
ARM_JOINTS = (
    "shoulder_joint",
    "upperArm_joint",
    "foreArm_joint",
    "wrist1_joint",
    "wrist2_joint",
    "wrist3_joint",
)
#: AUBO-i5 joint speed limits (rad/s): 3.14 for joints 1-3, 2.6 for joints 4-6.
JOINT_SPEED_LIMITS = np.array([3.14, 3.14, 3.14, 2.6, 2.6, 2.6])
#: The IK commands at most this fraction of the speed limits, leaving headroom for the servo.
SPEED_MARGIN = 0.9
#: Names of the cameras defined in the model.
CAMERAS = ("scene_cam", "ee_cam", "side_cam", "top_cam")
#: The joint servo's position reference is advanced this many times per control step.
SERVO_CHUNKS = 4
#: Largest end-effector displacement per step (m), as Fetch.
MAX_DISPLACEMENT = 0.05

# Layout of ``obs["observation"]`` (20 values).
OBS_EE_POS = slice(0, 3)
OBS_EE_VEL = slice(3, 6)
OBS_JOINTS = slice(6, 12)
OBS_HINGE = 12
OBS_HINGE_VEL = 13
OBS_HANDLE_POS = slice(14, 17)
OBS_EE_MINUS_HANDLE = slice(17, 20)
OBS_DIM = 20

#: The scripted policy stops pushing when hinge + _COAST_TIME * hinge speed reaches the target.
_COAST_TIME = 0.2
#: Scripted approach speed far from the stand-off point (m per step).
_APPROACH_SPEED = 0.05
#: Tool orientation the IK holds: tool axis (+z) along world +x, camera up (-y) along world +z.
_TOOL_ROT = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def goal_distance(goal_a: np.ndarray, goal_b: np.ndarray) -> np.ndarray:
    """Euclidean distance over the last axis (broadcasts over leading batch axes)."""
    return np.linalg.norm(np.asarray(goal_a) - np.asarray(goal_b), axis=-1)


class AuboDoorEnv(GoalEnv):
    """AUBO-i5 pushes open a hinged door; see the module docstring for the design.

    Args:
        render_mode: ``None`` or ``"rgb_array"`` (``render()`` then returns ``render_camera``'s
            image of ``camera``).
        gravity: ``False`` (default, as the paper: the real arm compensates gravity) or ``True``
            for -9.81 m/s^2 along z.
        target_angle: hinge angle (rad) whose handle position is the desired goal.
        distance_threshold: success radius around the desired handle position (m).
        cube_size: edge of the cube in which the door (and handle) position is sampled (m).
        camera: camera used by ``render()``: ``"scene_cam"`` or ``"ee_cam"``.
        width, height: size of ``render()`` images.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        render_mode: str | None = None,
        gravity: bool = False,
        target_angle: float = 0.3,
        distance_threshold: float = 0.05,
        cube_size: float = 0.3,
        camera: str = "scene_cam",
        width: int = 256,
        height: int = 256,
    ) -> None:
        if render_mode is not None and render_mode not in ("rgb_array",):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if camera not in CAMERAS:
            raise ValueError(f"unknown camera {camera!r}; choose from {', '.join(CAMERAS)}")
        self.render_mode = render_mode
        self.gravity = bool(gravity)
        self.target_angle = float(target_angle)
        self.distance_threshold = float(distance_threshold)
        self.cube_size = float(cube_size)
        self.camera = camera
        self.width = int(width)
        self.height = int(height)

        self.model = mujoco.MjModel.from_xml_path(str(ASSET_PATH))
        if self.gravity:
            self.model.opt.gravity[:] = (0.0, 0.0, -9.81)
        self.data = mujoco.MjData(self.model)
        self._ik_data = mujoco.MjData(self.model)
        self.frame_skip = 20
        self.dt = self.model.opt.timestep * self.frame_skip

        m = self.model
        self._arm_qadr = np.array([m.joint(j).qposadr[0] for j in ARM_JOINTS])
        self._arm_dof = np.array([m.joint(j).dofadr[0] for j in ARM_JOINTS])
        self._joint_range = np.array([m.joint(j).range for j in ARM_JOINTS])
        self._hinge_qadr = int(m.joint("door_hinge").qposadr[0])
        self._hinge_dof = int(m.joint("door_hinge").dofadr[0])
        self._ee_site = int(m.site("ee").id)
        self._handle_site = int(m.site("handle").id)
        self._frame_body = int(m.body("door_frame").id)
        self._home_key = int(m.key("home").id)
        #: Nominal door frame position: the centre of the sampling cube (shifted by the handle).
        self.door_centre = m.body_pos[self._frame_body].copy()
        self._jacp = np.zeros((3, m.nv))
        self._jacr = np.zeros((3, m.nv))
        self._vel = np.zeros(6)
        self._goal = np.zeros(3)
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}

        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        box = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float64)
        self.observation_space = spaces.Dict(
            {
                "observation": spaces.Box(-np.inf, np.inf, shape=(OBS_DIM,), dtype=np.float64),
                "achieved_goal": box,
                "desired_goal": spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float64),
            }
        )

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Put the arm at its home pose and the door (closed) at a random spot in the cube."""
        super().reset(seed=seed)
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self._home_key)
        half = 0.5 * self.cube_size
        offset = self.np_random.uniform(-half, half, size=3)
        m.body_pos[self._frame_body] = self.door_centre + offset
        d.ctrl[:6] = d.qpos[self._arm_qadr]
        d.ctrl[6:] = 0.0
        # Desired goal: the handle position with the door at target_angle.
        d.qpos[self._hinge_qadr] = self.target_angle
        mujoco.mj_kinematics(m, d)
        self._goal = d.site_xpos[self._handle_site].copy()
        d.qpos[self._hinge_qadr] = 0.0
        mujoco.mj_forward(m, d)
        return self._get_obs(), self._get_info()

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Move the tool tip by ``0.05 * action[:3]`` metres (via IK and joint servos)."""
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        if action.shape != (4,):
            raise ValueError(f"action must have shape (4,), got {action.shape}")
        d = self.data
        target = d.site_xpos[self._ee_site] + MAX_DISPLACEMENT * action[:3]
        q0 = d.qpos[self._arm_qadr].copy()
        dq = self._solve_ik(target) - q0
        # Servo along the straight joint-space path: the position reference advances in
        # SERVO_CHUNKS stages, the velocity reference is the path's constant joint speed.
        d.ctrl[6:] = dq / self.dt
        sub = self.frame_skip // SERVO_CHUNKS
        for k in range(1, SERVO_CHUNKS + 1):
            d.ctrl[:6] = q0 + dq * (k / SERVO_CHUNKS)
            mujoco.mj_step(self.model, d, nstep=sub)
        mujoco.mj_forward(self.model, d)
        obs = self._get_obs()
        info = self._get_info()
        reward = float(self.compute_reward(obs["achieved_goal"], self._goal, info))
        return obs, reward, False, False, info

    def compute_reward(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any = None
    ) -> np.ndarray:
        """Sparse reward, vectorised over leading axes: 0 within the threshold, else -1."""
        dist = goal_distance(achieved_goal, desired_goal)
        return -(dist > self.distance_threshold).astype(np.float64)

    def compute_terminated(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any = None
    ) -> bool:
        """Never terminates (episodes end by the 50-step time limit, as Fetch)."""
        return False

    def compute_truncated(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any = None
    ) -> bool:
        """Truncation is left to gymnasium's TimeLimit wrapper."""
        return False

    def render(self) -> np.ndarray | None:
        """Return an RGB image of ``self.camera`` when ``render_mode == "rgb_array"``."""
        if self.render_mode != "rgb_array":
            return None
        return self.render_camera(self.camera, self.width, self.height)

    def render_camera(self, name: str, width: int = 256, height: int = 256) -> np.ndarray:
        """Render camera ``name`` (one of :data:`CAMERAS`) headless, ``(h, w, 3)`` uint8."""
        if name not in CAMERAS:
            raise ValueError(f"unknown camera {name!r}; choose from {', '.join(CAMERAS)}")
        vis = self.model.vis.global_
        if not (0 < width <= vis.offwidth and 0 < height <= vis.offheight):
            raise ValueError(
                f"image size {width}x{height} outside 1..{vis.offwidth} x 1..{vis.offheight}"
            )
        key = (int(width), int(height))
        renderer = self._renderers.get(key)
        if renderer is None:
            headless_gl()
            try:
                renderer = mujoco.Renderer(self.model, height=key[1], width=key[0])
            except mujoco.FatalError as exc:
                raise RuntimeError(
                    "could not create an OpenGL context for rendering; for headless rendering "
                    "set MUJOCO_GL=egl (or osmesa) before anything imports mujoco "
                    f"(it was {os.environ.get('MUJOCO_GL')!r} here): {exc}"
                ) from exc
            self._renderers[key] = renderer
        renderer.update_scene(self.data, camera=name)
        return renderer.render().copy()

    def close(self) -> None:
        """Free the offscreen renderers."""
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()
        super().close()

    # ------------------------------------------------------------------ helpers
    @property
    def hinge_angle(self) -> float:
        """Current door hinge angle (rad, 0 = closed, positive = open away from the robot)."""
        return float(self.data.qpos[self._hinge_qadr])

    @property
    def joint_angles(self) -> np.ndarray:
        """Current arm joint angles (rad), base to tool."""
        return self.data.qpos[self._arm_qadr].copy()

    @property
    def joint_range(self) -> np.ndarray:
        """``(6, 2)`` joint position limits (rad)."""
        return self._joint_range.copy()

    def ee_position(self) -> np.ndarray:
        """World position of the tool tip (site ``ee``)."""
        return self.data.site_xpos[self._ee_site].copy()

    def handle_position(self) -> np.ndarray:
        """World position of the door handle (site ``handle``)."""
        return self.data.site_xpos[self._handle_site].copy()

    def _get_obs(self) -> dict[str, np.ndarray]:
        m, d = self.model, self.data
        ee = d.site_xpos[self._ee_site].copy()
        handle = d.site_xpos[self._handle_site].copy()
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, self._ee_site, self._vel, 0)
        obs = np.concatenate(
            [
                ee,
                self._vel[3:],
                d.qpos[self._arm_qadr],
                [d.qpos[self._hinge_qadr], d.qvel[self._hinge_dof]],
                handle,
                ee - handle,
            ]
        )
        return {"observation": obs, "achieved_goal": handle, "desired_goal": self._goal.copy()}

    def _get_info(self) -> dict[str, Any]:
        handle = self.data.site_xpos[self._handle_site]
        ee = self.data.site_xpos[self._ee_site]
        return {
            "is_success": float(goal_distance(handle, self._goal) < self.distance_threshold),
            "hinge_angle": float(self.data.qpos[self._hinge_qadr]),
            "ee_handle_distance": float(np.linalg.norm(ee - handle)),
        }

    def _solve_ik(
        self, target: np.ndarray, iters: int = 2, damping: float = 0.02, rot_gain: float = 0.5
    ) -> np.ndarray:
        """Joint targets that bring the tool tip to ``target`` (damped least squares).

        Position is the primary task; holding the tool orientation (pointing at the door) is a
        secondary task solved in the position task's null space, so it never costs position
        accuracy. Solved on a scratch copy of the state; the joint step is then scaled down
        uniformly (the Cartesian direction is kept) to respect the joint speed limits over one
        control step, and clipped to the joint ranges.
        """
        m, s = self.model, self._ik_data
        s.qpos[:] = self.data.qpos
        q0 = self.data.qpos[self._arm_qadr].copy()
        lo = self._joint_range[:, 0] + 0.01
        hi = self._joint_range[:, 1] - 0.01
        eye3 = np.eye(3)
        lam2 = damping**2
        for _ in range(iters):
            mujoco.mj_kinematics(m, s)
            mujoco.mj_comPos(m, s)
            mujoco.mj_jacSite(m, s, self._jacp, self._jacr, self._ee_site)
            jp = self._jacp[:, self._arm_dof]
            jr = self._jacr[:, self._arm_dof]
            pos_err = target - s.site_xpos[self._ee_site]
            rot = s.site_xmat[self._ee_site].reshape(3, 3)
            rot_err = 0.5 * np.cross(rot, _TOOL_ROT, axis=0).sum(axis=1)
            jp_pinv = jp.T @ np.linalg.inv(jp @ jp.T + lam2 * eye3)
            dq = jp_pinv @ pos_err
            null = np.eye(6) - jp_pinv @ jp
            jr_null = jr @ null
            dq += null @ (
                jr_null.T
                @ np.linalg.solve(jr_null @ jr_null.T + lam2 * eye3, rot_gain * rot_err - jr @ dq)
            )
            s.qpos[self._arm_qadr] = np.clip(s.qpos[self._arm_qadr] + dq, lo, hi)
        dq = s.qpos[self._arm_qadr] - q0
        scale = np.max(np.abs(dq) / (SPEED_MARGIN * JOINT_SPEED_LIMITS * self.dt))
        if scale > 1.0:
            dq /= scale
        return np.clip(q0 + dq, lo, hi)


def scripted_door_action(
    obs: Mapping[str, np.ndarray] | np.ndarray, target_angle: float = 0.3
) -> np.ndarray:
    """Hand-written policy: go in front of the handle, then push along the door normal.

    ``obs`` is the env's observation dict (or just its ``"observation"`` vector). The tool tip is
    first brought to a stand-off point 6 cm in front of the handle bar on the door's normal; once
    lined up (within 2 cm across the normal) it pushes into the door, slowing down as the hinge
    nears ``target_angle`` (the env's default desired opening), and holds still once the door,
    coasting included, will get there.
    """
    flat = np.asarray(obs["observation"] if isinstance(obs, Mapping) else obs, dtype=np.float64)
    hinge, hinge_vel = flat[OBS_HINGE], flat[OBS_HINGE_VEL]
    action = np.zeros(4, dtype=np.float32)
    remaining = target_angle - (hinge + _COAST_TIME * max(hinge_vel, 0.0))
    if remaining <= 0.01:
        return action
    ee = flat[OBS_EE_POS]
    handle = flat[OBS_HANDLE_POS]
    push_dir = np.array([np.cos(hinge), np.sin(hinge), 0.0])  # into the door
    rel = ee - (handle - 0.06 * push_dir)
    along = float(rel @ push_dir)
    across = rel - along * push_dir
    if np.linalg.norm(across) > 0.02 or along < -0.02:
        # Approach the stand-off point, slowing down on the way in so as not to hit the door.
        dist = float(np.linalg.norm(rel))
        move = -rel * min(1.0, _APPROACH_SPEED / dist) if dist > 0.1 else -0.5 * rel
    else:
        # Push, correcting any drift across the normal, gentler as the target angle nears.
        speed = MAX_DISPLACEMENT * float(np.clip(remaining / 0.3, 0.1, 0.25))
        move = -across + speed * push_dir
    move = move / MAX_DISPLACEMENT
    peak = float(np.abs(move).max())
    if peak > 1.0:
        move = move / peak
    action[:3] = move
    return action


def push_handle(env: AuboDoorEnv, force: float, seconds: float) -> float:
    """Reset (seed 0), push the handle along +x with ``force`` N for ``seconds``, let the door
    coast to rest for 2 s, and return the final hinge angle (rad): the door calibration probe."""
    m, d = env.model, env.data
    door = m.body("door").id
    env.reset(seed=0)
    point = env.handle_position()
    for _ in range(int(seconds / m.opt.timestep)):
        d.qfrc_applied[:] = 0.0
        mujoco.mj_applyFT(m, d, np.array([force, 0.0, 0.0]), np.zeros(3), point, door, d.qfrc_applied)
        mujoco.mj_step(m, d)
    d.qfrc_applied[:] = 0.0
    mujoco.mj_step(m, d, nstep=1000)
    return float(env.hinge_angle)
