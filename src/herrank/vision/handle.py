"""Door-handle detection data: ground-truth labels from the simulator, frame generation, and the
domain-randomised "outside" scene.

Labels come from segmentation rendering of the end-effector camera (``ee_cam``): the handle's
three geoms (group 1 in ``aubo_door.xml``) are counted twice, once in the full scene (what is
*visible*, occlusion included) and once with every other geom hidden (its *full* projected area).
A frame is ``handle`` (1) when at least ``min_pixels`` of the handle are visible, at least
``min_fraction`` of its projected area is unoccluded and its centre projects inside the frame; it
is ``no_handle`` (0) when fewer than ``max_negative_pixels`` are visible; anything in between
(a small, cut or mostly hidden handle) is *ambiguous* (-1) and left out of data sets and of
online training. The handle's projected pixel position and depth are recorded too, as
evidence in the manifest.
"""

from __future__ import annotations

from herrank.core.runtime import headless_gl

headless_gl()  # before anything imports mujoco


import copy  # noqa: E402
from collections.abc import Callable, Iterator  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from typing import Any  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from herrank.errors import UsageError  # noqa: E402

#: The geoms that make up the handle (group 1 in the MJCF).
HANDLE_GEOMS = ("handle_post_top", "handle_post_bottom", "handle_bar")
HANDLE_GROUP = 1
#: Class names, index = label.
CLASS_NAMES = ("no_handle", "handle")
AMBIGUOUS = -1
#: Manifest columns of the labelling evidence.
EVIDENCE_FIELDS = ("label", "visible_px", "full_px", "visible_frac", "u", "v", "depth", "in_fov")


@dataclass(frozen=True)
class LabelRule:
    """When a frame counts as showing the handle (pixel counts are at the render size)."""

    min_pixels: int = 600
    min_fraction: float = 0.5
    max_negative_pixels: int = 10
    require_centre: bool = True

    def label(self, visible_px: int, full_px: int, in_fov: bool = True) -> int:
        """1 (handle), 0 (no handle) or -1 (ambiguous: small, cut by the frame or hidden)."""
        frac = visible_px / full_px if full_px else 0.0
        if (visible_px >= self.min_pixels and frac >= self.min_fraction
                and (in_fov or not self.require_centre)):
            return 1
        if visible_px < self.max_negative_pixels:
            return 0
        return AMBIGUOUS


def check_camera(model: mujoco.MjModel, camera: str) -> int:
    """The camera's id, or a one-line error naming the cameras the model has."""
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cid < 0:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise UsageError(f"the env has no camera {camera!r}; it has {', '.join(names) or 'none'}")
    return int(cid)


class HandleLabeler:
    """Ground-truth handle visibility for one camera of a door model, by segmentation.

    Args:
        model: the door env's ``MjModel`` (or a domain-randomised copy with the same geoms).
        size: render width and height (pixels); labels are computed at this size.
        camera: camera name.
        rule: the labelling thresholds.
    """

    def __init__(self, model: mujoco.MjModel, size: int = 256, camera: str = "ee_cam",
                 rule: LabelRule | None = None) -> None:
        self.model = model
        self.size = int(size)
        self.camera = camera
        self.cam_id = check_camera(model, camera)
        self.rule = rule or LabelRule()
        self.geom_ids = np.array([model.geom(n).id for n in HANDLE_GEOMS])
        self._handle_site = int(model.site("handle").id)
        self._renderer = mujoco.Renderer(model, height=self.size, width=self.size)
        self._renderer.enable_segmentation_rendering()
        self._all = mujoco.MjvOption()
        self._only = mujoco.MjvOption()
        self._only.geomgroup[:] = 0
        self._only.geomgroup[HANDLE_GROUP] = 1
        for g in self.geom_ids:
            if model.geom_group[g] != HANDLE_GROUP:
                raise ValueError(f"handle geom {model.geom(int(g)).name} must be in group {HANDLE_GROUP}")

    def _count(self, data: mujoco.MjData, option: mujoco.MjvOption) -> int:
        self._renderer.update_scene(data, camera=self.cam_id, scene_option=option)
        seg = self._renderer.render()
        hit = np.isin(seg[..., 0], self.geom_ids) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))
        return int(hit.sum())

    def project(self, data: mujoco.MjData) -> tuple[float, float, float]:
        """Pixel ``(u, v)`` (column, row from the top left) and depth (m) of the handle centre."""
        c = data.cam_xpos[self.cam_id]
        rot = data.cam_xmat[self.cam_id].reshape(3, 3)
        p = rot.T @ (data.site_xpos[self._handle_site] - c)
        depth = float(-p[2])  # MuJoCo cameras look along their -z axis
        f = 0.5 * self.size / np.tan(np.deg2rad(self.model.cam_fovy[self.cam_id]) / 2)
        if depth <= 1e-6:
            return float("nan"), float("nan"), depth
        return 0.5 * self.size + f * p[0] / depth, 0.5 * self.size - f * p[1] / depth, depth

    def evidence(self, data: mujoco.MjData) -> dict[str, Any]:
        """Label plus the evidence behind it (see :data:`EVIDENCE_FIELDS`)."""
        visible = self._count(data, self._all)
        full = self._count(data, self._only)
        u, v, depth = self.project(data)
        in_fov = bool(depth > 0 and 0 <= u < self.size and 0 <= v < self.size)
        return {"label": self.rule.label(visible, full, in_fov), "visible_px": visible, "full_px": full,
                "visible_frac": round(visible / full, 4) if full else 0.0,
                "u": round(u, 2), "v": round(v, 2), "depth": round(depth, 4), "in_fov": int(in_fov)}

    def close(self) -> None:
        """Free the renderer."""
        self._renderer.close()


def place_tool(env: Any, target: np.ndarray, iters: int = 80, tol: float = 2e-3) -> float:
    """Teleport the door env's tool tip to ``target`` (kinematics only: repeated IK, no physics)
    and make the joint servos hold it there; returns the remaining position error (m)."""
    u = env.unwrapped
    m, d = u.model, u.data
    err = float("inf")
    for _ in range(iters):
        q = u._solve_ik(np.asarray(target, np.float64))
        d.qpos[u._arm_qadr] = q
        mujoco.mj_kinematics(m, d)
        err = float(np.linalg.norm(d.site_xpos[u._ee_site] - target))
        if err < tol:
            break
    d.qvel[:] = 0.0
    d.ctrl[:6] = d.qpos[u._arm_qadr]
    d.ctrl[6:] = 0.0
    mujoco.mj_forward(m, d)
    return err


#: Where approach episodes start, relative to the handle (m): in front of the door (-x), anywhere
#: across it and above or below, so that many starts do not see the handle.
START_BOX = ((-0.55, -0.5, -0.45), (-0.12, 0.5, 0.45))


def random_start(env: Any, rng: np.random.Generator, box: tuple = START_BOX) -> np.ndarray:
    """Place the tool at a uniformly random point of ``box`` around the handle; returns it."""
    lo, hi = np.asarray(box[0]), np.asarray(box[1])
    target = env.unwrapped.handle_position() + rng.uniform(lo, hi)
    place_tool(env, target)
    return target


# --------------------------------------------------------------------------- domain randomisation
#: Procedural texture kinds for doors, walls and floors.
_BUILTINS = ("checker", "gradient", "flat")


class DomainRandomizer:
    """A door scene whose look is re-randomised for every frame: the "outside" stand-in set.

    It compiles its own copy of the door model (same joints, so any door env state can be copied
    into it) with walls around the door frame, a bank of procedural textures and extra lights, then
    per frame draws: door, wall, frame, floor and handle materials and colours; the handle bar's
    shape (box, capsule, cylinder, ellipsoid), thickness and length, with or without its posts;
    light positions, colours and the headlight; the camera's field of view; and afterwards camera
    noise (Gaussian noise, blur, gain and gamma).
    """

    def __init__(self, seed: int = 0, n_textures: int = 24, size: int = 256,
                 camera: str = "ee_cam", rule: LabelRule | None = None) -> None:
        from herrank.envs.door import ASSET_PATH

        rng = np.random.default_rng(seed)
        spec = mujoco.MjSpec.from_file(str(ASSET_PATH))
        self._materials: list[str] = []
        for k in range(n_textures):
            kind = _BUILTINS[k % len(_BUILTINS)]
            tex = spec.add_texture(name=f"dr_tex{k}", type=mujoco.mjtTexture.mjTEXTURE_2D,
                                   width=64, height=64)
            tex.builtin = {"checker": mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                           "gradient": mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                           "flat": mujoco.mjtBuiltin.mjBUILTIN_FLAT}[kind]
            tex.rgb1 = rng.uniform(0, 1, 3)
            tex.rgb2 = rng.uniform(0, 1, 3)
            if kind == "flat":
                tex.mark = mujoco.mjtMark.mjMARK_RANDOM
                tex.random = float(rng.uniform(0.05, 0.4))
                tex.markrgb = rng.uniform(0, 1, 3)
            mat = spec.add_material(name=f"dr_mat{k}")
            mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"dr_tex{k}"
            mat.texrepeat = rng.uniform(1, 6, 2)
            self._materials.append(f"dr_mat{k}")
        frame = spec.body("door_frame")
        walls = {"wall_left": ((0.045, 0.46, 0.0), (0.005, 0.4, 0.9)),
                 "wall_right": ((0.045, -0.9, 0.0), (0.005, 0.4, 0.9)),
                 "wall_top": ((0.045, -0.22, 0.66), (0.005, 0.32, 0.33))}
        for name, (pos, half) in walls.items():
            frame.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=half,
                           contype=0, conaffinity=0, material=self._materials[0])
        for k in range(3):
            spec.worldbody.add_light(name=f"dr_light{k}", pos=[0.5, 0.0, 2.0], dir=[0, 0, -1])
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._base = copy.copy(m)  # pristine values to randomise around
        self.size = int(size)
        self.labeler = HandleLabeler(m, self.size, camera, rule)
        self.cam_id = self.labeler.cam_id
        self._renderer = mujoco.Renderer(m, height=self.size, width=self.size)
        self._mat_ids = np.array([m.material(n).id for n in self._materials])
        self._geoms = {n: m.geom(n).id for n in
                       ("door_panel", "post_hinge", "post_free", "lintel", "sill", "floor",
                        *walls, *HANDLE_GEOMS)}
        self._frame_body = int(m.body("door_frame").id)
        self._lights = np.array([m.light(f"dr_light{k}").id for k in range(3)])

    def copy_state(self, env: Any) -> None:
        """Copy a door env's state (joints and door placement) into the randomised scene."""
        u = env.unwrapped
        self.data.qpos[:] = u.data.qpos
        self.data.qvel[:] = 0.0
        self.model.body_pos[self._frame_body] = u.model.body_pos[u._frame_body]
        mujoco.mj_forward(self.model, self.data)

    def randomize(self, rng: np.random.Generator) -> None:
        """Draw a new look (materials, handle shape, lights, field of view)."""
        m, b, g = self.model, self._base, self._geoms
        for name in ("door_panel", "post_hinge", "post_free", "lintel", "sill", "floor",
                     "wall_left", "wall_right", "wall_top"):
            m.geom_matid[g[name]] = rng.choice(self._mat_ids)
            m.geom_rgba[g[name]] = np.r_[rng.uniform(0.3, 1.0, 3), 1.0]
        for name in ("wall_left", "wall_right", "wall_top"):
            m.geom_group[g[name]] = 0 if rng.random() < 0.8 else 4  # sometimes no wall
        hrgba = np.r_[rng.uniform(0.0, 1.0, 3), 1.0]
        hmat = rng.choice(self._mat_ids) if rng.random() < 0.3 else -1
        for name in HANDLE_GEOMS:
            m.geom_matid[g[name]] = hmat
            m.geom_rgba[g[name]] = hrgba
        bar = g["handle_bar"]
        m.geom_type[bar] = rng.choice([mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CAPSULE,
                                       mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_ELLIPSOID])
        thick, half_len = rng.uniform(0.007, 0.022), rng.uniform(0.035, 0.11)
        m.geom_size[bar] = (thick, thick, half_len) if m.geom_type[bar] in (
            mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_ELLIPSOID) else (thick, half_len, 0)
        posts = rng.random() < 0.7
        for name, sign in (("handle_post_top", 1), ("handle_post_bottom", -1)):
            gid = g[name]
            m.geom_group[gid] = HANDLE_GROUP if posts else 4
            m.geom_pos[gid] = b.geom_pos[gid]
            m.geom_pos[gid][2] = sign * min(0.06, half_len * 0.8)
        for lid in self._lights:
            m.light_active[lid] = rng.random() < 0.7
            m.light_pos[lid] = rng.uniform((-0.5, -1.5, 0.5), (1.5, 1.5, 2.5))
            m.light_dir[lid] = -m.light_pos[lid] / np.linalg.norm(m.light_pos[lid])
            m.light_diffuse[lid] = rng.uniform(0.1, 0.7) * rng.uniform(0.7, 1.0, 3)
        m.vis.headlight.ambient[:] = rng.uniform(0.1, 0.5)
        m.vis.headlight.diffuse[:] = rng.uniform(0.1, 0.6)
        m.cam_fovy[self.cam_id] = b.cam_fovy[self.cam_id] + rng.uniform(-8, 8)
        mujoco.mj_forward(m, self.data)

    def render(self, rng: np.random.Generator) -> np.ndarray:
        """RGB image of the current state with camera noise, ``(size, size, 3)`` uint8."""
        self._renderer.update_scene(self.data, camera=self.cam_id)
        image = self._renderer.render().astype(np.float32) / 255.0
        image = np.clip(image * rng.uniform(0.7, 1.3), 0, 1) ** rng.uniform(0.7, 1.4)
        image = image + rng.normal(0, rng.uniform(0, 0.05), image.shape)
        out = (np.clip(image, 0, 1) * 255).astype(np.uint8)
        if rng.random() < 0.5:
            from PIL import Image, ImageFilter

            out = np.asarray(Image.fromarray(out).filter(
                ImageFilter.GaussianBlur(float(rng.uniform(0.3, 1.5)))))
        return out

    def close(self) -> None:
        """Free the renderers."""
        self._renderer.close()
        self.labeler.close()


# --------------------------------------------------------------------------- frame generation
Policy = Callable[[dict[str, np.ndarray]], np.ndarray]


@dataclass(frozen=True)
class Frame:
    """One labelled end-effector camera frame."""

    image: np.ndarray
    evidence: dict[str, Any]
    source: str
    episode: int
    step: int


def approach_frames(env: Any, mode: str, episode: int, rng: np.random.Generator,
                    labeler: HandleLabeler, policy: Policy | None = None, steps: int = 30,
                    every: int = 3, randomizer: DomainRandomizer | None = None,
                    env_seed: int | None = None) -> Iterator[Frame]:
    """Frames of one approach episode: the tool starts at a random point in front of the door
    and moves by ``mode`` (``random`` actions, the ``scripted`` door policy, or a trained
    ``policy``); every ``every`` steps the end-effector camera is rendered and labelled (in the
    randomised scene when ``randomizer`` is given). The env is reset with ``env_seed`` (default:
    a draw from ``rng``)."""
    from herrank.envs.door import scripted_door_action

    u = env.unwrapped
    obs, _ = env.reset(seed=int(rng.integers(2**31)) if env_seed is None else env_seed)
    if rng.random() < 0.3:  # sometimes a door already ajar
        u.data.qpos[u._hinge_qadr] = rng.uniform(0.0, 0.4)
        mujoco.mj_forward(u.model, u.data)
    random_start(env, rng)
    obs = u._get_obs()
    for t in range(steps):
        if t % every == 0:
            if randomizer is None:
                image = u.render_camera(labeler.camera, labeler.size, labeler.size)
                ev = labeler.evidence(u.data)
            else:
                randomizer.copy_state(env)
                randomizer.randomize(rng)
                image = randomizer.render(rng)
                ev = randomizer.labeler.evidence(randomizer.data)
            yield Frame(image, ev, mode, episode, t)
        if mode == "random":
            action = rng.uniform(-1, 1, 4)
        elif mode == "scripted":
            action = scripted_door_action(obs)
        elif mode == "policy" and policy is not None:
            action = policy(obs)
        else:
            raise ValueError(f"unknown approach mode {mode!r}")
        obs, *_ = env.step(action)
