"""Behavioural: experience ranking speeds up learning on the tiny PointPush env.

On ``herrank/PointPush-v0`` about 80 % of early episodes never reach the puck, so their
hindsight goals are the puck's unchanged position. With the oracle ranker at threshold 0 only
episodes that moved the puck are relabelled (and are drawn 1 + k times as often), which is the
paper's filter at its strictest. Same schedule as ``benchmarks/pointpush_ranking.py``, fewer
epochs; the seeds and margin come from ``benchmarks/pointpush_spread.py``.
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

EPOCHS, SEEDS, MARGIN = 10, range(8), 0.02


@pytest.mark.slow
def test_ranking_beats_her_on_pointpush() -> None:
    """The mean over 8 seeds of the paired difference in mean test success exceeds 0.02.

    Runs on another host diverge like fresh seeds, so the rule is sized from the measured spread
    of many seeds (``benchmarks/results/pointpush/spread.json``), for a false-failure rate below
    1 in 1,000 (checked by the next test)."""
    auc = {}
    for v in ("ddpg-her", "ddpg-her-rank0"):
        curves = np.array([[r["test/success_rate"] for r in bench.run(v, s, EPOCHS)] for s in SEEDS])
        auc[v] = curves.mean(1)  # mean test success over the first EPOCHS epochs, per seed
    diff = auc["ddpg-her-rank0"] - auc["ddpg-her"]
    assert diff.mean() > MARGIN, auc


def test_the_rule_is_the_one_the_spread_was_measured_for() -> None:
    """The committed spread measurement covers this rule and puts its false failures below 1e-3."""
    import json

    d = json.loads((Path(__file__).resolve().parent.parent / "benchmarks" / "results" / "pointpush"
                    / "spread.json").read_text())
    assert d["test_rule"] == f"mean over {len(SEEDS)} seeds of the paired difference > {MARGIN}"
    assert d["epochs"] == EPOCHS and len(d["seeds"]) >= 2 * len(SEEDS)
    assert d["false_failure_normal_approx"] < 1e-3 and d["false_failure_over_all_subsets"] < 1e-3
