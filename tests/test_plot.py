"""The learning-curve plot, drawn here or by the process ``herrank train`` forks for it."""

from __future__ import annotations

import csv
import json
import os
import signal
import time

import pytest

from herrank.errors import UsageError
from herrank.plot import PlotProcess, plot_runs


def _fake_run(path, successes: list[float]) -> None:
    """A run directory with a progress.csv of ``successes`` (100 episodes per epoch)."""
    path.mkdir(parents=True)
    with open(path / "progress.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["epoch", "episodes", "test/success_rate"])
        for i, s in enumerate(successes, start=1):
            w.writerow([i, 100 * i, s])
    (path / "config.json").write_text(json.dumps({"env_id": "FetchPush-v4"}))


def test_the_plot_process_draws_what_plot_runs_draws(tmp_path) -> None:
    _fake_run(tmp_path / "a", [0.0, 0.2, 0.5, 0.7])
    _fake_run(tmp_path / "b", [0.1, 0.3, 0.4, 0.9])
    here = plot_runs([tmp_path / "a", tmp_path / "b"], tmp_path / "here.png", title="t")
    with PlotProcess() as p:
        there = p.plot_runs([tmp_path / "a", tmp_path / "b"], tmp_path / "there.png", title="t")
        assert not p._proc.is_alive()  # one plot per process: it has exited
    assert there == tmp_path / "there.png"
    # Agg draws deterministically: the same figure gives the same bytes
    assert there.read_bytes() == here.read_bytes() and here.stat().st_size > 1000


def test_the_plot_process_raises_plot_errors_here_and_falls_back_when_gone(tmp_path) -> None:
    (tmp_path / "empty").mkdir()
    with PlotProcess() as p, pytest.raises(UsageError, match="no progress.csv rows"):
        p.plot_runs([tmp_path / "empty"], tmp_path / "x.png")
    _fake_run(tmp_path / "a", [0.0, 0.5])
    with PlotProcess() as p:
        os.kill(p._proc.pid, signal.SIGKILL)
        p._proc.join()
        out = p.plot_runs([tmp_path / "a"], tmp_path / "fallback.png")  # drawn in this process
    assert out.stat().st_size > 1000


def test_a_plot_process_never_asked_exits_when_closed_and_ignores_ctrl_c() -> None:
    p = PlotProcess()
    time.sleep(0.2)
    os.kill(p._proc.pid, signal.SIGINT)  # a Ctrl-C reaches the whole process group: the parent's to handle
    time.sleep(0.2)
    assert p._proc.is_alive()
    tic = time.perf_counter()
    p.close()
    assert p._proc.exitcode == 0
    assert time.perf_counter() - tic < 5  # it saw the pipe close (the join would wait 10 s)
