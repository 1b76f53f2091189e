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


class FailingRanker:
    """A ranker that raises: its error must reach the trainer's process."""

    name = "failing"

    def rank(self, episodes):  # noqa: ANN001, ANN201
        raise ValueError("no groups today")


def test_background_ranker_returns_groups_in_order_and_reports_errors() -> None:
    """``BackgroundRanker`` ranks in a child process exactly as the ranker does here, batch by
    batch in submission order; a ranker's exception becomes a RuntimeError with its traceback."""
    import pytest

    from herrank.core.episode import Episodes
    from herrank.ranking import make_ranker
    from herrank.ranking.background import BackgroundRanker

    rng = np.random.default_rng(0)
    oracle = make_ranker("oracle", "herrank/PointPush-v0")
    assert oracle is not None

    def batch(n: int) -> Episodes:
        T = 5
        return Episodes(rng.normal(size=(n, T + 1, 6)).astype(np.float32),
                        rng.uniform(-1, 1, size=(n, T + 1, 2)).astype(np.float32),
                        rng.uniform(-1, 1, size=(n, T, 2)).astype(np.float32),
                        rng.normal(size=(n, T, 2)).astype(np.float32),
                        {"is_success": rng.integers(0, 2, n).astype(np.float64)})

    batches = [batch(n) for n in (3, 1, 4)]
    bg = BackgroundRanker(oracle)
    try:
        for b in batches:
            bg.submit(b)
        assert bg.pending == 3
        got = bg.take()
        assert bg.pending == 0
        assert len(got) == 3
        for b, g in zip(batches, got, strict=True):
            np.testing.assert_array_equal(g, oracle.rank(b))
        np.testing.assert_array_equal(bg.rank(batches[0]), oracle.rank(batches[0]))
    finally:
        bg.close()
    bad = BackgroundRanker(FailingRanker())
    try:
        bad.submit(batches[0])
        with pytest.raises(RuntimeError, match="no groups today"):
            bad.take()
    finally:
        bad.close()


class BusyRanker:
    """Spends at least 50 ms of its process's CPU per batch, then ranks every episode group 0."""

    name = "busy"
    CPU_S = 0.05

    def rank(self, episodes):  # noqa: ANN001, ANN201
        import time

        tic = time.process_time()
        while time.process_time() - tic < self.CPU_S:
            pass
        return np.zeros(episodes.n, np.int64)


def test_background_ranker_counts_its_cpu_seconds() -> None:
    """``cpu_s`` adds up the child's CPU time per taken batch: at least what the ranker burnt,
    and not the parent's (which only waits)."""
    from herrank.core.episode import Episodes
    from herrank.ranking.background import BackgroundRanker

    episodes = Episodes(np.zeros((2, 3, 4), np.float32), np.zeros((2, 3, 2), np.float32),
                        np.zeros((2, 2, 2), np.float32), np.zeros((2, 2, 2), np.float32), {})
    bg = BackgroundRanker(BusyRanker())
    try:
        assert bg.cpu_s == 0.0
        for _ in range(3):
            bg.submit(episodes)
        bg.take()
        assert bg.cpu_s >= 3 * BusyRanker.CPU_S
        assert bg.cpu_s < 3 * BusyRanker.CPU_S + 5.0  # one batch's overhead, not a clock's drift
    finally:
        bg.close()


class PolicyRanker:
    """Ranks every episode 1 if its process runs at ``SCHED_IDLE``, else 0."""

    name = "policy"

    def rank(self, episodes):  # noqa: ANN001, ANN201
        import os

        return np.full(episodes.n, int(os.sched_getscheduler(0) == os.SCHED_IDLE), np.int64)


def test_background_ranker_runs_at_idle_priority_unless_told_not_to() -> None:
    """The child runs at ``SCHED_IDLE`` (only on otherwise idle cores) by default, at normal
    priority with ``idle=False``; the parent's own policy is untouched."""
    import os

    import pytest

    from herrank.core.episode import Episodes
    from herrank.ranking.background import BackgroundRanker

    if not hasattr(os, "SCHED_IDLE"):
        pytest.skip("no SCHED_IDLE on this platform (the ranker falls back to nice 19)")
    episodes = Episodes(np.zeros((2, 3, 4), np.float32), np.zeros((2, 3, 2), np.float32),
                        np.zeros((2, 2, 2), np.float32), np.zeros((2, 2, 2), np.float32), {})
    before = os.sched_getscheduler(0)
    if before == os.SCHED_IDLE:
        pytest.skip("the test process itself runs at SCHED_IDLE, so every child inherits it")
    for idle, expected in ((True, 1), (False, 0)):
        bg = BackgroundRanker(PolicyRanker(), idle=idle)
        try:
            np.testing.assert_array_equal(bg.rank(episodes), [expected, expected])
        finally:
            bg.close()
    assert os.sched_getscheduler(0) == before


def test_rank_async_groups_arrive_one_cycle_late(tmp_path) -> None:
    """--rank-async: a cycle's episodes are unranked (-1) through their own cycle and carry the
    ranker's groups from the next store on; at an epoch's end every stored episode is ranked,
    with the groups the ranker gives in this process."""
    from herrank.config import TrainConfig

    cfg = TrainConfig(env_id="herrank/PointPush-v0", n_cycles=3, n_batches=2, batch_size=32, hidden=16,
                      n_test_rollouts=2, buffer_size=10_000, epochs=1, ranker="oracle", rank_async=True)
    tr = Trainer(cfg, tmp_path / "r", progress=False, tensorboard=False)
    try:
        assert tr.background is not None and tr.oracle is not None
        first, _ = tr.worker.generate(tr.agent, True, tr.rng)
        tr._store(first)
        n = first.n
        assert (tr.buffer.rank[:n] == -1).all()  # pending during its own cycle
        assert not tr.sampler.relabel_mask[:n].any() if tr.sampler.relabel_mask is not None else True
        second, _ = tr.worker.generate(tr.agent, True, tr.rng)
        tr._store(second)
        np.testing.assert_array_equal(tr.buffer.rank[:n], tr.oracle.rank(first))
        assert (tr.buffer.rank[n:2 * n] == -1).all()
        tr._take_ranks()
        np.testing.assert_array_equal(tr.buffer.rank[n:2 * n], tr.oracle.rank(second))
        row = tr.train_epoch()
        size = tr.buffer.size
        np.testing.assert_array_equal(tr.buffer.rank[:size], tr.oracle.rank(tr.buffer.get(np.arange(size))))
        assert abs(sum(row[f"rank/group_{g}"] for g in range(5)) - 1.0) < 1e-9
        assert row["time/rank_wait_s"] >= 0.0
        assert row["time/rank_cpu_s"] > 0.0  # the child's CPU seconds for this epoch's batches
    finally:
        tr.close()


def test_rank_async_is_reproducible(tmp_path) -> None:
    """The lag is one cycle whatever the host's speed: two async runs log the same numbers."""
    logs = []
    for name in ("a", "b"):
        run = tmp_path / name
        assert main(["train", "--env", "herrank/PointPush-v0", "--preset", "smoke", "--no-progress",
                     "--no-tensorboard", "--epochs", "2", "--ranker", "oracle", "--rank-async",
                     "--rank-threshold", "0", "--run-dir", str(run)]) == 0
        logs.append([{k: v for k, v in r.items() if not k.startswith(("time/", "sys/"))} for r in rows(run)])
    assert logs[0] == logs[1]
