"""Learning curves: test success against episodes, median and interquartile band over seeds."""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from collections import defaultdict
from collections.abc import Sequence
from multiprocessing.connection import Connection
from pathlib import Path
from types import TracebackType
from typing import Any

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
    # A Figure of its own on the Agg canvas: no pyplot, its backend machinery and its global
    # figure registry (nothing to close, and safe beside other plots in the same process).
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    groups = load_curves(run_dirs, metric)
    fig = Figure(figsize=(6.4, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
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
    return out

#: Seconds between the plot process's checks that its parent is alive.
POLL_S = 1.0


def _import_matplotlib() -> None:
    """Import what :func:`plot_runs` draws with."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: F401
    from matplotlib.figure import Figure  # noqa: F401


def _plot_server(conn: Connection, parent_end: Connection, parent: int) -> None:
    """The :class:`PlotProcess` child: import matplotlib, then draw the one plot asked for."""
    parent_end.close()  # the fork's copy: the parent closing its end must reach ``conn``
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C and stops are the parent's to handle
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        _import_matplotlib()
        # Processes the parent forks later hold its end too, so a parent killed outright is
        # seen by its pid, not only by the pipe's end.
        while not conn.poll(POLL_S):
            if os.getppid() != parent:
                return
        args, kwargs = conn.recv()
    except (EOFError, OSError, ImportError):  # the parent is gone, or plot_runs will say why
        return
    try:
        conn.send(("ok", plot_runs(*args, **kwargs)))
    except Exception as exc:  # noqa: BLE001 - the parent raises it
        conn.send(("error", exc))


class PlotProcess:
    """:func:`plot_runs` drawn by a process forked when this is made, which imports matplotlib
    at once (the slowest import after torch's): on another core while the caller sets up, not
    after its work.

    ``herrank train`` makes one before it imports torch, so the fork is small, and at the end
    only the drawing is left. One plot per process; a context manager. If the process
    is gone, :meth:`plot_runs` draws here instead; its errors are raised here either way.
    """

    def __init__(self) -> None:
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc: Any = ctx.Process(target=_plot_server, args=(child, self._conn, os.getpid()), daemon=True,
                                      name="herrank-plot")
        self._proc.start()
        child.close()

    def plot_runs(self, *args: Any, **kwargs: Any) -> Path:
        """:func:`plot_runs` with these arguments."""
        reply: tuple[str, Any] | None = None
        try:
            self._conn.send((args, kwargs))
            reply = self._conn.recv()
        except (EOFError, OSError):
            reply = None
        finally:
            self.close()
        if reply is None:
            return plot_runs(*args, **kwargs)
        status, value = reply
        if status == "error":
            raise value
        return Path(value)

    def close(self) -> None:
        """Stop the process (it exits by itself once the pipe closes)."""
        self._conn.close()
        self._proc.join(timeout=10)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join()

    def __enter__(self) -> PlotProcess:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

