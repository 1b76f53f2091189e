"""Behavioural: experience ranking speeds up learning on the tiny PointPush env.

On ``herrank/PointPush-v0`` about 80 % of early episodes never reach the puck, so their
hindsight goals are the puck's unchanged position. With the oracle ranker at threshold 0 only
episodes that moved the puck are relabelled (and are drawn 1 + k times as often), which is the
paper's filter at its strictest. Same seeds and schedule as ``benchmarks/pointpush_ranking.py``
(whose 5-seed result is in ``benchmarks/results/pointpush/ranking.json``), fewer epochs.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_spec = importlib.util.spec_from_file_location(
    "pointpush_ranking", Path(__file__).resolve().parent.parent / "benchmarks" / "pointpush_ranking.py")
assert _spec is not None and _spec.loader is not None
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

EPOCHS, SEEDS = 10, (0, 1, 2)


@pytest.mark.slow
def test_ranking_beats_her_on_pointpush() -> None:
    auc = {}
    for v in ("ddpg-her", "ddpg-her-rank0"):
        curves = np.array([[r["test/success_rate"] for r in bench.run(v, s, EPOCHS)] for s in SEEDS])
        auc[v] = curves.mean(1)  # mean test success over the first EPOCHS epochs, per seed
    # ranking ahead in the median over seeds by a clear margin, and in at least 2 of 3 seeds
    assert np.median(auc["ddpg-her-rank0"]) > np.median(auc["ddpg-her"]) + 0.05, auc
    assert (auc["ddpg-her-rank0"] > auc["ddpg-her"]).sum() >= 2, auc
