"""Minutes from start to 0.9 on FetchPush-v4 with the `fast` preset and the whole machine.

Each seed is a fresh ``herrank train --env FetchPush-v4 --preset fast --target-success 0.9``
with the default ``--torch-threads auto`` (on 2 cores: the helper process and the episode
worker), alone on the host, one seed after another. The whole process is timed, start-up and
test episodes included; ``target.json`` gives the run's own clock at the crossing. A lone `baselines` run of a few epochs is timed the same way, to price the ten
committed baselines seeds' episodes in minutes here. The SB3 peer (the throughput benchmark's
fair DDPG + HER, 2 threads) is timed in the same script before and after the runs, so the minutes come with the host's speed beside them; normalised minutes
= minutes x (SB3 steps/s here / 130), the reference host of the speed goal.

    python benchmarks/fast_wallclock.py --seeds 0 1 2 3 4

Seeds already in ``benchmarks/results/fast-wall/`` are skipped (run it again to go on). Writes
``benchmarks/results/fast_wallclock.json`` and each run's CSV, config and target under
``benchmarks/results/fast-wall/FetchPush-v4/fast/seed<k>/``; the runs themselves live in
``runs/fast-wall/``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from herrank.logger import read_progress

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results" / "fast-wall" / "FetchPush-v4" / "fast"
OUT = HERE / "results" / "fast_wallclock.json"
sys.path.insert(0, str(HERE))


def sb3_steps_per_s(cycles: int) -> float:
    """The fair SB3 peer's steps/s here, in a child process with 2 threads."""
    code = (f"import sys; sys.path.insert(0, {str(HERE)!r}); from throughput import bench_sb3; "
            f"print(bench_sb3({cycles}, threads=2)['steps_per_s'])")
    env = {**os.environ, "OMP_NUM_THREADS": "2"}
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, env=env)
    return float(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    """Run the missing seeds and write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--epochs", type=int, default=150, help="epoch cap of a run (censored there)")
    ap.add_argument("--sb3-cycles", type=int, default=20, help="100-step cycles the SB3 peer is timed over")
    ap.add_argument("--baselines-epochs", type=int, default=6,
                    help="epochs of the lone baselines run whose epoch cost prices the baselines seeds")
    args = ap.parse_args(argv)
    old = json.loads(OUT.read_text()) if OUT.exists() else {"seeds": {}, "sb3_steps_per_s": []}
    sb3 = list(old.get("sb3_steps_per_s", []))
    todo = [k for k in args.seeds if not (RESULTS / f"seed{k}" / "progress.csv").exists()]
    if todo:
        sb3.append(sb3_steps_per_s(args.sb3_cycles))
        print(f"[fast_wallclock] SB3 {sb3[-1]:.0f} steps/s", file=sys.stderr, flush=True)
    for k in todo:
        run_dir = ROOT / "runs" / "fast-wall" / f"seed{k}"
        cmd = [sys.executable, "-m", "herrank.cli", "train", "--env", "FetchPush-v4", "--preset", "fast",
               "--target-success", "0.9", "--epochs", str(args.epochs), "--seed", str(k), "--run-dir", str(run_dir),
               "--force", "--no-progress"]
        run_dir.parent.mkdir(parents=True, exist_ok=True)
        tic = time.perf_counter()
        with open(run_dir.parent / f"seed{k}.log", "w") as log:
            subprocess.run(cmd, check=True, stdout=log, stderr=subprocess.STDOUT)
        process_s = time.perf_counter() - tic
        RESULTS.joinpath(f"seed{k}").mkdir(parents=True, exist_ok=True)
        for name in ("progress.csv", "config.json", "target.json"):
            if (run_dir / name).exists():
                shutil.copy2(run_dir / name, RESULTS / f"seed{k}" / name)
        hit = json.loads((run_dir / "target.json").read_text()) if (run_dir / "target.json").exists() else None
        old["seeds"][str(k)] = {"process_s": process_s, "reached": hit is not None,
                                "episodes": hit["episodes"] if hit else None,
                                "run_wall_s": hit["wall_s"] if hit else None, "load_1min_after": os.getloadavg()[0]}
        print(f"[fast_wallclock] seed {k}: {process_s / 60:.1f} minutes, "
              + (f"0.9 at {hit['episodes']:,} episodes" if hit else "0.9 not reached"), file=sys.stderr, flush=True)
        OUT.write_text(json.dumps({**old, "sb3_steps_per_s": sb3}, indent=1) + "\n")
    if todo or "baselines_epoch_s" not in old:
        # a lone baselines run's epochs, timed the same way, for the minutes of the baselines seeds
        run_dir = ROOT / "runs" / "fast-wall" / "baselines-timing"
        subprocess.run([sys.executable, "-m", "herrank.cli", "train", "--env", "FetchPush-v4", "--epochs",
                        str(args.baselines_epochs), "--seed", "100", "--run-dir", str(run_dir), "--force",
                        "--no-progress"], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        rows = read_progress(run_dir / "progress.csv")
        walls = [float(r["time/wall_s"]) for r in rows]
        old["baselines_epoch_s"] = float(np.median(np.diff(walls)))  # the first epoch's start-up left out
        old["baselines_timing_epochs"] = args.baselines_epochs
        sb3.append(sb3_steps_per_s(args.sb3_cycles))
        print(f"[fast_wallclock] baselines {old['baselines_epoch_s']:.1f} s per epoch; SB3 {sb3[-1]:.0f} steps/s",
              file=sys.stderr, flush=True)
    OUT.write_text(json.dumps({**old, "sb3_steps_per_s": sb3, "reference_sb3_steps_per_s": 130.0,
                               "cores": len(os.sched_getaffinity(0)),
                               "command": "python benchmarks/fast_wallclock.py --seeds "
                               + " ".join(str(k) for k in args.seeds)}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
