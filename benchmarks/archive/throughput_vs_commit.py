"""herrank's training throughput against an earlier commit of itself, side by side.

SB3's speed on this shared host drifts between invocations, so a ratio to SB3 alone cannot say
how much a change helped. This script checks the given commit out into a temporary git worktree
and alternates, in fresh processes, ``benchmarks/throughput.py``'s herrank measurement (FetchPush-v4,
baselines' single-worker schedule, 10 timed cycles) between that commit and the working tree.
It reports each one's steps/s and the per-pair ratio (median over pairs).

    python benchmarks/archive/throughput_vs_commit.py --commit a82e336 --reps 5 --parallel-update --vector-mode episodes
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
from pathlib import Path

from gitutil import head_label, worktree

ROOT = Path(__file__).resolve().parents[2]

CHILD = """
import json, sys
sys.path.insert(0, {bench!r})
from throughput import bench_herrank
print("RESULT " + json.dumps(bench_herrank({cycles}, 1, {mode!r}, {par})))
"""


def measure(src: Path, cycles: int, mode: str, parallel_update: bool) -> dict[str, float]:
    """One herrank measurement with the package imported from ``src`` (a fresh process)."""
    code = CHILD.format(bench=str(ROOT / "benchmarks"), cycles=cycles, mode=mode, par=parallel_update)
    env = dict(os.environ, PYTHONPATH=str(src))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    line = next(x for x in out.stdout.splitlines() if x.startswith("RESULT "))
    return json.loads(line[len("RESULT "):])  # type: ignore[no-any-return]


def main() -> None:
    """Alternate the two versions and write ``benchmarks/results/throughput_vs_<commit>.json``."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--commit", required=True, help="the earlier commit to compare with")
    p.add_argument("--reps", type=int, default=5, help="pairs of measurements")
    p.add_argument("--cycles", type=int, default=10)
    p.add_argument("--vector-mode", default="episodes")
    p.add_argument("--parallel-update", action="store_true")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    label = head_label()
    with tempfile.TemporaryDirectory() as tmp, worktree(args.commit, Path(tmp) / "old") as tree:
        old, new = [], []
        for rep in range(args.reps):
            old.append(measure(tree / "src", args.cycles, args.vector_mode, args.parallel_update))
            new.append(measure(ROOT / "src", args.cycles, args.vector_mode, args.parallel_update))
            print(f"rep {rep}: {args.commit} {old[-1]['steps_per_s']:.0f} steps/s, "
                  f"{label} {new[-1]['steps_per_s']:.0f} steps/s", flush=True)
    ratios = [n["steps_per_s"] / o["steps_per_s"] for o, n in zip(old, new, strict=True)]
    result = {
        "command": shlex.join(["python", "benchmarks/archive/throughput_vs_commit.py", *sys.argv[1:]]),
        "old_commit": args.commit, "new_commit": label,
        "vector_mode": args.vector_mode, "parallel_update": args.parallel_update, "cycles": args.cycles,
        "old": {"median_steps_per_s": statistics.median(r["steps_per_s"] for r in old), "runs": old},
        "new": {"median_steps_per_s": statistics.median(r["steps_per_s"] for r in new), "runs": new},
        "speedup_per_pair": ratios, "speedup_median": statistics.median(ratios),
    }
    out = args.out or ROOT / "benchmarks" / "results" / f"throughput_vs_{args.commit}.json"
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: result[k] for k in ("old_commit", "new_commit", "speedup_median")}))


if __name__ == "__main__":
    main()
