#!/usr/bin/env bash
# The test command: set up, lint, type-check, then the whole test suite, slow tests included
# (.ci/run calls this). `scripts/test.sh --fast` runs the daily subset (no slow tests).
# Other arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
.venv/bin/ruff check src tests experiments benchmarks
.venv/bin/mypy
.venv/bin/lint-imports
marks=()
if [ "${1:-}" = "--fast" ]; then
  shift
  marks=(-m "not slow")
fi
OMP_NUM_THREADS=1 MUJOCO_GL=egl .venv/bin/python -m pytest -q --durations=15 "${marks[@]}" "$@"
