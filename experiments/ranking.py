"""The experience-ranking comparison: DDPG+HER vs + ranking (oracle) vs + EBP.

Every variant uses the same trainer, seeds and the baselines single-worker schedule; only the
sampling switches differ. Runs go to ``runs/<task>/<variant>/seed<S>`` and finished (and, about
once a minute, partial) CSVs to ``benchmarks/results/<task>/<variant>/seed<S>``. Finished runs are
skipped and partial ones resumed, so the command can be re-run until the sweep is complete;
``--epochs`` may be raised later to extend every run. Then ``python benchmarks/summarize.py``
writes the plot and the README table.

    python -m experiments.ranking --task fetchpush --seeds 0 1 2 --parallel 2
    python -m experiments.ranking --task fetchpickandplace --epochs 200 --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import sys

from experiments import sweep

TASKS = {
    "fetchpush": ("FetchPush-v4", 150),
    "fetchpickandplace": ("FetchPickAndPlace-v4", 200),
    "door": ("herrank/AuboDoor-v0", 30),
}

VARIANTS = {
    "ddpg-her": "",
    "ddpg-her-rank": "--ranker oracle",
    "ddpg-her-ebp": "--priority energy",
    "ddpg-her-soft": "--ranker oracle --rank-mode soft",
    "ddpg-her-rank-ebp": "--ranker oracle --priority energy",
}
DEFAULT_VARIANTS = ("ddpg-her", "ddpg-her-rank", "ddpg-her-ebp")


def main(argv: list[str] | None = None) -> int:
    """Build the sweep arguments for a task and run it."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", choices=sorted(TASKS), required=True)
    p.add_argument("--epochs", type=int, default=None, help="default: 150 FetchPush (as the DDPG+HER runs), 200 PickAndPlace, 30 door")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=list(DEFAULT_VARIANTS))
    p.add_argument("--parallel", type=int, default=2, help="runs at a time (one per core)")
    p.add_argument("--torch-threads", type=int, default=1, help="torch threads per run (see experiments.sweep)")
    args = p.parse_args(argv)
    env_id, default_epochs = TASKS[args.task]
    cmd = ["--env", env_id, "--epochs", str(args.epochs or default_epochs), "--seeds",
           *map(str, args.seeds), "--runs", f"runs/{args.task}", "--results",
           f"benchmarks/results/{args.task}", "--parallel", str(args.parallel), "--seed-major",
           "--torch-threads", str(args.torch_threads)]
    for v in args.variants:
        cmd += ["--variant", f"{v}={VARIANTS[v]}"]
    return sweep.main(cmd)


if __name__ == "__main__":
    sys.exit(main())
