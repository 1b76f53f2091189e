"""Build goal envs by id, with clear errors for ids that do not exist or are not goal envs."""

from __future__ import annotations

import difflib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from herrank.core.envinfo import EnvInfo
from herrank.envs.fast import speed_up_fetch
from herrank.errors import UsageError

#: A picklable ``env -> env`` wrapper applied to each env of a vector env.
Wrapper = Callable[[gym.Env], gym.Env]

GOAL_KEYS = ("observation", "achieved_goal", "desired_goal")

RewardFn = Callable[[np.ndarray, np.ndarray, object], np.ndarray]


def _ensure_registered(env_id: str) -> None:
    if env_id.startswith("Fetch") or env_id.startswith("HandManipulate"):
        import gymnasium_robotics

        gym.register_envs(gymnasium_robotics)


def check_env_id(env_id: str) -> None:
    """Raise :class:`UsageError` if ``env_id`` is not registered, suggesting close names."""
    _ensure_registered(env_id)
    if env_id in gym.registry:
        return
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    close = difflib.get_close_matches(env_id, list(gym.registry), n=3, cutoff=0.6)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    raise UsageError(f"unknown env id {env_id!r}{hint}")


def make_goal_env(env_id: str, **kwargs: Any) -> gym.Env:
    """``gym.make(env_id)``, checked to be a goal env with a finite horizon."""
    check_env_id(env_id)
    env = gym.make(env_id, **kwargs)
    space = env.observation_space
    if not isinstance(space, gym.spaces.Dict) or any(k not in space.spaces for k in GOAL_KEYS):
        env.close()
        raise UsageError(
            f"{env_id} is not a goal env: its observation must be a Dict with keys "
            f"{', '.join(GOAL_KEYS)} (got {type(space).__name__})"
        )
    if not callable(getattr(env.unwrapped, "compute_reward", None)):
        env.close()
        raise UsageError(f"{env_id} is not a goal env: it has no compute_reward()")
    if env.spec is None or env.spec.max_episode_steps is None:
        env.close()
        raise UsageError(f"{env_id} has no max_episode_steps; HER needs fixed-length episodes")
    if not isinstance(env.action_space, gym.spaces.Box):
        env.close()
        raise UsageError(f"{env_id} needs a continuous (Box) action space for DDPG")
    return env


def env_info(env: gym.Env) -> EnvInfo:
    """Dimensions, action bound and horizon of a goal env from :func:`make_goal_env`."""
    space = env.observation_space
    act = env.action_space
    assert isinstance(space, gym.spaces.Dict) and isinstance(act, gym.spaces.Box)
    assert env.spec is not None and env.spec.max_episode_steps is not None
    return EnvInfo(
        obs_dim=int(np.prod(space["observation"].shape or ())),
        goal_dim=int(np.prod(space["desired_goal"].shape or ())),
        act_dim=int(np.prod(act.shape)),
        max_u=float(np.asarray(act.high, dtype=np.float64).max()),
        horizon=int(env.spec.max_episode_steps),
    )


def make_vector_env(env_id: str, n: int, mode: str = "async", sim_state: bool = False,
                    wrappers: Sequence[Wrapper] = (), fast: bool = True,
                    near_starts: bool = False) -> gym.vector.VectorEnv:
    """``n`` copies of ``env_id``: in-process (``sync``), in worker processes (``async``,
    gymnasium's ``AsyncVectorEnv``), or the first in-process and the rest in workers, stepped
    concurrently (``split``, :class:`~herrank.envs.split.SplitVectorEnv`).

    Autoreset is disabled: the caller resets all envs at the start of every batch of episodes.
    With ``sim_state``, each env is wrapped in :class:`~herrank.envs.state.SimStateInfo`, so the
    last step's info carries the state needed to re-render the episode's end. ``wrappers`` are
    then applied in order (picklable callables ``env -> env``, built by the caller, e.g. the
    handle detector's frame wrapper). ``fast`` gives Fetch envs herrank's exact, faster step
    (:func:`~herrank.envs.fast.speed_up_fetch`). ``near_starts`` wraps each env in
    :class:`~herrank.envs.assist.NearStarts` first (reset options then decide which episodes
    start beside the object).
    """
    fns = make_env_fns(env_id, n, sim_state, wrappers, fast, near_starts)
    mode_disabled = gym.vector.AutoresetMode.DISABLED
    if mode == "async" and n > 1:
        return gym.vector.AsyncVectorEnv(fns, context="fork", autoreset_mode=mode_disabled)
    if mode == "split" and n > 1:
        from herrank.envs.split import SplitVectorEnv

        return SplitVectorEnv(fns, autoreset_mode=mode_disabled)
    return gym.vector.SyncVectorEnv(fns, autoreset_mode=mode_disabled)


def make_env_fns(env_id: str, n: int, sim_state: bool = False, wrappers: Sequence[Wrapper] = (),
                 fast: bool = True, near_starts: bool = False) -> list[Callable[[], gym.Env]]:
    """``n`` picklable constructors of the (wrapped) env that :func:`make_vector_env` batches."""
    return [_EnvFn(env_id, sim_state, tuple(wrappers), fast, near_starts) for _ in range(n)]


@dataclass(frozen=True)
class _EnvFn:
    """Picklable env constructor for worker processes."""

    env_id: str
    sim_state: bool = False
    wrappers: tuple[Wrapper, ...] = ()
    fast: bool = True
    near_starts: bool = False

    def __call__(self) -> gym.Env:
        from herrank.envs import register_envs

        register_envs()  # in spawned workers too

        _ensure_registered(self.env_id)
        env = gym.make(self.env_id)
        if self.fast:
            speed_up_fetch(env)  # exact; see herrank.envs.fast
        if self.near_starts:
            from herrank.envs.assist import NearStarts

            env = NearStarts(env)
        if self.sim_state:
            from herrank.envs.state import SimStateInfo

            env = SimStateInfo(env)
        for wrap in self.wrappers:
            env = wrap(env)
        return env
