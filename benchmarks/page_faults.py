"""Page faults of the DDPG update, and its speed, with glibc's default ``malloc`` settings and
with freed memory kept mapped, side by side.

A DDPG update allocates and frees its activations and gradients (256 KB each at batch 256) on
every step. glibc serves allocations that size with ``mmap`` until its dynamic threshold has
adapted, and trims its heap's top whenever enough is free, so the next step's tensors can land
on fresh pages, which fault (a kernel zeroing a page each) at the GEMMs' first write of their
output. ``mallopt(M_MMAP_THRESHOLD, 32 MB)`` and ``mallopt(M_TRIM_THRESHOLD, 1 GB)`` keep freed
memory mapped instead.

Each repetition starts two fresh processes, alternating which goes first: one with glibc's
defaults, one that sets those two ``mallopt`` values first. Each builds a
FetchPush-sized learner (batch 256, 3x256 actor and critic, weights from seed 0) with
``--parallel-update`` (the actor's half in a helper process forked at the first update), warms
up, then times runs of 40 updates (``DDPG.update_batches``, as a training cycle runs them) on one
prepared batch, and counts the minor page faults of the learner and of the helper
(``/proc/PID/stat``) over them. Both processes train the same numbers; each reports a checksum
of its actor's weights. Writes ``benchmarks/results/page_faults.json``.

    python benchmarks/page_faults.py --reps 8
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHILD = """
import json, os, sys, time
sys.path.insert(0, {bench!r})
if {keep!r}:
    import ctypes
    mallopt = ctypes.CDLL(None).mallopt
    assert mallopt(-3, 32 << 20) == 1 and mallopt(-1, 1 << 30) == 1  # M_MMAP_, M_TRIM_THRESHOLD
import torch
from update_kernels import fixed_batch, fresh_agent

torch.set_num_threads(1)
def faults(pid):
    return int(open(f"/proc/{{pid}}/stat").read().rsplit(")", 1)[1].split()[7])
batch = fixed_batch()
agent = fresh_agent(parallel_update=True)
prepared = agent.prepare(batch)
for _ in range(3):
    agent.update_batches(40, lambda: prepared)
helper = agent.fused.helper.proc.pid
l0, h0, t0 = faults(os.getpid()), faults(helper), time.perf_counter()
for _ in range({runs}):
    agent.update_batches(40, lambda: prepared)
dt, n = time.perf_counter() - t0, 40 * {runs}
out = {{"ms_per_update": 1e3 * dt / n, "learner_faults_per_update": (faults(os.getpid()) - l0) / n,
       "helper_faults_per_update": (faults(helper) - h0) / n,
       "actor_checksum": float(sum(p.double().sum() for p in agent.actor.parameters()))}}
agent.close()
print("RESULT " + json.dumps(out))
"""


def measure(keep: bool, runs: int) -> dict[str, float]:
    """One fresh process's measurement."""
    code = CHILD.format(bench=str(HERE), keep=keep, runs=runs)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("RESULT "))
    return json.loads(line[len("RESULT "):])  # type: ignore[no-any-return]


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--reps", type=int, default=8, help="pairs of processes")
    p.add_argument("--runs", type=int, default=8, help="timed runs of 40 updates per process")
    p.add_argument("--out", type=Path, default=HERE / "results" / "page_faults.json")
    args = p.parse_args(argv)
    rows: dict[str, list[dict[str, float]]] = {"default": [], "keep": []}
    for rep in range(args.reps):
        order = ("default", "keep") if rep % 2 == 0 else ("keep", "default")
        for name in order:
            rows[name].append(measure(name == "keep", args.runs))
        print(f"[page-faults] rep {rep}: default {rows['default'][-1]['ms_per_update']:.2f} ms, "
              f"{rows['default'][-1]['helper_faults_per_update']:.0f} helper faults/update; keep "
              f"{rows['keep'][-1]['ms_per_update']:.2f} ms, {rows['keep'][-1]['helper_faults_per_update']:.0f}",
              flush=True)
    speedups = [d["ms_per_update"] / k["ms_per_update"] for d, k in zip(rows["default"], rows["keep"], strict=True)]

    def med(name: str, key: str) -> float:
        return statistics.median(r[key] for r in rows[name])

    result = {
        "command": shlex.join(["python", "benchmarks/page_faults.py", *(argv if argv is not None else sys.argv[1:])]),
        "setting": "--parallel-update, batch 256, 3x256 networks, 1 torch thread per process",
        "runs_per_process": args.runs, "updates_per_run": 40,
        "median": {name: {key: med(name, key) for key in
                          ("ms_per_update", "learner_faults_per_update", "helper_faults_per_update")}
                   for name in rows},
        "speedup_per_pair": speedups, "speedup_median": statistics.median(speedups),
        "pairs_faster": sum(s > 1 for s in speedups),
        "same_numbers": all(d["actor_checksum"] == k["actor_checksum"]
                            for d, k in zip(rows["default"], rows["keep"], strict=True)),
        "runs": rows, "load_avg_1min": os.getloadavg()[0],
    }
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: result[k] for k in ("median", "speedup_median", "pairs_faster", "same_numbers")}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
