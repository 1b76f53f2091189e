"""Git helpers for the benchmarks that run an earlier commit beside the working tree."""

from __future__ import annotations

import contextlib
import subprocess
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


@contextlib.contextmanager
def worktree(commit: str, path: Path) -> Iterator[Path]:
    """``commit`` checked out (detached) at ``path`` for the duration; removed afterwards."""
    subprocess.run(["git", "worktree", "add", "--detach", str(path), commit], cwd=ROOT, check=True,
                   capture_output=True)
    try:
        yield path
    finally:
        subprocess.run(["git", "worktree", "remove", "--force", str(path)], cwd=ROOT, check=False,
                       capture_output=True)


def head_label() -> str:
    """The short HEAD commit, with ``+uncommitted`` when ``src/`` has changes."""
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.strip()
    dirty = bool(subprocess.run(["git", "status", "--porcelain", "src"], cwd=ROOT, capture_output=True,
                                text=True, check=True).stdout.strip())
    return head + ("+uncommitted" if dirty else "")


def cli_child(src: Path, patch: str = "") -> str:
    """``python -c`` code that runs herrank's CLI (``sys.argv`` after ``-c``) with the package
    imported from ``src`` (checked), after running ``patch`` (source lines, or nothing), the way
    that version's ``herrank`` command does: ``herrank.cli.run()`` where it has one, else
    ``sys.exit(herrank.cli.main())``."""
    return (f"import sys\nimport herrank\n"
            f"assert herrank.__file__.startswith({str(src)!r}), herrank.__file__\n"
            f"{patch}\nimport herrank.cli as cli\n"
            f"cli.run() if hasattr(cli, 'run') else sys.exit(cli.main())\n")
