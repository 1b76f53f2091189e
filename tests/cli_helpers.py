"""Shared helpers for tests that run the ``herrank`` command line."""

import subprocess
import sys


def herrank_cli(*args: str) -> subprocess.CompletedProcess:
    """Run ``python -m herrank.cli ARGS`` and capture its output."""
    return subprocess.run([sys.executable, "-m", "herrank.cli", *args], capture_output=True,
                          text=True, timeout=300)


def one_error_line(r: subprocess.CompletedProcess, needle: str) -> None:
    """Exit code 2 and exactly one stderr line (gymnasium-robotics' Adroit notice aside) with ``needle``."""
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and "Adroit" not in ln]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert needle in lines[0], lines[0]
