"""Time the baselines-faithful PyTorch HER port (TianhongDai/hindsight-experience-replay) on
FetchPush, single worker, beside the throughput benchmark's SB3 peer on the same host.

The port is not vendored: pass its checkout (``fetch`` it, or ``git clone``) with ``--port``.
It runs outside this repository through two small shims written to a temporary directory:

- ``mpi4py``: one process (rank 0 of 1; ``Bcast`` keeps the buffer, ``Allreduce`` copies it),
  which is what the port does with ``mpirun -np 1``;
- ``gym``: ``gym.make('FetchPush-v1')`` returns gymnasium-robotics' FetchPush-v4 behind the old
  gym API (``reset()`` gives the observation, ``step`` four values, ``seed()``), as the port expects.

The port's epochs are 50 cycles x 2 episodes x 50 steps with 40 updates of 256 per cycle, as
baselines. The SB3 peer (``throughput.bench_sb3``: the same networks, batch and schedule) is timed
with 2 threads right after, in this process. Writes ``benchmarks/results/port_timing.json`` and
the port's own log beside it.

    python benchmarks/port_timing.py --port /path/to/hindsight-experience-replay --epochs 3
    # from an exported tree (no .git), say which commit it is:
    git -C MIRROR archive --prefix=her-port/ HEAD | tar -x -C /tmp
    python benchmarks/port_timing.py --port /tmp/her-port --port-commit "$(git -C MIRROR rev-parse HEAD)"
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path
from typing import Any

MPI_SHIM = '''"""One-process stand-in for mpi4py (rank 0 of 1)."""
import numpy as np


class _Comm:
    def Get_rank(self):
        return 0

    def Get_size(self):
        return 1

    def Bcast(self, buf, root=0):
        return None

    def Allreduce(self, send, recv, op=None):
        recv[...] = send

    def allreduce(self, x, op=None):
        return x


class MPI:
    COMM_WORLD = _Comm()
    SUM = "sum"
'''

GYM_SHIM = '''"""Old-gym-API front for gymnasium(-robotics): the names the port uses, mapped to v4 envs."""
import gymnasium
import gymnasium_robotics

gymnasium.register_envs(gymnasium_robotics)
NAMES = {"FetchPush-v1": "FetchPush-v4", "FetchReach-v1": "FetchReach-v4",
         "FetchSlide-v1": "FetchSlide-v4", "FetchPickAndPlace-v1": "FetchPickAndPlace-v4"}


class _OldApi:
    def __init__(self, env):
        self.env = env
        self._seed = None
        self.action_space = env.action_space
        self.observation_space = env.observation_space
        self._max_episode_steps = env.spec.max_episode_steps

    def seed(self, seed):
        self._seed = seed

    def reset(self):
        obs, _ = self.env.reset(seed=self._seed)
        self._seed = None
        return obs

    def step(self, action):
        obs, r, terminated, truncated, info = self.env.step(action)
        return obs, r, terminated or truncated, info

    def compute_reward(self, achieved_goal, desired_goal, info):
        return self.env.unwrapped.compute_reward(achieved_goal, desired_goal, info)

    def render(self, *a, **k):
        return self.env.render()


def make(name):
    return _OldApi(gymnasium.make(NAMES.get(name, name)))
'''

STAMP = re.compile(r"\[(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d+)\] epoch is: (\d+), eval success rate is: ([\d.]+)")


def run_port(port: Path, epochs: int, seed: int, log: Path) -> dict[str, Any]:
    """Run the port's train.py for ``epochs`` epochs on FetchPush; per-epoch wall-clock."""
    with tempfile.TemporaryDirectory() as d:
        shims = Path(d) / "shims"
        (shims / "mpi4py").mkdir(parents=True)
        (shims / "mpi4py" / "__init__.py").write_text(MPI_SHIM)
        (shims / "gym").mkdir()
        (shims / "gym" / "__init__.py").write_text(GYM_SHIM)
        work = Path(d) / "work"
        work.mkdir()
        env = {**os.environ, "PYTHONPATH": f"{shims}{os.pathsep}{port}", "OMP_NUM_THREADS": "1",
               "MKL_NUM_THREADS": "1"}
        cmd = [sys.executable, str(port / "train.py"), "--env-name", "FetchPush-v1", "--n-epochs", str(epochs),
               "--seed", str(seed), "--save-dir", str(work / "saved_models")]
        t0 = time.time()
        proc = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
        total = time.time() - t0
        log.write_text(proc.stdout + proc.stderr)
        if proc.returncode != 0:
            raise SystemExit(f"the port failed ({proc.returncode}); its log: {log}\n{proc.stderr[-2000:]}")
    stamps = [(datetime.fromisoformat(m.group(1)).timestamp(), int(m.group(2)), float(m.group(3)))
              for m in STAMP.finditer(proc.stdout)]
    epoch_s = [b[0] - a[0] for a, b in zip(stamps, stamps[1:], strict=False)]
    steps = 50 * 2 * 50
    return {"epochs": len(stamps), "success": [s for _, _, s in stamps], "total_s": total,
            "epoch_s_after_first": epoch_s,
            "steps_per_s": steps / (sum(epoch_s) / len(epoch_s)) if epoch_s else None,
            "note": "an epoch's wall-clock includes its 10 test episodes, as the port runs them"}


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--port", type=Path, required=True, help="a checkout of TianhongDai/hindsight-experience-replay")
    p.add_argument("--epochs", type=int, default=3)
    p.add_argument("--seed", type=int, default=123)
    p.add_argument("--port-commit", default=None, help="the port's commit, when --port is not a git checkout")
    p.add_argument("--sb3-cycles", type=int, default=10, help="SB3 peer: timed cycles of 100 steps")
    p.add_argument("--sb3-threads", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/port_timing.json"))
    args = p.parse_args(argv)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    log = args.out.with_name("port_timing_port.log")
    port = run_port(args.port.resolve(), args.epochs, args.seed, log)
    print(f"[port] {port['steps_per_s']} steps/s", flush=True)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from throughput import bench_sb3

    sb3 = bench_sb3(args.sb3_cycles, args.sb3_threads)
    git = shutil.which("git")
    rev = (subprocess.run([git, "-C", str(args.port), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
           if git else "")
    out = {"port": {"repo": "TianhongDai/hindsight-experience-replay", "commit": rev or args.port_commit, **port},
           "sb3": {"threads": args.sb3_threads, "cycles": args.sb3_cycles, **sb3},
           "host": {"cpu": platform.processor() or platform.machine(), "cores": len(os.sched_getaffinity(0))},
           "port_over_sb3_steps_per_s": (port["steps_per_s"] or 0) / sb3["steps_per_s"],
           "command": f"python benchmarks/port_timing.py --port PORT --epochs {args.epochs}"}
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
