"""Collect whole episodes: from a vector of goal envs in lockstep (:class:`RolloutWorker`), or
with each env running its own episode in a worker process (:class:`EpisodeRollouts`)."""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import time
import traceback
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from herrank.agent.noise import Exploration, Noise
from herrank.core.episode import Episodes
from herrank.core.pipe import receive, serve
from herrank.core.runtime import set_torch_threads
from herrank.spin import spin


class Actor(Protocol):
    """Anything with ``act(o, g, explore, rng) -> actions`` (the DDPG learner or a Policy)."""

    def act(self, o: np.ndarray, g: np.ndarray, explore: bool,
            rng: np.random.Generator | None = None) -> np.ndarray:
        """Actions for observations ``o`` and goals ``g``; ``explore`` adds the training noise."""
        ...


class SharedActor(Actor, Protocol):
    """What :class:`EpisodeRollouts` needs: an :class:`Actor` (the DDPG learner) that can put its
    policy in shared memory and hand its input normalisation to forked copies of itself."""

    def share_policy(self) -> None:
        """Put the policy's weights in shared memory (before workers are forked)."""
        ...

    def inputs_state(self) -> tuple[np.ndarray, ...]:
        """The current input normalisation."""
        ...

    def load_inputs_state(self, state: tuple[np.ndarray, ...]) -> None:
        """Use another copy's :meth:`inputs_state`."""
        ...


@dataclass
class RolloutStats:
    """Per-episode outcomes of a batch."""

    success: np.ndarray
    returns: np.ndarray


class Rollouts:
    """Batches of ``num_envs`` episodes of length ``horizon``: :meth:`generate` one batch,
    :meth:`evaluate` deterministic ones. ``timers`` accumulates seconds spent in ``env``
    (stepping) and ``inference`` (the actor)."""

    def __init__(self, horizon: int, timers: defaultdict | None = None) -> None:
        self.horizon = horizon
        self.timers: defaultdict[str, float] = timers if timers is not None else defaultdict(float)

    @property
    def num_envs(self) -> int:
        """Episodes per batch."""
        raise NotImplementedError

    def generate(
        self, agent: Actor, explore: bool, rng: np.random.Generator, options: dict[str, Any] | None = None
    ) -> tuple[Episodes, RolloutStats]:
        """One batch of episodes; env seeds (and noise) are drawn from ``rng``; ``options`` go to
        every env's reset."""
        raise NotImplementedError

    def evaluate(self, agent: Actor, n_episodes: int, rng: np.random.Generator) -> RolloutStats:
        """``n_episodes`` deterministic episodes (batches of ``num_envs``; extras dropped)."""
        stats = [self.generate(agent, False, rng)[1] for _ in range(-(-n_episodes // self.num_envs))]
        return RolloutStats(
            np.concatenate([s.success for s in stats])[:n_episodes],
            np.concatenate([s.returns for s in stats])[:n_episodes],
        )

    def close(self) -> None:
        """Release the envs (and any worker processes)."""
        raise NotImplementedError


class RolloutWorker(Rollouts):
    """Runs ``venv.num_envs`` episodes at a time, all envs in lockstep."""

    def __init__(self, venv: gym.vector.VectorEnv, horizon: int, timers: defaultdict | None = None) -> None:
        super().__init__(horizon, timers)
        self.venv = venv

    @property
    def num_envs(self) -> int:
        """Episodes per batch."""
        return int(self.venv.num_envs)

    def generate(
        self, agent: Actor, explore: bool, rng: np.random.Generator, options: dict[str, Any] | None = None
    ) -> tuple[Episodes, RolloutStats]:
        """One batch of episodes; env seeds are drawn from ``rng`` (so runs are reproducible).

        With ``explore``, the whole batch's noise is drawn from ``rng`` after the seeds
        (:meth:`~herrank.agent.noise.Exploration.draw`), in the order a step-by-step draw makes.
        """
        n, T = self.num_envs, self.horizon
        seeds, explorer = _draw(agent, explore, rng, n, T, self.venv.single_action_space)
        tic = time.perf_counter()
        obs, _ = self.venv.reset(seed=seeds, options=options)  # type: ignore[arg-type]  # vector envs take a list
        self.timers["env"] += time.perf_counter() - tic

        def step(action: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray, dict]:
            nxt, reward, _, _, info = self.venv.step(action)
            return nxt, reward, info

        o, ag, g, u, returns, info = _step_loop(step, obs, agent, explorer, T,
                                                _act_dim(self.venv.single_action_space), self.timers)
        return _batch(o, ag, g, u, returns, info, n)

    def close(self) -> None:
        """Close the envs."""
        self.venv.close()


#: ``o, ag, g, u, returns, last_info`` of :func:`_step_loop`.
StepLoopOut = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]


def _step_loop(step: Callable[[np.ndarray], tuple[dict[str, np.ndarray], np.ndarray, dict]],
               obs: dict[str, np.ndarray], agent: Actor, explorer: Explorer | None, horizon: int,
               act_dim: int, timers: defaultdict[str, float]) -> StepLoopOut:
    """The one step loop: ``horizon`` steps of ``n`` envs in lockstep from the batched reset
    observations ``obs`` (arrays ``(n, dim)``), acting with ``agent`` (plus ``explorer``'s noise)
    and stepping with ``step(actions) -> (obs, rewards, info)``.

    Returns ``o, ag (n, T+1, .)``, ``g, u (n, T, .)`` (float32), the returns ``(n,)`` and the
    last step's info. Seconds in ``step`` count as ``env`` and in acting as ``inference``.
    """
    n = obs["observation"].shape[0]
    o = np.empty((n, horizon + 1, obs["observation"].shape[-1]), np.float32)
    ag = np.empty((n, horizon + 1, obs["achieved_goal"].shape[-1]), np.float32)
    g = np.empty((n, horizon, obs["desired_goal"].shape[-1]), np.float32)
    u = np.empty((n, horizon, act_dim), np.float32)
    returns = np.zeros(n)
    o[:, 0], ag[:, 0] = obs["observation"], obs["achieved_goal"]
    info: dict = {}
    for t in range(horizon):
        g[:, t] = obs["desired_goal"]
        tic = time.perf_counter()
        action = agent.act(obs["observation"], obs["desired_goal"], False)
        if explorer is not None:
            action = explorer[0].apply(action, explorer[1], t)
        toc = time.perf_counter()
        obs, reward, info = step(action)
        timers["inference"] += toc - tic
        timers["env"] += time.perf_counter() - toc
        u[:, t] = action
        o[:, t + 1], ag[:, t + 1] = obs["observation"], obs["achieved_goal"]
        returns += reward
    return o, ag, g, u, returns, info


def merge_infos(infos: Sequence[dict[str, Any]]) -> dict[str, np.ndarray]:
    """Per-env last-step infos stacked into arrays, as a gymnasium vector env batches them: a
    number becomes an array of its type, an array one more axis, anything else an object array.
    Keys an env lacks stay zero (None) in its row; nested dicts are not merged."""
    n, out = len(infos), {}
    for i, env_info in enumerate(infos):
        for key, value in env_info.items():
            if isinstance(value, dict):
                continue
            if key not in out:
                if type(value) in (int, float, bool) or isinstance(value, np.number):
                    out[key] = np.zeros(n, dtype=type(value))
                elif isinstance(value, np.ndarray):
                    out[key] = np.zeros((n, *value.shape), dtype=value.dtype)
                else:
                    out[key] = np.full(n, None, dtype=object)
            out[key][i] = value
    return out


def _act_dim(space: gym.Space) -> int:
    return int(np.prod(space.shape or ()))


Explorer = tuple[Exploration, Noise]


def _draw(agent: Actor, explore: bool, rng: np.random.Generator, n: int, T: int,
          action_space: gym.Space) -> tuple[list[int], Explorer | None]:
    """A batch's env seeds, then (with ``explore``) its exploration noise, from ``rng``."""
    seeds = [int(s) for s in rng.integers(0, 2**31 - 1, size=n)]
    if not explore:
        return seeds, None
    ex = getattr(agent, "exploration", None)
    if not isinstance(ex, Exploration):
        raise TypeError(f"{type(agent).__name__} has no exploration noise; it cannot explore")
    return seeds, (ex, ex.draw(rng, T, n, _act_dim(action_space)))


def _env_rows(explorer: Explorer | None, i: int) -> Explorer | None:
    """Env ``i``'s part of a batch's noise."""
    return None if explorer is None else (explorer[0], explorer[1].env(i))


def _batch(o: np.ndarray, ag: np.ndarray, g: np.ndarray, u: np.ndarray, returns: np.ndarray,
           info: dict, n: int) -> tuple[Episodes, RolloutStats]:
    """Episodes and stats from stacked arrays and the vector env's last-step info."""
    final_info = {
        k: np.asarray(v) for k, v in info.items()
        if not k.startswith("_") and np.asarray(v).dtype.kind in "biuf"
    }
    success = np.asarray(final_info.get("is_success", np.zeros(n)), dtype=np.float64)
    return Episodes(o, ag, g, u, final_info), RolloutStats(success, returns)


# --------------------------------------------------------------------------- episodes mode
@dataclass
class EpisodeRun:
    """One env's episode: ``o``/``ag`` ``(T+1, .)``, ``g``/``u`` ``(T, .)``, float32; its return
    and its last step's info."""

    o: np.ndarray
    ag: np.ndarray
    g: np.ndarray
    u: np.ndarray
    ret: np.float64
    info: dict


def run_episode(env: gym.Env, agent: Actor, seed: int, explorer: Explorer | None, horizon: int,
                timers: defaultdict | None = None, options: dict[str, Any] | None = None) -> EpisodeRun:
    """One episode of one env, exactly as that env's row of :meth:`RolloutWorker.generate`.

    Observations are cast to the observation space's dtypes, as a vector env's batching does.
    ``explorer`` holds the noise and this env's draws (``Noise.env(i)``), or is ``None`` for no
    exploration.
    """
    timers = timers if timers is not None else defaultdict(float)
    space = env.observation_space
    assert isinstance(space, gym.spaces.Dict)
    dtypes = {k: space[k].dtype for k in ("observation", "achieved_goal", "desired_goal")}

    def batch1(obs: dict) -> dict[str, np.ndarray]:
        return {k: np.asarray(obs[k], dtype=d).reshape(1, -1) for k, d in dtypes.items()}

    tic = time.perf_counter()
    obs = batch1(env.reset(seed=seed, options=options)[0])
    timers["env"] += time.perf_counter() - tic

    def step(action: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray, dict]:
        raw, reward, _, _, info = env.step(action[0])
        return batch1(raw), np.asarray([reward], dtype=np.float64), info

    o, ag, g, u, ret, info = _step_loop(step, obs, agent, explorer, horizon, _act_dim(env.action_space),
                                        timers)
    return EpisodeRun(o[0], ag[0], g[0], u[0], ret[0], info)


def _episode_worker(conn: Connection, env_fn: Callable[[], gym.Env], agent: SharedActor,
                    horizon: int, parent: int) -> None:
    """A forked worker: builds its env, then runs whole episodes on request."""
    set_torch_threads(1)
    try:
        env = env_fn()
        conn.send(("ok", None))
    except Exception:  # noqa: BLE001 - reported to the parent, which raises
        conn.send(("error", traceback.format_exc()))
        return

    def run(data: Any) -> Any:
        seed, explorer, inputs, options = data
        agent.load_inputs_state(inputs)
        return run_episode(env, agent, seed, explorer, horizon, options=options)

    # No spinning in the wait: the next batch comes after a cycle's updates, a spin would only
    # take a core from them.
    serve(conn, parent, "run", run)
    env.close()
    conn.close()


class EpisodeRollouts(Rollouts):
    """``--vector-mode episodes``: env 0 runs here, envs ``1..n-1`` in forked workers, each
    running its whole episode with the shared-memory actor; nothing is exchanged per step.

    The workers are forked from the trainer, so they hold the agent as it is now; its actor's
    weights are moved to shared memory first (``agent.share_policy()``), so they see every
    update. Each batch sends a worker its seed, its rows of the noise and the normalisers'
    current mean and std. Every number is :class:`RolloutWorker`'s over a ``SyncVectorEnv``.
    """

    def __init__(self, env_fns: Sequence[Callable[[], gym.Env]], horizon: int, agent: SharedActor,
                 timers: defaultdict | None = None) -> None:
        super().__init__(horizon, timers)
        self.agent = agent
        agent.share_policy()
        self.env = env_fns[0]()
        ctx = mp.get_context("fork")
        self.conns: list[Connection] = []
        self.procs: list[Any] = []
        try:
            for fn in env_fns[1:]:
                conn, child = ctx.Pipe()
                proc = ctx.Process(target=_episode_worker, args=(child, fn, agent, horizon, os.getpid()),
                                   daemon=True, name="herrank-rollout")
                proc.start()
                child.close()
                self.conns.append(conn)
                self.procs.append(proc)
            for i in range(len(self.conns)):
                self._recv(i)  # each worker reports that its env was built
        except BaseException:
            self.close()
            raise

    @property
    def num_envs(self) -> int:
        """Episodes per batch."""
        return 1 + len(self.conns)

    def _recv(self, i: int) -> Any:
        conn = self.conns[i]
        return receive(conn, self.procs[i], "a rollout worker", ready=spin(conn.poll))

    def generate(
        self, agent: Actor, explore: bool, rng: np.random.Generator, options: dict[str, Any] | None = None
    ) -> tuple[Episodes, RolloutStats]:
        """One batch of episodes, the same as :meth:`RolloutWorker.generate` gives.

        ``agent`` must be the one these rollouts were built with: the workers run their forked
        copy of it.
        """
        if agent is not self.agent:
            raise ValueError("EpisodeRollouts can only run the agent it was built with")
        n, T = self.num_envs, self.horizon
        seeds, explorer = _draw(agent, explore, rng, n, T, self.env.action_space)
        inputs = self.agent.inputs_state()
        for i, conn in enumerate(self.conns, start=1):
            try:
                conn.send(("run", (seeds[i], _env_rows(explorer, i), inputs, options)))
            except OSError:  # BrokenPipeError: the worker is gone
                raise RuntimeError(f"a rollout worker died (exit code {self.procs[i - 1].exitcode})") from None
        runs = [run_episode(self.env, agent, seeds[0], _env_rows(explorer, 0), T, self.timers, options)]
        tic = time.perf_counter()
        runs += [self._recv(i) for i in range(len(self.conns))]
        self.timers["env"] += time.perf_counter() - tic
        info = merge_infos([run.info for run in runs])
        return _batch(np.stack([r.o for r in runs]), np.stack([r.ag for r in runs]),
                      np.stack([r.g for r in runs]), np.stack([r.u for r in runs]),
                      np.array([r.ret for r in runs]), info, n)

    def close(self) -> None:
        """Stop the workers and close the envs."""
        for conn, proc in zip(self.conns, self.procs, strict=True):
            if proc.is_alive():
                with contextlib.suppress(BrokenPipeError, OSError):
                    conn.send(("close", None))
                proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
                proc.join()
            conn.close()
        self.conns, self.procs = [], []
        self.env.close()
