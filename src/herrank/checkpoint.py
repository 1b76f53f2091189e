"""A run directory's files (:class:`RunStore`), safe loading, and the deterministic :class:`Policy`
of a finished run."""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch

from herrank.agent.networks import Actor, RowActor
from herrank.agent.normalizer import Normalizer, actor_inputs
from herrank.core.io import atomic_savez, atomic_torch_save
from herrank.errors import UsageError

__all__ = ["BEST", "LAST_POLICY", "STATE", "RunStore", "atomic_savez", "atomic_torch_save", "safe_load"]

STATE = "state.pt"
BEST = "best.pt"
LAST_POLICY = "policy.pt"


def safe_load(path: Path) -> dict[str, Any]:
    """Load a checkpoint written by herrank; any failure becomes a one-line :class:`UsageError`."""
    if not path.is_file():
        raise UsageError(f"no checkpoint at {path}")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is the same user error
        first = (str(exc).strip().splitlines() or [""])[0][:200]
        raise UsageError(f"corrupt or unreadable checkpoint {path}: {type(exc).__name__}: {first}") from None
    if not isinstance(obj, dict) or "format" not in obj:
        raise UsageError(f"{path} is not a herrank checkpoint")
    return obj


class Policy:
    """A trained deterministic policy: ``act(obs_dict) -> action``."""

    def __init__(self, state: dict[str, Any]) -> None:
        dims = state["dims"]
        self.clip_obs = float(state["clip_obs"])
        self.actor = Actor(dims["obs_dim"] + dims["goal_dim"], dims["act_dim"], state["hidden"],
                           state["layers"], dims["max_u"])
        self.o_norm = Normalizer(dims["obs_dim"])
        self.g_norm = Normalizer(dims["goal_dim"])
        try:
            self.actor.load_state_dict(state["policy"]["actor"])
            self.o_norm.load_state_dict(state["policy"]["o_norm"])
            self.g_norm.load_state_dict(state["policy"]["g_norm"])
        except (KeyError, RuntimeError) as exc:
            raise UsageError(f"checkpoint does not match its policy description: {exc}") from None
        self.actor.eval()
        self._rows = RowActor(self.actor)  # the trainer's act(): the same numbers
        self.epoch = int(state.get("epoch", -1))
        self.env_id = str(state.get("env_id", ""))

    def act(self, obs: dict[str, np.ndarray], explore: bool = False,
            rng: np.random.Generator | None = None) -> np.ndarray:
        """Action for one observation dict (or a batch with a leading axis). Deterministic."""
        o = np.asarray(obs["observation"], dtype=np.float64)
        g = np.asarray(obs["desired_goal"], dtype=np.float64)
        return self.act_og(o, g)

    def act_og(self, o: np.ndarray, g: np.ndarray, explore: bool = False,
               rng: np.random.Generator | None = None) -> np.ndarray:
        """Action from observation and goal arrays (the rollout worker's interface)."""
        single = o.ndim == 1
        o2, g2 = np.atleast_2d(o), np.atleast_2d(g)
        x = actor_inputs(o2, g2, self.o_norm, self.g_norm, self.clip_obs)
        u = self._rows(x).astype(np.float64)
        return u[0] if single else u


class _PolicyActor:
    """Adapter so a :class:`Policy` can drive a :class:`herrank.rollout.RolloutWorker`."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy

    def act(self, o: np.ndarray, g: np.ndarray, explore: bool,
            rng: np.random.Generator | None = None) -> np.ndarray:
        return self.policy.act_og(o, g)


def load_policy(run_dir: str | Path, which: str = "best") -> Policy:
    """The policy of a run: ``which='best'`` (highest test success) or ``'last'``."""
    names = {"best": BEST, "last": LAST_POLICY}
    if which not in names:
        raise UsageError(f"which must be 'best' or 'last', got {which!r}")
    path = Path(run_dir) / "checkpoints" / names[which]
    return Policy(safe_load(path))


class RunStore:
    """The files of one run directory, and the rules that keep them consistent.

    ``config.json``, ``progress.csv`` (written by the logger), ``checkpoints/state.pt`` (the
    learner, RNGs and counters, written last in an epoch), ``checkpoints/best.pt`` and
    ``policy.pt`` (policies), ``checkpoints/buffer/epoch_N.npz`` (each epoch's new episodes) and,
    with ``--log-episodes``, ``episodes/epoch_N.npz``. Every file is written atomically. A run
    killed mid-epoch resumes from ``state.pt``: files of later epochs are dropped on resume.
    """

    #: What marks a directory as holding a run (``tb/`` goes with them on ``--force``).
    MARKERS = ("config.json", "progress.csv", "checkpoints", "episodes")

    #: The lock file a training process holds in its run directory.
    LOCK = ".lock"

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self._lock_fd: int | None = None
        self.checkpoints = self.root / "checkpoints"
        self.chunks = self.checkpoints / "buffer"
        self.episode_logs = self.root / "episodes"

    @property
    def config_path(self) -> Path:
        """``config.json``."""
        return self.root / "config.json"

    def prepare(self, resume: bool, force: bool) -> None:
        """Refuse to overwrite another run unless ``force``; ``resume`` needs an existing run."""
        holds_run = self.root.exists() and any((self.root / m).exists() for m in self.MARKERS)
        if resume:
            if not self.config_path.is_file():
                raise UsageError(f"cannot resume: {self.root} holds no herrank run (no config.json)")
            return
        if holds_run and not force:
            raise UsageError(f"{self.root} already holds a run; pass --resume to continue it or "
                             "--force to replace it")
        if holds_run:
            for m in (*self.MARKERS, "tb"):
                path = self.root / m
                if path.is_dir():
                    shutil.rmtree(path)
                elif path.exists():
                    path.unlink()
        self.root.mkdir(parents=True, exist_ok=True)

    def lock(self) -> None:
        """Hold ``RUN_DIR/.lock`` for this process, so that a second process training the same
        directory (the same command started twice, two sweeps over one ``RUNS``) stops with a
        one-line error before it touches a file. A POSIX record lock: the kernel drops it when
        the process ends, however it ends, and forked helpers do not inherit it."""
        import fcntl

        if self._lock_fd is not None:
            return
        self.root.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.root / self.LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise UsageError(f"{self.root} is being trained by another process; wait for it, or stop "
                             "it and resume") from None
        self._lock_fd = fd  # (the file stays empty: taking the lock changes no file)

    def unlock(self) -> None:
        """Release :meth:`lock` (closing the file drops the lock)."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def load_state(self) -> dict[str, Any] | None:
        """``state.pt``, or None before the first epoch ended."""
        path = self.checkpoints / STATE
        return safe_load(path) if path.exists() else None

    def save_state(self, state: dict[str, Any]) -> None:
        """``state.pt``: the epoch is complete once this is written."""
        atomic_torch_save(state, self.checkpoints / STATE)

    def save_policy(self, payload: dict[str, Any], best: bool) -> None:
        """``policy.pt`` (the last policy) and, if ``best``, ``best.pt``."""
        atomic_torch_save(payload, self.checkpoints / LAST_POLICY)
        if best:
            atomic_torch_save(payload, self.checkpoints / BEST)

    def chunk_path(self, epoch: int) -> Path:
        """The buffer chunk of ``epoch``."""
        return self.chunks / f"epoch_{epoch:05d}.npz"

    def save_episode_log(self, epoch: int, arrays: dict[str, np.ndarray]) -> None:
        """``episodes/epoch_N.npz`` (what ``herrank dataset`` replays)."""
        atomic_savez(self.episode_logs / f"epoch_{epoch:05d}.npz", arrays)

    def start(self, epoch: int) -> None:
        """Ready the folders, and drop buffer chunks and episode logs of epochs after ``epoch``
        (and half-written files): they come from an epoch that was killed."""
        self.chunks.mkdir(parents=True, exist_ok=True)
        for path in [*self.chunks.glob("epoch_*.npz*"), *self.episode_logs.glob("epoch_*.npz*")]:
            try:
                e = int(path.name.split("_")[1].split(".")[0])
            except ValueError:
                continue
            if e > epoch or path.name.endswith(".tmp"):
                path.unlink()
