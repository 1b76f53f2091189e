"""Experience ranking on the tiny ``herrank/PointPush-v0``: many seeds in minutes.

Same trainer and switches as the Fetch runs, on a 2-D task where, as in FetchPush, most early
episodes never move the object: DDPG+HER vs + ranking (the paper's filter at its default
threshold 3, and at threshold 0: only episodes that moved the puck get hindsight goals) vs
+ EBP vs + soft rank priority vs near-object starts (``--near-starts 0.5``). Schedule: 10 cycles x 2 episodes, 80 updates of 128 per cycle,
64-unit networks, 20 test episodes per epoch. Writes ``benchmarks/results/pointpush/ranking.json``
and ``ranking_pointpush.png`` (a run of some ``--variants`` keeps the other variants' curves
already there when seeds, epochs and schedule are the same); ``tests/test_ranking_learning.py``
is the same comparison, smaller.

    python benchmarks/pointpush_ranking.py --seeds 0 1 2 3 4 --epochs 20
    python benchmarks/pointpush_ranking.py --edges      # re-measure the oracle's default edges
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from herrank.config import TrainConfig
from herrank.train import Trainer

ENV = "herrank/PointPush-v0"
SCHEDULE: dict[str, Any] = {"n_cycles": 10, "n_batches": 80, "batch_size": 128, "hidden": 64, "n_test_rollouts": 20,
            "buffer_size": 100_000}
VARIANTS: dict[str, dict[str, Any]] = {
    "ddpg-her": {},
    "ddpg-her-rank": {"ranker": "oracle"},
    "ddpg-her-rank0": {"ranker": "oracle", "rank_threshold": 0},
    "ddpg-her-ebp": {"priority": "energy"},
    "ddpg-her-soft": {"ranker": "oracle", "rank_mode": "soft"},
    "ddpg-her-near": {"near_starts": 0.5},
}
OUT = Path(__file__).parent / "results" / "pointpush"


def run(variant: str, seed: int, epochs: int) -> list[dict[str, float]]:
    """Train one seed of a variant; return its log rows."""
    cfg = TrainConfig(env_id=ENV, seed=seed, epochs=epochs, label=variant, **SCHEDULE, **VARIANTS[variant])
    with tempfile.TemporaryDirectory() as d:
        tr = Trainer(cfg, Path(d) / "run", progress=False, tensorboard=False)
        try:
            return [tr.train_epoch() for _ in range(epochs)]
        finally:
            tr.close()


def first_epoch(med: np.ndarray, level: float) -> int | None:
    """1-based epoch of the first median >= level."""
    hit = np.nonzero(med >= level)[0]
    return int(hit[0]) + 1 if len(hit) else None


def summarize(curves: dict[str, np.ndarray], auc_epochs: int) -> dict[str, dict[str, object]]:
    """Median-over-seeds figures per variant."""
    out = {}
    for v, ys in curves.items():
        med = np.median(ys, 0)
        auc = ys[:, :auc_epochs].mean(1)
        out[v] = {"seeds": len(ys), "median_curve": med.round(3).tolist(),
                  "epoch_to_median_0.5": first_epoch(med, 0.5), "epoch_to_median_0.9": first_epoch(med, 0.9),
                  f"mean_success_first_{auc_epochs}_epochs_median": float(np.median(auc)),
                  f"mean_success_first_{auc_epochs}_epochs_iqr": np.percentile(auc, [25, 75]).round(3).tolist(),
                  "final_median": float(med[-1])}
    return out


def plot(curves: dict[str, np.ndarray], path: Path) -> None:
    """Median and IQR per variant against episodes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for v, ys in curves.items():
        x = np.arange(1, ys.shape[1] + 1) * SCHEDULE["n_cycles"] * 2
        ax.plot(x, np.median(ys, 0), label=f"{v} ({len(ys)} seeds)")
        ax.fill_between(x, *np.percentile(ys, [25, 75], 0), alpha=0.2)
    ax.set(xlabel="training episodes", ylabel="test success rate", title=f"{ENV}: median and IQR over seeds")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def measure_edges(n: int = 1000) -> None:
    """Print the untrained actor's moved fraction and final-distance quartiles."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from rank_edges import early_episodes  # the same epoch-1 collection as for Fetch

    from herrank.ranking.point import MOVE_THRESHOLD

    ep = early_episodes(ENV, n, 0)
    disp = np.linalg.norm(ep.achieved_goal[:, -1] - ep.achieved_goal[:, 0], axis=-1)
    dist = np.linalg.norm(ep.observation[:, -1, 4:6], axis=-1)
    still = disp <= MOVE_THRESHOLD
    print(json.dumps({"episodes": n, "moved_frac": float((~still).mean()),
                      "final_distance_quartiles_not_moved": np.quantile(dist[still], [.25, .5, .75]).round(3).tolist()}))


def main() -> None:
    """Run every variant x seed (one process, one thread) and write the JSON and plot."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    p.add_argument("--auc-epochs", type=int, default=10)
    p.add_argument("--edges", action="store_true", help="only re-measure the oracle's default edges")
    args = p.parse_args()
    torch.set_num_threads(1)
    if args.edges:
        measure_edges()
        return
    OUT.mkdir(parents=True, exist_ok=True)
    curves, wall = {}, {}
    for v in args.variants:
        tic = time.perf_counter()
        logs = [run(v, s, args.epochs) for s in args.seeds]
        wall[v] = time.perf_counter() - tic
        curves[v] = np.array([[r["test/success_rate"] for r in lg] for lg in logs])
        print(v, np.round(np.median(curves[v], 0), 2).tolist(), f"{wall[v]:.0f} s", flush=True)
    old = json.loads((OUT / "ranking.json").read_text()) if (OUT / "ranking.json").exists() else {}
    if old.get("epochs") == args.epochs and old.get("seeds") == args.seeds and old.get("schedule") == SCHEDULE:
        # the same protocol: keep the variants not rerun now
        for v, c in old["curves"].items():
            if v not in curves and v in VARIANTS:
                curves[v], wall[v] = np.array(c), old["wall_s"][v]
    curves = {v: curves[v] for v in VARIANTS if v in curves}
    result = {"env": ENV, "schedule": SCHEDULE, "epochs": args.epochs, "seeds": args.seeds,
              "episodes_per_epoch": SCHEDULE["n_cycles"] * 2, "variants": VARIANTS,
              "summary": summarize(curves, args.auc_epochs), "wall_s": wall,
              "curves": {v: c.tolist() for v, c in curves.items()}}
    (OUT / "ranking.json").write_text(json.dumps(result, indent=2) + "\n")
    plot(curves, OUT / "ranking_pointpush.png")
    print(json.dumps(result["summary"], indent=2))


if __name__ == "__main__":
    main()
