"""Tests of the AUBO-i5 door env, its scripted policy, the door oracle ranker and ``record``."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco: headless rendering

import argparse  # noqa: E402

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

from herrank.envs import register_envs  # noqa: E402
from herrank.envs.door import (  # noqa: E402
    ARM_JOINTS,
    CAMERAS,
    JOINT_SPEED_LIMITS,
    OBS_DIM,
    OBS_HINGE,
    SPEED_MARGIN,
    AuboDoorEnv,
    push_handle,
    scripted_door_action,
)
from herrank.errors import UsageError  # noqa: E402
from herrank.ranking.base import Ranker  # noqa: E402
from herrank.ranking.door import DEFAULT_EDGES, DoorOracleRanker  # noqa: E402
from herrank.replay.episode import Episodes  # noqa: E402

# AUBO-i5 URDF joint origins (xyz, rpy); every joint turns about its local z.
URDF_JOINTS = [
    ((0, 0, 0.122), (0, 0, 3.1416)),
    ((0, 0.1215, 0), (-1.5708, -1.5708, 0)),
    ((0.408, 0, 0), (-3.1416, 0, 0)),
    ((0.376, 0, 0), (3.1416, 0, 1.5708)),
    ((0, 0.1025, 0), (-1.5708, 0, 0)),
    ((0, -0.094, 0), (1.5708, 0, 0)),
]
LINKS = [
    "shoulder_link",
    "upperArm_link",
    "foreArm_link",
    "wrist1_link",
    "wrist2_link",
    "wrist3_link",
]


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def _urdf_fk(q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Link frames (position, rotation) relative to base_link, straight from the URDF table."""
    p, r, out = np.zeros(3), np.eye(3), []
    for (xyz, (roll, pitch, yaw)), qi in zip(URDF_JOINTS, q, strict=True):
        p = p + r @ np.asarray(xyz, dtype=float)
        r = r @ _rot(2, yaw) @ _rot(1, pitch) @ _rot(0, roll) @ _rot(2, qi)
        out.append((p.copy(), r.copy()))
    return out


def _rollout(env: AuboDoorEnv, policy, seed: int, steps: int = 50):
    obs, info = env.reset(seed=seed)
    for _ in range(steps):
        obs, reward, _, _, info = env.step(policy(obs))
    return obs, info


@pytest.fixture(scope="module")
def env():
    e = AuboDoorEnv()
    yield e
    e.close()


def test_check_env_and_registration():
    base = AuboDoorEnv(render_mode="rgb_array")
    try:
        check_env(base, skip_render_check=False)
    finally:
        base.close()
    register_envs()
    wrapped = gym.make("herrank/AuboDoor-v0")
    try:
        assert wrapped.spec.max_episode_steps == 50
        obs, _ = wrapped.reset(seed=0)
        assert obs["observation"].shape == (OBS_DIM,)
        assert obs["achieved_goal"].shape == obs["desired_goal"].shape == (3,)
        assert wrapped.action_space.shape == (4,)
        for t in range(50):
            _, _, terminated, truncated, info = wrapped.step(wrapped.action_space.sample())
            assert not terminated
            assert truncated == (t == 49)
        assert set(info) >= {"is_success", "hinge_angle", "ee_handle_distance"}
    finally:
        wrapped.close()


def test_forward_kinematics_matches_aubo_urdf(env):
    m, d = env.model, mujoco.MjData(env.model)
    ids = [m.body(n).id for n in LINKS]
    base = m.body("base_link").id
    rng = np.random.default_rng(0)
    for q in [np.zeros(6), *rng.uniform(-3.0, 3.0, size=(5, 6))]:
        d.qpos[:6] = q
        mujoco.mj_kinematics(m, d)
        for bid, (p, r) in zip(ids, _urdf_fk(q), strict=True):
            np.testing.assert_allclose(d.xpos[bid] - d.xpos[base], p, atol=1e-6)
            np.testing.assert_allclose(d.xmat[bid].reshape(3, 3), r, atol=1e-6)
    # Straight arm (all joints 0, pointing up): upper-arm axis to wrist centre = the i5's reach.
    d.qpos[:] = 0.0
    mujoco.mj_kinematics(m, d)
    pos = {n: d.xpos[m.body(n).id].copy() for n in LINKS}
    reach = np.linalg.norm(pos["wrist2_link"] - pos["upperArm_link"])
    assert abs(reach - 0.8865) < 0.01
    assert abs(np.linalg.norm(pos["foreArm_link"] - pos["upperArm_link"]) - 0.408) < 1e-4
    assert abs(np.linalg.norm(pos["wrist1_link"] - pos["foreArm_link"]) - 0.376) < 1e-4
    # Hinges, limits and masses as in REFERENCE.md.
    for name, mass in zip(LINKS, [1.577, 4.042, 2.271, 0.5, 0.5, 0.158], strict=True):
        assert m.body(name).mass[0] == pytest.approx(mass)
    for j in ARM_JOINTS:
        assert m.joint(j).type[0] == mujoco.mjtJoint.mjJNT_HINGE
        assert m.jnt_limited[m.joint(j).id]
        np.testing.assert_allclose(m.joint(j).range, [-3.05, 3.05])
    assert np.all(m.opt.gravity == 0.0)
    assert AuboDoorEnv(gravity=True).model.opt.gravity[2] == pytest.approx(-9.81)


def test_scripted_opens_door_and_zero_does_not(env):
    opened = [_rollout(env, scripted_door_action, s)[1]["hinge_angle"] > 0.05 for s in range(20)]
    assert sum(opened) >= 19
    for s in range(10):
        assert _rollout(env, lambda o: np.zeros(4), s)[1]["hinge_angle"] == 0.0


@pytest.mark.slow
def test_scripted_opens_door_100_starts(env):
    hinge = [_rollout(env, scripted_door_action, 1000 + s)[1]["hinge_angle"] for s in range(100)]
    assert sum(h > 0.05 for h in hinge) >= 95
    zero = [_rollout(env, lambda o: np.zeros(4), 1000 + s)[1]["hinge_angle"] for s in range(100)]
    assert max(zero) <= 0.05


def test_joint_limits_hold_under_random_and_extreme_actions(env):
    lo, hi = env.joint_range.T
    rng = np.random.default_rng(1)
    env.reset(seed=3)
    a = np.zeros(4)
    speed = []
    for t in range(400):
        # Random actions, then long runs of one extreme action to drive joints to their ends.
        if t < 150:
            a = rng.uniform(-1, 1, 4)
        elif t % 50 == 0:
            a = np.sign(rng.uniform(-1, 1, 4))
        env.step(a)
        q = env.joint_angles
        assert np.all(q >= lo - 1e-3) and np.all(q <= hi + 1e-3)
        ctrl = env.data.ctrl[:6]
        assert np.all(ctrl >= lo) and np.all(ctrl <= hi)
        assert np.all(np.isfinite(env.data.qpos))
        speed.append(np.abs(env.data.qvel[:6]) / JOINT_SPEED_LIMITS)
        # The guarantee the env makes, exact on every host: the commanded joint speed (the servo's
        # velocity reference) stays within SPEED_MARGIN of the AUBO's limits.
        assert np.all(np.abs(env.data.ctrl[6:]) <= SPEED_MARGIN * JOINT_SPEED_LIMITS * (1 + 1e-9))
    # The servo tracking that reference overshoots it briefly when the arm strains at
    # out-of-reach targets (contact dynamics differ in the last bits between hosts: peaks of 1.2x
    # and 1.28x the limit were seen on 5 % of steps). Only a broken servo comes near twice the
    # limit, or over it for a quarter of the steps.
    over = np.max(speed, axis=1)
    assert over.max() < 2.0
    assert np.mean(over > 1.0) <= 0.25


def test_end_effector_displacement_per_step(env):
    obs, _ = env.reset(seed=0)
    for axis in range(3):
        for sign in (1.0, -1.0):
            a = np.zeros(4)
            a[axis] = sign
            before = obs["observation"][:3].copy()
            obs, *_ = env.step(a)
            move = obs["observation"][:3] - before
            assert np.linalg.norm(move) <= 0.055  # at most 5 cm (+ servo overshoot)
            assert sign * move[axis] > 0.01  # and in the commanded direction
            assert abs(sign * move[axis]) > 2 * np.abs(np.delete(move, axis)).max()


def test_seeding_reproducible_and_door_in_cube(env):
    other = AuboDoorEnv()
    try:
        rng = np.random.default_rng(5)
        actions = rng.uniform(-1, 1, size=(20, 4))
        obs_a, _ = env.reset(seed=42)
        obs_b, _ = other.reset(seed=42)
        for a in actions:
            np.testing.assert_array_equal(obs_a["observation"], obs_b["observation"])
            np.testing.assert_array_equal(obs_a["desired_goal"], obs_b["desired_goal"])
            obs_a, r_a, *_ = env.step(a)
            obs_b, r_b, *_ = other.step(a)
            assert r_a == r_b
        np.testing.assert_array_equal(obs_a["observation"], obs_b["observation"])
    finally:
        other.close()
    nominal = env.door_centre + (env.model.body("door").pos + env.model.site("handle").pos)
    handles = np.array([env.reset(seed=s)[0]["achieved_goal"] for s in range(200)])
    assert np.all(np.abs(handles - nominal) <= 0.15 + 1e-9)
    assert np.all(np.ptp(handles, axis=0) > 0.25)  # spans most of the 30 cm cube
    assert len({tuple(h) for h in handles}) == 200


def test_cameras_render_and_see_the_door_open():
    e = AuboDoorEnv(render_mode="rgb_array")
    try:
        obs, _ = e.reset(seed=2)
        before = {c: e.render_camera(c) for c in CAMERAS}
        for img in before.values():
            assert img.shape == (256, 256, 3) and img.dtype == np.uint8
            assert img.std() > 5  # not blank
        assert e.render().shape == (256, 256, 3)
        assert len(e._renderers) == 1  # one renderer per size, reused
        for _ in range(50):
            obs, *_ = e.step(scripted_door_action(obs))
        assert obs["observation"][OBS_HINGE] > 0.05
        for c in CAMERAS:
            after = e.render_camera(c)
            diff = np.abs(after.astype(int) - before[c].astype(int)).mean()
            assert diff > 2.0, c
        assert e.render_camera("ee_cam", 64, 48).shape == (48, 64, 3)
        with pytest.raises(ValueError, match="unknown camera"):
            e.render_camera("nope")
    finally:
        e.close()
    assert e._renderers == {}


def test_compute_reward_agrees_with_step(env):
    obs, _ = env.reset(seed=4)
    ags, dgs, rewards, succ = [], [], [], []
    for _ in range(50):
        obs, r, _, _, info = env.step(scripted_door_action(obs))
        ags.append(obs["achieved_goal"])
        dgs.append(obs["desired_goal"])
        rewards.append(r)
        succ.append(info["is_success"])
        assert r == env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
    batch = env.compute_reward(np.array(ags), np.array(dgs), {})
    assert batch.shape == (50,)
    np.testing.assert_array_equal(batch, rewards)
    np.testing.assert_array_equal(batch == 0.0, np.array(succ) == 1.0)
    assert set(rewards) == {-1.0, 0.0}  # it started away from the goal and reached it
    # HER relabelling: goals from the same episode, any batch shape.
    grid = env.compute_reward(np.array(ags)[None, :, :], np.array(ags)[:, None, :], None)
    assert grid.shape == (50, 50) and np.all(np.diag(grid) == 0.0)


def _move_to(env: AuboDoorEnv, obs: dict, rel_target: np.ndarray, max_a: float, steps: int):
    """Drive ee - handle towards ``rel_target`` with actions of at most ``max_a``."""
    info: dict = {}
    for _ in range(steps):
        err = rel_target - obs["observation"][17:20]
        obs, _, _, _, info = env.step(np.r_[np.clip(err / 0.05, -max_a, max_a), 0.0])
    return obs, info


def test_graze_does_not_open_but_firm_push_does(env):
    """Calibration: a slow brush along the door face leaves it shut, a push opens it."""
    for seed in range(6, 10):
        obs, _ = env.reset(seed=seed)
        # In front of the door, 8 cm beside the handle (towards the hinge), then up to 2 mm short
        # of the panel face (which is 6 cm behind the handle site; the tip's radius is 2.5 cm).
        obs, _ = _move_to(env, obs, np.array([-0.06, 0.08, 0.0]), 1.0, 25)
        obs, _ = _move_to(env, obs, np.array([0.033, 0.08, 0.0]), 0.1, 30)
        obs, *_ = env.step(np.array([0.04, 0.0, 0.0, 0.0]))  # 2 mm: touching
        gaps = []
        for dz in [0.2] * 5 + [-0.2] * 10 + [0.2] * 5:  # brush 5 cm up, 10 down, 5 up
            obs, _, _, _, info = env.step(np.array([0.0, 0.0, dz, 0.0]))
            gaps.append(0.035 - obs["observation"][17])  # tip surface to panel face
        assert max(abs(g) for g in gaps) < 0.002  # kept within 2 mm of the face throughout
        assert info["hinge_angle"] < 0.05
        for _ in range(5):  # a firm push: 2.5 cm per step into the door
            obs, _, _, _, info = env.step(np.array([0.5, 0.0, 0.0, 0.0]))
        assert info["hinge_angle"] > 0.05


def test_door_needs_a_firm_force(env):
    """A light force at the handle barely moves the door; a firm one opens it past 0.05 rad."""
    def push(force: float, seconds: float) -> float:
        return push_handle(env, force, seconds)

    assert push(4.0, 1.0) < 0.01
    assert push(15.0, 0.2) > 0.05


def _episodes(hinge: list[float], dist: list[float]) -> Episodes:
    n, t = len(hinge), 3
    return Episodes(
        observation=np.zeros((n, t + 1, OBS_DIM)),
        achieved_goal=np.zeros((n, t + 1, 3)),
        desired_goal=np.zeros((n, t, 3)),
        action=np.zeros((n, t, 4)),
        final_info={"hinge_angle": np.array(hinge), "ee_handle_distance": np.array(dist)},
    )


def test_door_oracle_ranker_boundaries():
    ranker = DoorOracleRanker(edges=(0.1, 0.2, 0.3))
    assert isinstance(ranker, Ranker) and ranker.name == "door_oracle"
    e1, e2, e3 = 0.1, 0.2, 0.3
    eps = 1e-9
    cases = [
        (0.0501, 5.0, 0),  # open: group 0 whatever the distance
        (0.3, 0.0, 0),
        (0.05, 0.0, 1),  # exactly 0.05 rad is not "more than 0.05"
        (0.0, e1 - eps, 1),
        (0.0, e1, 2),
        (0.0, e2 - eps, 2),
        (0.0, e2, 3),
        (0.0, e3 - eps, 3),
        (0.0, e3, 4),
        (0.0, 10.0, 4),
    ]
    groups = ranker.rank(_episodes([c[0] for c in cases], [c[1] for c in cases]))
    assert groups.dtype == np.int64
    np.testing.assert_array_equal(groups, [c[2] for c in cases])
    default = DoorOracleRanker().rank(_episodes([0.0] * 4, [0.0, 0.3, 0.4, 0.5]))
    assert DEFAULT_EDGES == (0.28, 0.36, 0.44)
    np.testing.assert_array_equal(default, [1, 2, 3, 4])
    with pytest.raises(ValueError):
        DoorOracleRanker(edges=(0.3, 0.2, 0.1))
    with pytest.raises(KeyError, match="hinge_angle"):
        ranker.rank(
            Episodes(
                np.zeros((1, 2, 1)),
                np.zeros((1, 2, 3)),
                np.zeros((1, 1, 3)),
                np.zeros((1, 1, 4)),
                {},
            )
        )


def test_ranker_on_real_episodes(env):
    """Scripted episodes land in group 0, zero-action ones in 1-4."""
    infos = {"hinge_angle": [], "ee_handle_distance": []}
    for policy in (scripted_door_action, lambda o: np.zeros(4)):
        for s in range(3):
            _, info = _rollout(env, policy, s)
            for k in infos:
                infos[k].append(info[k])
    groups = DoorOracleRanker().rank(_episodes(infos["hinge_angle"], infos["ee_handle_distance"]))
    assert np.all(groups[:3] == 0) and np.all(groups[3:] >= 1)


def _record_parser() -> argparse.ArgumentParser:
    from herrank import record

    parser = argparse.ArgumentParser(prog="herrank")
    record.add_parser(parser.add_subparsers(dest="command"))
    return parser


def test_record_writes_gif(tmp_path):
    import imageio.v2 as imageio

    out = tmp_path / "door.gif"
    args = _record_parser().parse_args(
        [
            "record",
            "--policy",
            "scripted",
            "--out",
            str(out),
            "--camera",
            "ee_cam",
            "--seed",
            "1",
            "--size",
            "64",
        ]
    )
    assert args.func(args) == 0
    frames = imageio.mimread(out)
    assert len(frames) > 1 and frames[0].shape[:2] == (64, 64)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--camera", "back_cam"], "unknown camera"),
        (["--policy", "clever"], "unknown policy"),
        (["--episodes", "0"], "--episodes"),
        (["--env", "herrank/Nope-v0"], "unknown env"),
    ],
)
def test_record_bad_input_raises_usage_error(tmp_path, extra, message):
    args = _record_parser().parse_args(["record", "--out", str(tmp_path / "x.gif"), *extra])
    with pytest.raises(UsageError, match=message):
        args.func(args)
    assert not (tmp_path / "x.gif").exists()
