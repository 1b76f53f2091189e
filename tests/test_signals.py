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


class _SignalsWhilePickled:
    """Pickles as the int 1, sending the process SIGINT while it is being written."""

    def __reduce__(self) -> tuple[type, tuple[int]]:
        signal.raise_signal(signal.SIGINT)
        return (int, (1,))


def test_a_stop_signal_during_a_checkpoint_write_waits_for_it(tmp_path) -> None:
    """Ctrl-C in the middle of ``torch.save`` used to cut the zip file short and end the process
    with a RuntimeError (exit 1) instead of the interrupt; now the file is written whole first."""
    import numpy as np
    import torch

    from herrank.core.io import atomic_savez, atomic_torch_save

    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        path = tmp_path / "state.pt"
        with pytest.raises(KeyboardInterrupt):
            atomic_torch_save({"x": torch.arange(1000), "bomb": _SignalsWhilePickled()}, path)
        back = torch.load(path, weights_only=False)  # the int comes back through a reduce
        assert back["bomb"] == 1 and torch.equal(back["x"], torch.arange(1000))
        assert not path.with_name("state.pt.tmp").exists()
        npz = tmp_path / "log.npz"
        with pytest.raises(KeyboardInterrupt):
            atomic_savez(npz, {"a": np.arange(5), "b": np.array([_SignalsWhilePickled()], dtype=object)})
        assert np.load(npz, allow_pickle=True)["a"].tolist() == [0, 1, 2, 3, 4]
    finally:
        signal.signal(signal.SIGINT, old)


def test_an_ignored_signal_stays_ignored_and_blocks_nest() -> None:
    """A held signal goes to the handler that was in place: ignored stays ignored, and an inner
    block hands what it held to the outer one, which delivers it when it ends."""
    from herrank.core.io import deferred_signals

    got: list[int] = []
    old = signal.signal(signal.SIGINT, lambda s, f: got.append(s))
    old_term = signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        with deferred_signals():
            with deferred_signals():
                signal.raise_signal(signal.SIGINT)
                signal.raise_signal(signal.SIGTERM)
            assert got == []  # still held by the outer block
        assert got == [signal.SIGINT]
    finally:
        signal.signal(signal.SIGINT, old)
        signal.signal(signal.SIGTERM, old_term)


def test_a_signal_between_the_progress_row_and_the_state_lands_after_the_epoch(tmp_path) -> None:
    """The window the CI run hit: the stop arrives after the epoch's CSV row, before ``state.pt``.
    The epoch is finished whole (row and state agree), then the run stops and resumes from it."""
    from herrank.config import TrainConfig, preset
    from herrank.train import Trainer

    cfg = TrainConfig(**{**preset("smoke", "herrank/PointPush-v0"), "env_id": "herrank/PointPush-v0",
                         "torch_threads": 1, "epochs": 3})
    run = tmp_path / "run"
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        trainer = Trainer(cfg, run, progress=False, tensorboard=False)
        real = trainer.logger.log

        def log(row):  # type: ignore[no-untyped-def]
            real(row)
            signal.raise_signal(signal.SIGINT)

        trainer.logger.log = log  # type: ignore[method-assign]
        with pytest.raises(KeyboardInterrupt):
            trainer.run()
    finally:
        signal.signal(signal.SIGINT, old)
    assert [int(r["epoch"]) for r in read_progress(run / "progress.csv")] == [1]
    resumed = Trainer(cfg, run, resume=True, progress=False, tensorboard=False)
    assert resumed.epoch == 1
    resumed.run()
    assert [int(r["epoch"]) for r in read_progress(run / "progress.csv")] == [1, 2, 3]
