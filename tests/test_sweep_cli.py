"""``herrank sweep``: a spec's grid runs to the end, a rerun skips it, bad specs fail before any
run starts, a run whose process is killed resumes with contiguous epochs, and Ray runs the grid."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from herrank.logger import read_progress
from tests.cli_helpers import herrank_cli, one_error_line

GRID = """
[sweep]
envs = ["herrank/PointPush-v0"]
seeds = {seeds}
epochs = {epochs}
flags = "--preset smoke --no-tensorboard"
[variants]
her = ""
rank = "--ranker oracle"
"""


def spec(tmp_path: Path, seeds: str = "[0]", epochs: int = 1, text: str | None = None) -> Path:
    path = tmp_path / "grid.toml"
    path.write_text(text if text is not None else GRID.format(seeds=seeds, epochs=epochs))
    return path


def results_of(root: Path) -> dict[str, int]:
    """run name -> epochs in its committed-results CSV."""
    return {str(p.parent.relative_to(root)): len(read_progress(p)) for p in root.rglob("progress.csv")}


def test_local_sweep_runs_the_grid_then_skips_it(tmp_path) -> None:
    s, runs, res = spec(tmp_path), tmp_path / "runs", tmp_path / "res"
    r = herrank_cli("sweep", str(s), "--out", str(runs), "--results", str(res), "--no-progress")
    assert r.returncode == 0, r.stderr
    assert results_of(res) == {"herrank-PointPush-v0/her/seed0": 1, "herrank-PointPush-v0/rank/seed0": 1}
    assert (runs / "herrank-PointPush-v0" / "rank" / "seed0" / "checkpoints" / "state.pt").exists()
    again = herrank_cli("sweep", str(s), "--out", str(runs), "--results", str(res), "--no-progress")
    assert again.returncode == 0 and "2 runs, 2 already done, 0 finished now" in again.stderr, again.stderr


def test_a_run_made_with_other_settings_is_not_resumed_under_an_edited_spec(tmp_path) -> None:
    """A resume keeps the run's own config, so a spec whose flags now give other settings (an
    edited variant, or a preset that changed) must stop before that run, and leave it as it is."""
    runs, res = tmp_path / "runs", tmp_path / "res"
    assert herrank_cli("sweep", str(spec(tmp_path)), "--out", str(runs), "--results", str(res),
                       "--no-progress").returncode == 0
    csv = runs / "herrank-PointPush-v0" / "rank" / "seed0" / "progress.csv"
    before = csv.read_text()
    edited = GRID.format(seeds="[0]", epochs=2).replace('"--ranker oracle"', '"--ranker oracle --n-step 3"')
    r = herrank_cli("sweep", str(spec(tmp_path, text=edited)), "--out", str(runs), "--results", str(res),
                    "--no-progress")
    one_error_line(r, "n_step 1 (spec: 3)")
    assert csv.read_text() == before
    longer = herrank_cli("sweep", str(spec(tmp_path, epochs=2)), "--out", str(runs), "--results", str(res),
                         "--no-progress")  # the same flags, a longer schedule: resumes
    assert longer.returncode == 0, longer.stderr
    assert len(read_progress(csv)) == 2


@pytest.mark.parametrize(("text", "needle"), [
    (GRID.format(seeds="[0]", epochs=1).replace("herrank/PointPush-v0", "herrank/NoSuch-v0"), "unknown env id"),
    (GRID.format(seeds="[0]", epochs=1).replace('rank = "--ranker oracle"', 'rank = "--no-such-flag 1"'),
     "variant 'rank'"),
    (GRID.format(seeds="[]", epochs=1), "the grid is empty"),
    (GRID.format(seeds="[0]", epochs=0), "epochs must be a positive integer"),
    (GRID.format(seeds="[0]", epochs=1).replace('her = ""', 'her = "--seed 3"'), "the sweep sets those itself"),
    ("[sweep\n", "not valid TOML"),
    (GRID.format(seeds="[0]", epochs=1).replace("[variants]", 'order = "random"\n[variants]'), "order must be"),
])
def test_bad_specs_fail_before_any_run(tmp_path, text: str, needle: str) -> None:
    runs = tmp_path / "runs"
    r = herrank_cli("sweep", str(spec(tmp_path, text=text)), "--out", str(runs), "--results",
                    str(tmp_path / "res"), "--no-progress")
    one_error_line(r, needle)
    assert not runs.exists()



def test_an_unknown_slice_fails_before_any_run(tmp_path) -> None:
    runs = tmp_path / "runs"
    r = herrank_cli("sweep", str(spec(tmp_path)), "--out", str(runs), "--results", str(tmp_path / "res"),
                    "--only-variants", "rank", "nosuch", "--no-progress")
    one_error_line(r, "no variant 'nosuch'")
    assert not runs.exists()

def test_unreachable_ray_address_fails_before_any_run(tmp_path) -> None:
    pytest.importorskip("ray")
    runs = tmp_path / "runs"
    r = herrank_cli("sweep", str(spec(tmp_path)), "--out", str(runs), "--results", str(tmp_path / "res"),
                    "--backend", "ray", "--address", "127.0.0.1:9", "--no-progress")
    one_error_line(r, "cannot reach a Ray cluster")
    assert not (runs / "herrank-PointPush-v0" / "her").exists()


@pytest.mark.slow
def test_a_killed_run_resumes_and_its_epochs_stay_contiguous(tmp_path) -> None:
    """The run's process is frozen once it has checkpointed an epoch, then killed: the sweep starts it
    again, it resumes from its checkpoint, and the CSV holds epochs 1..N once each."""
    text = GRID.format(seeds="[0]", epochs=6).replace('rank = "--ranker oracle"\n', "")
    s, runs = spec(tmp_path, text=text), tmp_path / "runs"
    run_dir = runs / "herrank-PointPush-v0" / "her" / "seed0"
    proc = subprocess.Popen([sys.executable, "-m", "herrank.cli", "sweep", str(s), "--out", str(runs),
                             "--results", str(tmp_path / "res"), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    killed_at = None
    while time.monotonic() < deadline and killed_at is None:
        pid_file = run_dir / "train.pid"
        checkpoint = run_dir / "checkpoints" / "state.pt"
        if pid_file.exists() and checkpoint.exists() and read_progress(run_dir / "progress.csv"):
            pid = int(pid_file.read_text())
            os.kill(pid, signal.SIGSTOP)
            killed_at = len(read_progress(run_dir / "progress.csv"))
            os.kill(pid, signal.SIGKILL)
        time.sleep(0.02)
    out, err = proc.communicate(timeout=300)
    assert killed_at is not None and 1 <= killed_at < 6, killed_at
    assert proc.returncode == 0, err
    assert [int(r["epoch"]) for r in read_progress(run_dir / "progress.csv")] == [1, 2, 3, 4, 5, 6]
    log = (run_dir / "train.log").read_text()
    assert "attempt 2" in log and "--resume" in log.split("attempt 2")[1].splitlines()[0]


@pytest.mark.slow
def test_ctrl_c_stops_every_run_and_the_same_command_picks_up(tmp_path) -> None:
    """SIGINT to the sweep (as Ctrl-C) stops it and its runs, exit 130; the same command then
    finishes both runs, each with epochs 1..N once."""
    # 60 smoke epochs: seconds of work left after the first epoch's row even on a host several
    # times faster than this one, so the signal always lands while both runs are training
    epochs = 60
    text = GRID.format(seeds="[0]", epochs=epochs)
    s, runs, res = spec(tmp_path, text=text), tmp_path / "runs", tmp_path / "res"
    cmd = [sys.executable, "-m", "herrank.cli", "sweep", str(s), "--out", str(runs), "--results", str(res),
           "--no-progress"]
    # Started with SIGINT ignored, as a script's background job (``cmd &``) is: the sweep
    # takes SIGINT back itself, and its runs inherit the default.
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    first = runs / "herrank-PointPush-v0" / "her" / "seed0"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not read_progress(first / "progress.csv"):
        time.sleep(0.05)
    pids = [int(p.read_text()) for p in runs.rglob("train.pid")]
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "run the same command again" in err
    for pid in pids:  # the runs stopped with the sweep
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    assert results_of(res).get("herrank-PointPush-v0/her/seed0", 0) < epochs
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    for variant in ("her", "rank"):
        rows = read_progress(runs / "herrank-PointPush-v0" / variant / "seed0" / "progress.csv")
        assert [int(r["epoch"]) for r in rows] == list(range(1, epochs + 1))


@pytest.mark.slow
def test_ray_runs_a_two_by_two_grid_on_a_local_instance(tmp_path) -> None:
    pytest.importorskip("ray")
    s, runs, res = spec(tmp_path, seeds="[0, 1]"), tmp_path / "runs", tmp_path / "res"
    r = subprocess.run([sys.executable, "-m", "herrank.cli", "sweep", str(s), "--out", str(runs), "--results",
                        str(res), "--backend", "ray", "--no-progress"], capture_output=True, text=True,
                       timeout=900)  # Ray's own start-up is most of it
    assert r.returncode == 0, r.stderr
    assert results_of(res) == {f"herrank-PointPush-v0/{v}/seed{k}": 1 for v in ("her", "rank") for k in (0, 1)}
