"""Render the final state of a logged episode from a fixed scene camera (headless, EGL).

The ER-CNN sees one image per episode: the door env's ``scene_cam``, or for the Fetch tasks a
fixed free camera over the table, with a translucent marker where the object started, so that
"the object was moved" (group 0) is visible in a single final-state image.
"""

from __future__ import annotations

from herrank.core.runtime import headless_gl

headless_gl()  # before anything imports mujoco

import os  # noqa: E402
from collections.abc import Sequence  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from herrank.envs.make import make_goal_env  # noqa: E402
from herrank.envs.state import set_sim_state, supports_sim_state  # noqa: E402
from herrank.errors import UsageError  # noqa: E402

#: Fixed free camera of the Fetch scenes: looks down at the table from the far side.
FETCH_CAMERA = {"lookat": (1.3, 0.75, 0.42), "distance": 0.95, "azimuth": 180.0, "elevation": -60.0}
#: RGBA of the marker drawn at the object's start position (Fetch).
START_MARKER_RGBA = (0.1, 0.3, 1.0, 0.45)
#: How a scene image is rendered. ``full``: as the model file says (shadows, 4x multisampling;
#: the images of the committed data sets and the paper's look). ``lean``: no shadows and no
#: multisampling, which on software OpenGL (no GPU) are most of a render's cost
#: (benchmarks/ercnn_cost.py). ``flat``: lean, and no reflections, no skybox, no floor (plane
#: geoms are made transparent) and coarser round geoms (:data:`FLAT_TESSELLATION`): what the
#: groups need (the tool, the door and its handle, the object) at a fraction of lean's cost.
#: ``focus``: flat, drawing only the bodies the groups are read from (:data:`FOCUS_BODIES`): the
#: rest of the arm, the robot's base and the door frame are left out. On software OpenGL a render
#: costs about its triangle count, whatever its pixel count, and the Fetch robot's body meshes hold
#: nine tenths of the Fetch scene's triangles.
QUALITIES = ("full", "lean", "flat", "focus")
#: The bodies a ``focus`` render draws (with the world's own geoms and the start marker): the
#: door's tool, last wrist link and door leaf (its handle included); the Fetch gripper, and the
#: object (every body named ``object...``). Sites (the goal marker) are not drawn.
FOCUS_BODIES = {"door": ("tool", "wrist3_link", "door"),
                "fetch": ("robot0:gripper_link", "robot0:r_gripper_finger_link",
                          "robot0:l_gripper_finger_link")}
#: Geom group that a ``focus`` render hides (MuJoCo draws groups 0-2 by default; 5 is unused).
_HIDDEN_GROUP = 5
#: (slices, stacks) of spheres, capsules and cylinders in a ``flat`` render (MuJoCo: 28, 16).
FLAT_TESSELLATION = (8, 4)
#: What the image shows. ``scene``: one fixed scene camera (the door's ``scene_cam``, the paper's
#: view; for Fetch :data:`FETCH_CAMERA`). ``side+top``: the reach seen from the side (door
#: ``side_cam``, along +y) and from above (``top_cam``; Fetch: :data:`FETCH_VIEWS`), side by side
#: in one ``size x 2 size`` image, so that the distance the groups bin is visible in all three
#: axes.
#: ``side+top+near`` (Fetch): and a close top view centred where the object started
#: (:data:`NEAR_CAMERA`), in which "moved by 2 cm" is several pixels wide.
VIEWS = ("scene", "side+top", "side+top+near")
#: The door cameras of each view.
DOOR_VIEWS = {"scene": ("scene_cam",), "side+top": ("side_cam", "top_cam")}
#: Close top camera of the Fetch ``near`` view. Its ``lookat`` follows the object's start position
#: (the centre of the start marker), so the object's offset from the image centre is its
#: displacement; 0.32 m away with MuJoCo's 45-degree field of view it spans about 0.27 m.
NEAR_CAMERA = {"lookat": "start", "distance": 0.32, "azimuth": 180.0, "elevation": -90.0}
#: The Fetch free cameras of each view: over the table from the far side; from the robot's
#: left, nearly level; straight down; straight down and close over the object's start.
_FETCH_SIDE_TOP = ({"lookat": (1.3, 0.75, 0.5), "distance": 1.0, "azimuth": 90.0, "elevation": -10.0},
                   {"lookat": (1.3, 0.75, 0.42), "distance": 0.85, "azimuth": 180.0, "elevation": -90.0})
FETCH_VIEWS = {"scene": (FETCH_CAMERA,), "side+top": _FETCH_SIDE_TOP,
               "side+top+near": (*_FETCH_SIDE_TOP, NEAR_CAMERA)}


def _free_camera(spec: dict, start: np.ndarray | None = None) -> mujoco.MjvCamera:
    """A free MuJoCo camera from ``lookat``, ``distance``, ``azimuth`` and ``elevation``; a
    ``lookat`` of ``"start"`` is ``start`` (the object's start position)."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = start if spec["lookat"] == "start" else spec["lookat"]
    cam.distance = spec["distance"]
    cam.azimuth = spec["azimuth"]
    cam.elevation = spec["elevation"]
    return cam


def _focus_geoms(model: mujoco.MjModel, door: bool) -> np.ndarray:
    """Which geoms a ``focus`` render draws (:data:`FOCUS_BODIES`): a boolean per geom, true for
    the world body's geoms (the floor, transparent in a flat render), the kept bodies' and, on
    Fetch, the object's."""
    keep = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            for name in FOCUS_BODIES["door" if door else "fetch"]}
    if -1 in keep:
        raise UsageError("this model lacks a body that the focus render keeps: "
                         + ", ".join(FOCUS_BODIES["door" if door else "fetch"]))
    out = np.zeros(model.ngeom, dtype=bool)
    for g in range(model.ngeom):
        body = int(model.geom_bodyid[g])
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or ""
        out[g] = body in keep or body == 0 or (not door and name.startswith("object"))
    return out


class SceneRenderer:
    """Restores sim states (:mod:`herrank.envs.state`) into a private env and renders them.

    Args:
        env_id: a door or Fetch env id.
        size: image width and height (pixels).
        quality: ``full``, ``lean``, ``flat`` or ``focus`` (:data:`QUALITIES`); a data set and
            the ranker that uses its model must render alike.
        view: ``scene`` or ``side+top`` (:data:`VIEWS`). A view of ``k`` cameras
            renders each at ``size x size`` and returns them side by side, ``(size, k size, 3)``.
    """

    def __init__(self, env_id: str, size: int = 256, quality: str = "full", view: str = "scene") -> None:
        headless_gl()
        if quality not in QUALITIES:
            raise UsageError(f"unknown render quality {quality!r}; choose from {', '.join(QUALITIES)}")
        if view not in VIEWS:
            raise UsageError(f"unknown view {view!r}; choose from {', '.join(VIEWS)}")
        self.env_id = env_id
        self.size = int(size)
        self.quality = quality
        self.view = view
        self.env = make_goal_env(env_id)
        if not supports_sim_state(self.env):
            self.env.close()
            raise UsageError(f"{env_id} has no sim state to render (door and Fetch envs do)")
        from herrank.envs.door import AuboDoorEnv

        self.env.reset(seed=0)
        u = self.env.unwrapped
        self._door = isinstance(u, AuboDoorEnv)
        if self._door and view not in DOOR_VIEWS:
            self.env.close()
            raise UsageError(f"view {view!r} is for the Fetch tasks; the door has "
                             f"{', '.join(DOOR_VIEWS)}")
        model = u.model  # type: ignore[attr-defined]  # this renderer's own env: its model may change
        if self.size > min(model.vis.global_.offwidth, model.vis.global_.offheight):
            raise UsageError(f"image size {self.size} exceeds the model's offscreen buffer")
        if quality != "full":
            model.vis.quality.offsamples = 0  # read when the renderer's framebuffer is made
        if quality in ("flat", "focus"):  # read when the renderer's context builds its geom buffers
            model.vis.quality.numslices, model.vis.quality.numstacks = FLAT_TESSELLATION
            model.geom_rgba[model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE, 3] = 0.0
        self._option = mujoco.MjvOption()
        if quality == "focus":
            model.geom_group[~_focus_geoms(model, door=self._door)] = _HIDDEN_GROUP
            self._option.geomgroup[_HIDDEN_GROUP] = 0
            self._option.sitegroup[:] = 0  # the goal marker and grip sites: no group reads them
        try:
            self._renderer: mujoco.Renderer | None = mujoco.Renderer(model, height=self.size, width=self.size)
        except mujoco.FatalError as exc:
            raise UsageError(f"cannot create an OpenGL context (MUJOCO_GL="
                             f"{os.environ.get('MUJOCO_GL')!r}): {exc}") from None
        # Fixed cameras are built once; one that follows the start stays a spec until each render.
        self._cameras: tuple[mujoco.MjvCamera | str | dict, ...] = (
            DOOR_VIEWS[view] if self._door else
            tuple(c if c["lookat"] == "start" else _free_camera(c) for c in FETCH_VIEWS[view]))
        self._object_size = 0.025

    def render(self, state: np.ndarray) -> np.ndarray:
        """``(size, k size, 3)`` uint8 image of ``state`` (``k`` cameras of the view; 1 for ``scene``)."""
        start = set_sim_state(self.env, state)
        images = [self._render_camera(camera, start) for camera in self._cameras]
        return images[0] if len(images) == 1 else np.concatenate(images, axis=1)

    def _render_camera(self, camera: mujoco.MjvCamera | str | dict, start: np.ndarray) -> np.ndarray:
        u = self.env.unwrapped
        assert self._renderer is not None
        cam = _free_camera(camera, start) if isinstance(camera, dict) else camera
        self._renderer.update_scene(u.data, camera=cam, scene_option=self._option)  # type: ignore[attr-defined]
        scene = self._renderer.scene
        if self.quality != "full":
            scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        if self.quality in ("flat", "focus"):
            scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = 0
        if not self._door and scene.ngeom < scene.maxgeom:
            geom = scene.geoms[scene.ngeom]
            h = self._object_size
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_BOX, np.array([h, h, h]),
                                np.asarray(start, np.float64), np.eye(3).ravel(),
                                np.asarray(START_MARKER_RGBA, np.float32))
            # mjv_initGeom leaves the slot's object ids as they were: mark it as no model object
            geom.objtype, geom.objid, geom.category = mujoco.mjtObj.mjOBJ_UNKNOWN, -1, mujoco.mjtCatBit.mjCAT_DECOR
            scene.ngeom += 1
        return self._renderer.render().copy()

    def render_many(self, states: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
        """``(n, size, k size, 3)`` uint8 images."""
        return np.stack([self.render(s) for s in states]) if len(states) else np.zeros(
            (0, self.size, self.size * len(self._cameras), 3), np.uint8)

    def close(self) -> None:
        """Free the renderer and env."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.env.close()
