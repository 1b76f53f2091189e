"""Learning curves: test success against episodes, median and interquartile band over seeds."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from herrank.config import TrainConfig
from herrank.errors import UsageError
from herrank.logger import read_progress


def load_curves(run_dirs: Sequence[str | Path], metric: str = "test/success_rate"
                ) -> dict[str, list[tuple[np.ndarray, np.ndarray]]]:
    """Group runs by their config's variant label: ``{label: [(episodes, metric), ...]}``."""
    groups: dict[str, list[tuple[np.ndarray, np.ndarray]]] = defaultdict(list)
    for d in map(Path, run_dirs):
        rows = read_progress(d / "progress.csv")
        if not rows:
            raise UsageError(f"{d} has no progress.csv rows to plot")
        if metric not in rows[0]:
            raise UsageError(f"{d}/progress.csv has no column {metric!r}")
        cfg_path = d / "config.json"
        label = TrainConfig.from_json(cfg_path).variant if cfg_path.exists() else d.name
        groups[label].append((np.array([r["episodes"] for r in rows]),
                              np.array([r[metric] for r in rows])))
    return dict(groups)


def aggregate(curves: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Median, 25th and 75th percentile over seeds, on the epochs all seeds have reached."""
    n = min(len(x) for x, _ in curves)
    x = curves[0][0][:n]
    y = np.stack([c[1][:n] for c in curves])
    return x, np.median(y, 0), np.percentile(y, 25, axis=0), np.percentile(y, 75, axis=0)


def plot_runs(run_dirs: Sequence[str | Path], out: str | Path, metric: str = "test/success_rate",
              title: str | None = None, smooth: int = 1) -> Path:
    """Write a PNG of ``metric`` against episodes; one line (median) and band (IQR) per variant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = load_curves(run_dirs, metric)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for label, curves in sorted(groups.items()):
        x, med, lo, hi = aggregate(curves)
        if smooth > 1:
            k = np.ones(smooth) / smooth
            med, lo, hi = (np.convolve(np.pad(a, (smooth - 1, 0), mode="edge"), k, "valid")
                           for a in (med, lo, hi))
        line, = ax.plot(x, med, label=f"{label} (n={len(curves)})")
        if len(curves) > 1:
            ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.25)
    ax.set_xlabel("training episodes")
    ax.set_ylabel(metric)
    ax.set_ylim(-0.02, 1.02) if "success" in metric else None
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or "median and interquartile range over seeds")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
