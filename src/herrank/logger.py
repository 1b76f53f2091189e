"""Run logging: ``progress.csv`` (one row per epoch) and TensorBoard, in namespaces."""

from __future__ import annotations

import csv
import math
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def timed(timers: dict[str, float], key: str) -> Iterator[None]:
    """Add the seconds spent in the block to ``timers[key]``."""
    tic = time.perf_counter()
    try:
        yield
    finally:
        timers[key] = timers.get(key, 0.0) + time.perf_counter() - tic


def read_progress(path: Path) -> list[dict[str, float]]:
    """Rows of a ``progress.csv`` as floats; a torn last line (from a crash) is skipped."""
    rows: list[dict[str, float]] = []
    if not path.exists():
        return rows
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        for raw in reader:
            try:
                rows.append({k: float(v) for k, v in raw.items() if k is not None and v not in ("", None)})
            except (TypeError, ValueError):
                continue
            if len(rows[-1]) != len(reader.fieldnames or []):
                rows.pop()
    return rows


class RunLogger:
    """Appends epoch rows to ``progress.csv`` and writes the same scalars to TensorBoard."""

    def __init__(self, run_dir: Path, resume_epoch: int | None = None, tensorboard: bool = True) -> None:
        self.path = run_dir / "progress.csv"
        self.fields: list[str] | None = None
        if resume_epoch is not None:
            rows = [r for r in read_progress(self.path) if r.get("epoch", math.inf) <= resume_epoch]
            self._rewrite(rows)
        elif self.path.exists():
            self.path.unlink()
        self.tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            purge = None if resume_epoch is None else resume_epoch + 1
            self.tb = SummaryWriter(str(run_dir / "tb"), purge_step=purge)

    def _rewrite(self, rows: list[dict[str, float]]) -> None:
        if not rows:
            if self.path.exists():
                self.path.unlink()
            return
        self.fields = list(rows[0])
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=self.fields)
            writer.writeheader()
            for r in rows:
                writer.writerow({k: _fmt(r.get(k, "")) for k in self.fields})
        tmp.replace(self.path)

    def log(self, row: dict[str, float]) -> None:
        """Append one epoch's row (the first row fixes the columns) and flush it to disk."""
        new = self.fields is None or not self.path.exists()
        if self.fields is None:
            self.fields = list(row)
        with open(self.path, "a", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=self.fields, extrasaction="ignore")
            if new:
                writer.writeheader()
            writer.writerow({k: _fmt(row.get(k, "")) for k in self.fields})
            fh.flush()
            os.fsync(fh.fileno())
        if self.tb is not None:
            step = int(row["epoch"])
            for k, v in row.items():
                if "/" in k:
                    self.tb.add_scalar(k, v, step)
            self.tb.flush()

    def close(self) -> None:
        """Close TensorBoard."""
        if self.tb is not None:
            self.tb.close()


def _fmt(v: object) -> object:
    return f"{v:.6g}" if isinstance(v, float) else v
