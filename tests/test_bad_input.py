"""Bad input: one line on stderr, exit code 2, no traceback, existing run data untouched."""

import hashlib
import subprocess
import sys
from pathlib import Path

import pytest


def herrank(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "herrank.cli", *args], capture_output=True,
                          text=True, timeout=120)


def digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("runs") / "done"
    r = herrank("train", "--env", "herrank/PointGoal-v0", "--preset", "smoke", "--epochs", "1",
                "--run-dir", str(run), "--no-progress", "--no-tensorboard")
    assert r.returncode == 0, r.stderr
    return run


def assert_clean_error(r: subprocess.CompletedProcess, *needles: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and "Adroit" not in ln]
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    for n in needles:
        assert n in lines[0], lines[0]


def test_unknown_env_suggests_close_names(tmp_path) -> None:
    r = herrank("train", "--env", "FetchPsh-v4", "--run-dir", str(tmp_path / "x"))
    assert_clean_error(r, "unknown env id", "FetchPush-v4")
    assert not (tmp_path / "x").exists()


def test_not_a_goal_env(tmp_path) -> None:
    r = herrank("train", "--env", "CartPole-v1", "--run-dir", str(tmp_path / "x"))
    assert_clean_error(r, "not a goal env")


@pytest.mark.parametrize("flag,value", [("--epochs", "0"), ("--n-cycles", "-3"), ("--batch-size", "0"),
                                        ("--n-test-rollouts", "0"), ("--buffer-size", "-1")])
def test_non_positive_counts(tmp_path, flag: str, value: str) -> None:
    r = herrank("train", "--env", "herrank/PointGoal-v0", flag, value, "--run-dir", str(tmp_path / "x"))
    assert_clean_error(r, flag, "positive")
    assert not (tmp_path / "x").exists()


def test_eval_episodes_must_be_positive(finished_run) -> None:
    assert_clean_error(herrank("eval", "--run-dir", str(finished_run), "--episodes", "0"), "positive")


def test_existing_run_is_not_overwritten(finished_run) -> None:
    before = digest(finished_run)
    r = herrank("train", "--env", "herrank/PointGoal-v0", "--run-dir", str(finished_run))
    assert_clean_error(r, "already holds a run", "--resume", "--force")
    assert digest(finished_run) == before


@pytest.mark.parametrize("name", ["state.pt", "best.pt"])
def test_corrupt_checkpoint(finished_run, tmp_path, name: str) -> None:
    import shutil

    run = tmp_path / "copy"
    shutil.copytree(finished_run, run)
    (run / "checkpoints" / name).write_bytes(b"\x00not a checkpoint" * 10)
    before = digest(run)
    if name == "state.pt":
        r = herrank("train", "--resume", str(run), "--epochs", "2", "--no-progress")
    else:
        r = herrank("eval", "--run-dir", str(run), "--episodes", "2")
    assert_clean_error(r, "corrupt or unreadable checkpoint", name)
    assert digest(run) == before


def test_resume_of_a_dir_without_run(tmp_path) -> None:
    assert_clean_error(herrank("train", "--resume", str(tmp_path)), "no herrank run")


def test_bad_flag_value_is_one_line(tmp_path) -> None:
    assert_clean_error(herrank("train", "--epochs", "many"), "invalid int value")


@pytest.mark.parametrize("args,needle", [
    (["--ranker", "magic"], "unknown --ranker"),
    (["--ranker", "oracle", "--rank-threshold", "5"], "--rank-threshold"),
    (["--ranker", "oracle", "--rank-threshold", "-1"], "--rank-threshold"),
    (["--ranker", "cnn:/no/such/ercnn.pt"], "does not exist"),
    (["--rank-mode", "soft"], "needs a ranker"),
    (["--priority", "rank"], "now --rank-mode soft"),
    (["--priority", "loud"], "unknown --priority"),
    (["--ranker", "oracle", "--rank-edges", "0.3,0.1"], "--rank-edges"),
])
def test_bad_ranking_flags_touch_nothing(finished_run, args: list[str], needle: str) -> None:
    """Ranking mistakes are caught before training, even with --force on an existing run."""
    before = digest(finished_run)
    r = herrank("train", "--env", "FetchPush-v4", *args, "--run-dir", str(finished_run), "--force")
    assert_clean_error(r, needle)
    assert digest(finished_run) == before


def test_oracle_for_an_env_it_does_not_know(finished_run) -> None:
    before = digest(finished_run)
    r = herrank("train", "--env", "herrank/PointGoal-v0", "--ranker", "oracle",
                "--run-dir", str(finished_run), "--force")
    assert_clean_error(r, "no oracle ranker", "PointGoal")
    assert digest(finished_run) == before
