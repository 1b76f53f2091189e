"""What experience ranking adds to an epoch on FetchPush-v4 (baselines schedule).

Per epoch the trainer ranks 100 stored episodes in 50 batches of 2, computes their EBP energy,
refreshes the episode probabilities and their CDF 50 times, and draws 2000 weighted batches of
256 instead of uniform ones. This times each piece at buffer sizes up to the full 20,000
episodes, interleaved with the uniform sampler, and sets the sum against the median epoch
wall-clock of the committed DDPG+HER runs. Result: ``benchmarks/results/ranking_cost.json``.

    python benchmarks/ranking_cost.py
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from herrank.logger import read_progress
from herrank.ranking import make_ranker
from herrank.replay.episode import Episodes
from herrank.replay.her import sample_her_transitions
from herrank.replay.priority import trajectory_energy
from herrank.replay.sampler import SamplingScheme

RES = Path(__file__).parent / "results"
T, REPS = 50, 5


def per_call_ms(fn, n: int) -> float:  # noqa: ANN001 - any callable
    """Median over REPS of the mean ms per call of ``fn`` over ``n`` calls."""
    out = []
    for _ in range(REPS):
        tic = time.perf_counter()
        for _ in range(n):
            fn()
        out.append(1e3 * (time.perf_counter() - tic) / n)
    return statistics.median(out)


def main() -> None:
    """Measure and write the JSON."""
    rng = np.random.default_rng(0)
    ranker = make_ranker("oracle", "FetchPush-v4")
    assert ranker is not None
    scheme = SamplingScheme(mode="filter", threshold=3, replay_k=4)
    pair = Episodes(rng.random((2, T + 1, 25)).astype(np.float32), rng.random((2, T + 1, 3)).astype(np.float32),
                    np.zeros((2, T, 3), np.float32), np.zeros((2, T, 4), np.float32))
    reward = lambda a, g, i: -(np.linalg.norm(a - g, axis=-1) > 0.05).astype(np.float32)  # noqa: E731
    epoch_s = statistics.median(
        r["time/train_s"] + r["time/test_s"]
        for d in sorted((RES / "fetchpush" / "ddpg-her").glob("seed*"))
        for r in read_progress(d / "progress.csv"))
    out: dict[str, Any] = {"median_epoch_s_ddpg_her": epoch_s, "sizes": {}}
    for n in (1_000, 10_000, 20_000):
        eps = {"observation": np.zeros((n, T + 1, 25), np.float32),
               "achieved_goal": rng.random((n, T + 1, 3)).astype(np.float32),
               "desired_goal": np.zeros((n, T, 3), np.float32), "action": np.zeros((n, T, 4), np.float32)}
        rank = rng.integers(0, 5, n)
        energy = rng.random(n)
        cdf = np.cumsum(scheme.probabilities(rank, energy))
        mask = scheme.passes(rank)
        rank_ms = per_call_ms(lambda: (ranker.rank(pair), trajectory_energy(pair.achieved_goal, 0.04)), 200)
        refresh_ms = per_call_ms(lambda r=rank, e=energy: np.cumsum(scheme.probabilities(r, e)), 50)
        uni_ms = per_call_ms(lambda d=eps, k=n: sample_her_transitions(d, k, 256, rng, reward), 200)
        w_ms = per_call_ms(lambda d=eps, k=n, c=cdf, m=mask: sample_her_transitions(
            d, k, 256, rng, reward, episode_cdf=c, relabel_mask=m), 200)
        added_s = (50 * (rank_ms + refresh_ms) + 2000 * max(w_ms - uni_ms, 0.0)) / 1e3
        out["sizes"][n] = {"rank_and_energy_ms_per_pair": rank_ms, "refresh_ms": refresh_ms,
                           "uniform_batch_ms": uni_ms, "weighted_batch_ms": w_ms,
                           "added_s_per_epoch": added_s, "share_of_epoch": added_s / epoch_s}
        print(n, json.dumps(out["sizes"][n]))
    (RES / "ranking_cost.json").write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
