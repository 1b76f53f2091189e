"""Time the README's main job on a fresh clone, set-up included, and keep what it draws.

Clones this checkout's HEAD into a temporary folder, runs ``scripts/quickstart.sh`` there (which
creates its own ``.venv``; pip's cache is used as a user's would be), and records the wall-clock
of the set-up and of the whole job, the epochs it trained and the trailing-mean success it
stopped at. The learning curve and the GIF are copied to ``docs/quickstart/`` for the README::

    python benchmarks/main_job.py            # writes benchmarks/results/main_job.json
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
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/main_job.json")
    ap.add_argument("--docs", type=Path, default=ROOT / "docs/quickstart")
    args = ap.parse_args(argv)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, check=True,
                            capture_output=True, text=True).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        clone = Path(tmp) / "herrank"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")}
        tic = time.perf_counter()
        log = clone / "quickstart.log"
        with open(log, "w") as fh:
            subprocess.run(["scripts/quickstart.sh"], cwd=clone, check=True, env=env, stdout=fh,
                           stderr=subprocess.STDOUT)
        total_s = time.perf_counter() - tic
        run = clone / "runs/quickstart"
        found = re.search(r"\[quickstart\] set-up took (\d+) s", log.read_text())
        setup_s = float(found.group(1)) if found else float("nan")
        sys.path.insert(0, str(ROOT / "src"))
        from herrank.stats import load_run, smoothed

        rec = load_run(run)
        last = smoothed(rec)[-1]
        args.docs.mkdir(parents=True, exist_ok=True)
        for name in ("learning_curve.png", "policy.gif"):
            shutil.copy2(run / name, args.docs / name)
        for name in ("progress.csv", "config.json"):
            shutil.copy2(run / name, args.docs / name)
        result = {
            "command": "python benchmarks/main_job.py", "commit": commit,
            "host": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                     "cores_allowed": len(os.sched_getaffinity(0)),
                     "load_avg_1min_at_end": round(os.getloadavg()[0], 2)},
            "setup_s": round(setup_s, 1), "total_s": round(total_s, 1),
            "epochs": int(rec.epochs[-1]), "episodes": int(rec.episodes[-1]),
            "final_mean_successes": [last.numerator, last.denominator],
            "final_mean_success": float(last),
            "reached_0.9": bool(last >= 0.9),
            "log_tail": log.read_text().splitlines()[-6:],
        }
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
