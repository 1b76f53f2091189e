"""Shared fixtures: keep tests single-threaded and quiet."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)


@pytest.fixture
def tiny_args() -> list[str]:
    """CLI flags for a seconds-long run on the tiny point-mass env."""
    return ["--env", "herrank/PointGoal-v0", "--preset", "smoke", "--no-progress", "--no-tensorboard"]
