"""``--torch-threads auto`` (the default of a new run) decides from CPU affinity alone."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from herrank.cli import auto_threads


def test_auto_picks_the_helper_process_with_two_cores_and_never_overrides_a_flag() -> None:
    assert auto_threads({}, 1)[0] == {"torch_threads": 1}
    two, line = auto_threads({}, 2)
    assert two == {"torch_threads": 1, "parallel_update": True, "vector_mode": "episodes"}
    assert "--parallel-update --vector-mode episodes" in line
    assert auto_threads({"vector_mode": "sync"}, 2)[0] == {"torch_threads": 1}
    assert auto_threads({"update_kernel": "reference"}, 8)[0] == {"torch_threads": 1}


def _train(tmp_path, cores: set[int], *extra: str) -> tuple[dict, str]:
    run = tmp_path / f"run{len(cores)}{len(extra)}"
    r = subprocess.run([sys.executable, "-m", "herrank.cli", "train", "--env", "herrank/PointGoal-v0",
                        "--preset", "smoke", "--epochs", "1", "--no-progress", "--no-tensorboard",
                        "--run-dir", str(run), *extra],
                       capture_output=True, text=True, timeout=300,
                       preexec_fn=lambda: os.sched_setaffinity(0, cores))
    assert r.returncode == 0, r.stderr
    return json.loads((run / "config.json").read_text()), r.stderr


@pytest.mark.slow
def test_a_plain_run_uses_the_cores_it_may_use(tmp_path) -> None:
    allowed = sorted(os.sched_getaffinity(0))
    cfg, err = _train(tmp_path, {allowed[0]})
    assert (cfg["torch_threads"], cfg["parallel_update"], cfg["vector_mode"]) == (1, False, "sync")
    assert "--torch-threads auto: 1 usable core(s)" in err
    cfg, err = _train(tmp_path, set(allowed[:2]), "--torch-threads", "1")  # explicit: no auto
    assert (cfg["torch_threads"], cfg["parallel_update"]) == (1, False) and "auto" not in err
    if len(allowed) < 2:
        pytest.skip("one usable core: the two-core choice is covered by the unit test above")
    cfg, err = _train(tmp_path, set(allowed[:2]))
    assert (cfg["parallel_update"], cfg["vector_mode"]) == (True, "episodes")
