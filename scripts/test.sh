#!/usr/bin/env bash
# The test command: set up, lint, then the fast test suite (long tests are marked slow).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
.venv/bin/ruff check src tests experiments benchmarks
.venv/bin/mypy
OMP_NUM_THREADS=1 MUJOCO_GL=egl .venv/bin/python -m pytest -q "$@"
