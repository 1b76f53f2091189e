"""Exact learning-curve statistics with uncertainty, shared by every results generator.

Definitions used throughout herrank's tables and plots:

- **Successes are counted, not averaged.** Each epoch logs the success rate of ``n_test``
  deterministic test episodes; :func:`load_run` turns it back into the integer count of
  successes (and refuses a rate that is not a whole count).
- **Smoothed success** at an epoch is the trailing mean over ``window`` epochs (5 by default;
  fewer at the start of a run) of the test success, computed exactly as a fraction
  ``successes / test episodes`` in the window.
- **Episodes to level X** of one seed: the training episodes at the end of the first epoch whose
  smoothed success reaches X. A seed that never reaches X within the horizon (its last epoch,
  or a stated horizon) is *censored*: it counts as the horizon and is flagged.
- Across seeds: the **median curve** (median over seeds of the smoothed success, epoch by
  epoch) and its first crossing; and the **per-seed** values with median, IQR, and the
  interquartile mean (IQM) with a stratified-bootstrap 95 % confidence interval (Agarwal et al.
  2021, `rliable`).
- A **ratio** of two variants is IQM(reference episodes) / IQM(variant episodes), so above 1
  means fewer episodes than the reference; its 95 % interval comes from bootstrapping the seeds
  of both variants independently.
"""

from __future__ import annotations

import contextlib
import json
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from herrank.logger import read_progress

#: Epochs in the trailing mean of test success.
WINDOW = 5
#: Bootstrap repetitions for the confidence intervals.
REPS = 5_000
#: Confidence level of every interval.
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Run:
    """One seed's test record: integer successes per epoch, and where each epoch ended."""

    name: str
    epochs: np.ndarray  #: epoch numbers, 1-based
    episodes: np.ndarray  #: training episodes at each epoch's end
    successes: np.ndarray  #: successful test episodes at each epoch (integers)
    n_test: int  #: test episodes per epoch
    env_steps: np.ndarray  #: training env steps at each epoch's end
    wall_s: np.ndarray  #: wall-clock seconds at each epoch's end (nan where not logged)
    #: the ``--target-success`` level the run stopped at (its ``target.json``), None if it ran on
    stopped_at: float | None = None

    def __len__(self) -> int:
        return len(self.epochs)

    def epoch_seconds(self) -> np.ndarray:
        """Wall-clock seconds of each epoch (the differences of ``wall_s``)."""
        return np.diff(np.concatenate([[0.0], self.wall_s]))

    def truncated(self, n: int) -> Run:
        """The first ``n`` epochs (a run cut before its stop no longer stopped at its target)."""
        return Run(self.name, self.epochs[:n], self.episodes[:n], self.successes[:n], self.n_test,
                   self.env_steps[:n], self.wall_s[:n], self.stopped_at if n >= len(self) else None)

    def measures(self, level: float) -> bool:
        """Whether the run says when it reached ``level``: it ran on, or it stopped at a target
        of at least ``level`` (above its target, what it would have done is unknown)."""
        return self.stopped_at is None or _level(self.stopped_at) >= _level(level)


def counts_from_rates(rates: np.ndarray, n_test: int) -> np.ndarray:
    """Integer successes from logged success rates of ``n_test`` episodes; raises on a rate that
    is not ``k / n_test`` for a whole ``k``."""
    k = np.rint(np.asarray(rates, dtype=np.float64) * n_test)
    bad = np.abs(k - np.asarray(rates) * n_test) > 1e-6
    if bad.any():
        raise ValueError(f"success rates {np.asarray(rates)[bad][:3]} are not counts of {n_test} episodes")
    return k.astype(np.int64)


def load_run(run_dir: Path) -> Run:
    """A run directory's ``progress.csv`` (and ``config.json`` for the test episodes per epoch)."""
    rows = read_progress(run_dir / "progress.csv")
    cfg_file = run_dir / "config.json"
    n_test = 10
    if cfg_file.exists():
        n_test = int(json.loads(cfg_file.read_text()).get("n_test_rollouts", 10))
    if rows and "test/episodes" in rows[0]:
        n_test = int(rows[0]["test/episodes"])
    if rows and "test/successes" in rows[0]:
        succ = np.array([int(r["test/successes"]) for r in rows], np.int64)
    else:
        succ = counts_from_rates(np.array([r["test/success_rate"] for r in rows]), n_test)
    col = lambda key, default=np.nan: np.array([r.get(key, default) for r in rows], np.float64)  # noqa: E731
    wall = col("time/wall_s")
    epochs = col("epoch").astype(np.int64)
    stopped_at = None
    hit = run_dir / "target.json"
    if hit.exists() and len(epochs):
        t = json.loads(hit.read_text())
        if int(t["epoch"]) == int(epochs[-1]):  # a run resumed past an old stop has not stopped there
            stopped_at = float(t["target_success"])
    return Run(run_dir.name, epochs, col("episodes").astype(np.int64), succ,
               n_test, col("env_steps", 0).astype(np.int64), wall, stopped_at)


def smoothed(run: Run, window: int = WINDOW) -> list[Fraction]:
    """Exact trailing mean of test success over ``window`` epochs (fewer at the start)."""
    c = np.concatenate([[0], np.cumsum(run.successes)])
    out = []
    for i in range(len(run)):
        lo = max(0, i + 1 - window)
        out.append(Fraction(int(c[i + 1] - c[lo]), run.n_test * (i + 1 - lo)))
    return out


def reached(successes: Sequence[int], n_test: int, level: float, window: int = WINDOW) -> bool:
    """Whether the exact trailing mean of the last ``window`` epochs' successes (fewer at the
    start, as :func:`smoothed`) has reached ``level``: the stop rule of ``--target-success``."""
    if not successes:
        return False
    last = list(successes)[-window:]
    return Fraction(int(sum(last)), n_test * len(last)) >= _level(level)


def _level(level: float) -> Fraction:
    return Fraction(str(level))


@dataclass(frozen=True)
class Reach:
    """Episodes (and epoch) at which a smoothed curve first reaches a level."""

    episodes: int  #: episodes at the crossing, or the horizon if censored
    epoch: int | None  #: the crossing epoch, None if censored
    censored: bool  #: never reached within the horizon

    def text(self) -> str:
        """``12,300`` or ``>15,000 (censored)``."""
        return f">{self.episodes:,} (not reached)" if self.censored else f"{self.episodes:,}"


def first_reach(run: Run, level: float, window: int = WINDOW, horizon: int | None = None) -> Reach:
    """Episodes to ``level`` for one seed; censored at ``horizon`` episodes (default: its last
    epoch) if the smoothed success never reaches it by then."""
    target = _level(level)
    limit = int(run.episodes[-1]) if horizon is None else horizon
    for s, e, ep in zip(smoothed(run, window), run.episodes, run.epochs, strict=True):
        if e > limit:
            break
        if s >= target:
            return Reach(int(e), int(ep), False)
    return Reach(limit, None, True)


def common_epochs(runs: list[Run]) -> int:
    """The epochs every run covers: the shortest run that did not stop at a target (a run that
    did holds its last smoothed success after its stop), or the longest if all did."""
    going = [len(r) for r in runs if r.stopped_at is None]
    return min(going) if going else max(len(r) for r in runs)


def common_horizon(runs: list[Run]) -> int:
    """The episodes every run covers: the last episode count of the shortest run that did not
    stop at a target, or of the longest if all did (the default horizon of a comparison)."""
    going = [int(r.episodes[-1]) for r in runs if r.stopped_at is None]
    return min(going) if going else max(int(r.episodes[-1]) for r in runs)


def held_curve(run: Run, n: int, window: int = WINDOW) -> list[Fraction]:
    """The smoothed success over ``n`` epochs; a run stopped at its target holds its last value."""
    s = smoothed(run.truncated(n), window)
    return s + [s[-1]] * (n - len(s)) if run.stopped_at is not None else s


def median_curve(runs: list[Run], window: int = WINDOW) -> tuple[np.ndarray, list[Fraction]]:
    """(episodes, median over seeds of the smoothed success) over the epochs all runs have
    (:func:`common_epochs`)."""
    n = common_epochs(runs)
    curves = [held_curve(r, n, window) for r in runs]
    full = next(r for r in runs if len(r) >= n)
    med = []
    for i in range(n):
        col = sorted(c[i] for c in curves)
        m = len(col)
        med.append(col[m // 2] if m % 2 else (col[m // 2 - 1] + col[m // 2]) / 2)
    return full.episodes[:n], med


def median_reach(runs: list[Run], level: float, window: int = WINDOW) -> Reach:
    """The median curve's first crossing of ``level`` (censored at the common last epoch)."""
    episodes, med = median_curve(runs, window)
    target = _level(level)
    for i, m in enumerate(med):
        if m >= target:
            return Reach(int(episodes[i]), i + 1, False)
    return Reach(int(episodes[-1]), None, True)


def success_at(run: Run, episodes: int, window: int = WINDOW) -> Fraction | None:
    """Smoothed success at the last epoch ending at or before ``episodes`` (None if the run has
    no such epoch or stops before that budget)."""
    if run.episodes[-1] < episodes:
        return None
    idx = np.nonzero(run.episodes <= episodes)[0]
    return smoothed(run, window)[int(idx[-1])] if len(idx) else None


def iqm(values: np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50 % (rliable's trimmed mean)."""
    from rliable import metrics

    return float(metrics.aggregate_iqm(np.asarray(values, np.float64).reshape(-1, 1)))


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its 95 % bootstrap interval."""

    value: float
    low: float
    high: float

    def text(self, fmt: str = "{:,.0f}") -> str:
        """``value [low, high]``."""
        return f"{fmt.format(self.value)} [{fmt.format(self.low)}, {fmt.format(self.high)}]"

    def excludes(self, x: float) -> bool:
        """Whether ``x`` lies outside the interval."""
        return not self.low <= x <= self.high


@contextlib.contextmanager
def _global_seed(seed: int) -> Iterator[None]:
    """rliable's bootstraps draw from numpy's global generator (not only from ``random_state``):
    seed it for the block and give the caller's state back."""
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():  # arch (under rliable) warns that RandomState is deprecated
            warnings.filterwarnings("ignore", category=FutureWarning, module="arch")
            yield
    finally:
        np.random.set_state(saved)


def iqm_ci(values: np.ndarray, reps: int = REPS, seed: int = 0) -> Estimate:
    """IQM of per-seed values with rliable's stratified-bootstrap 95 % interval."""
    return _bootstrap(values, iqm, reps, seed)


def mean_ci(values: np.ndarray, reps: int = REPS, seed: int = 0) -> Estimate:
    """The mean of ``values`` with the same bootstrap 95 % interval as :func:`iqm_ci`: the
    estimate to use when every value counts in full (a share of wall-clock, not a typical seed)."""
    return _bootstrap(values, lambda s: float(np.mean(s)), reps, seed)


def _bootstrap(values: np.ndarray, aggregate: Callable[[np.ndarray], float], reps: int, seed: int) -> Estimate:
    from rliable import library

    x = np.asarray(values, np.float64).reshape(-1, 1)
    with _global_seed(seed):
        point, ci = library.get_interval_estimates(
            {"x": x}, lambda s: np.array([aggregate(s)]), reps=reps, confidence_interval_size=CONFIDENCE,
            random_state=np.random.RandomState(seed))
    return Estimate(float(point["x"][0]), float(ci["x"][0, 0]), float(ci["x"][1, 0]))


def ratio_ci(reference: np.ndarray, variant: np.ndarray, reps: int = REPS, seed: int = 0) -> Estimate:
    """IQM(reference) / IQM(variant) with a 95 % interval from bootstrapping both sets of seeds
    independently (rliable's ``StratifiedIndependentBootstrap``). Above 1: the variant needs
    fewer episodes than the reference."""
    from rliable import library

    a = np.asarray(reference, np.float64).reshape(-1, 1)
    b = np.asarray(variant, np.float64).reshape(-1, 1)

    def ratio(x: np.ndarray, y: np.ndarray) -> float:
        return iqm(x) / iqm(y)

    with _global_seed(seed):
        boot = library.StratifiedIndependentBootstrap(a, b, random_state=np.random.RandomState(seed))
        lo, hi = boot.conf_int(ratio, reps=reps, size=CONFIDENCE, method="percentile")
    return Estimate(ratio(a, b), float(np.squeeze(lo)), float(np.squeeze(hi)))


def quartiles(values: np.ndarray) -> tuple[float, float, float]:
    """(median, 25th, 75th percentile)."""
    v = np.asarray(values, np.float64)
    return float(np.median(v)), float(np.percentile(v, 25)), float(np.percentile(v, 75))


def episodes_to_level(runs: list[Run], level: float, window: int = WINDOW,
                      horizon: int | None = None) -> list[Reach]:
    """Per-seed :func:`first_reach`, all censored at one horizon (default: the last epoch of the
    shortest run that did not stop at a target, so that every seed had the same chance)."""
    h = common_horizon(runs) if horizon is None else horizon
    return [first_reach(r, level, window, h) for r in runs]
