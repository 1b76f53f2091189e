"""The command's start and end: building the parser imports no torch, and ``herrank.cli.run``
skips the interpreter's teardown only once nothing is left to finish."""

import subprocess
import sys
import textwrap
from pathlib import Path


def python(code: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *args], capture_output=True,
                          text=True, timeout=120)


def test_parser_imports_no_torch_or_matplotlib():
    # `herrank --help` stays fast, and `herrank train` forks its plot process before torch loads.
    r = python("""
        import sys
        from herrank.cli import build_parser
        build_parser().parse_args(["train", "--run-dir", "x"])
        print(sorted(m for m in ("torch", "matplotlib", "mujoco") if m in sys.modules))
    """)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_help_exits_zero():
    r = subprocess.run([sys.executable, "-m", "herrank.cli", "--help"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0 and "usage: herrank" in r.stdout


def test_run_keeps_exit_code_runs_atexit_and_flushes(tmp_path: Path):
    # stdout is a pipe here, so what the handler prints sits in a buffer until flushed.
    r = python("""
        import atexit, sys
        from herrank.cli import run
        atexit.register(lambda: print("atexit handler ran"))
        print("before")
        run(["train", "--env", "Nope-v0", "--run-dir", sys.argv[1]])
    """, str(tmp_path / "run"))
    assert r.returncode == 2
    assert r.stdout.split() == ["before", "atexit", "handler", "ran"]
    assert "herrank train: error: unknown env id 'Nope-v0'" in r.stderr
    assert not (tmp_path / "run").exists()


def test_run_waits_for_other_threads(tmp_path: Path):
    # A thread still running when main has returned is waited for, as a normal exit does.
    marker = tmp_path / "thread-finished"
    r = python("""
        import pathlib, sys, threading, time
        import herrank.cli as cli
        returned = threading.Event()
        main = cli.main
        def main_then_signal(argv=None):
            code = main(argv)
            returned.set()
            return code
        cli.main = main_then_signal
        def late():
            returned.wait()
            time.sleep(0.3)
            pathlib.Path(sys.argv[1]).write_text("done")
        threading.Thread(target=late).start()
        cli.run(["train", "--env", "Nope-v0", "--run-dir", sys.argv[2]])
    """, str(marker), str(tmp_path / "run"))
    assert r.returncode == 2, r.stderr
    assert marker.read_text() == "done"
