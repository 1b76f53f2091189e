"""The training loop of baselines ``her/experiment/train.py``:

epoch -> n_cycles x (rollout_batch_size episodes, store, n_batches updates, target update)
-> n_test_rollouts deterministic test episodes -> log -> checkpoint (and keep the best policy).
"""

from __future__ import annotations

import contextlib
import functools
import json
import random
import resource
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from herrank.agent.ddpg import DDPG, PreparedBatch
from herrank.checkpoint import STATE, RunStore
from herrank.config import RESUME_MAY_CHANGE, TrainConfig
from herrank.core.episode import Episodes
from herrank.core.io import deferred_signals
from herrank.core.runtime import set_torch_threads, torch_threads
from herrank.envs.assist import (
    GRASP_INFO_KEY,
    GRASP_OPTION_KEY,
    supports_grasp_starts,
    supports_near_starts,
)
from herrank.envs.assist import INFO_KEY as NEAR_INFO_KEY
from herrank.envs.assist import OPTION_KEY as NEAR_OPTION_KEY
from herrank.envs.make import Wrapper, env_info, make_env_fns, make_goal_env, make_vector_env
from herrank.envs.state import SIM_STATE_KEY, supports_sim_state
from herrank.errors import UsageError
from herrank.logger import RunLogger, timed
from herrank.ranking import N_GROUPS, Ranker, make_ranker
from herrank.ranking.background import BackgroundRanker
from herrank.replay.buffer import EpisodeBuffer
from herrank.replay.her import GoalStrategy
from herrank.replay.priority import trajectory_energy
from herrank.replay.sampler import HERSampler, SamplingScheme
from herrank.rollout import EpisodeRollouts, Rollouts, RolloutWorker
from herrank.stats import WINDOW, reached

CKPT_FORMAT = 1


def _cnn_ranker(path: str, env_id: str) -> Ranker:
    """The ER-CNN ranker of ``cnn:PATH`` (``herrank fit-cnn`` output)."""
    if not Path(path).is_file():
        raise UsageError(f"CNN ranker model {path!r} does not exist")
    from herrank.vision.ranker import CNNRanker

    return CNNRanker(path, env_id)


def build_ranker(spec: str, env_id: str, edges: tuple[float, ...] | None = None) -> Ranker | None:
    """The ranker ``--ranker`` names: ``none``, ``oracle`` or ``cnn:PATH`` (the ER-CNN)."""
    return make_ranker(spec, env_id, edges, factories={"cnn:": _cnn_ranker})


class Trainer:
    """Wires env, learner, buffer and logs; :meth:`run` trains to ``cfg.epochs``."""

    def __init__(self, cfg: TrainConfig, run_dir: str | Path, resume: bool = False,
                 force: bool = False, progress: bool = True, tensorboard: bool = True,
                 ranker: Ranker | None = None) -> None:
        """Set up a run (or resume one).

        ``ranker``, if given, replaces the one ``cfg.ranker`` names: any object with
        ``rank(episodes) -> int array`` plugs in without touching the trainer (the config's
        ``ranker`` field should then name it, for the logs, e.g. ``none``).
        """
        cfg.validate()
        self.run_dir = Path(run_dir)
        self.progress = progress
        reward_env = make_goal_env(cfg.env_id)  # validates the id before any file is touched
        self.store = RunStore(self.run_dir)
        if self.run_dir.is_dir() and (resume or force):  # about to read or replace a run: nobody
            self.store.lock()                             # else may be training it
        resume_state = saved = None
        if resume:
            self.store.prepare(resume=True, force=False)
            saved = TrainConfig.from_json(self.store.config_path)
            cfg = saved.replace(**{f: getattr(cfg, f) for f in RESUME_MAY_CHANGE})
            resume_state = self.store.load_state()
        # Rankers are built before any file is touched, so a bad name loses no data.
        self.ranker = ranker if ranker is not None else build_ranker(cfg.ranker, cfg.env_id, cfg.edges)
        # Without a ranker there are no groups for rank_mode to act on.
        self.scheme = SamplingScheme(mode=cfg.rank_mode if self.ranker is not None else "none",
                                     priority=cfg.priority, threshold=cfg.rank_threshold,
                                     replay_k=cfg.replay_k, rank_weights=cfg.weights,
                                     temperature=cfg.energy_temperature)
        # Without a ranker, the oracle (where the env has one) still ranks episodes for the
        # rank/ logs, so every run shows what a filter would have seen; it changes no sampling.
        # With a learned ranker, the oracle's groups give rank/<name>_oracle_agreement.
        try:
            self.oracle: Ranker | None = make_ranker("oracle", cfg.env_id, cfg.edges)
        except UsageError:
            self.oracle = None
        self.monitor = self.ranker if self.ranker is not None else self.oracle
        self.compare = self.ranker is not None and self.oracle is not None and cfg.ranker != "oracle"
        self.sim_state = cfg.log_episodes or bool(getattr(self.ranker, "needs_sim_state", False))
        if self.sim_state and not supports_sim_state(reward_env):
            reward_env.close()
            raise UsageError(f"{cfg.env_id} cannot save its sim state, which --log-episodes and "
                             "image rankers need (door and Fetch envs can)")
        if cfg.log_episodes and not callable(getattr(self.oracle, "measure", None)):
            reward_env.close()
            raise UsageError(f"--log-episodes needs an oracle ranker with distances for {cfg.env_id}")
        if cfg.near_starts > 0:
            if not supports_near_starts(reward_env):
                reward_env.close()
                raise UsageError(f"--near-starts: {cfg.env_id} has no near-object start (the Fetch "
                                 "object tasks and herrank/PointPush-v0 have)")
            if self.monitor is None:
                reward_env.close()
                raise UsageError(f"--near-starts needs groups: give --ranker, or use an env with an "
                                 f"oracle ranker ({cfg.env_id} has none)")
            if cfg.grasp_starts > 0 and not supports_grasp_starts(reward_env):
                reward_env.close()
                raise UsageError(f"--grasp-starts: {cfg.env_id}'s gripper is blocked (FetchPickAndPlace's opens)")
        #: this epoch's near-start probability (cfg.near_starts times 1 - the last own-start group-0 share)
        self.near_p = cfg.near_starts
        self.detector = None
        if cfg.handle_detector:
            from herrank.vision.online import HandleFrames, OnlineDetector

            self.detector = OnlineDetector(cfg.handle_detector, cfg.detector_online, cfg.detector_lr,
                                           cfg.detector_decay, cfg.detector_momentum, cfg.detector_steps,
                                           holdout=cfg.detector_holdout, seed=cfg.seed)
            try:
                HandleFrames(make_goal_env(cfg.env_id)).close()  # the env must have the camera
            except (UsageError, TypeError) as exc:
                reward_env.close()
                raise UsageError(f"--handle-detector: {exc}") from None
        if not resume:
            self.store.prepare(resume=False, force=force)
            self.store.lock()  # (a no-op if taken above)
        self.cfg = cfg
        self.dt = float(getattr(reward_env.unwrapped, "dt", 1.0))
        self._rank_stats: defaultdict[str, float] = defaultdict(float)
        self._episode_log: list[dict[str, np.ndarray]] = []
        self.info = env_info(reward_env)
        self.reward_fn = reward_env.unwrapped.compute_reward  # type: ignore[attr-defined]
        self._reward_env = reward_env
        T = self.info.horizon
        self.gamma = cfg.gamma if cfg.gamma > 0 else 1.0 - 1.0 / T
        self.strategy = GoalStrategy.parse(cfg.replay_strategy)
        set_torch_threads(cfg.torch_threads)
        torch.manual_seed(cfg.seed)
        random.seed(cfg.seed)
        self.rng = np.random.default_rng(cfg.seed)
        self.agent = DDPG(self.info, cfg, self.gamma)
        self.buffer = EpisodeBuffer(cfg.buffer_size, T, self.info.obs_dim, self.info.goal_dim,
                                    self.info.act_dim)
        self.sampler = HERSampler(self.buffer, self.reward_fn, self.strategy, cfg.replay_k, self.scheme,
                                  transition_filter=cfg.transition_filter, goal_filter=cfg.goal_filter,
                                  n_step=cfg.n_step, gamma=self.gamma)
        self.epoch = 0
        self.counters = {"episodes": 0, "env_steps": 0, "updates": 0}
        self.best_success = -1.0
        self.test_successes: list[int] = []  # successful test episodes of each epoch
        self.wall_offset = 0.0
        if resume_state is not None:
            self._restore(resume_state)
            print(f"[herrank] resuming {self.run_dir} after epoch {self.epoch} "
                  f"({self.counters['episodes']} episodes)", flush=True)
        if cfg != saved:  # a new run, or a resumed one with a changed length or thread count
            cfg.to_json(self.store.config_path)
        self.store.start(self.epoch)
        self.logger = RunLogger(self.run_dir, resume_epoch=self.epoch if resume else None,
                                tensorboard=tensorboard)
        self.timers: defaultdict[str, float] = defaultdict(float)
        self.bar: tqdm | None = None
        self._new_chunk = (0, 0)
        if self.detector is not None and resume:
            self.detector.restore(self.run_dir)
        wrappers: list[Wrapper] = []
        if self.detector is not None:
            from herrank.vision.online import HandleFrames

            wrappers.append(functools.partial(HandleFrames, every=cfg.detector_every,
                                              input_size=self.detector.input_size))
        # --rank-async: forked before the rollout workers, with the ranker as built above
        self.background: BackgroundRanker | None = None
        self._pending: list[tuple[int, Episodes]] = []  # (first global index, episodes) unranked
        if cfg.rank_async and self.ranker is not None:
            self.background = BackgroundRanker(self.ranker)
        env_kw: dict[str, Any] = {"sim_state": self.sim_state, "wrappers": wrappers, "fast": cfg.fast_env,
                                  "near_starts": cfg.near_starts > 0}
        n_envs = cfg.rollout_batch_size
        self.worker: Rollouts
        if cfg.vector_mode == "episodes":
            self.worker = EpisodeRollouts(make_env_fns(cfg.env_id, n_envs, **env_kw), T, self.agent,
                                          self.timers)
        else:
            self.worker = RolloutWorker(make_vector_env(cfg.env_id, n_envs, cfg.vector_mode, **env_kw),
                                        T, self.timers)
        self.messages = [
            f"env {cfg.env_id}: obs {self.info.obs_dim}, goal {self.info.goal_dim}, "
            f"action {self.info.act_dim}, T {T}",
            f"gamma = {self.gamma:.4f}" + (" (1 - 1/T)" if cfg.gamma == 0 else ""),
            f"HER {self.strategy.value}, replay_k {cfg.replay_k}",
            f"ranker {cfg.ranker}, priority {cfg.priority}"
            + (f", filter keeps groups 0..{cfg.rank_threshold}" if self.scheme.mode == "filter" else "")
            + (", soft rank weights " + cfg.rank_weights if self.scheme.mode == "soft" else "")
            + (", ranked in a background process (groups apply one cycle later)"
               if self.background is not None else ""),
        ]
        if cfg.matmul_precision == "bf16" and not self.agent.bf16_active:
            self.messages.append("warning: --matmul-precision bf16 has no effect on this CPU "
                                 "(oneDNN computes exact float32 here); this run is an ieee run")

    # ------------------------------------------------------------- the loop
    def _store(self, episodes: Episodes) -> None:
        self._take_ranks(refresh=False)  # --rank-async: the previous cycle's groups (refreshed below)
        with timed(self.timers, "rank"):
            energy = trajectory_energy(episodes.achieved_goal, self.dt, self.cfg.energy_clip)
            rank = None
            if self.background is None and self.monitor is not None:
                rank = self.monitor.rank(episodes)
        start = self.buffer.total_stored
        self.buffer.store(episodes, rank=rank, priority=energy)
        self._rank_stats["energy"] += float(energy.sum())
        if self.background is not None:  # unranked (-1) until the next cycle's store
            with timed(self.timers, "rank"):
                self.background.submit(self._rankable(episodes))
                self.sampler.refresh()
            self._pending.append((start, episodes))
            return
        self._ranked(episodes, rank)

    def _rankable(self, episodes: Episodes) -> Episodes:
        """``episodes`` without the handle detector's frames, which no ranker reads."""
        if self.detector is None:
            return episodes
        from herrank.vision.online import FRAMES_KEY

        info = {k: v for k, v in episodes.final_info.items() if k != FRAMES_KEY}
        return Episodes(episodes.observation, episodes.achieved_goal, episodes.desired_goal,
                        episodes.action, info)

    def _take_ranks(self, refresh: bool = True) -> None:
        """Apply the background ranker's groups to the episodes still waiting for them (and,
        with ``refresh``, recompute the sampling weights)."""
        if self.background is None or not self._pending:
            return
        tic = time.perf_counter()
        ranks = self.background.take()
        wait = time.perf_counter() - tic
        self.timers["rank_wait"] += wait  # part of time/rank_s
        self.timers["rank"] += wait
        for (start, episodes), rank in zip(self._pending, ranks, strict=True):
            with contextlib.suppress(ValueError):  # already overwritten (a buffer smaller than a cycle)
                self.buffer.rank[self.buffer.stored_range(start, start + episodes.n)] = rank
            self._ranked(episodes, rank, refresh=False)
        self._pending.clear()
        if refresh:
            with timed(self.timers, "rank"):
                self.sampler.refresh()

    def _ranked(self, episodes: Episodes, rank: np.ndarray | None, refresh: bool = True) -> None:
        """What follows an episode batch's groups: rank logs, normalisers, sampling weights."""
        st = self._rank_stats
        oracle_rank = rank if self.monitor is self.oracle else None
        # The oracle's second opinion (agreement logs, episode logs) is instrumentation, not the
        # ranker's cost, so it is left out of time/rank_s.
        if (self.compare or self.cfg.log_episodes) and self.oracle is not None:
            oracle_rank = self.oracle.rank(episodes) if oracle_rank is None else oracle_rank
        if self.compare and rank is not None and oracle_rank is not None:
            st["agree"] += int(np.sum(rank == oracle_rank))
            for g in range(N_GROUPS):  # per-group recall against the oracle
                st[f"oracle_{g}"] += int(np.sum(oracle_rank == g))
                st[f"hit_{g}"] += int(np.sum((oracle_rank == g) & (rank == g)))
        if self.cfg.log_episodes:
            self._log_episodes(episodes, rank, oracle_rank)
        st["episodes"] += episodes.n
        if rank is not None:
            for g in range(N_GROUPS):
                st[f"group_{g}"] += int(np.sum(rank == g))
            if self.cfg.near_starts > 0:
                own = np.asarray(episodes.final_info[NEAR_INFO_KEY]) == 0
                st["helped"] += int(np.sum(~own))
                st["own"] += int(np.sum(own))
                st["own_group_0"] += int(np.sum(rank[own] == 0))
                if self.cfg.grasp_starts > 0:
                    st["grasped"] += int(np.sum(np.asarray(episodes.final_info[GRASP_INFO_KEY]) > 0))
            st["filtered"] += int(np.sum(~self.scheme.passes(rank))) if self.ranker is not None else 0
        # baselines: update the normalisers with HER-sampled transitions of the new episodes
        # (with the filter, only passing episodes have hindsight copies to sample).
        tr = self.sampler.normalizer_batch(episodes, rank, self.rng)
        self.agent.update_normalizers(tr["observation"], tr["desired_goal"])
        if refresh:
            with timed(self.timers, "rank"):
                self.sampler.refresh()

    def _log_episodes(self, episodes: Episodes, rank: np.ndarray | None,
                      oracle_rank: np.ndarray | None) -> None:
        """Keep what ``herrank dataset`` needs to re-render each episode's end (saved per epoch)."""
        m = self.oracle.measure(episodes)  # type: ignore[union-attr]  # checked in __init__
        first = self.counters["episodes"] + sum(len(x["episode"]) for x in self._episode_log)
        n = episodes.n
        self._episode_log.append({
            "episode": np.arange(first, first + n, dtype=np.int64),
            "sim_state": np.asarray(episodes.final_info[SIM_STATE_KEY], dtype=np.float64),
            "distance": m.distance, "opening": m.opening, "opened": m.opened,
            "group": oracle_rank if oracle_rank is not None else np.full(n, -1, np.int64),
            "ranker_group": rank if rank is not None else np.full(n, -1, np.int64),
            "success": np.asarray(episodes.final_info.get("is_success", np.zeros(n)), np.float64),
        })

    def _rank_row(self) -> dict[str, float]:
        """The epoch's ``rank/`` figures (group histogram of the stored episodes and so on)."""
        st, row = self._rank_stats, {}
        n = max(st["episodes"], 1.0)
        if self.monitor is not None:
            for g in range(N_GROUPS):
                row[f"rank/group_{g}"] = st[f"group_{g}"] / n
            if self.ranker is not None:
                row["rank/filtered_frac"] = st["filtered"] / n
        if self.compare:
            name = getattr(self.ranker, "name", "ranker")
            row[f"rank/{name}_oracle_agreement"] = st["agree"] / n
            # mean per-group recall against the oracle's groups (groups the oracle gave this epoch)
            recalls = [st[f"hit_{g}"] / st[f"oracle_{g}"] for g in range(N_GROUPS) if st[f"oracle_{g}"]]
            row[f"rank/{name}_oracle_balanced_agreement"] = float(np.mean(recalls)) if recalls else float("nan")
        sampled, relabelled, dropped = self.sampler.take_counts()
        row["rank/relabelled_frac"] = relabelled / max(sampled, 1.0)
        if self.cfg.transition_filter or self.cfg.goal_filter:
            row["rank/dropped_transitions_frac"] = dropped / max(sampled + dropped, 1.0)
        row["rank/energy_mean"] = st["energy"] / n
        if self.cfg.near_starts > 0:
            row["rank/near_start_p"] = self.near_p
            row["rank/near_start_frac"] = st["helped"] / n
            if self.cfg.grasp_starts > 0:
                row["rank/grasp_start_frac"] = st["grasped"] / n
            if st["own"]:
                share = st["own_group_0"] / st["own"]
                row["rank/own_start_group_0"] = share
                self.near_p = self.cfg.near_starts * (1.0 - share)  # the next epoch's
        st.clear()
        return row

    def train_epoch(self) -> dict[str, float]:
        """One epoch; returns its log row."""
        cfg, timers = self.cfg, self.timers
        timers.clear()
        start_stored = self.buffer.total_stored
        helper_wait0 = self.agent.helper_wait_s
        rank_cpu0 = self.background.cpu_s if self.background is not None else 0.0
        train_success, train_return = [], []
        losses: defaultdict[str, list[float]] = defaultdict(list)
        tic = time.perf_counter()
        for _ in range(cfg.n_cycles):
            with torch_threads(1):  # batch-of-2 inference: extra threads only add wake-ups
                episodes, stats = self.worker.generate(self.agent, True, self.rng, self._reset_options())
            train_success.append(stats.success)
            train_return.append(stats.returns)
            with timed(timers, "store"):
                self._store(episodes)
            if self.detector is not None:
                self._detect(episodes)
            # Batches are sampled and prepared inside update_batches (with --parallel-update
            # while the helper works; the rng draws come in the same order either way). That
            # time counts as sampling, not as update.
            sampled = timers["sample"]
            tic_u = time.perf_counter()
            metrics = self.agent.update_batches(cfg.n_batches, self._fetcher(cfg.n_batches))
            timers["update"] += time.perf_counter() - tic_u - (timers["sample"] - sampled)
            for k, v in metrics.items():
                losses[k] += v
            with timed(timers, "update"):
                self.agent.update_target()
            if self.bar is not None:
                self.bar.update(1)
        self._take_ranks()  # the last cycle's groups: every stored episode is ranked at epoch end
        train_s = time.perf_counter() - tic
        with torch_threads(1), timed(timers, "test"):
            test = self.worker.evaluate(self.agent, cfg.n_test_rollouts, self.rng)
        self.epoch += 1
        self.test_successes.append(int(np.sum(test.success)))
        n_ep = cfg.n_cycles * cfg.rollout_batch_size
        steps = n_ep * self.info.horizon
        n_upd = cfg.n_cycles * cfg.n_batches
        self.counters["episodes"] += n_ep
        self.counters["env_steps"] += steps
        self.counters["updates"] += n_upd
        row: dict[str, Any] = {"epoch": self.epoch, **self.counters,
                               "test/success_rate": float(test.success.mean()),
                               "test/mean_return": float(test.returns.mean()),
                               "train/success_rate": float(np.concatenate(train_success).mean()),
                               "train/mean_return": float(np.concatenate(train_return).mean())}
        row.update({f"train/{k}": float(np.mean(v)) for k, v in losses.items()})
        row.update(self._rank_row())
        if self.detector is not None:
            row.update(self.detector.log_row())
            row["time/detector_s"] = timers["detector"]
            row["time/handle_render_s"] = timers["handle_render"]
        row["buffer/episodes"] = self.buffer.size
        row["time/env_steps_per_s"] = steps / train_s
        row["time/updates_per_s"] = n_upd / max(timers["update"], 1e-9)
        for k in ("env", "inference", "store", "rank", "rank_wait", "sample", "update", "test"):
            row[f"time/{k}_s"] = timers[k]
        row["time/train_s"] = train_s
        if self.background is not None:  # off the learner's path: CPU seconds, not wall-clock
            row["time/rank_cpu_s"] = self.background.cpu_s - rank_cpu0
        # part of time/update_s: the learner waiting for the --parallel-update helper (0 without)
        row["time/helper_wait_s"] = self.agent.helper_wait_s - helper_wait0
        row["sys/peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        self._new_chunk = (start_stored, self.buffer.total_stored)
        return row

    def _fetcher(self, n: int) -> Callable[[], PreparedBatch]:
        """The next of :meth:`_batches` ``(n)`` at each call, timed as sampling."""
        batches = self._batches(n)

        def fetch() -> PreparedBatch:
            with timed(self.timers, "sample"):
                return next(batches)

        return fetch

    def _batches(self, n: int) -> Iterator[PreparedBatch]:
        """A cycle's ``n`` training batches in order: the first on its own, then the other
        ``n - 1`` sampled and prepared in one pass when the second is asked for (with
        ``--parallel-update``, while the helper works on the first). The rng draws are those of
        ``n`` single batches in the same order, and every step is row by row, so the batches
        are the same to the bit (``tests/test_her.py``); the pass saves numpy's per-call cost."""
        cfg = self.cfg
        yield self.agent.prepare(self.sampler.sample(cfg.batch_size, self.rng))
        if n > 1:
            rows, sizes = self.sampler.sample_many(n - 1, cfg.batch_size, self.rng)
            yield from self.agent.prepare(rows).split(sizes)

    def _reset_options(self) -> dict[str, Any] | None:
        """Reset options of a training batch (``--near-starts``: this epoch's probability)."""
        if self.cfg.near_starts <= 0:
            return None
        # a grasp probability of 0 draws nothing: the near starts' episodes bit for bit
        return {NEAR_OPTION_KEY: self.near_p, GRASP_OPTION_KEY: self.cfg.grasp_starts}

    def _detect(self, episodes: Episodes) -> None:
        """Feed the episodes' labelled end-effector frames to the handle detector (and train it)."""
        from herrank.vision.online import FRAMES_KEY, LABELS_KEY, RENDER_S_KEY

        info = episodes.final_info
        assert self.detector is not None
        self.timers["handle_render"] += float(np.sum(info.get(RENDER_S_KEY, 0.0)))
        with timed(self.timers, "detector"):
            self.detector.observe(np.asarray(info[FRAMES_KEY]), np.asarray(info[LABELS_KEY]))
            self.detector.train()

    def run(self) -> dict[str, float]:
        """Train until ``cfg.epochs``; returns the last log row."""
        cfg = self.cfg
        for m in self.messages:
            print(f"[herrank] {m}", file=sys.stderr)
        self.bar = tqdm(total=cfg.epochs * cfg.n_cycles, initial=self.epoch * cfg.n_cycles,
                        desc="train", unit="cycle", disable=not self.progress, dynamic_ncols=True)
        row: dict[str, float] = {}
        wall0 = time.perf_counter() - self.wall_offset
        try:
            while self.epoch < cfg.epochs:
                row = self.train_epoch()
                with deferred_signals():  # a finished epoch is written whole: files, row, state
                    tic = time.perf_counter()
                    self.save(row)
                    row["time/checkpoint_s"] = time.perf_counter() - tic
                    row["time/wall_s"] = time.perf_counter() - wall0
                    self.wall_offset = row["time/wall_s"]
                    self.logger.log(row)
                    self._save_state()
                self.bar.set_postfix(test_success=f"{row['test/success_rate']:.2f}")
                if cfg.target_success and reached(self.test_successes, cfg.n_test_rollouts, cfg.target_success):
                    hit = {"target_success": cfg.target_success, "window_epochs": WINDOW, "epoch": self.epoch,
                           "episodes": self.counters["episodes"], "env_steps": self.counters["env_steps"],
                           "wall_s": row["time/wall_s"]}
                    (self.run_dir / "target.json").write_text(json.dumps(hit, indent=1) + "\n")
                    print(f"[herrank] target reached at epoch {self.epoch}: the {WINDOW}-epoch mean test success "
                          f"reached {cfg.target_success} after {hit['episodes']:,} episodes and "
                          f"{hit['wall_s'] / 60:.1f} minutes", file=sys.stderr)
                    break
        finally:
            self.bar.close()
            self.close()
        return row

    # ------------------------------------------------------------ checkpoints
    def _policy_payload(self) -> dict[str, Any]:
        return {"format": CKPT_FORMAT, "policy": self.agent.policy_state(),
                "dims": asdict(self.info), "hidden": self.cfg.hidden, "layers": self.cfg.layers,
                "clip_obs": self.cfg.clip_obs, "epoch": self.epoch, "env_id": self.cfg.env_id}

    def save(self, row: dict[str, float]) -> None:
        """Write this epoch's buffer chunk and the policies (state.pt follows the CSV row)."""
        if self.cfg.save_buffer:
            start, stop = self._new_chunk
            self.buffer.save_chunk(self.store.chunk_path(self.epoch), start, stop)
        if self._episode_log:
            log = {k: np.concatenate([x[k] for x in self._episode_log]) for k in self._episode_log[0]}
            log["epoch"] = np.full(len(log["episode"]), self.epoch, np.int64)
            self.store.save_episode_log(self.epoch, log)
            self._episode_log.clear()
        if self.detector is not None:
            self.detector.save(self.run_dir)
        success = row["test/success_rate"]
        best = success > self.best_success
        if best:
            self.best_success = success
        self.store.save_policy({**self._policy_payload(), "test_success_rate": success}, best)

    def _save_state(self) -> None:
        state = {
            "format": CKPT_FORMAT, "epoch": self.epoch, "counters": dict(self.counters),
            "best_success": self.best_success, "wall_s": self.wall_offset,
            "test_successes": self.test_successes,
            "agent": self.agent.state_dict(), "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(), "py_rng": list(random.getstate()[1]),
            "buffer_saved": self.cfg.save_buffer, "total_stored": self.buffer.total_stored,
            "near_start_p": self.near_p,
        }
        self.store.save_state(state)

    def _restore(self, state: dict[str, Any]) -> None:
        try:
            self.agent.load_state_dict(state["agent"])
            self.epoch = int(state["epoch"])
            self.counters = {k: int(v) for k, v in state["counters"].items()}
            self.best_success = float(state["best_success"])
            self.test_successes = [int(k) for k in state.get("test_successes", [])]
            self.wall_offset = float(state["wall_s"])
            self.near_p = float(state.get("near_start_p", self.cfg.near_starts))
            self.rng.bit_generator.state = state["rng"]
            torch.set_rng_state(state["torch_rng"])
            random.setstate((3, tuple(state["py_rng"]), None))
        except (KeyError, RuntimeError, ValueError, TypeError) as exc:
            raise UsageError(f"checkpoint {self.store.checkpoints / STATE} does not match "
                             f"this run: {type(exc).__name__}: {exc}") from None
        if state.get("buffer_saved", True):
            for e in range(1, self.epoch + 1):
                path = self.store.chunk_path(e)
                try:
                    self.buffer.load_chunk(path)
                except Exception as exc:  # noqa: BLE001
                    raise UsageError(f"cannot read replay chunk {path}: {exc}") from None
            if self.buffer.total_stored != int(state["total_stored"]):
                raise UsageError("replay chunks do not add up to the checkpointed buffer")
            self.sampler.refresh()

    def close(self) -> None:
        """Close envs and logs."""
        self.worker.close()
        self._reward_env.close()
        if self.background is not None:
            self.background.close()
        close_ranker = getattr(self.ranker, "close", None)
        if callable(close_ranker):
            close_ranker()
        self.agent.close()
        self.logger.close()
        self.store.unlock()
