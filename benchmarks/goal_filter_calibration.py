"""Calibrate ``--goal-filter D`` per task from the distribution of virtual-to-original goal distances.

For each Fetch object task, one epoch of a baselines-preset run (100 episodes of the untrained,
exploring actor: the data the filter first sees) fills a buffer; HER then samples 200,000
transitions from it and, for the relabelled ones, measures the distance between the virtual goal
and the episode's original goal. The chosen threshold is the 75th percentile of that
distribution: the filter then drops the quarter of early relabelled transitions whose virtual goal
lies farthest from where the task puts its goals, and keeps the rest (the follow-up paper filters
"far" virtual goals without giving a number for these tasks).

Writes ``benchmarks/results/goal_filter_calibration.json``::

    python benchmarks/goal_filter_calibration.py      # about 4 minutes on one core
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from herrank.config import TrainConfig
from herrank.train import Trainer

TASKS = ("FetchPush-v4", "FetchPickAndPlace-v4", "FetchSlide-v4")
QUANTILES = (0.25, 0.5, 0.75, 0.9)
CHOSEN = 0.75


def distances(env_id: str, seed: int, n: int) -> tuple[np.ndarray, float]:
    """Virtual-to-original goal distances of the relabelled transitions in ``n`` HER samples
    from one epoch of ``env_id``, and the share of all ``n`` that ``--transition-filter 0.4``
    (the authors' filter) would drop."""
    with tempfile.TemporaryDirectory() as d:
        cfg = TrainConfig(env_id=env_id, seed=seed, epochs=1, n_batches=1, n_test_rollouts=1,
                          save_buffer=False, torch_threads=1)
        tr = Trainer(cfg, Path(d) / "run", progress=False, tensorboard=False)
        try:
            tr.run()
            batch = tr.sampler.sample(n, np.random.default_rng(seed))
            original = tr.buffer.data["desired_goal"][batch["episode"], batch["t"]]
        finally:
            tr.close()
    rel = batch["relabelled"]
    far = np.linalg.norm(batch["next_achieved_goal"] - batch["desired_goal"], axis=-1) >= 0.4
    return np.linalg.norm(batch["desired_goal"][rel] - original[rel], axis=-1), float(far.mean())


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--samples", type=int, default=200_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/goal_filter_calibration.json"))
    args = p.parse_args(argv)
    out: dict[str, object] = {"quantile_chosen": CHOSEN, "samples": args.samples, "seed": args.seed,
                              "command": "python benchmarks/goal_filter_calibration.py", "tasks": {}}
    for env_id in TASKS:
        dist, tf_drop = distances(env_id, args.seed, args.samples)
        q = {str(x): float(np.quantile(dist, x)) for x in QUANTILES}
        out["tasks"][env_id] = {"relabelled": int(dist.size), "quantiles_m": q,  # type: ignore[index]
                                "goal_filter_m": round(float(np.quantile(dist, CHOSEN)), 3),
                                "transition_filter_0.4_drops": tf_drop}
        print(f"[calibrate] {env_id}: {q}", flush=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))
    for env_id, t in out["tasks"].items():  # type: ignore[attr-defined]
        write_spec(env_id, t["goal_filter_m"])
    return 0


SPEC = """# Experience ranking that pays, on {env_id}: DDPG+HER against the authors' released transition
# filter, the goal-level filter (threshold from benchmarks/goal_filter_calibration.py, which
# writes this file), the paper's episode filter and the threshold-0 filter, baselines preset,
# {epochs} epochs, 10 seeds per variant.
[sweep]
envs = ["{env_id}"]
seeds = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
epochs = {epochs}
order = "seeds"

[variants]
ddpg-her = ""
ddpg-her-transition-filter = "--transition-filter 0.4"
ddpg-her-goal-filter = "--goal-filter {d}"
ddpg-her-rank = "--ranker oracle"
ddpg-her-rank0 = "--ranker oracle --rank-threshold 0"
"""


def write_spec(env_id: str, d: float) -> Path:
    """``specs/ranking-filters-<task>.toml`` with the calibrated goal-filter threshold."""
    task = env_id.removeprefix("Fetch").removesuffix("-v4").lower()
    path = Path(__file__).resolve().parent.parent / "specs" / f"ranking-filters-{task}.toml"
    path.write_text(SPEC.format(env_id=env_id, d=d, epochs=150 if task == "push" else 200))
    return path


if __name__ == "__main__":
    sys.exit(main())
