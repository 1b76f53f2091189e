"""Behavioural: experience ranking speeds up learning on the tiny PointPush env.

On ``herrank/PointPush-v0`` about 80 % of early episodes never reach the puck, so their
hindsight goals are the puck's unchanged position. With the oracle ranker at threshold 0 only
episodes that moved the puck are relabelled (and are drawn 1 + k times as often), which is the
paper's filter at its strictest. Same schedule as ``benchmarks/pointpush_ranking.py``, fewer
epochs; the seeds and margin come from ``benchmarks/pointpush_spread.py`` (whose schedule and
variants a test checks are these).
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pytest

from herrank.config import TrainConfig
from herrank.train import Trainer

ENV = "herrank/PointPush-v0"
#: The schedule of ``benchmarks/pointpush_ranking.py`` and ``benchmarks/pointpush_spread.py``.
SCHEDULE = {"n_cycles": 10, "n_batches": 80, "batch_size": 128, "hidden": 64, "n_test_rollouts": 20,
            "buffer_size": 100_000}
VARIANTS = {"ddpg-her": {}, "ddpg-her-rank0": {"ranker": "oracle", "rank_threshold": 0}}


def run(variant: str, seed: int, epochs: int) -> list[dict[str, float]]:
    """Train one seed of a variant; its log rows."""
    cfg = TrainConfig(env_id=ENV, seed=seed, epochs=epochs, label=variant, **SCHEDULE, **VARIANTS[variant])
    with tempfile.TemporaryDirectory() as d:
        tr = Trainer(cfg, Path(d) / "run", progress=False, tensorboard=False)
        try:
            return [tr.train_epoch() for _ in range(epochs)]
        finally:
            tr.close()


EPOCHS, SEEDS, MARGIN = 10, range(8), 0.02


@pytest.mark.slow
def test_ranking_beats_her_on_pointpush() -> None:
    """The mean over 8 seeds of the paired difference in mean test success exceeds 0.02.

    Runs on another host diverge like fresh seeds, so the rule is sized from the measured spread
    of many seeds (``benchmarks/results/pointpush/spread.json``), for a false-failure rate below
    1 in 1,000 (checked by the next test)."""
    auc = {}
    for v in ("ddpg-her", "ddpg-her-rank0"):
        curves = np.array([[r["test/success_rate"] for r in run(v, s, EPOCHS)] for s in SEEDS])
        auc[v] = curves.mean(1)  # mean test success over the first EPOCHS epochs, per seed
    diff = auc["ddpg-her-rank0"] - auc["ddpg-her"]
    assert diff.mean() > MARGIN, auc


def test_the_rule_is_the_one_the_spread_was_measured_for() -> None:
    """The committed spread measurement covers this rule and puts its false failures below 1e-3."""
    d = json.loads((Path(__file__).resolve().parent.parent / "benchmarks" / "results" / "pointpush"
                    / "spread.json").read_text())
    assert d["test_rule"] == f"mean over {len(SEEDS)} seeds of the paired difference > {MARGIN}"
    assert d["epochs"] == EPOCHS and len(d["seeds"]) >= 2 * len(SEEDS)
    assert d["false_failure_normal_approx"] < 1e-3 and d["false_failure_over_all_subsets"] < 1e-3


def test_the_schedule_is_the_benchmarks() -> None:
    """The benchmark that measured the spread ran this schedule and these variants."""
    import ast

    src = (Path(__file__).resolve().parent.parent / "benchmarks" / "pointpush_ranking.py").read_text()
    tree = ast.parse(src)
    assigned = [(t, node.value) for node in tree.body if isinstance(node, ast.Assign) for t in node.targets]
    assigned += [(node.target, node.value) for node in tree.body if isinstance(node, ast.AnnAssign) and node.value]
    values = {t.id: ast.literal_eval(v) for t, v in assigned
              if isinstance(t, ast.Name) and t.id in ("SCHEDULE", "VARIANTS", "ENV")}
    assert values["SCHEDULE"] == SCHEDULE and values["ENV"] == ENV
    assert all(values["VARIANTS"][v] == VARIANTS[v] for v in VARIANTS)
