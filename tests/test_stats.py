"""herrank.stats: integer successes, exact trailing means, censoring, IQM and ratio intervals,
checked against numbers worked out by hand."""

import csv
import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from herrank import stats


def write_run(path: Path, successes: list[int], n_test: int = 10, per_epoch: int = 100) -> Path:
    """A run directory whose progress.csv logs these test successes (as rates, like the trainer)."""
    path.mkdir(parents=True)
    (path / "config.json").write_text(json.dumps({"n_test_rollouts": n_test}))
    with open(path / "progress.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["epoch", "episodes", "env_steps", "test/success_rate"])
        for i, k in enumerate(successes):
            w.writerow([i + 1, (i + 1) * per_epoch, (i + 1) * per_epoch * 50, k / n_test])
    return path


def test_exactly_the_level_counts_as_reached(tmp_path) -> None:
    """Epochs 2-6 average exactly 9/10: reached at epoch 6, where a difference of float
    cumulative sums reads 0.8999999999999998 and finds it late."""
    counts = [2, 7, 9, 10, 9, 10]
    c = np.cumsum(np.insert(np.array(counts) / 10, 0, 0.0))
    assert (c[6] - c[1]) / 5 < 0.9  # the float bug this module removes
    run = stats.load_run(write_run(tmp_path / "r", counts))
    assert stats.smoothed(run)[5] == Fraction(45, 50)
    assert stats.first_reach(run, 0.9) == stats.Reach(600, 6, False)
    # the partial windows at the start: epoch 2's mean is (2 + 7) / 20
    assert stats.smoothed(run)[1] == Fraction(9, 20)
    # the stop rule of --target-success agrees epoch by epoch
    assert [stats.reached(counts[: i + 1], 10, 0.9) for i in range(6)] == [False] * 5 + [True]


def test_never_reaching_is_censored_at_the_horizon(tmp_path) -> None:
    run = stats.load_run(write_run(tmp_path / "r", [0, 1, 2, 3, 4, 5]))
    r = stats.first_reach(run, 0.5)
    assert r.censored and r.episodes == 600 and r.epoch is None
    # epochs 1-3 average 0/10, 1/20 and 3/30 = 0.1: reached at epoch 3
    assert stats.first_reach(run, 0.1) == stats.Reach(300, 3, False)
    assert stats.first_reach(run, 0.1, horizon=300) == stats.Reach(300, 3, False)
    assert stats.first_reach(run, 0.2, horizon=300).censored


def test_rates_that_are_not_counts_are_refused(tmp_path) -> None:
    assert stats.counts_from_rates(np.array([0.3, 0.7, 1.0]), 10).tolist() == [3, 7, 10]
    with pytest.raises(ValueError, match="not counts"):
        stats.counts_from_rates(np.array([0.35]), 10)


def test_median_curve_of_three_seeds(tmp_path) -> None:
    runs = [stats.load_run(write_run(tmp_path / f"s{i}", s))
            for i, s in enumerate([[10, 10, 10], [0, 0, 10], [5, 5, 5]])]
    episodes, med = stats.median_curve(runs, window=1)
    assert episodes.tolist() == [100, 200, 300]
    assert med == [Fraction(1, 2), Fraction(1, 2), Fraction(1)]
    assert stats.median_reach(runs, 0.9, window=1) == stats.Reach(300, 3, False)


def test_iqm_and_intervals() -> None:
    # IQM of 8 values: the middle 4 after sorting (3, 4, 5, 6) -> 4.5
    x = np.array([1, 2, 3, 4, 5, 6, 7, 100], float)
    assert stats.iqm(x) == pytest.approx(4.5)
    est = stats.iqm_ci(x, reps=2000)
    assert est.low <= est.value <= est.high and est.value == pytest.approx(4.5)
    a, b = np.array([10, 10, 10, 10.0]), np.array([5, 5, 5, 5.0])
    r = stats.ratio_ci(a, b, reps=500)
    assert (r.value, r.low, r.high) == pytest.approx((2.0, 2.0, 2.0))
    assert r.excludes(1.0) and not r.excludes(2.0)


def test_mean_interval_counts_every_value() -> None:
    """``mean_ci`` is the plain mean (the outlier counts in full, as a share of wall-clock must)
    inside its own bootstrap interval; the IQM of the same values drops it."""
    x = np.array([1, 2, 3, 4, 5, 6, 7, 100], float)
    est = stats.mean_ci(x, reps=2000)
    assert est.value == pytest.approx(16.0) and est.low <= 16.0 <= est.high and est.low < est.high
    assert stats.iqm_ci(x, reps=2000).value == pytest.approx(4.5)


def test_cycle_pairs_move_the_groups_wait_to_the_cycle_that_ranked() -> None:
    """The cycle-paired cost benchmark: with ABBA cycles whose on cycles leave a 0.1 s wait for
    their groups at the next store, each pair is (on work + its wait, off work); a cycle marked
    invalid drops its pair; a pattern that is not ABBA is refused."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from ranking_cost_cycles import pair_cycles

    on = [True, False, False, True] * 3
    work = [1.3 if o else 1.0 for o in on]  # the on cycles' own time, wait aside
    waits = [0.0] + [0.1 if o else 0.0 for o in on]  # waits[i + 1]: cycle i's groups, taken at store i + 1
    stamps = [0.0]
    for i in range(len(on)):
        stamps.append(stamps[-1] + waits[i] + work[i])
    valid = [True] * len(on)
    np.testing.assert_allclose(pair_cycles(stamps, waits, on, valid), [[1.4, 1.0]] * 6)
    valid[5] = False  # the second block's first pair
    assert len(pair_cycles(stamps, waits, on, valid)) == 5
    with pytest.raises(ValueError, match="not an"):
        pair_cycles(stamps, waits, [not o for o in on], [True] * len(on))
    with pytest.raises(ValueError, match="one entry more"):
        pair_cycles(stamps[:-1], waits, on, valid)


def test_intervals_are_reproducible_and_leave_numpys_global_state_alone() -> None:
    a, b = np.array([9600, 8900, 10100, 9200, 10500.0]), np.array([8600, 8000, 9100, 8300, 9400.0])
    np.random.seed(123)
    before = np.random.random()
    np.random.seed(123)
    first = stats.ratio_ci(a, b, reps=500), stats.iqm_ci(a, reps=500)
    assert np.random.random() == before
    assert (stats.ratio_ci(a, b, reps=500), stats.iqm_ci(a, reps=500)) == first
