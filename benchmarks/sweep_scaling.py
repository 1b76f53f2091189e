"""Sweep throughput and fault cost: one grid run through ``herrank sweep`` with 1 and 2 local
workers, through a local Ray instance, and once more with a run killed mid-sweep.

Writes ``benchmarks/results/sweep_scaling.json``:

- runs per hour with 1 and 2 local workers on the same grid (and the speed-up);
- the Ray backend (a local instance, 2 CPUs) against the local pool with 2 workers: the extra
  wall-clock, and the overhead per run (extra core-seconds / runs);
- the fault test: a run killed (SIGKILL) once it has checkpointed ``--kill-after`` epochs, the
  epoch it resumed from, whether its epochs are contiguous, and the wall-clock the sweep lost
  against the clean 2-worker sweep;
- storage per run: bytes a run directory gains per epoch (what shared storage sees) and its
  checkpoint size, measured on the grid's runs.

Run it with nothing else on the cores::

    python benchmarks/sweep_scaling.py            # about 12 minutes on a 2-core host
    python benchmarks/sweep_scaling.py --storage-of runs/figure4/FetchSlide-v4/*/seed0
        # only the storage figures of existing (baselines-size) runs: sweep_storage.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from herrank.logger import read_progress

GRID = """
[sweep]
envs = ["herrank/PointPush-v0"]
seeds = [0, 1]
epochs = {epochs}
flags = "--n-cycles {cycles} --no-tensorboard"
[variants]
her = ""
rank = "--ranker oracle"
"""


def sweep(spec: Path, out: Path, *extra: str) -> tuple[float, subprocess.Popen[str]]:
    """Start ``herrank sweep`` on ``spec``; returns (start time, process)."""
    cmd = [sys.executable, "-m", "herrank.cli", "sweep", str(spec), "--out", str(out / "runs"),
           "--results", str(out / "res"), "--no-progress", *extra]
    return time.monotonic(), subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(t0: float, proc: subprocess.Popen[str]) -> float:
    """Wait for a sweep; its wall-clock seconds (raises if it failed)."""
    _, err = proc.communicate()
    if proc.returncode != 0:
        raise SystemExit(f"sweep failed ({proc.returncode}):\n{err[-2000:]}")
    return time.monotonic() - t0


def run_dirs(out: Path) -> list[Path]:
    """Every run directory of a finished sweep."""
    return sorted(p.parent for p in (out / "runs").rglob("progress.csv"))


def dir_bytes(path: Path) -> int:
    """Bytes of every file below ``path``."""
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def storage(dirs: list[Path]) -> dict[str, float | str]:
    """What a run writes to its (shared) run directory: each epoch appends one replay chunk and
    rewrites the state checkpoint and the policy (``best.pt`` too when the test success improves)."""
    n = len(dirs)
    chunks = [sorted((d / "checkpoints" / "buffer").glob("*")) for d in dirs]
    chunk = sum(f.stat().st_size for c in chunks for f in c) / sum(len(c) for c in chunks)
    state = sum((d / "checkpoints" / "state.pt").stat().st_size for d in dirs) / n
    policy = sum((d / "checkpoints" / "policy.pt").stat().st_size for d in dirs) / n
    return {"replay_chunk_bytes_per_epoch": chunk, "state_bytes": state, "policy_bytes": policy,
            "written_bytes_per_epoch": chunk + state + 2 * policy,
            "run_dir_bytes_at_end": sum(dir_bytes(d) for d in dirs) / n,
            "note": "per run, means over the grid's runs; a replay chunk holds one epoch's episodes"}


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--epochs", type=int, default=8)
    p.add_argument("--cycles", type=int, default=20, help="cycles per epoch of each run")
    p.add_argument("--kill-after", type=int, default=3, help="epochs the killed run has checkpointed")
    p.add_argument("--skip-ray", action="store_true")
    p.add_argument("--out", type=Path, default=None,
                   help="default: benchmarks/results/sweep_scaling.json (sweep_storage.json with --storage-of)")
    p.add_argument("--storage-of", type=Path, nargs="+", default=None, metavar="RUN_DIR",
                   help="only measure what these run directories write per epoch")
    args = p.parse_args(argv)
    if args.storage_of:
        cfg = json.loads((args.storage_of[0] / "config.json").read_text())
        info: dict[str, Any] = {"runs": [str(d) for d in args.storage_of], "env_id": cfg["env_id"], "n_cycles": cfg["n_cycles"],
               "rollout_batch_size": cfg["rollout_batch_size"],
               "epochs_logged": [len(read_progress(d / "progress.csv")) for d in args.storage_of],
               **storage(args.storage_of),
               "command": "python benchmarks/sweep_scaling.py --storage-of " + " ".join(map(str, args.storage_of))}
        path = args.out or Path("benchmarks/results/sweep_storage.json")
        path.write_text(json.dumps(info, indent=1) + "\n")
        print(json.dumps(info, indent=1))
        return 0
    args.out = args.out or Path("benchmarks/results/sweep_scaling.json")
    tmp = Path(tempfile.mkdtemp(prefix="sweep-scaling-"))
    spec = tmp / "grid.toml"
    spec.write_text(GRID.format(epochs=args.epochs, cycles=args.cycles))
    n_runs = 4
    res: dict[str, object] = {
        "host": platform.processor() or platform.machine(), "cores": len(os.sched_getaffinity(0)),
        "grid": {"env": "herrank/PointPush-v0", "variants": ["her", "rank (--ranker oracle)"], "seeds": [0, 1],
                 "epochs": args.epochs, "n_cycles": args.cycles, "runs": n_runs},
        "command": "python benchmarks/sweep_scaling.py",
    }
    walls: dict[str, float] = {}
    for name, extra in (("local_1", ("--workers", "1")), ("local_2", ("--workers", "2")),
                        *(() if args.skip_ray else (("ray_2", ("--backend", "ray")),))):
        out = tmp / name
        walls[name] = finish(*sweep(spec, out, *extra))
        print(f"[scaling] {name}: {walls[name]:.1f} s", flush=True)
        if name == "local_2":
            res["storage"] = storage(run_dirs(out))
    res["wall_s"] = walls
    res["runs_per_hour"] = {k: n_runs * 3600 / v for k, v in walls.items()}
    res["speedup_2_vs_1_workers"] = walls["local_1"] / walls["local_2"]
    if "ray_2" in walls:
        res["ray_vs_local"] = {"extra_wall_s": walls["ray_2"] - walls["local_2"],
                               "overhead_core_s_per_run": (walls["ray_2"] - walls["local_2"]) * 2 / n_runs}

    # the fault test: kill her/seed0 once it has checkpointed --kill-after epochs
    out = tmp / "fault"
    run_dir = out / "runs" / "herrank-PointPush-v0" / "her" / "seed0"
    t0, proc = sweep(spec, out, "--workers", "2")
    killed_at, kill_time = None, None
    while proc.poll() is None and killed_at is None:
        pid_file, ckpt = run_dir / "train.pid", run_dir / "checkpoints" / "state.pt"
        rows = read_progress(run_dir / "progress.csv") if ckpt.exists() else []
        if pid_file.exists() and len(rows) >= args.kill_after:
            pid = int(pid_file.read_text())
            os.kill(pid, signal.SIGSTOP)  # freeze it so the count below is what it had
            killed_at = len(read_progress(run_dir / "progress.csv"))
            os.kill(pid, signal.SIGKILL)
            kill_time = time.monotonic() - t0
        time.sleep(0.05)
    wall = finish(t0, proc)
    epochs = [int(r["epoch"]) for r in read_progress(run_dir / "progress.csv")]
    log = (run_dir / "train.log").read_text()
    second = log.split("[sweep] attempt 2")[1] if "[sweep] attempt 2" in log else ""
    found = re.search(r"resuming .* after epoch (\d+)", second)
    resumed_from = int(found.group(1)) + 1 if found else None
    res["fault"] = {
        "killed_run": "herrank-PointPush-v0/her/seed0", "epochs_logged_when_killed": killed_at,
        "killed_after_s": kill_time,
        "resumed_at_epoch": resumed_from, "second_attempt": bool(second),
        "epochs_contiguous": epochs == list(range(1, args.epochs + 1)),
        "wall_s": wall, "lost_wall_s": wall - walls["local_2"],
    }
    print(json.dumps(res, indent=1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
