"""The ranking switches inside the trainer: logs, relabelling, resume."""

from __future__ import annotations

import csv
import json

import numpy as np

from herrank.cli import main
from herrank.train import Trainer


def rows(run) -> list[dict[str, str]]:
    with open(run / "progress.csv") as fh:
        return list(csv.DictReader(fh))


def test_filter_logs_and_relabel_fraction(tmp_path) -> None:
    run = tmp_path / "rank"
    assert main(["train", "--env", "herrank/PointPush-v0", "--preset", "smoke", "--no-progress",
                 "--no-tensorboard", "--epochs", "2", "--ranker", "oracle", "--rank-threshold", "0",
                 "--run-dir", str(run)]) == 0
    last = rows(run)[-1]
    hist = [float(last[f"rank/group_{g}"]) for g in range(5)]
    assert abs(sum(hist) - 1.0) < 1e-6
    filtered = float(last["rank/filtered_frac"])
    assert abs(filtered - sum(hist[1:])) < 1e-6  # threshold 0: all but group 0 filtered
    # only group-0 episodes may be relabelled, so at most 0.8 of the samples are, and fewer when
    # most stored episodes failed
    assert float(last["rank/relabelled_frac"]) < 0.8


def test_trainer_samples_by_scheme(tmp_path) -> None:
    """The episode probabilities the trainer uses are the scheme's over the stored ranks."""
    from herrank.config import TrainConfig

    cfg = TrainConfig(env_id="herrank/PointPush-v0", n_cycles=3, n_batches=2, batch_size=32, hidden=16,
                      n_test_rollouts=2, buffer_size=10_000, epochs=1, ranker="oracle")
    tr = Trainer(cfg, tmp_path / "r", progress=False, tensorboard=False)
    try:
        tr.train_epoch()
        size = tr.buffer.size
        rank = tr.buffer.rank[:size]
        assert (rank >= 0).all()
        expected = np.where(rank <= 3, 5.0, 1.0)
        np.testing.assert_allclose(tr.sampler.episode_p, expected / expected.sum())
        np.testing.assert_array_equal(tr.sampler.relabel_mask, rank <= 3)
    finally:
        tr.close()


def test_resume_restores_ranks(tmp_path) -> None:
    run = tmp_path / "r"
    args = ["train", "--env", "herrank/PointPush-v0", "--preset", "smoke", "--no-progress", "--no-tensorboard",
            "--ranker", "oracle", "--priority", "energy", "--run-dir", str(run)]
    assert main([*args, "--epochs", "1"]) == 0
    assert main(["train", "--resume", str(run), "--epochs", "2", "--torch-threads", "2",
                 "--no-progress", "--no-tensorboard"]) == 0
    assert [r["epoch"] for r in rows(run)] == ["1", "2"]
    assert json.loads((run / "config.json").read_text())["torch_threads"] == 2  # a resource setting
    assert main(["train", "--resume", str(run), "--epochs", "3", "--batch-size", "8"]) == 2
    assert "rank/energy_mean" in rows(run)[-1]


class WorstRanker:
    """A custom ranker: every episode is group 4."""

    name = "worst"

    def rank(self, episodes):  # noqa: ANN001, ANN201
        return np.full(episodes.n, 4)


def test_custom_ranker_plugs_in(tmp_path) -> None:
    """A Ranker passed to the Trainer is used as is; group 4 fails the default threshold."""
    from herrank.config import TrainConfig

    cfg = TrainConfig(env_id="herrank/PointGoal-v0", n_cycles=2, n_batches=3, batch_size=16, hidden=16,
                      n_test_rollouts=2, buffer_size=10_000, epochs=1)
    tr = Trainer(cfg, tmp_path / "r", progress=False, tensorboard=False, ranker=WorstRanker())
    try:
        row = tr.train_epoch()
    finally:
        tr.close()
    assert row["rank/group_4"] == 1.0 and row["rank/filtered_frac"] == 1.0
    assert row["rank/relabelled_frac"] == 0.0  # nothing passes, so nothing is relabelled
