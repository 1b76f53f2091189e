"""What the ER-CNN ranker adds to an RL epoch's wall-clock, measured in RL.

Short runs of one env are trained three ways, each a fresh ``herrank train`` process on an
otherwise idle host, taking turns (A B C A B C ...):

* ``none``: DDPG+HER without a CNN (the oracle still ranks every episode, for the rank/ logs);
* ``sync``: ``--ranker cnn:MODEL``, the episodes of each cycle ranked in the learner's process
  as they are stored (render, resize, inference);
* ``async``: ``--ranker cnn:MODEL --rank-async``, ranked in a forked process during the updates.

Per run, the epochs after the first (which carries the warm-up) give the epoch wall-clock
(``time/train_s + time/test_s``), ``time/rank_s`` (ranking's time on the learner's critical
path, for the oracle: its few-microsecond groups) and ``time/rank_wait_s`` (the learner waiting for the
background process). The added share of each CNN setting is IQM(its epochs) / IQM(none's
epochs) - 1, with a 95 % stratified-bootstrap interval (``herrank.stats.ratio_ci``), and its
critical-path share is its median ``rank_s`` over none's median epoch. For ``async``,
``time/rank_cpu_s`` is the ranker process's CPU seconds (every thread): ``cpu_share`` =
(median ``rank_s`` + median ``rank_cpu_s``) over none's median epoch is what the ranker would
add if each CPU second it used delayed the learner by one second. It is not a bound: the lone
run's learner, helper and episode worker hand work to each other by spinning briefly, and a
fourth process that takes a core from one of them can cost them more than its own CPU time (the
ranker process runs at idle priority since, ``herrank.ranking.background.idle_priority``; files
measured before say so in ``ranker_priority``). ``--settings none async``
leaves ``sync`` out.

    python benchmarks/ranking_cost_rl.py --task door --model runs/heldout/door-rank-fit/model.pt
    python benchmarks/ranking_cost_rl.py --task door --reps 4 \
        --model runs/heldout/door-rank-fit-flat-sidetop-keypoint-more/model.pt \
        --out benchmarks/results/ercnn/door/cost_rl_keypoint.json

Result: ``benchmarks/results/ercnn/<task>/cost_rl.json`` (``--out``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from herrank.logger import read_progress
from herrank.ranking.background import IDLE_BY_DEFAULT
from herrank.stats import iqm, quartiles, ratio_ci

ENVS = {"door": "herrank/AuboDoor-v0", "fetchpush": "FetchPush-v4"}
SETTINGS = ("none", "sync", "async")


def train(env: str, setting: str, model: str, epochs: int, seed: int, run_dir: Path,
          extra: list[str]) -> list[dict]:
    """One fresh run; its progress rows."""
    cmd = [sys.executable, "-m", "herrank.cli", "train", "--env", env, "--epochs", str(epochs),
           "--seed", str(seed), "--run-dir", str(run_dir), "--no-progress", "--no-tensorboard", *extra]
    if setting != "none":
        cmd += ["--ranker", f"cnn:{model}"]
    if setting == "async":
        cmd += ["--rank-async"]
    env_vars = {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    subprocess.run(cmd, check=True, env=env_vars, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return read_progress(run_dir / "progress.csv")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", choices=sorted(ENVS), default="door")
    ap.add_argument("--model", required=True, help="a fitted ER-CNN (herrank fit-cnn --task rank)")
    ap.add_argument("--epochs", type=int, default=3, help="epochs per run (the first is left out)")
    ap.add_argument("--reps", type=int, default=2, help="runs per setting, in turns")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-cycles", type=int, default=0, help="cycles per epoch (0: the preset's 50)")
    ap.add_argument("--settings", nargs="+", choices=SETTINGS, default=list(SETTINGS),
                    help="which settings take turns (none is always one of them)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    settings = tuple(x for x in SETTINGS if x in args.settings or x == "none")
    if args.epochs < 2:
        ap.error("--epochs must be at least 2 (the first epoch is warm-up)")
    env = ENVS[args.task]
    out = args.out or Path(f"benchmarks/results/ercnn/{args.task}/cost_rl.json")
    if not Path(args.model).is_file():
        ap.error(f"no model at {args.model}")
    per: dict[str, dict[str, list[float]]] = {s: {"epoch_s": [], "rank_s": [], "rank_wait_s": [],
                                                   "rank_cpu_s": [], "agreement": [],
                                                   "balanced_agreement": []}
                                               for s in settings}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.reps):
            for s in settings:
                tic = time.perf_counter()
                extra = ["--n-cycles", str(args.n_cycles)] if args.n_cycles else []
                rows = train(env, s, args.model, args.epochs, args.seed, Path(tmp) / f"{s}-{rep}", extra)
                for r in rows[1:]:
                    per[s]["epoch_s"].append(float(r["time/train_s"]) + float(r["time/test_s"]))
                    per[s]["rank_s"].append(float(r["time/rank_s"]))
                    per[s]["rank_wait_s"].append(float(r.get("time/rank_wait_s") or 0.0))
                    if r.get("time/rank_cpu_s") is not None:
                        per[s]["rank_cpu_s"].append(float(r["time/rank_cpu_s"]))
                    for key, col in (("agreement", "rank/cnn_oracle_agreement"),
                                     ("balanced_agreement", "rank/cnn_oracle_balanced_agreement")):
                        if r.get(col):
                            per[s][key].append(float(r[col]))
                print(f"[ranking_cost_rl] rep {rep} {s}: {time.perf_counter() - tic:.0f} s", file=sys.stderr)
    none = np.asarray(per["none"]["epoch_s"])
    none_med = float(np.median(none))
    summary: dict[str, dict] = {}
    for s in settings:
        walls = np.asarray(per[s]["epoch_s"])
        med, q1, q3 = quartiles(walls)
        entry: dict = {"epoch_s_median": med, "epoch_s_iqr": [q1, q3], "epoch_s_iqm": iqm(walls),
                       "rank_s_median": float(np.median(per[s]["rank_s"])),
                       "rank_wait_s_median": float(np.median(per[s]["rank_wait_s"])),
                       "critical_path_share": float(np.median(per[s]["rank_s"])) / none_med}
        if per[s]["rank_cpu_s"]:
            entry["rank_cpu_s_median"] = float(np.median(per[s]["rank_cpu_s"]))
            entry["cpu_share"] = (entry["rank_s_median"] + entry["rank_cpu_s_median"]) / none_med
        if s != "none":
            rc = ratio_ci(walls, none)
            entry["added_share"] = {"value": rc.value - 1, "low": rc.low - 1, "high": rc.high - 1}
            for key in ("agreement", "balanced_agreement"):
                entry[f"{key}_median"] = float(np.median(per[s][key])) if per[s][key] else None
        summary[s] = entry
    result = {"task": args.task, "env": env, "model": args.model, "epochs_per_run": args.epochs,
              "n_cycles": args.n_cycles or 50,
              "reps": args.reps, "seed": args.seed, "ranker_priority": "idle" if IDLE_BY_DEFAULT else "normal", "epochs_counted_per_setting": len(none),
              "load_1min_after": os.getloadavg()[0], "per_epoch": per, "summary": summary,
              "command": "python benchmarks/ranking_cost_rl.py " + " ".join(argv if argv is not None else sys.argv[1:])
              + ("" if args.out else f" --out {out}")}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    for s, e in summary.items():
        add = e.get("added_share")
        print(f"{s:6s} epoch {e['epoch_s_median']:.2f} s  rank_s {e['rank_s_median']:.3f} s  "
              f"critical path {100 * e['critical_path_share']:.2f} %"
              + (f"  added {100 * add['value']:.2f} % [{100 * add['low']:.2f}, {100 * add['high']:.2f}]" if add else "")
              + (f"  CPU share {100 * e['cpu_share']:.2f} %" if "cpu_share" in e else ""))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
