"""Near-object starts: training episodes that begin with the gripper beside the object.

The ranking diagnosis (docs/ranking.md) says a FetchPush run is as fast as its policy is early
to push: the group-0 share (episodes that moved the object) in epochs 41-70 predicts the
episodes to 0.9 (Spearman about -0.7 over 15 runs), and in epochs 1-10 only about 13 % of the
exploring policy's episodes touch the object at all. :class:`NearStarts` makes contact common
from the first epoch without touching what is learned from it: at reset, with a probability the
trainer passes in the reset options (``options={"near_start_prob": p}``), it moves the gripper
to a random point beside the object before the episode's first observation, as a reset to a
demonstration state does (Nair et al. 2018), but with no demonstration. Every transition is
then the env's own. Test episodes pass no options and start as the stock env starts.

* Fetch object tasks: the gripper goes up to 10 cm above the object's centre, across to a
  point 5.5-7.5 cm from the object (uniform direction), and down to the object's height plus 1 cm,
  or the env's own start height where that is lower (Push, Slide). The mocap target moves at
  most 3 cm per control step of ``n_substeps`` (the env's own action moves it up to 5 cm),
  then ``settle`` steps let the arm come to rest: 10 to 20 steps in all, and the object does
  not move (``tests/test_near_starts.py``).
* Grasped starts (``options={"near_start_prob": p, "grasp_start_prob": q}``; Fetch tasks whose
  gripper is not blocked, FetchPickAndPlace): of the helped episodes, a fraction ``q`` instead
  starts holding the object, as a reset to a demonstration's grasp does (Nair et al. 2018),
  again with no demonstration: the gripper opens and goes over the object, down around it,
  closes on it for ``GRASP_CLOSE`` steps and lifts it by a uniform ``[0, GRASP_LIFT]`` m. The
  policy's first action decides whether it keeps holding it.
* ``herrank/PointPush-v0``: the point starts at a uniform distance in ``[contact, contact +
  step_size]`` from the puck, one step from touching it.

The decision and the offset are drawn from the env's ``np_random`` after the stock reset
(which reseeds it every episode), so an episode is a function of its seed and ``p``, and
``p = 0`` draws nothing and leaves the episode bit for bit the stock one. The last step's
``info["near_start"]`` says whether the episode was helped.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

#: Reset option (probability in [0, 1]) and last-step ``info`` key (1.0 if helped).
OPTION_KEY = "near_start_prob"
INFO_KEY = "near_start"
#: Reset option: the probability that a helped episode starts holding the object; ``info`` key.
GRASP_OPTION_KEY = "grasp_start_prob"
GRASP_INFO_KEY = "grasp_start"
#: Grasped starts: control steps with the fingers shut on the object, and the largest lift (m).
GRASP_CLOSE = 6
GRASP_LIFT = 0.1
#: Fetch: the gripper's start lies this far (m) from the object's centre in the table plane,
FETCH_RADIUS = (0.055, 0.075)
#: at most this high (m) above the object's centre (or at the env's own start height if lower),
FETCH_DZ = 0.01
#: and it gets there over the object, this high (m) above its centre, at most this far (m) a step.
FETCH_CLEARANCE = 0.1
FETCH_MAX_MOVE = 0.03


def _ring(rng: np.random.Generator, r_min: float, r_max: float) -> np.ndarray:
    """A 2-D offset with uniform direction and length uniform in ``[r_min, r_max]``."""
    angle = rng.uniform(0.0, 2 * np.pi)
    return rng.uniform(r_min, r_max) * np.array([np.cos(angle), np.sin(angle)])


def _is_fetch_object(env: gym.Env) -> bool:
    u = env.unwrapped
    return bool(getattr(u, "has_object", False)) and hasattr(u, "_utils") and hasattr(u, "data")


def _is_point_push(env: gym.Env) -> bool:
    from herrank.envs.point import PointPushEnv

    return isinstance(env.unwrapped, PointPushEnv)


def supports_near_starts(env: gym.Env) -> bool:
    """True for the Fetch object tasks (Push, Slide, PickAndPlace) and PointPush."""
    return _is_fetch_object(env) or _is_point_push(env)


def supports_grasp_starts(env: gym.Env) -> bool:
    """True for the Fetch object tasks whose gripper can open (FetchPickAndPlace)."""
    return _is_fetch_object(env) and not bool(getattr(env.unwrapped, "block_gripper", True))


def _fingers(u: Any, command: float) -> None:
    """Set the finger actuators as an env step with gripper action ``command`` does."""
    if not u.block_gripper:
        u._utils.ctrl_set_action(u.model, u.data, np.array([0.0] * 7 + [command, command]))


def _fetch_near(env: gym.Env, rng: np.random.Generator, settle: int, grasp: bool = False) -> None:
    u: Any = env.unwrapped
    model, data, utils = u.model, u.data, u._utils
    obj = np.array(utils.get_site_xpos(model, data, "object0"), dtype=np.float64)
    grip = np.array(utils.get_site_xpos(model, data, "robot0:grip"), dtype=np.float64)
    # A reset leaves the mocap body where the model put it; a step first moves it onto the
    # gripper (reset_mocap2body_xpos), and so does this, so the move starts from rest.
    utils.reset_mocap2body_xpos(model, data)
    mocap = np.array(data.mocap_pos[0], dtype=np.float64)
    offset = mocap - grip  # the mocap body sits a little above the grip site
    safe = max(grip[2], obj[2] + FETCH_CLEARANCE)
    command: float | None
    if grasp:  # straight over the object with open fingers, and down until it is between them
        xy, low, command = obj[:2], obj[2], 1.0
    else:
        xy = obj[:2] + _ring(rng, *FETCH_RADIUS)
        low = min(grip[2], obj[2] + FETCH_DZ)  # Push and Slide start lower than this: stay there
        command = None  # the fingers' actuators as the reset left them
    pos = mocap

    def step() -> None:
        if command is not None:
            _fingers(u, command)
        u._mujoco.mj_step(model, data, nstep=u.n_substeps)
        u._step_callback()  # the blocked gripper's fingers stay shut, as in a step

    def go(leg: np.ndarray) -> None:
        nonlocal pos
        target = np.asarray(leg) + offset
        n = max(1, int(np.ceil(np.linalg.norm(target - pos) / FETCH_MAX_MOVE)))
        for waypoint in np.linspace(pos, target, n + 1)[1:]:
            utils.set_mocap_pos(model, data, "robot0:mocap", waypoint)
            step()
        pos = target

    for leg in ([grip[0], grip[1], safe], [xy[0], xy[1], safe], [xy[0], xy[1], low]):
        go(np.asarray(leg))
    if grasp:
        command = -1.0
        for _ in range(GRASP_CLOSE):
            step()
        go(np.array([xy[0], xy[1], low + rng.uniform(0.0, GRASP_LIFT)]))
    for _ in range(settle):
        step()


def _point_near(env: gym.Env, rng: np.random.Generator) -> None:
    u: Any = env.unwrapped
    u._pos = np.clip(u._puck + _ring(rng, u.contact, u.contact + u.step_size), -1.0, 1.0)


class NearStarts(gym.Wrapper):
    """Start an episode beside the object with the probability given in the reset options.

    See the module docstring. ``settle`` is the number of control steps the arm gets to come
    to rest after its move (Fetch only).
    """

    def __init__(self, env: gym.Env, settle: int = 3) -> None:
        super().__init__(env)
        if not supports_near_starts(env):
            raise TypeError(f"{type(env.unwrapped).__name__} has no near-object start "
                            "(the Fetch object tasks and PointPush have)")
        self.settle = settle
        self._helped = self._grasped = 0.0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        """Reset; with probability ``options["near_start_prob"]`` move next to the object."""
        opts = dict(options or {})
        p = float(opts.pop(OPTION_KEY, 0.0))
        q = float(opts.pop(GRASP_OPTION_KEY, 0.0))
        obs, info = self.env.reset(seed=seed, options=opts or None)
        self._helped = self._grasped = 0.0
        if p > 0.0:
            rng = self.env.unwrapped.np_random
            if rng.random() < p:
                u: Any = self.env.unwrapped
                if _is_point_push(self.env):
                    _point_near(self.env, rng)
                    obs = u._obs()
                else:
                    # q = 0 draws nothing, so near starts alone keep their episodes bit for bit
                    grasp = q > 0.0 and supports_grasp_starts(self.env) and rng.random() < q
                    _fetch_near(self.env, rng, self.settle, grasp)
                    obs = u._get_obs()
                    self._grasped = float(grasp)
                self._helped = 1.0
        return obs, info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        """Step; the last step's ``info`` says whether the episode started helped."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            info = {**info, INFO_KEY: self._helped, GRASP_INFO_KEY: self._grasped}
        return obs, reward, terminated, truncated, info
