"""Seconds a plain ``herrank train`` spends in Python's cyclic garbage collector, with the CLI's
``gc.freeze()`` after set-up and without it (patched out), each in fresh processes, alternating.

``gc.callbacks`` times every collection of the process, from the import of ``herrank.cli`` to
the end of ``main``; the process's wall-clock is timed from outside, so the collection at
interpreter exit counts there. Writes ``benchmarks/results/gc_time.json``.

    python benchmarks/gc_time.py --epochs 1 --reps 3
"""

from __future__ import annotations

import argparse
import json
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = """
import gc, json, sys, time
spent = [0.0, 0.0, 0.0]
count = [0, 0, 0]
start = [0.0]
def timed(phase, info):
    if phase == "start":
        start[0] = time.perf_counter()
    else:
        spent[info["generation"]] += time.perf_counter() - start[0]
        count[info["generation"]] += 1
gc.callbacks.append(timed)
if {no_freeze}:
    gc.freeze = lambda: None
import herrank.cli
herrank.cli.main(["train", "--env", "FetchPush-v4", "--epochs", "{epochs}", "--run-dir", {run_dir!r}, "--no-progress"])
print("RESULT " + json.dumps({{"gc_s": sum(spent), "gc_s_by_generation": spent, "collections": count,
                              "frozen": gc.get_freeze_count()}}))
"""


def one(epochs: int, run_dir: str, no_freeze: bool) -> dict[str, object]:
    """One fresh process: its GC seconds and wall-clock."""
    code = CHILD.format(no_freeze=no_freeze, epochs=epochs, run_dir=run_dir)
    tic = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    wall = time.perf_counter() - tic
    line = next(x for x in out.stdout.splitlines() if x.startswith("RESULT "))
    return {**json.loads(line[len("RESULT "):]), "process_s": wall}


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--epochs", type=int, default=1)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/gc_time.json"))
    args = p.parse_args(argv)
    runs: dict[str, list[dict[str, object]]] = {"freeze": [], "no_freeze": []}
    with tempfile.TemporaryDirectory() as d:
        for rep in range(args.reps):
            for name in runs:
                runs[name].append(one(args.epochs, f"{d}/{name}{rep}", name == "no_freeze"))
            print(f"[gc-time] rep {rep}: in the collector {runs['freeze'][-1]['gc_s']:.3f} s with the freeze, "
                  f"{runs['no_freeze'][-1]['gc_s']:.3f} s without", flush=True)
    med = {name: {k: statistics.median(float(r[k]) for r in rs) for k in ("gc_s", "process_s")}  # type: ignore[arg-type]
           for name, rs in runs.items()}
    result = {"command": shlex.join(["python", "benchmarks/gc_time.py", *(argv if argv is not None else sys.argv[1:])]),
              "epochs": args.epochs, "reps": args.reps, "median": med, "runs": runs}
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(med))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
