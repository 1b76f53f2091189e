"""Replay memory on FetchPush-v4: the 1e6-transition buffer's bytes against the raw array sizes.

Fills an :class:`~herrank.replay.buffer.EpisodeBuffer` of 1e6 transitions (20,000 episodes of 50
steps) with random FetchPush-shaped episodes and reports its bytes, the raw size of the episode
arrays, the size a transition-major buffer (SB3 style: obs, next_obs, goals, action, reward, done
per transition) would need, and the process RSS before and after. With ``--pid PID ...`` it
also records the peak RSS (VmHWM) of running ``herrank train`` processes.

With ``--door-detector`` it also trains the door env twice for a few epochs, one after the
other in child processes, without and with ``--handle-detector`` (episodes then carry 10
128x128x3 uint8 frames each), and records each run's peak RSS and the size of its buffer
checkpoint: the frames reach the detector but not the replay buffer.

    herrank train --env FetchPush-v4 --epochs 2 --n-cycles 5 --run-dir runs/mem_probe --force
    python benchmarks/memory.py [--pid PID ...] [--from-run runs/mem_probe] [--door-detector]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from herrank.logger import read_progress
from herrank.replay.buffer import EpisodeBuffer
from herrank.replay.episode import Episodes

T, OBS, GOAL, ACT = 50, 25, 3, 4


def rss_mb() -> float:
    """Current resident set size in MiB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def vm_hwm_mb(pid: int) -> float:
    """Peak RSS of another process in MiB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def door_detector_runs(epochs: int, n_cycles: int) -> dict[str, dict[str, float]]:
    """Peak RSS and buffer-checkpoint bytes of short door runs without and with a handle detector
    (an untrained paper CNN: its accuracy does not matter for memory)."""
    import torch

    from herrank.vision.fit import FitConfig, model_payload
    from herrank.vision.model import PaperCNN

    out = {}
    with tempfile.TemporaryDirectory() as d:
        model = Path(d) / "detector.pt"
        cfg = FitConfig(input_size=128, batch_norm=True)
        torch.save(model_payload(PaperCNN(2, batch_norm=True), cfg, "handle",
                                 {"env_id": "herrank/AuboDoor-v0", "image_size": 128}, 0.0, 0), model)
        for name, extra in (("without", []), ("with --handle-detector", ["--handle-detector", str(model)])):
            run = Path(d) / name.split()[0]
            subprocess.run([sys.executable, "-m", "herrank.cli", "train", "--env", "herrank/AuboDoor-v0",
                            "--epochs", str(epochs), "--n-cycles", str(n_cycles), "--run-dir", str(run),
                            "--no-progress", "--no-tensorboard", *extra], check=True)
            rows = read_progress(run / "progress.csv")
            chunks = list((run / "checkpoints" / "buffer").glob("*.npz"))
            out[name] = {"epochs": len(rows), "episodes": int(rows[-1]["episodes"]),
                         "peak_rss_mb": float(rows[-1]["sys/peak_rss_mb"]),
                         "buffer_checkpoint_mb": sum(c.stat().st_size for c in chunks) / 2**20}
    return out


def main() -> None:
    """Measure and write ``benchmarks/results/memory.json``."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--pid", type=int, nargs="*", default=[])
    p.add_argument("--from-run", type=Path, nargs="*", default=[],
                   help="herrank run dirs whose progress.csv logged sys/peak_rss_mb")
    p.add_argument("--door-detector", action="store_true",
                   help="also train the door env without and with --handle-detector")
    p.add_argument("--door-epochs", type=int, default=2)
    p.add_argument("--door-cycles", type=int, default=10)
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "memory.json")
    args = p.parse_args()
    before = rss_mb()
    buf = EpisodeBuffer(1_000_000, T, OBS, GOAL, ACT)
    after_alloc = rss_mb()
    rng = np.random.default_rng(0)
    n = 500
    for _ in range(buf.capacity // n):
        ep = Episodes(rng.random((n, T + 1, OBS), np.float32), rng.random((n, T + 1, GOAL), np.float32),
                      rng.random((n, T, GOAL), np.float32), rng.random((n, T, ACT), np.float32),
                      {"is_success": np.zeros(n)})
        buf.store(ep)
    after_fill = rss_mb()
    f4 = 4
    episode_raw = buf.capacity * ((T + 1) * (OBS + GOAL) + T * (GOAL + ACT)) * f4
    transition_raw = 1_000_000 * (2 * OBS + 2 * GOAL + GOAL + ACT + 1 + 1) * f4
    result: dict[str, Any] = {
        "command": "python benchmarks/memory.py"
                   + "".join(f" --from-run {r}" for r in args.from_run)
                   + (f" --door-detector --door-epochs {args.door_epochs} --door-cycles {args.door_cycles}"
                      if args.door_detector else ""),
        "buffer_transitions": 1_000_000, "episodes": buf.capacity,
        "buffer_nbytes_mb": buf.nbytes() / 2**20,
        "episode_arrays_raw_mb": episode_raw / 2**20,
        "transition_major_raw_mb": transition_raw / 2**20,
        "overhead_vs_raw": buf.nbytes() / episode_raw - 1.0,
        "saving_vs_transition_major": 1.0 - buf.nbytes() / transition_raw,
        "rss_mb": {"before": before, "after_alloc": after_alloc, "after_fill": after_fill},
        "rss_growth_on_fill_mb": after_fill - after_alloc,
        "peak_rss_this_process_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "training_processes": [],
    }
    for pid in args.pid:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        result["training_processes"].append({"pid": pid, "cmdline": cmd, "peak_rss_mb": vm_hwm_mb(pid)})
    for run in args.from_run:
        rows = read_progress(run / "progress.csv")
        result["training_processes"].append({"run": str(run), "epochs": len(rows),
                                             "peak_rss_mb": rows[-1]["sys/peak_rss_mb"]})
    if args.door_detector:
        result["door_handle_detector"] = door_detector_runs(args.door_epochs, args.door_cycles)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
