"""Atomic checkpoints, safe loading, and the deterministic :class:`Policy` of a finished run."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from herrank.agent.networks import Actor, RowActor
from herrank.agent.normalizer import Normalizer, actor_inputs
from herrank.core.io import atomic_savez, atomic_torch_save
from herrank.errors import UsageError

__all__ = ["BEST", "LAST_POLICY", "STATE", "atomic_savez", "atomic_torch_save", "safe_load"]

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
