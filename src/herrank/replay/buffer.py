"""Episode-major FIFO replay buffer with per-episode metadata (rank group, priority)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from herrank.core.episode import Episodes

FIELDS = ("observation", "achieved_goal", "desired_goal", "action")
#: The final-step info fields replay keeps per episode. Everything else an episode carries
#: (sim states, handle-detector frames, timings) is for the rankers and detectors that see the
#: episode before it is stored, and is not kept, nor written to buffer checkpoints.
INFO_FIELDS = ("is_success",)


class EpisodeBuffer:
    """Stores whole episodes in preallocated arrays ``(capacity, T(+1), dim)``.

    When full, the oldest episode is overwritten (FIFO). Beside the arrays it keeps per-episode
    metadata: ``rank`` (int8, -1 while unranked), ``priority`` (float32) and the numeric
    final-step info fields named in ``info_fields`` (default :data:`INFO_FIELDS`); other keys of
    ``Episodes.final_info`` are dropped.
    """

    def __init__(
        self, capacity_transitions: int, horizon: int, obs_dim: int, goal_dim: int, act_dim: int,
        info_fields: tuple[str, ...] = INFO_FIELDS,
    ) -> None:
        if capacity_transitions < horizon:
            raise ValueError(f"buffer of {capacity_transitions} transitions holds no episode of {horizon}")
        self.capacity = capacity_transitions // horizon
        self.horizon = horizon
        n, T = self.capacity, horizon
        # np.empty: pages are only touched (and counted in RSS) as episodes arrive.
        self.data = {
            "observation": np.empty((n, T + 1, obs_dim), np.float32),
            "achieved_goal": np.empty((n, T + 1, goal_dim), np.float32),
            "desired_goal": np.empty((n, T, goal_dim), np.float32),
            "action": np.empty((n, T, act_dim), np.float32),
        }
        self.rank = np.full(n, -1, np.int8)
        self.priority = np.ones(n, np.float32)
        self.info_fields = info_fields
        self.final_info: dict[str, np.ndarray] = {}
        self.size = 0
        self.total_stored = 0

    @property
    def n_transitions(self) -> int:
        """Transitions currently held."""
        return self.size * self.horizon

    def nbytes(self) -> int:
        """Bytes allocated for the arrays and metadata."""
        arrays: list[np.ndarray] = [*self.data.values(), self.rank, self.priority,
                                    *self.final_info.values()]
        return int(sum(a.nbytes for a in arrays))

    def store(
        self, episodes: Episodes, rank: np.ndarray | None = None, priority: np.ndarray | None = None
    ) -> np.ndarray:
        """Append ``episodes`` (overwriting the oldest when full); return their row indices."""
        if episodes.horizon != self.horizon:
            raise ValueError(f"episode length {episodes.horizon} != buffer horizon {self.horizon}")
        idx = (self.total_stored + np.arange(episodes.n)) % self.capacity
        for name in FIELDS:
            self.data[name][idx] = getattr(episodes, name)
        for key, value in episodes.final_info.items():
            if key not in self.info_fields:
                continue
            value = np.asarray(value)
            if key not in self.final_info:
                if value.dtype.kind not in "biuf":
                    continue
                self.final_info[key] = np.zeros((self.capacity, *value.shape[1:]), value.dtype)
            self.final_info[key][idx] = value
        self.rank[idx] = -1 if rank is None else rank
        self.priority[idx] = 1.0 if priority is None else priority
        self.total_stored += episodes.n
        self.size = min(self.size + episodes.n, self.capacity)
        return idx

    def get(self, idx: np.ndarray) -> Episodes:
        """The stored episodes at rows ``idx``."""
        d = self.data
        return Episodes(d["observation"][idx], d["achieved_goal"][idx], d["desired_goal"][idx],
                        d["action"][idx], {k: v[idx] for k, v in self.final_info.items()})

    def stored_range(self, start: int, stop: int) -> np.ndarray:
        """Row indices of the episodes stored as the ``start``-th to ``stop``-th (global count)."""
        if stop - start > self.capacity or start < self.total_stored - self.capacity:
            raise ValueError("those episodes have been overwritten")
        return np.arange(start, stop) % self.capacity

    # ------------------------------------------------------------ persistence
    def save_chunk(self, path: Path, start: int, stop: int) -> None:
        """Write the episodes stored between global counts ``start`` and ``stop`` to ``path``.

        The file is written beside ``path``, synced and renamed, so a crash never leaves half a
        chunk (:func:`herrank.checkpoint.atomic_savez`).
        """
        from herrank.core.io import atomic_savez

        idx = self.stored_range(start, stop)
        arrays = {name: self.data[name][idx] for name in FIELDS}
        arrays.update({f"info.{k}": v[idx] for k, v in self.final_info.items()})
        arrays.update(rank=self.rank[idx], priority=self.priority[idx],
                      range=np.array([start, stop], np.int64))
        atomic_savez(path, arrays)

    def load_chunk(self, path: Path) -> None:
        """Append the episodes of a chunk written by :meth:`save_chunk`."""
        with np.load(path) as z:
            info = {k[5:]: z[k] for k in z.files if k.startswith("info.")}
            ep = Episodes(z["observation"], z["achieved_goal"], z["desired_goal"], z["action"], info)
            self.store(ep, rank=z["rank"], priority=z["priority"])
