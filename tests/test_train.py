"""Training loop: HER beats plain DDPG on the tiny env, FetchReach runs, logs and policies."""

import json

import numpy as np
import pytest

import herrank
from herrank.cli import main
from herrank.config import TrainConfig, preset
from herrank.logger import read_progress
from herrank.train import Trainer


def _run(tmp_path, name: str, **kw) -> list[dict[str, float]]:
    cfg = TrainConfig(**{**preset("smoke", "herrank/PointGoal-v0"), "env_id": "herrank/PointGoal-v0",
                         "torch_threads": 1, **kw})
    Trainer(cfg, tmp_path / name, progress=False, tensorboard=False).run()
    return read_progress(tmp_path / name / "progress.csv")


@pytest.mark.slow
def test_her_solves_point_env_and_plain_ddpg_does_not(tmp_path) -> None:
    """One seed suffices by the measured spread (``benchmarks/pointgoal_spread.py``: the rule's
    false-failure rate over fresh seeds is recorded in ``benchmarks/results/pointgoal_spread.json``
    and checked below to be under 1e-3)."""
    her = _run(tmp_path, "her", epochs=30, n_test_rollouts=20, seed=1)
    plain = _run(tmp_path, "none", epochs=30, n_test_rollouts=20, seed=1, replay_strategy="none")
    her_final = np.mean([r["test/success_rate"] for r in her[-5:]])
    plain_final = np.mean([r["test/success_rate"] for r in plain[-5:]])
    assert her_final >= 0.4, her_final
    assert plain_final <= her_final - 0.25, (her_final, plain_final)


def test_progress_columns_and_counters(tmp_path) -> None:
    rows = _run(tmp_path, "cols", epochs=2)
    need = {"epoch", "episodes", "env_steps", "updates", "test/success_rate", "test/mean_return",
            "train/success_rate", "train/critic_loss", "train/actor_loss", "time/updates_per_s",
            "time/env_steps_per_s", "time/wall_s"}
    assert need <= set(rows[0])
    assert [r["episodes"] for r in rows] == [10, 20]  # 5 cycles x 2 episodes
    assert rows[1]["env_steps"] == 20 * 20 and rows[1]["updates"] == 2 * 5 * 10
    assert rows[1]["time/wall_s"] > rows[0]["time/wall_s"] > 0


def test_fetchreach_smoke_eval_plot_and_policy(tmp_path, capsys) -> None:
    run = tmp_path / "reach"
    rc = main(["train", "--env", "FetchReach-v4", "--epochs", "1", "--n-cycles", "2", "--n-batches", "5",
               "--n-test-rollouts", "2", "--run-dir", str(run), "--no-progress"])
    assert rc == 0
    assert (run / "learning_curve.png").stat().st_size > 1000
    assert list((run / "tb").glob("events.out.tfevents.*"))
    for f in ("state.pt", "best.pt", "policy.pt", "buffer/epoch_00001.npz"):
        assert (run / "checkpoints" / f).is_file(), f
    capsys.readouterr()
    assert main(["eval", "--run-dir", str(run), "--episodes", "3", "--seed", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["episodes"] == 3 and 0.0 <= out["success_rate"] <= 1.0 and out["mean_return"] <= 0
    policy = herrank.load_policy(run)
    import gymnasium as gym

    env = gym.make("FetchReach-v4")
    obs, _ = env.reset(seed=0)
    a = policy.act(obs)
    assert a.shape == (4,) and np.all(np.abs(a) <= 1.0)
    np.testing.assert_array_equal(a, policy.act(obs))
    env.close()
    assert main(["plot", str(run), str(run), "--out", str(tmp_path / "c.png")]) == 0
    assert (tmp_path / "c.png").stat().st_size > 1000


def test_the_her_rule_is_the_one_the_spread_was_measured_for() -> None:
    from pathlib import Path

    d = json.loads((Path(__file__).resolve().parent.parent / "benchmarks" / "results"
                    / "pointgoal_spread.json").read_text())
    assert d["test_rule"] == "over 1 seeds: mean HER success >= 0.4 and mean lead over plain >= 0.25"
    assert d["settings"]["epochs"] == 30 and d["settings"]["n_test_rollouts"] == 20
    assert len(d["seeds"]) >= 20
    assert d["false_failure_normal_approx"] < 1e-3 and d["false_failure_over_all_subsets"] < 1e-3


def test_target_success_stops_where_the_stats_definition_first_reaches(tmp_path) -> None:
    """--target-success ends the run at the first epoch whose trailing mean (herrank.stats) reaches
    the level, and the CSV then says the same; test outcomes are forced so the stop is certain."""
    from herrank.rollout import RolloutStats
    from herrank.stats import first_reach, load_run

    cfg = TrainConfig(**{**preset("smoke", "herrank/PointGoal-v0"), "env_id": "herrank/PointGoal-v0",
                         "torch_threads": 1, "epochs": 6, "target_success": 0.5})
    trainer = Trainer(cfg, tmp_path / "stop", progress=False, tensorboard=False)
    forced = iter([0, 1, 1, 1, 1, 1])  # per epoch: none, then all test episodes succeed
    real = trainer.worker.evaluate

    def evaluate(agent, n, rng):  # type: ignore[no-untyped-def]
        out = real(agent, n, rng)
        return RolloutStats(np.full(n, next(forced), dtype=out.success.dtype), out.returns)

    trainer.worker.evaluate = evaluate  # type: ignore[method-assign]
    trainer.run()
    rows = read_progress(tmp_path / "stop" / "progress.csv")
    assert [r["test/success_rate"] for r in rows] == [0.0, 1.0]  # (0 + 4) / 8 = 0.5 at epoch 2
    run = load_run(tmp_path / "stop")
    reach = first_reach(run, 0.5)
    assert not reach.censored and reach.epoch == len(rows) == 2
    assert run.stopped_at == 0.5  # herrank report reads the stop from target.json
    hit = json.loads((tmp_path / "stop" / "target.json").read_text())
    assert (hit["epoch"], hit["episodes"]) == (2, int(rows[-1]["episodes"]))
    assert hit["wall_s"] == pytest.approx(rows[-1]["time/wall_s"], rel=1e-4)
