#!/usr/bin/env bash
# Create .venv (if missing) and install herrank with its pinned dependencies.
# torch is installed first and alone: `torch==2.13.0` resolves to the CPU wheel on this
# machine kind, while a later resolver step could otherwise pull a multi-GB CUDA build.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q "torch==2.13.0"
.venv/bin/python -m pip install -q -e ".[dev${HERRANK_EXTRAS:+,$HERRANK_EXTRAS}]"
