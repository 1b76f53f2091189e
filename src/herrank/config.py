"""Training configuration: one frozen dataclass whose field docs become ``--help``.

Presets reproduce published settings. ``baselines`` is OpenAI baselines' HER defaults
(``baselines/her/experiment/config.py``), single worker.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from herrank.errors import UsageError

STRATEGIES = ("future", "final", "episode", "none")
MATMUL_PRECISIONS = ("ieee", "bf16")
UPDATE_KERNELS = ("fused", "reference")
VECTOR_MODES = ("sync", "async", "split", "episodes")
PRIORITIES = ("uniform", "energy")
#: What a ranker's groups do (herrank.replay.sampler.RANK_MODES).
RANK_MODES = ("filter", "soft", "none")


def _floats(text: str, what: str, n: int) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise UsageError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if len(values) != n:
        raise UsageError(f"{what} needs {n} numbers, got {len(values)} ({text!r})")
    return values


def _f(default: Any, help: str, **kw: Any) -> Any:
    """A dataclass field with a help string (shown by ``herrank train --help``)."""
    return field(default=default, metadata={"help": help, **kw})


@dataclass(frozen=True)
class TrainConfig:
    """Every knob of a DDPG + HER run. Defaults are the ``baselines`` preset."""

    env_id: str = _f("FetchReach-v4", "gymnasium goal-env id", cli="env")
    seed: int = _f(0, "seed for networks, exploration and env resets")
    epochs: int = _f(50, "number of epochs (an epoch is n_cycles cycles, then a test)")
    target_success: float = _f(0.0, "stop before --epochs once the trailing 5-epoch mean test "
                               "success reaches this level (herrank.stats' definition; 0: never); "
                               "the epoch, episodes and wall-clock go to RUN_DIR/target.json")
    n_cycles: int = _f(50, "cycles per epoch (baselines: 50, 10 for FetchReach)")
    rollout_batch_size: int = _f(2, "episodes per cycle, collected in parallel envs")
    n_batches: int = _f(40, "gradient updates per cycle")
    batch_size: int = _f(256, "transitions per gradient update")
    n_test_rollouts: int = _f(10, "deterministic test episodes per epoch")
    buffer_size: int = _f(1_000_000, "replay capacity in transitions (stored as whole episodes)")
    hidden: int = _f(256, "units per hidden layer (actor and critic)")
    layers: int = _f(3, "hidden layers (actor and critic)")
    init: str = _f("torch", "weight init: 'torch' (PyTorch's default) or 'xavier' (baselines: "
                   "Xavier-uniform weights, zero biases)")
    lr_actor: float = _f(1e-3, "Adam learning rate of the actor")
    lr_critic: float = _f(1e-3, "Adam learning rate of the critic")
    polyak: float = _f(0.95, "target <- polyak * target + (1 - polyak) * main, once per cycle")
    gamma: float = _f(0.0, "discount; 0 means 1 - 1/T (0.98 for T=50), logged at start")
    clip_return: bool = _f(True, "clip critic targets to [-1/(1-gamma), 0]")
    action_l2: float = _f(1.0, "weight of the actor's mean((pi/max_u)^2) penalty")
    random_eps: float = _f(0.3, "probability of a uniform random action while exploring")
    noise_eps: float = _f(0.2, "std of Gaussian action noise, times max_u")
    norm_eps: float = _f(0.01, "minimum std of the running normalisers")
    norm_clip: float = _f(5.0, "normalised inputs are clipped to [-norm_clip, norm_clip]")
    clip_obs: float = _f(200.0, "raw observations and goals are clipped to [-clip_obs, clip_obs]")
    replay_strategy: str = _f("future", "HER goal strategy: future, final, episode or none")
    replay_k: int = _f(4, "HER ratio: relabel probability is 1 - 1/(1 + replay_k)")
    n_step: int = _f(1, "steps of the critic's return (multi-step HER, Yang et al. 2021): the "
                     "target sums the next n rewards, each recomputed for the relabelled goal, "
                     "and bootstraps gamma^n Q' from the state n steps on (fewer at the "
                     "episode's end); 1 is one-step TD, as baselines")
    ranker: str = _f("none", "episode ranker: 'none', 'oracle' (true final state; FetchPush, "
                     "FetchPickAndPlace, FetchSlide, herrank/AuboDoor-v0, herrank/PointPush-v0) or 'cnn:PATH' "
                     "(the ER-CNN)")
    rank_mode: str = _f("filter", "what the ranker's groups do: 'filter' (the paper's Algorithm 1: "
                        "episodes in groups above --rank-threshold give no hindsight transitions), "
                        "'soft' (a sampling weight per group, --rank-weights; every episode "
                        "relabelled) or 'none' (groups only logged under rank/). No effect "
                        "without --ranker")
    rank_threshold: int = _f(3, "--rank-mode filter: worst group (0 best .. 4 worst) whose "
                             "episodes get hindsight transitions; passing episodes are sampled 1+k "
                             "times as often and relabelled, failing ones never relabelled (3 drops "
                             "group 4; 4 drops none)")
    rank_async: bool = _f(False, "rank in a forked process while the learner updates, so a costly "
                          "ranker (cnn:PATH: render and inference) leaves the critical path; it "
                          "needs a free core. Each cycle's episodes get their groups before the "
                          "next cycle's updates and count as unranked (no hindsight under the "
                          "filter, the worst weight under soft) during their own cycle's: a lag "
                          "of one cycle on every host, so runs stay reproducible")
    priority: str = _f("uniform", "episode sampling apart from ranks: 'uniform' or 'energy' (EBP, "
                       "Zhao & Tresp 2018; with --rank-mode filter or soft the rank weights multiply it)")
    rank_edges: str = _f("", "three comma-separated distance bin edges (m) of groups 1-4 for the "
                         "oracle ranker; empty: the task's measured default (docs/ranking.md)")
    rank_weights: str = _f("5,4,3,2,1", "soft rank priority: sampling weight of groups 0,1,2,3,4")
    energy_clip: float = _f(0.5, "EBP: clip of each step's energy increase")
    energy_temperature: float = _f(1.0, "EBP: episode probability ~ energy^(1/temperature)")
    transition_filter: float = _f(0.0, "the authors' released filter (ExperienceRanking, her.py): after "
                                  "relabelling, drop every sampled transition whose next achieved goal "
                                  "is at least this far (m) from its goal, relabelled or not, so the "
                                  "batch shrinks (their code: 0.4; 0: off)")
    goal_filter: float = _f(0.0, "goal-level ranking (Nguyen, La et al. 2019): drop relabelled "
                            "transitions whose virtual goal is farther than this (m) from the "
                            "episode's original goal, so the batch shrinks (0: off)")
    near_starts: float = _f(0.0, "ranking that makes pushes happen sooner: at most this fraction of "
                            "training episodes starts with the gripper beside the object "
                            "(herrank.envs.assist; Fetch object tasks, PointPush). Each epoch's "
                            "fraction is this times (1 - the group-0 share of the previous epoch's "
                            "own-start episodes, by the ranker's groups, or the oracle's without "
                            "--ranker), so the help fades as the policy pushes by itself; test "
                            "episodes always start as the env does (0: off)")
    grasp_starts: float = _f(0.0, "with --near-starts: this fraction of the helped episodes starts "
                             "instead with the object held and lifted by up to 0.1 m (grasped "
                             "starts; Fetch tasks whose gripper opens: FetchPickAndPlace), so "
                             "grasps and lifts need no exploration to be found (0: off)")
    log_episodes: bool = _f(False, "record every training episode's final sim state, distance, "
                            "opening and oracle group under RUN_DIR/episodes/ (what 'herrank "
                            "dataset' replays); door and Fetch envs")
    handle_detector: str = _f("", "a fitted handle detector (herrank fit-cnn --task handle; "
                              "model.pt): the door env's end-effector camera is rendered every "
                              "--detector-every steps, labelled by the simulator, and the detector's "
                              "accuracy on a held-out part of that stream is logged as "
                              "vision/handle_acc")
    detector_online: bool = _f(False, "fine-tune the handle detector online on the RL image stream "
                               "(SGD, lr = detector_lr / (1 + detector_decay * step)); the result is "
                               "saved as RUN_DIR/handle_detector.pt")
    detector_every: int = _f(5, "render and label one end-effector frame every this many env steps")
    detector_lr: float = _f(1e-3, "online fine-tuning: initial SGD learning rate")
    detector_decay: float = _f(2e-3, "online fine-tuning: learning-rate decay per SGD step")
    detector_momentum: float = _f(0.9, "online fine-tuning: SGD momentum")
    detector_steps: int = _f(2, "online fine-tuning: SGD steps (batch 16) per rollout cycle")
    detector_holdout: int = _f(300, "frames of the stream held out (every 4th frame, until full) "
                               "to measure the detector before and after fine-tuning")
    vector_mode: str = _f("sync", "parallel envs: 'sync' (in-process, one after the other), 'async' "
                          "(gymnasium's AsyncVectorEnv: every env in a worker process), 'split' "
                          "(the first env in-process, the others in worker processes, stepped at "
                          "the same time) or 'episodes' (the first env in-process, each other env "
                          "runs its whole episode in a worker with a shared-memory copy of the "
                          "policy; the fastest). sync, split and episodes give the same numbers")
    torch_threads: int = _f(1, "torch threads for updates; >1 only on otherwise idle cores")
    parallel_update: bool = _f(False, "compute the actor's gradient in a helper process while "
                               "the critic's runs here (same numbers; for a free second "
                               "core, with --torch-threads 1; docs/throughput.md)")
    update_kernel: str = _f("fused", "how a gradient update is computed: 'fused' (hand-written "
                            "TorchScript passes and a direct fused Adam call, autograd's numbers "
                            "fast) or 'reference' (plain autograd through the modules and "
                            "Optimizer.step: the readable definition, slower; not with "
                            "--parallel-update)")
    matmul_precision: str = _f("ieee", "float32 matmuls of the gradient updates: 'ieee' (exact "
                               "float32, baselines) or 'bf16' (oneDNN computes them with bfloat16 "
                               "inputs and float32 accumulation, like TF32 on GPUs; weights, "
                               "activations and Adam stay float32; where oneDNN ignores the "
                               "knob, as on CPUs without AVX512-BF16 or AMX, the run warns once "
                               "and stays exact)")
    fast_env: bool = _f(True, "give gymnasium-robotics Fetch envs herrank's faster MuJoCo step "
                        "(herrank/envs/fast.py: the same numbers bit for bit; --no-fast-env runs "
                        "the stock step)")
    flush_denormal: bool = _f(True, "run the gradient and target updates with denormal floats "
                              "(below 1.2e-38) flushed to zero, as TensorFlow (and so baselines) "
                              "does; much faster Adam steps once moments decay that far. Per "
                              "thread: with --torch-threads above 1, torch's worker threads keep "
                              "PyTorch's default")
    save_buffer: bool = _f(True, "checkpoint the replay buffer so --resume restores it")
    label: str = _f("", "name of this variant in plots and tables (default: env and strategy)")

    def validate(self) -> None:
        """Raise :class:`UsageError` for out-of-range values (before anything is touched)."""
        positive = ["epochs", "n_step", "n_cycles", "rollout_batch_size", "n_batches", "batch_size", "n_test_rollouts", "buffer_size", "hidden", "layers", "torch_threads"]
        for name in positive:
            value = getattr(self, name)
            if value <= 0:
                raise UsageError(f"--{name.replace('_', '-')} must be a positive integer, got {value}")
        if self.replay_k < 0:
            raise UsageError(f"--replay-k must be >= 0, got {self.replay_k}")
        if self.replay_strategy not in STRATEGIES:
            raise UsageError(
                f"unknown --replay-strategy {self.replay_strategy!r}; choose from {', '.join(STRATEGIES)}"
            )
        if self.init not in ("torch", "xavier"):
            raise UsageError(f"--init must be 'torch' or 'xavier', got {self.init!r}")
        if self.matmul_precision not in MATMUL_PRECISIONS:
            raise UsageError(f"--matmul-precision must be one of {', '.join(MATMUL_PRECISIONS)}, "
                             f"got {self.matmul_precision!r}")
        if self.update_kernel not in UPDATE_KERNELS:
            raise UsageError(f"--update-kernel must be one of {', '.join(UPDATE_KERNELS)}, "
                             f"got {self.update_kernel!r}")
        if self.update_kernel == "reference" and self.parallel_update:
            raise UsageError("--update-kernel reference runs in one process; drop --parallel-update")
        if self.vector_mode not in VECTOR_MODES:
            raise UsageError(f"--vector-mode must be one of {', '.join(VECTOR_MODES)}, got {self.vector_mode!r}")
        for name in ("transition_filter", "goal_filter"):
            if getattr(self, name) < 0:
                raise UsageError(f"--{name.replace('_', '-')} must be >= 0 (0: off), got {getattr(self, name)}")
        for name in ("polyak", "random_eps", "target_success", "near_starts", "grasp_starts"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise UsageError(f"--{name.replace('_', '-')} must be in [0, 1]")
        if self.grasp_starts > 0 and self.near_starts <= 0:
            raise UsageError("--grasp-starts is a fraction of the near starts: give --near-starts too")
        if not 0.0 <= self.gamma < 1.0:
            raise UsageError(f"--gamma must be in [0, 1) (0 = 1 - 1/T), got {self.gamma}")
        for name in ("lr_actor", "lr_critic", "norm_eps", "norm_clip", "clip_obs"):
            if getattr(self, name) <= 0:
                raise UsageError(f"--{name.replace('_', '-')} must be positive")
        if not (self.ranker in ("none", "oracle") or self.ranker.startswith("cnn:")):
            raise UsageError(f"unknown --ranker {self.ranker!r}; choose none, oracle or cnn:PATH")
        if not 0 <= self.rank_threshold <= 4:
            raise UsageError(f"--rank-threshold must be a group in 0..4, got {self.rank_threshold}")
        if self.priority == "rank":
            raise UsageError("--priority rank is now --rank-mode soft (with --priority uniform)")
        if self.priority not in PRIORITIES:
            raise UsageError(f"unknown --priority {self.priority!r}; choose from {', '.join(PRIORITIES)}")
        if self.rank_mode not in RANK_MODES:
            raise UsageError(f"unknown --rank-mode {self.rank_mode!r}; choose from {', '.join(RANK_MODES)}")
        if self.rank_mode == "soft" and self.ranker == "none":
            raise UsageError("--rank-mode soft needs a ranker (--ranker oracle or cnn:PATH)")
        weights = _floats(self.rank_weights, "--rank-weights", 5)
        if any(w < 0 for w in weights) or not any(w > 0 for w in weights):
            raise UsageError("--rank-weights must be >= 0 with at least one > 0")
        if self.rank_edges:
            _floats(self.rank_edges, "--rank-edges", 3)
        if self.energy_clip <= 0 or self.energy_temperature <= 0:
            raise UsageError("--energy-clip and --energy-temperature must be positive")
        for name in ("detector_every", "detector_steps", "detector_holdout"):
            if getattr(self, name) <= 0:
                raise UsageError(f"--{name.replace('_', '-')} must be a positive integer, got {getattr(self, name)}")
        if self.detector_lr <= 0 or self.detector_decay < 0 or not 0 <= self.detector_momentum < 1:
            raise UsageError("--detector-lr must be > 0, --detector-decay >= 0, --detector-momentum in [0, 1)")
        if self.detector_online and not self.handle_detector:
            raise UsageError("--detector-online needs --handle-detector PATH")
        if self.noise_eps < 0 or self.action_l2 < 0:
            raise UsageError("--noise-eps and --action-l2 must be >= 0")

    @property
    def variant(self) -> str:
        """The label used to group seeds in plots."""
        return self.label or f"{self.env_id} {self.replay_strategy}"

    @property
    def edges(self) -> tuple[float, ...] | None:
        """``rank_edges`` parsed (None: the ranker's default)."""
        return _floats(self.rank_edges, "--rank-edges", 3) if self.rank_edges else None

    @property
    def weights(self) -> tuple[float, ...]:
        """``rank_weights`` parsed."""
        return _floats(self.rank_weights, "--rank-weights", 5)

    def replace(self, **changes: Any) -> TrainConfig:
        """A copy with ``changes`` applied."""
        return dataclasses.replace(self, **changes)

    def to_json(self, path: Path) -> None:
        """Write the config as JSON (atomically: a kill mid-write leaves the old file)."""
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(dataclasses.asdict(self), indent=2) + "\n")
        tmp.replace(path)

    @classmethod
    def from_json(cls, path: Path) -> TrainConfig:
        """Read a config written by :meth:`to_json` (unknown keys are an error). A config written
        before ``flush_denormal`` existed reads as ``False``: that run's updates were IEEE, so its
        resume stays so. One written before ``rank_mode`` reads ``priority 'rank'`` as
        ``rank_mode 'soft'`` and anything else as ``'filter'``, as those runs sampled."""
        data = json.loads(path.read_text())
        if isinstance(data, dict):
            data.setdefault("flush_denormal", False)
            if "stop_success" in data:  # the field's earlier name
                data["target_success"] = data.pop("stop_success")
            if "rank_mode" not in data:  # written before rank_mode: soft priority was a priority
                data["rank_mode"] = "soft" if data.get("priority") == "rank" else "filter"
                if data.get("priority") == "rank":
                    data["priority"] = "uniform"
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise UsageError(f"{path}: unknown config keys {sorted(unknown)}")
        return cls(**data)


def preset(name: str, env_id: str) -> dict[str, Any]:
    """Field overrides of a named preset for ``env_id``.

    * ``baselines``: OpenAI baselines HER defaults; FetchReach uses ``n_cycles=10`` as there.
    * ``fast``: ``baselines`` with near-object starts (``near_starts=0.5``) on the object tasks
      (:data:`NEAR_START_TASKS`), and with 3-step HER returns (``n_step=3``) on the others. On
      FetchPush, 3-step returns on top of near starts cost episodes to 0.9 (10 seeds a side),
      so the object tasks keep one-step returns (docs/fast.md).
    * ``smoke``: a tiny schedule for smoke tests and the tiny goal env (not for results).
    """
    if name == "baselines":
        return {"n_cycles": 10} if env_id.startswith("FetchReach") else {}
    if name == "fast":
        speedup = {"near_starts": 0.5} if env_id.startswith(NEAR_START_TASKS) else {"n_step": 3}
        return {**preset("baselines", env_id), **speedup}
    if name == "smoke":
        return {"n_cycles": 5, "n_batches": 10, "batch_size": 64, "hidden": 64,
                "n_test_rollouts": 4, "buffer_size": 100_000}
    raise UsageError(f"unknown preset {name!r}; choose from {', '.join(PRESETS)}")


PRESETS = ("baselines", "fast", "smoke")
#: Env ids (prefixes) with a near-object start (``herrank.envs.assist``), which ``fast`` uses.
NEAR_START_TASKS = ("FetchPush", "FetchSlide", "FetchPickAndPlace", "herrank/PointPush")
#: The fields ``--resume`` may change: the schedule's length and pure resource settings (which
#: give the same numbers: threads, the helper process, how the envs are stepped).
RESUME_MAY_CHANGE = ("epochs", "target_success", "torch_threads", "parallel_update", "vector_mode", "fast_env")
