"""Seconds a plain ``herrank train`` process spends outside its training loop (imports, set-up,
the closing plot, exit), at an earlier commit and at the working tree, alternating in fresh
processes.

Each process is a short FetchPush-v4 run with the defaults (1 epoch of 2 cycles, 2 test
episodes), timed whole; its own log gives the seconds inside the loop (``time/wall_s``), and the
rest is outside it. Of that rest, the exit is timed on its own: from the return of
``herrank.cli.main`` (stamped by a wrapper) to the end of the process. Each repetition also
times ``herrank --help`` of both versions. Writes ``benchmarks/results/startup_vs_<commit>.json``.

    python benchmarks/archive/startup_vs_commit.py --commit b023d91 --reps 7
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gitutil import cli_child, head_label, worktree

ROOT = Path(__file__).resolve().parents[2]
TRAIN = ["train", "--env", "FetchPush-v4", "--epochs", "1", "--n-cycles", "2", "--n-test-rollouts", "2",
         "--no-progress"]


#: Stamps the wall-clock time at which ``herrank.cli.main`` returns, on stderr.
STAMP = """
import time as _time
import herrank.cli as _cli
_main = _cli.main
def _stamped(argv=None):
    code = _main(argv)
    print("herrank-main-returned", repr(_time.time()), file=sys.stderr, flush=True)
    return code
_cli.main = _stamped
"""


def outside_loop_s(src: Path, run_dir: Path) -> dict[str, float]:
    """Whole-process, outside-the-loop and exit seconds of one run with the package from ``src``."""
    env = dict(os.environ, PYTHONPATH=str(src))
    tic = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", cli_child(src, STAMP), *TRAIN, "--run-dir", str(run_dir)],
                       env=env, check=True, capture_output=True, text=True)
    total = time.perf_counter() - tic
    ended = time.time()
    returned = float(next(line.split()[1] for line in r.stderr.splitlines()
                          if line.startswith("herrank-main-returned")))
    sys.path.insert(0, str(ROOT / "src"))
    from herrank.logger import read_progress

    inside = read_progress(run_dir / "progress.csv")[-1]["time/wall_s"]
    return {"process_s": total, "loop_s": inside, "outside_s": total - inside, "exit_s": ended - returned}


def help_s(src: Path) -> float:
    """Wall-clock seconds of ``herrank --help`` with the package from ``src``."""
    env = dict(os.environ, PYTHONPATH=str(src))
    tic = time.perf_counter()
    subprocess.run([sys.executable, "-c", cli_child(src), "--help"], env=env, check=True, capture_output=True)
    return time.perf_counter() - tic


def main() -> None:
    """Alternate the two versions and write the JSON."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--commit", required=True, help="the earlier commit")
    p.add_argument("--reps", type=int, default=7, help="pairs of runs")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    label = head_label()
    old, new = [], []
    with tempfile.TemporaryDirectory() as tmp_, worktree(args.commit, Path(tmp_) / "old") as tree:
        tmp = Path(tmp_)
        for rep in range(args.reps):
            old.append({**outside_loop_s(tree / "src", tmp / f"old{rep}"), "help_s": help_s(tree / "src")})
            new.append({**outside_loop_s(ROOT / "src", tmp / f"new{rep}"), "help_s": help_s(ROOT / "src")})
            print(f"rep {rep}: outside the loop {args.commit} {old[-1]['outside_s']:.2f} s, "
                  f"{label} {new[-1]['outside_s']:.2f} s; exit {old[-1]['exit_s']:.2f} s, "
                  f"{new[-1]['exit_s']:.2f} s; --help {old[-1]['help_s']:.2f} s, {new[-1]['help_s']:.2f} s",
                  flush=True)
    saved = [o["outside_s"] - n["outside_s"] for o, n in zip(old, new, strict=True)]
    result = {
        "command": shlex.join(["python", "benchmarks/archive/startup_vs_commit.py", *sys.argv[1:]]),
        "old_commit": args.commit, "new_commit": label, "train_flags": TRAIN,
        **{name: {f"median_{k}": statistics.median(r[k] for r in runs)
                  for k in ("outside_s", "exit_s", "help_s")} | {"runs": runs}
           for name, runs in (("old", old), ("new", new))},
        "saved_s_per_pair": saved, "saved_s_median": statistics.median(saved),
        "load_1min_after": os.getloadavg()[0],
    }
    out = args.out or ROOT / "benchmarks" / "results" / f"startup_vs_{args.commit}.json"
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: result[k] for k in ("old_commit", "new_commit", "saved_s_median")}))


if __name__ == "__main__":
    main()
