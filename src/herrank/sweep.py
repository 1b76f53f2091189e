"""Sweeps: ``herrank train`` over envs x variants x seeds, on a local process pool or a Ray cluster.

A spec is a TOML file::

    [sweep]
    envs = ["herrank/PointPush-v0"]
    seeds = [0, 1]
    epochs = 3
    flags = "--preset smoke"          # optional: given to every run
    order = "seeds"                  # optional: every variant of a seed first (default "variants")

    [variants]
    her = ""
    rank = "--ranker oracle"

Every run is its own ``herrank train`` process with one torch thread, writing
``RUNS/<env>/<variant>/seed<k>/`` (an env id's ``/`` becomes ``-``). A finished run is skipped,
a partial one resumes from its last checkpoint, and a run whose process dies (a killed worker,
a lost node) is started again and resumes, so its epochs stay contiguous. When a run finishes,
its ``progress.csv`` and ``config.json`` are copied to ``RESULTS/<env>/<variant>/seed<k>/``, a
small tree meant to be committed while ``RUNS`` (checkpoints, buffers) is not.
"""

from __future__ import annotations

import contextlib
import json
import os
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from herrank.errors import UsageError
from herrank.logger import read_progress

BACKENDS = ("local", "ray")
#: Times a run whose process died is started again (it resumes from its checkpoint).
RETRIES = 2


@dataclass(frozen=True)
class Run:
    """One run of a sweep: where it lives and the flags it trains with."""

    env_id: str
    variant: str
    seed: int
    epochs: int
    flags: tuple[str, ...]
    run_dir: Path
    result_dir: Path
    name: str  #: its path below the runs root, e.g. ``FetchPush-v4/her/seed0``

    @property
    def target(self) -> float:
        """The ``--target-success`` its flags give (0.0: none)."""
        value = 0.0
        for i, flag in enumerate(self.flags):
            if flag == "--target-success" and i + 1 < len(self.flags):
                value = float(self.flags[i + 1])
            elif flag.startswith("--target-success="):
                value = float(flag.split("=", 1)[1])
        return value


@dataclass(frozen=True)
class Spec:
    """A parsed sweep spec: the grid and the flags shared by every run."""

    envs: tuple[str, ...]
    seeds: tuple[int, ...]
    epochs: int
    variants: dict[str, tuple[str, ...]]
    flags: tuple[str, ...] = ()
    name: str = "sweep"
    env_in_path: bool = True  #: False: ``RUNS/<variant>/seed<k>`` (one-env layouts of experiments/)
    seed_major: bool = False  #: every variant of a seed before the next seed

    def runs(self, runs_root: Path, results_root: Path) -> list[Run]:
        """Every run of the grid, variant by variant within an env, seeds innermost (or seed by
        seed with ``seed_major``)."""
        out = []
        for env_id in self.envs:
            for variant, vflags in self.variants.items():
                for seed in self.seeds:
                    rel = Path(variant) / f"seed{seed}"
                    if self.env_in_path:
                        rel = env_dir(env_id) / rel
                    out.append(Run(env_id, variant, seed, self.epochs, (*self.flags, *vflags),
                                   runs_root / rel, results_root / rel, rel.as_posix()))
        if self.seed_major:
            out.sort(key=lambda r: (r.env_id, self.seeds.index(r.seed)))
        return out

    def select(self, variants: Sequence[str] | None = None, seeds: Sequence[int] | None = None) -> Spec:
        """The same spec cut to some of its variants and seeds (None: all), in the spec's order,
        so that a slice runs into the very run directories the whole grid would use;
        :class:`UsageError` for a variant or seed the spec does not have."""
        if variants is not None:
            unknown = [v for v in variants if v not in self.variants]
            if unknown:
                raise UsageError(f"{self.name}: no variant {', '.join(map(repr, unknown))} in the spec "
                                 f"(it has {', '.join(self.variants)})")
        if seeds is not None:
            missing = [k for k in seeds if k not in self.seeds]
            if missing:
                raise UsageError(f"{self.name}: seed {', '.join(map(str, missing))} is not in the spec's "
                                 f"seeds {list(self.seeds)}")
        keep = {v: f for v, f in self.variants.items() if variants is None or v in variants}
        return replace(self, variants=keep, seeds=tuple(
            k for k in self.seeds if seeds is None or k in seeds))


def env_dir(env_id: str) -> str:
    """An env id as one path component (``herrank/AuboDoor-v0`` -> ``herrank-AuboDoor-v0``)."""
    return env_id.replace("/", "-")


def load_spec(path: Path, check_env: Callable[[str], None] | None = None,
              check_flags: Callable[[list[str]], None] | None = None) -> Spec:
    """Read and check a TOML spec; :class:`UsageError` on anything a run would trip over later
    (``check_env`` and ``check_flags`` raise it for an unknown env or train flag)."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise UsageError(f"no sweep spec at {path}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UsageError(f"{path}: not valid TOML: {exc}") from None
    unknown = set(data) - {"sweep", "variants"}
    if unknown:
        raise UsageError(f"{path}: unknown tables {sorted(unknown)}; a spec has [sweep] and [variants]")
    s = data.get("sweep", {})
    extra = set(s) - {"envs", "seeds", "epochs", "flags", "order"}
    if extra:
        raise UsageError(f"{path}: unknown [sweep] keys {sorted(extra)}")
    envs, seeds, epochs = s.get("envs", []), s.get("seeds", []), s.get("epochs")
    if not (isinstance(envs, list) and all(isinstance(e, str) for e in envs)):
        raise UsageError(f"{path}: [sweep] envs must be a list of env ids")
    if not (isinstance(seeds, list) and all(isinstance(k, int) and k >= 0 for k in seeds)):
        raise UsageError(f"{path}: [sweep] seeds must be a list of non-negative integers")
    if not isinstance(epochs, int) or epochs <= 0:
        raise UsageError(f"{path}: [sweep] epochs must be a positive integer, got {epochs!r}")
    variants_raw = data.get("variants", {"ddpg-her": ""})
    if not all(isinstance(v, str) for v in variants_raw.values()):
        raise UsageError(f"{path}: each [variants] entry is a string of train flags")
    if not envs or not seeds or not variants_raw:
        raise UsageError(f"{path}: the grid is empty (envs x variants x seeds = "
                         f"{len(envs)} x {len(variants_raw)} x {len(seeds)})")
    if len(set(seeds)) != len(seeds) or len(set(envs)) != len(envs):
        raise UsageError(f"{path}: envs and seeds must not repeat")
    order = s.get("order", "variants")
    if order not in ("variants", "seeds"):
        raise UsageError(f"{path}: [sweep] order must be 'variants' (each variant's seeds in turn) or "
                         f"'seeds' (every variant of a seed before the next seed), got {order!r}")
    common = tuple(shlex.split(str(s.get("flags", ""))))
    variants = {name: tuple(shlex.split(v)) for name, v in variants_raw.items()}
    owned = {"--env", "--seed", "--epochs", "--run-dir", "--resume", "--force", "--label"}
    for name, flags in {"flags": common, **variants}.items():
        clash = owned & {f.split("=")[0] for f in flags}
        if clash:
            raise UsageError(f"{path}: {name!r} sets {sorted(clash)}; the sweep sets those itself")
        if not name.replace("-", "").replace("_", "").isalnum():
            raise UsageError(f"{path}: variant name {name!r} must be letters, digits, - or _")
    for env_id in envs:
        if check_env is not None:
            check_env(env_id)
    if check_flags is not None:  # per env: a preset's fields depend on the env (near starts)
        for env_id in envs:
            for name, flags in variants.items():
                try:
                    check_flags([*common, "--env", env_id, *flags])
                except UsageError as exc:
                    raise UsageError(f"{path}: variant {name!r} on {env_id}: {exc}") from None
    return Spec(tuple(envs), tuple(seeds), epochs, variants, common, Path(path).stem,
                seed_major=order == "seeds")


# ------------------------------------------------------------------ one run
def run_done(run_dir: Path, epochs: int, target: float = 0.0) -> bool:
    """True when the run has logged ``epochs`` epochs, or stopped at a ``--target-success`` of
    at least ``target`` (it wrote ``target.json``). A run stopped at a lower level than a spec
    now asks for (a screen to 0.5 raised to 0.9) is not done: it resumes with the new target."""
    hit = run_dir / "target.json"
    if hit.exists():
        try:
            reached_level = float(json.loads(hit.read_text()).get("target_success", target))
        except (ValueError, AttributeError):
            reached_level = target
        if reached_level >= target:
            return True
    rows = read_progress(run_dir / "progress.csv")
    return bool(rows) and int(rows[-1]["epoch"]) >= epochs


def train_cmd(run: Run, threads: int = 1) -> list[str]:
    """The ``herrank train`` command of ``run``: ``--resume`` when it has a checkpoint."""
    base = [sys.executable, "-m", "herrank.cli", "train", "--no-progress", "--torch-threads", str(threads)]
    if (run.run_dir / "checkpoints" / "state.pt").exists():
        target = ["--target-success", str(run.target)] if run.target else []
        return [*base, "--resume", str(run.run_dir), "--epochs", str(run.epochs), *target]
    return [*base, "--env", run.env_id, "--epochs", str(run.epochs), "--seed", str(run.seed),
            "--run-dir", str(run.run_dir), "--force", *run.flags, "--label", run.variant]


def collect(run_dir: Path, dest: Path) -> None:
    """Copy a run's CSV and config to the results tree, never replacing a longer CSV there
    (a run restarted after ``RUNS`` was lost must not overwrite a longer committed result)."""
    src_rows, dest_rows = read_progress(run_dir / "progress.csv"), read_progress(dest / "progress.csv")
    if not src_rows or (dest_rows and len(src_rows) < len(dest_rows)):
        return
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("progress.csv", "config.json", "target.json"):
        if (run_dir / name).exists():
            shutil.copy2(run_dir / name, dest / name)


def execute(run: Run, threads: int = 1, retries: int = RETRIES) -> int:
    """Train ``run`` to its epochs in a child process, starting it again (it resumes) when the
    process dies of a signal; the child's pid is in ``RUN_DIR/train.pid`` while it runs.
    Returns the last exit code (0: done)."""
    run.run_dir.mkdir(parents=True, exist_ok=True)
    rc = 0
    for attempt in range(retries + 1):
        if run_done(run.run_dir, run.epochs, run.target):
            rc = 0
            break
        with open(run.run_dir / "train.log", "a") as log:
            log.write(f"[sweep] attempt {attempt + 1}: {shlex.join(train_cmd(run, threads))}\n")
            log.flush()
            env = {**os.environ, "OMP_NUM_THREADS": str(threads)}  # one core's worth, on any node
            proc = subprocess.Popen(train_cmd(run, threads), stdout=log, stderr=subprocess.STDOUT, env=env)
            (run.run_dir / "train.pid").write_text(f"{proc.pid}\n")
            try:
                rc = proc.wait()
            except BaseException:
                proc.send_signal(signal.SIGINT)
                proc.wait()
                raise
            finally:
                (run.run_dir / "train.pid").unlink(missing_ok=True)
        if rc >= 0:  # exited by itself: done, or an error a retry would repeat
            break
    collect(run.run_dir, run.result_dir)
    return rc


# ------------------------------------------------------------------ backends
@dataclass
class Tally:
    """Runs done, running and failed, for the progress bar and the exit code."""

    total: int
    skipped: int = 0
    done: int = 0
    failed: list[str] = field(default_factory=list)
    running: set[str] = field(default_factory=set)

    def postfix(self) -> dict[str, int]:
        """The progress bar's counters."""
        return {"done": self.done + self.skipped, "running": len(self.running), "failed": len(self.failed)}


def _local(todo: list[Run], workers: int, threads: int, tally: Tally,
           update: Callable[[], None]) -> None:
    """A pool of ``workers`` threads, each running one ``execute`` at a time (the training itself
    is a child process, so threads suffice)."""
    from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait

    pool = ThreadPoolExecutor(max_workers=workers)
    pending: dict[Future[int], Run] = {}
    queue = iter(todo)
    try:
        for run in queue:
            pending[pool.submit(execute, run, threads)] = run
            tally.running.add(run.name)
            if len(pending) >= workers:
                break
        update()
        while pending:
            finished, _ = wait(pending, timeout=5, return_when=FIRST_COMPLETED)
            for fut in finished:
                run = pending.pop(fut)
                _settle(tally, run, fut.result())
                nxt = next(queue, None)
                if nxt is not None:
                    pending[pool.submit(execute, nxt, threads)] = nxt
                    tally.running.add(nxt.name)
            for run in pending.values():  # partial CSVs can be committed as the sweep goes on
                collect(run.run_dir, run.result_dir)
            update()
    except KeyboardInterrupt:  # stop the children too (a terminal's Ctrl-C reaches them anyway)
        for run in pending.values():
            _interrupt(run)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _interrupt(run: Run) -> None:
    with contextlib.suppress(OSError, ValueError):
        os.kill(int((run.run_dir / "train.pid").read_text()), signal.SIGINT)


def _settle(tally: Tally, run: Run, rc: int) -> None:
    tally.running.discard(run.name)
    if rc == 0:
        tally.done += 1
    else:
        tally.failed.append(f"{run.name} (exit {rc}; log {run.run_dir / 'train.log'})")


def _ray(todo: list[Run], address: str | None, threads: int, tally: Tally,
         update: Callable[[], None]) -> None:
    """Each run a Ray task of 1 CPU; a task whose worker dies is retried by Ray and resumes."""
    ray = connect_ray(address)
    task = ray.remote(num_cpus=1, max_retries=RETRIES)(execute)
    refs = {task.remote(run, threads, RETRIES): run for run in todo}
    tally.running.update(run.name for run in todo)
    update()
    try:
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1, timeout=5)
            for ref in ready:
                run = refs.pop(ref)
                try:
                    rc = int(ray.get(ref))
                except Exception as exc:  # noqa: BLE001 - a task that failed for good
                    rc = -1
                    print(f"[sweep] {run.name}: {type(exc).__name__}: {exc}", file=sys.stderr)
                _settle(tally, run, rc)
            update()
    except KeyboardInterrupt:
        for ref in refs:
            ray.cancel(ref)
        raise


def connect_ray(address: str | None) -> Any:  # noqa: ANN401 - the ray module
    """``ray.init`` on ``address`` (``auto``, ``HOST:PORT``), or a local instance when None;
    :class:`UsageError` when Ray is missing or the cluster cannot be reached."""
    try:
        import ray
    except ImportError:
        raise UsageError("--backend ray needs Ray: pip install 'herrank[cluster]'") from None
    if address not in (None, "auto", "local") and not address.startswith("ray://"):
        host, _, port = address.rpartition(":")
        try:
            socket.create_connection((host or "127.0.0.1", int(port)), timeout=3).close()
        except (OSError, ValueError) as exc:  # Ray itself would retry for minutes
            raise UsageError(f"cannot reach a Ray cluster at {address!r}: {exc}") from None
    if not ray.is_initialized():
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False,
                     configure_logging=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise UsageError(f"cannot reach a Ray cluster at {address!r}: {exc}") from None
    return ray


def run_sweep(spec: Spec, runs_root: Path, results_root: Path, backend: str = "local",
              workers: int | None = None, address: str | None = None, threads: int = 1,
              progress: bool = True) -> Tally:
    """Run every unfinished run of ``spec``; the tally says what happened (``failed`` empty:
    the sweep is complete). Ctrl-C stops the runs (each resumes on the next invocation)."""
    from tqdm import tqdm

    if backend not in BACKENDS:
        raise UsageError(f"unknown --backend {backend!r}; choose from {', '.join(BACKENDS)}")
    runs = spec.runs(runs_root, results_root)
    tally = Tally(total=len(runs))
    todo = []
    for run in runs:
        if run_done(run.run_dir, run.epochs, run.target) or (
                not run.run_dir.exists() and run_done(run.result_dir, run.epochs, run.target)):
            collect(run.run_dir, run.result_dir)
            tally.skipped += 1
            if not progress:
                print(f"[sweep] skip {run.name}: finished", flush=True)
        else:
            todo.append(run)
    if backend == "ray":
        connect_ray(address)  # an unreachable cluster fails before anything starts
    bar = tqdm(total=len(runs), initial=tally.skipped, desc=f"sweep {spec.name}", unit="run",
               disable=not progress, dynamic_ncols=True)

    def update() -> None:
        bar.n = tally.skipped + tally.done + len(tally.failed)
        bar.set_postfix(tally.postfix())
        bar.refresh()

    try:
        if todo and backend == "local":
            _local(todo, workers or max(1, len(os.sched_getaffinity(0))), threads, tally, update)
        elif todo:
            _ray(todo, address, threads, tally, update)
    finally:
        bar.close()
    return tally

