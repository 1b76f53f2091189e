"""SIGINT and SIGTERM stop ``herrank train`` as Ctrl-C does (exit 130, the checkpoint of the last
finished epoch stands, ``--resume`` picks up), also when the process was started with SIGINT
ignored, as a non-interactive shell starts a background job (``cmd &`` in a script)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from herrank.logger import read_progress


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_training_cleanly_and_resume_continues(tmp_path, sig: signal.Signals) -> None:
    run = tmp_path / "run"
    epochs = 200  # far more than the seconds before the signal can finish, on any host
    cmd = [sys.executable, "-m", "herrank.cli", "train", "--env", "herrank/PointPush-v0", "--preset", "smoke",
           "--epochs", str(epochs), "--run-dir", str(run), "--no-tensorboard", "--torch-threads", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not read_progress(run / "progress.csv"):
        time.sleep(0.05)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted; resume with --resume" in err
    done = [int(r["epoch"]) for r in read_progress(run / "progress.csv")]
    assert 1 <= len(done) < epochs and done == list(range(1, len(done) + 1))
    again = subprocess.run([*cmd[:4], "--resume", str(run), "--epochs", str(len(done) + 1)],
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert [int(r["epoch"]) for r in read_progress(run / "progress.csv")] == list(range(1, len(done) + 2))
