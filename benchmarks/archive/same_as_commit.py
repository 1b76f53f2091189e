"""Whether the present code, acting as an earlier commit did, trains exactly as that commit.

``benchmarks/archive/numbers_by_commit.py`` shows which commits changed a run's numbers. Since 1f433af
(the code of the committed ``ddpg-her`` FetchPush seeds) only two did, and both only change how
the actor is evaluated while acting: on a batch of rows with torch before ``ce7d529``, row by row
since (torch, then numpy at ``90be15a``), which rounds differently (``numbers_by_commit.json``:
``actor_rounding``). This script runs the earlier commit (in a git worktree) and the working
tree side by side with the same flags, the working tree with ``DDPG.act`` replaced by the
earlier batched torch forward pass and ``--no-flush-denormal`` (the earlier code ran IEEE mode),
and reports the first epoch at which their logs differ (``None``: identical). Identical logs
over whole epochs (rollouts, HER sampling, normalisers, updates, target updates, test episodes,
checkpoints) mean the rest of the algorithm is the same, bit for bit.

    python benchmarks/archive/same_as_commit.py --commit 1f433af --env FetchPush-v4 --epochs 10 --seed 0 \\
        --out benchmarks/results/same_as_1f433af.json

``--unpatched`` is the control: the working tree as it is, which must differ at the first epoch
(``benchmarks/results/same_as_1f433af_unpatched.json``).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks" / "archive"))

from compare_runs import first_difference  # noqa: E402
from gitutil import cli_child, head_label, worktree  # noqa: E402

# The working tree, acting as the code before ce7d529 did: the actor on the whole batch of rows
# in torch, then the same exploration draws.
BATCHED_ACTING = """
import numpy as np
import torch
from herrank.agent.ddpg import DDPG

def act(self, o, g, explore, rng=None):
    with torch.inference_mode():
        u = self.actor(torch.from_numpy(self._prep_np(o, g))).numpy().astype(np.float64)
    if explore:
        ex = self.exploration
        u = ex.apply(u, ex.draw(rng, 1, u.shape[0], u.shape[1]), 0)
    return u

DDPG.act = act
"""


def main() -> None:
    """Run both, compare, write the JSON."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--commit", required=True, help="the earlier commit")
    p.add_argument("--env", default="FetchPush-v4")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--epochs", type=int, default=3)
    p.add_argument("--n-cycles", type=int, default=None, help="default: the env's baselines value")
    p.add_argument("--unpatched", action="store_true",
                   help="a control: run the working tree as it is (row-by-row acting, default flags), "
                   "which should differ from the earlier commit at once")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    train = ["train", "--env", args.env, "--seed", str(args.seed), "--epochs", str(args.epochs),
             "--no-progress", "--torch-threads", "1"]
    if args.n_cycles is not None:
        train += ["--n-cycles", str(args.n_cycles)]
    label = head_label()
    with tempfile.TemporaryDirectory() as tmp_, worktree(args.commit, Path(tmp_) / "old") as tree:
        tmp = Path(tmp_)
        jobs = {
            "old": (cli_child(tree / "src"), tree / "src", []),
            "new": (cli_child(ROOT / "src", "" if args.unpatched else BATCHED_ACTING), ROOT / "src",
                    [] if args.unpatched else ["--no-flush-denormal"]),
        }
        procs = {}
        for name, (code, src, extra) in jobs.items():
            env = dict(os.environ, PYTHONPATH=str(src), MUJOCO_GL="egl")
            procs[name] = subprocess.Popen(
                [sys.executable, "-c", code, *train, *extra, "--run-dir", str(tmp / name)],
                env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for name, proc in procs.items():
            out, _ = proc.communicate()
            if proc.returncode != 0:
                raise SystemExit(f"the {name} run failed:\n{out}")
        diff = first_difference(tmp / "old", tmp / "new")
    result = {
        "command": shlex.join(["python", "benchmarks/archive/same_as_commit.py", *sys.argv[1:]]),
        "old_commit": args.commit,
        "new_commit": label,
        "new_acting": ("unpatched (control)" if args.unpatched else
                       "DDPG.act replaced by the batched torch forward of the code before ce7d529; "
                       "--no-flush-denormal"),
        **diff,
    }
    text = json.dumps(result, indent=2)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
