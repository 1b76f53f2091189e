"""Near-object starts (``--near-starts``): the env wrapper and the trainer's schedule."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from herrank.cli import main
from herrank.envs.assist import (
    FETCH_RADIUS,
    GRASP_INFO_KEY,
    GRASP_LIFT,
    GRASP_OPTION_KEY,
    INFO_KEY,
    OPTION_KEY,
)
from herrank.envs.make import make_env_fns

FETCH_OBJECT_TASKS = ("FetchPush-v4", "FetchSlide-v4", "FetchPickAndPlace-v4")


def _pair(env_id: str):
    return make_env_fns(env_id, 1)[0](), make_env_fns(env_id, 1, near_starts=True)[0]()


@pytest.mark.parametrize("env_id", ["FetchPush-v4", "herrank/PointPush-v0"])
def test_probability_zero_is_the_stock_episode_bit_for_bit(env_id: str) -> None:
    stock, helped = _pair(env_id)
    try:
        for seed in range(3):
            a, _ = stock.reset(seed=seed)
            b, _ = helped.reset(seed=seed, options={OPTION_KEY: 0.0})
            for t in range(5):
                for k in a:
                    np.testing.assert_array_equal(a[k], b[k])
                action = np.full(stock.action_space.shape, 0.3 * (-1) ** t, dtype=np.float32)
                a, *_ = stock.step(action)
                b, *_ = helped.step(action)
    finally:
        stock.close()
        helped.close()


@pytest.mark.parametrize("env_id", FETCH_OBJECT_TASKS)
def test_fetch_start_is_beside_the_object_which_does_not_move(env_id: str) -> None:
    stock, helped = _pair(env_id)
    try:
        for seed in range(12):
            ref, _ = stock.reset(seed=seed)
            obs, _ = helped.reset(seed=seed, options={OPTION_KEY: 1.0})
            # the object, its start and the goal are the stock episode's
            np.testing.assert_allclose(obs["achieved_goal"], ref["achieved_goal"], atol=1e-3)
            np.testing.assert_array_equal(obs["desired_goal"], ref["desired_goal"])
            # the gripper is beside the object (the grip-to-object vector is obs[6:9])
            xy = float(np.linalg.norm(obs["observation"][6:8]))
            assert FETCH_RADIUS[0] - 0.005 <= xy <= FETCH_RADIUS[1] + 0.005, (seed, xy)
            assert abs(float(obs["observation"][8])) < 0.03  # at the object's height
            assert not np.allclose(obs["observation"][:3], ref["observation"][:3], atol=0.02)
            # the first observation is the simulator's state, not a stale one
            fresh = helped.unwrapped._get_obs()
            np.testing.assert_array_equal(obs["observation"], fresh["observation"])
            # and the episode then runs as any other, ending with the flag
            for _ in range(helped.spec.max_episode_steps):
                _, _, term, trunc, info = helped.step(np.zeros(4, dtype=np.float32))
                if term or trunc:
                    break
            assert info[INFO_KEY] == 1.0
    finally:
        stock.close()
        helped.close()


def test_grasped_start_holds_the_object_and_a_closed_lift_carries_it() -> None:
    stock, helped = _pair("FetchPickAndPlace-v4")
    try:
        for seed in range(12):
            ref, _ = stock.reset(seed=seed)
            obs, _ = helped.reset(seed=seed, options={OPTION_KEY: 1.0, GRASP_OPTION_KEY: 1.0})
            np.testing.assert_array_equal(obs["desired_goal"], ref["desired_goal"])
            o = obs["observation"]
            assert float(np.linalg.norm(o[6:9])) < 0.01, seed  # the object is between the fingers
            np.testing.assert_allclose(o[3:5], ref["observation"][3:5], atol=0.01)  # not pushed away
            lift = float(o[5] - ref["observation"][5])
            assert -0.005 <= lift <= GRASP_LIFT + 0.005, (seed, lift)
            assert float(o[9] + o[10]) < 0.055  # the fingers are shut on the 5 cm cube
            for _ in range(6):  # up 5 cm a step with the gripper closed: the object comes along
                obs, _, _, _, info = helped.step(np.array([0.0, 0.0, 1.0, -1.0], dtype=np.float32))
            assert float(obs["observation"][5] - o[5]) > 0.08, seed
            for _ in range(helped.spec.max_episode_steps):
                _, _, term, trunc, info = helped.step(np.zeros(4, dtype=np.float32))
                if term or trunc:
                    break
            assert info[INFO_KEY] == 1.0 and info[GRASP_INFO_KEY] == 1.0
    finally:
        stock.close()
        helped.close()


def test_grasp_probability_zero_is_the_near_start_bit_for_bit() -> None:
    a_env, b_env = (make_env_fns("FetchPickAndPlace-v4", 1, near_starts=True)[0]() for _ in range(2))
    try:
        for seed in range(4):
            a, _ = a_env.reset(seed=seed, options={OPTION_KEY: 1.0})
            b, _ = b_env.reset(seed=seed, options={OPTION_KEY: 1.0, GRASP_OPTION_KEY: 0.0})
            for k in a:
                np.testing.assert_array_equal(a[k], b[k])
    finally:
        a_env.close()
        b_env.close()


def test_decision_follows_seed_and_probability() -> None:
    env = make_env_fns("herrank/PointPush-v0", 1, near_starts=True)[0]()
    try:
        def helped(seed: int, p: float) -> bool:
            obs, _ = env.reset(seed=seed, options={OPTION_KEY: p})
            d = float(np.linalg.norm(obs["observation"][4:6]))  # puck relative to the point
            for _ in range(env.spec.max_episode_steps):
                *_, trunc, info = env.step(np.zeros(2, dtype=np.float32))
            assert trunc
            if info[INFO_KEY]:  # helped: one step from touching the puck
                assert env.unwrapped.contact - 1e-9 <= d <= env.unwrapped.contact + env.unwrapped.step_size + 1e-9
            return bool(info[INFO_KEY])

        first = [helped(s, 0.5) for s in range(400)]
        assert first == [helped(s, 0.5) for s in range(400)]  # a function of seed and p
        assert 160 <= sum(first) <= 240  # 0.5 of 400 seeded draws, within 4 standard deviations
        assert all(helped(s, 1.0) for s in range(50))
        assert not any(helped(s, 0.0) for s in range(50))
    finally:
        env.close()


def test_schedule_fades_with_the_own_start_group_0_share(tmp_path) -> None:
    run = tmp_path / "near"
    assert main(["train", "--env", "herrank/PointPush-v0", "--preset", "smoke", "--no-progress",
                 "--no-tensorboard", "--epochs", "3", "--near-starts", "0.8", "--run-dir", str(run)]) == 0
    with open(run / "progress.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert float(rows[0]["rank/near_start_p"]) == 0.8
    for prev, row in zip(rows, rows[1:], strict=False):
        expected = 0.8 * (1.0 - float(prev["rank/own_start_group_0"]))
        assert float(row["rank/near_start_p"]) == pytest.approx(expected)
    assert any(float(r["rank/near_start_frac"]) > 0 for r in rows)


def test_test_episodes_and_plain_batches_are_never_helped(tmp_path) -> None:
    from herrank.config import TrainConfig
    from herrank.train import Trainer

    cfg = TrainConfig(env_id="herrank/PointPush-v0", n_cycles=2, n_batches=2, batch_size=32, hidden=16,
                      n_test_rollouts=2, buffer_size=10_000, epochs=1, near_starts=1.0)
    tr = Trainer(cfg, tmp_path / "r", progress=False, tensorboard=False)
    try:
        helped, _ = tr.worker.generate(tr.agent, True, tr.rng, tr._reset_options())
        assert (helped.final_info[INFO_KEY] == 1.0).all()
        plain, _ = tr.worker.generate(tr.agent, False, tr.rng)  # what evaluate() runs
        assert (plain.final_info[INFO_KEY] == 0.0).all()
    finally:
        tr.close()


@pytest.mark.parametrize("args, message", [
    (["--env", "FetchReach-v4", "--near-starts", "0.5"], "no near-object start"),
    (["--env", "herrank/PointPush-v0", "--near-starts", "1.5"], "near-starts"),
    (["--env", "FetchPickAndPlace-v4", "--grasp-starts", "0.5"], "give --near-starts"),
    (["--env", "FetchPush-v4", "--near-starts", "0.5", "--grasp-starts", "0.5"], "gripper is blocked"),
])
def test_bad_near_starts_fail_before_any_run(tmp_path, capsys, args, message) -> None:
    run = tmp_path / "bad"
    assert main(["train", *args, "--preset", "smoke", "--no-progress", "--run-dir", str(run)]) == 2
    assert message in capsys.readouterr().err
    assert not run.exists()
