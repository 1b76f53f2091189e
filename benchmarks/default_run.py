"""Whole-process throughput of a plain ``herrank train --env FetchPush-v4`` (its defaults:
``--torch-threads auto``) against the SB3 peer's whole process, side by side in one script.

Each repetition times, as wall-clock of a fresh process (start-up, env creation, test episodes
and checkpoints included):

- ``herrank train --env FetchPush-v4 --epochs E`` with nothing else set;
- ``benchmarks/fetchpush_sb3.py`` for the same env steps with the fair SB3 peer (the same
  networks, batch and schedule; ``VecNormalize``; 2 torch threads) and its own evaluation of
  10 episodes per 5,000 steps.

Env steps per second = training steps / process wall-clock. Writes
``benchmarks/results/default_run.json``.

    python benchmarks/default_run.py --epochs 2 --reps 2      # about 8 minutes on 2 cores
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def timed(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, str]:
    """(wall-clock seconds, stderr) of a command; raises if it fails."""
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"{cmd[:4]} failed ({r.returncode}):\n{r.stderr[-2000:]}")
    return dt, r.stderr


def loop_breakdown(run_dir: Path) -> dict[str, float]:
    """Seconds the run's own log puts inside its training loop (``time/wall_s`` of the last
    epoch) and in its parts, summed over epochs; the rest of the process is start-up and end."""
    from herrank.logger import read_progress

    rows = read_progress(run_dir / "progress.csv")
    parts = ("env_s", "update_s", "sample_s", "test_s", "checkpoint_s", "helper_wait_s")
    return {"loop_s": rows[-1]["time/wall_s"], **{p: sum(r[f"time/{p}"] for r in rows) for p in parts}}


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--epochs", type=int, default=2, help="baselines epochs of 5,000 env steps")
    p.add_argument("--reps", type=int, default=2)
    p.add_argument("--sb3-threads", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/default_run.json"))
    args = p.parse_args(argv)
    steps = args.epochs * 5000
    rows = []
    auto_line = ""
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as d:
        for rep in range(args.reps):
            ours, err = timed([sys.executable, "-m", "herrank.cli", "train", "--env", "FetchPush-v4", "--epochs",
                               str(args.epochs), "--run-dir", f"{d}/herrank{rep}", "--no-progress"])
            auto_line = next((ln for ln in err.splitlines() if "--torch-threads auto" in ln), auto_line)
            env = {**os.environ, "OMP_NUM_THREADS": str(args.sb3_threads)}
            peer, _ = timed([sys.executable, str(HERE / "fetchpush_sb3.py"), "--steps", str(steps), "--seed", "0",
                             "--threads", str(args.sb3_threads), "--checkpoint-every", "0", "--run-dir", f"{d}/sb3{rep}"], env)
            inside = loop_breakdown(Path(d) / f"herrank{rep}")
            outside = ours - inside["loop_s"]
            rows.append({"herrank_s": ours, "sb3_s": peer, "herrank_steps_per_s": steps / ours,
                         "sb3_steps_per_s": steps / peer, "ratio": peer / ours,
                         "herrank_outside_loop_s": outside, "herrank_loop": inside})
            print(f"[default-run] rep {rep}: herrank {steps / ours:.0f} steps/s, SB3 {steps / peer:.0f}, "
                  f"{peer / ours:.2f}x; herrank {outside:.1f} s outside its loop", flush=True)
    out = {"env_steps": steps, "reps": rows, "auto": auto_line.strip(),
           "median_ratio": statistics.median(r["ratio"] for r in rows),
           "median_herrank_steps_per_s": statistics.median(r["herrank_steps_per_s"] for r in rows),
           "median_sb3_steps_per_s": statistics.median(r["sb3_steps_per_s"] for r in rows),
           "median_herrank_outside_loop_s": statistics.median(r["herrank_outside_loop_s"] for r in rows),
           "load_1min": [load_before, os.getloadavg()[0]],
           "host": {"cpu": platform.processor() or platform.machine(), "cores": len(os.sched_getaffinity(0))},
           "command": f"python benchmarks/default_run.py --epochs {args.epochs} --reps {args.reps}"}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
