"""Checkpoints: a run killed with SIGKILL mid-epoch resumes and matches an uninterrupted run."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from herrank.checkpoint import safe_load
from herrank.logger import read_progress

EPOCHS = 6
FLAGS = ["--env", "herrank/PointGoal-v0", "--preset", "smoke", "--no-progress", "--no-tensorboard",
         "--n-cycles", "20", "--seed", "3"]


def _train(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "herrank.cli", "train", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


@pytest.mark.slow
def test_resume_after_sigkill_matches_uninterrupted(tmp_path) -> None:
    ref, run = tmp_path / "ref", tmp_path / "run"
    p = _train(*FLAGS, "--epochs", str(EPOCHS), "--run-dir", str(ref))
    assert p.wait(timeout=300) == 0, p.stderr.read()

    # The run to kill is asked for far more epochs than the reference, so the kill lands mid-run
    # however fast the host is; it is frozen (SIGSTOP) the moment its second epoch is logged and
    # then killed, and the resume shortens it to EPOCHS (a resume may change the length).
    p = _train(*FLAGS, "--epochs", "1000", "--run-dir", str(run))
    deadline = time.time() + 300
    while not (run / "progress.csv").exists() or len(read_progress(run / "progress.csv")) < 2:
        assert time.time() < deadline and p.poll() is None, "the run should log two epochs"
        time.sleep(0.01)
    os.kill(p.pid, signal.SIGSTOP)
    children = [int(c) for c in Path(f"/proc/{p.pid}/task/{p.pid}/children").read_text().split()]
    assert children, "herrank train has its plot process (and workers) by now"
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    done = len(read_progress(run / "progress.csv"))
    assert 2 <= done < EPOCHS, "the kill should land mid-run"
    # ... and its child processes see it gone and exit by themselves
    deadline = time.time() + 20
    while any(Path(f"/proc/{c}").exists() and "Z" not in Path(f"/proc/{c}/stat").read_text().split()[2]
              for c in children):
        assert time.time() < deadline, "a child of the killed run is still running"
        time.sleep(0.1)

    p = _train("--resume", str(run), "--epochs", str(EPOCHS), "--no-progress")
    assert p.wait(timeout=300) == 0, p.stderr.read()

    rows, ref_rows = read_progress(run / "progress.csv"), read_progress(ref / "progress.csv")
    assert [r["epoch"] for r in rows] == list(range(1, EPOCHS + 1))
    assert len(list((run / "checkpoints" / "buffer").glob("epoch_*.npz"))) == EPOCHS
    assert not list(run.rglob("*.tmp"))
    assert safe_load(run / "checkpoints" / "state.pt")["epoch"] == EPOCHS
    # Same seeds, restored RNG, buffer, optimiser and normalisers: the same learning.
    for a, b in zip(rows, ref_rows, strict=True):
        for k in ("test/success_rate", "train/critic_loss", "train/actor_loss", "train/q_mean"):
            assert a[k] == pytest.approx(b[k], rel=1e-4, abs=1e-6), (a["epoch"], k)


def test_a_run_directory_being_trained_elsewhere_is_refused(tmp_path) -> None:
    """While another process holds a run directory's lock, ``herrank train`` on it (resume or
    --force) stops with one line before touching a file; once that process is gone, it runs."""
    from tests.cli_helpers import herrank_cli, one_error_line

    run = tmp_path / "run"
    base = ["train", "--env", "herrank/PointGoal-v0", "--preset", "smoke", "--epochs", "1",
            "--no-progress", "--no-tensorboard", "--torch-threads", "1"]
    assert herrank_cli(*base, "--run-dir", str(run)).returncode == 0
    before = (run / "progress.csv").read_text()
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time\nfrom herrank.checkpoint import RunStore\n"
                               f"RunStore({str(run)!r}).lock()\nprint('locked', flush=True)\ntime.sleep(60)\n"],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        for extra in (["--resume", str(run), "--epochs", "2"], ["--run-dir", str(run), "--force"]):
            r = herrank_cli(*(base if extra[0] != "--resume" else base[:1]), *extra,
                            *(["--no-progress", "--no-tensorboard"] if extra[0] == "--resume" else []))
            one_error_line(r, "being trained by another process")
            assert (run / "progress.csv").read_text() == before
    finally:
        holder.kill()
        holder.wait()
    assert herrank_cli("train", "--resume", str(run), "--epochs", "2", "--no-progress", "--no-tensorboard").returncode == 0
    assert len(read_progress(run / "progress.csv")) == 2
