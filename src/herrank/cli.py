"""The ``herrank`` command: train, sweep, report, eval, plot, record, dataset and fit-cnn."""

from __future__ import annotations

import argparse
import atexit
import contextlib
import dataclasses
import gc
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from herrank.config import PRESETS, RESUME_MAY_CHANGE, TrainConfig, preset
from herrank.errors import UsageError

if TYPE_CHECKING:
    from herrank.plot import PlotProcess
    from herrank.sweep import Run


class _Parser(argparse.ArgumentParser):
    """argparse that reports errors in one line and exits with code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _positive_int(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def _threads(text: str) -> int | str:
    if text == "auto":
        return text
    return _positive_int(text)


def auto_threads(given: dict, cores: int) -> tuple[dict, str]:
    """The fields ``--torch-threads auto`` sets for ``cores`` usable cores (never those given
    explicitly), and the line that says so. From CPU affinity only, never from the load."""
    if cores < 2 or given.get("update_kernel") == "reference" or {"parallel_update", "vector_mode"} & set(given):
        return {"torch_threads": 1}, f"--torch-threads auto: {cores} usable core(s): 1 torch thread"
    return ({"torch_threads": 1, "parallel_update": True, "vector_mode": "episodes"},
            f"--torch-threads auto: {cores} usable cores: --parallel-update --vector-mode episodes, "
            "1 torch thread in each process (the same numbers as one thread alone)")


def _add_config_flags(p: argparse.ArgumentParser) -> None:
    group = p.add_argument_group("config (defaults: the baselines preset)")
    for f in dataclasses.fields(TrainConfig):
        flag = "--" + f.metadata.get("cli", f.name).replace("_", "-")
        kw: dict = {"dest": f.name, "help": f"{f.metadata['help']} (default: {f.default})",
                    "default": argparse.SUPPRESS}
        if f.type in ("bool", bool):
            kw["action"] = argparse.BooleanOptionalAction
        else:
            kw["type"] = {"int": int, "float": float, "str": str}[str(f.type)]
            kw["metavar"] = f.name.upper() if f.type != "str" else "STR"
        if f.name == "torch_threads":
            kw.update(type=_threads, metavar="N|auto",
                      help="torch threads for updates, or 'auto' (the default of a new run): the fastest "
                      "exact setting for the cores this process may use (with 2 or more: "
                      "--parallel-update --vector-mode episodes, one thread each; pin side-by-side runs "
                      "to a core each, e.g. with taskset, and a sweep gives each run one core)")
        group.add_argument(flag, **kw)


def build_parser() -> argparse.ArgumentParser:
    """The full CLI parser."""
    parser = _Parser(prog="herrank", description=__doc__ + " Run 'herrank CMD --help' for details.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    t = sub.add_parser("train", help="train DDPG + HER on a goal env",
                       description="Train DDPG + HER. Logs go to RUN_DIR/progress.csv and "
                       "RUN_DIR/tb (TensorBoard); checkpoints to RUN_DIR/checkpoints; a learning "
                       "curve to RUN_DIR/learning_curve.png.")
    t.add_argument("--run-dir", type=Path, help="output directory (required unless --resume)")
    t.add_argument("--resume", type=Path, metavar="RUN_DIR",
                   help="continue the run in RUN_DIR from its last completed epoch; only "
                   + ", ".join("--" + f.replace("_", "-") for f in RESUME_MAY_CHANGE)
                   + " may change (the length, and how the run uses the cores: none of them "
                   "changes the numbers)")
    t.add_argument("--force", action="store_true", help="replace a run already in --run-dir")
    t.add_argument("--preset", choices=PRESETS, default="baselines",
                   help="named defaults, applied before explicit flags: baselines (OpenAI "
                        "baselines' HER, the default); fast (baselines + --near-starts 0.5 on the "
                        "object tasks, + --n-step 3 on the others; docs/fast.md); smoke (tiny, "
                        "for smoke tests)")
    t.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    t.add_argument("--no-tensorboard", action="store_true", help="skip TensorBoard event files")
    _add_config_flags(t)
    t.set_defaults(func=_cmd_train)

    e = sub.add_parser("eval", help="evaluate a run's policy; prints JSON",
                       description="Run deterministic episodes with a run's best (or last) policy "
                       "and print JSON with success_rate and mean_return.")
    e.add_argument("--run-dir", type=Path, required=True)
    e.add_argument("--episodes", type=_positive_int, default=100)
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--which", choices=("best", "last"), default="best")
    e.set_defaults(func=_cmd_eval)

    pl = sub.add_parser("plot", help="plot learning curves of runs",
                        description="Test success against training episodes. Runs with the same "
                        "variant label (config 'label', else env and strategy) are seeds of one "
                        "curve: median line and interquartile band.")
    pl.add_argument("runs", nargs="+", type=Path, metavar="RUN_DIR")
    pl.add_argument("--out", type=Path, required=True, metavar="FILE.png")
    pl.add_argument("--metric", default="test/success_rate")
    pl.add_argument("--title", default=None)
    pl.add_argument("--smooth", type=_positive_int, default=1, help="moving-average window (epochs)")
    pl.set_defaults(func=_cmd_plot)

    try:
        from herrank import record
    except ImportError:  # the door env's recorder is optional
        record = None  # type: ignore[assignment]
    if record is not None:
        record.add_parser(sub)
    sw = sub.add_parser("sweep", help="run herrank train over envs x variants x seeds",
                        description="Run every run of a TOML sweep spec ([sweep] envs, seeds, epochs, "
                        "flags; [variants] name = \"train flags\") into RUNS/<env>/<variant>/seed<k>/, "
                        "skipping finished runs, resuming partial ones and restarting runs whose "
                        "process died. Finished runs' progress.csv and config.json are copied to "
                        "--results. Ctrl-C stops; run the same command again to pick up.")
    sw.add_argument("spec", type=Path, metavar="SPEC.toml")
    sw.add_argument("--out", type=Path, required=True, metavar="RUNS", help="root of the run directories "
                    "(with --backend ray: a path every node shares)")
    sw.add_argument("--results", type=Path, default=None,
                    help="where finished runs' small files go (default: benchmarks/results/sweeps/<spec name>)")
    sw.add_argument("--backend", choices=("local", "ray"), default="local",
                    help="local: a process pool on this machine (default); ray: one Ray task of 1 CPU "
                    "per run on an existing cluster (--address) or a local Ray instance")
    sw.add_argument("--address", default=None, help="Ray cluster: 'auto' or HOST:PORT (default: start a "
                    "local instance)")
    sw.add_argument("--workers", type=_positive_int, default=None,
                    help="local: runs at a time (default: the cores this process may use)")
    sw.add_argument("--torch-threads", type=_positive_int, default=1, help="torch threads per run")
    sw.add_argument("--only-variants", nargs="+", default=None, metavar="NAME",
                    help="run only these of the spec's variants (a slice of the grid, into the same run "
                    "directories; the rest are left for a later invocation)")
    sw.add_argument("--only-seeds", nargs="+", type=int, default=None, metavar="K",
                    help="run only these of the spec's seeds")
    sw.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    sw.set_defaults(func=_cmd_sweep)
    rp = sub.add_parser("report", help="tables, JSON and figures of every run below some directories",
                        description="Compare the variants of every env found below RUNS (run directories "
                        "with progress.csv and config.json; the variant is the run's --label) against "
                        "DDPG+HER: episodes to each level (median curve, per-seed median and IQR, IQM with "
                        "stratified-bootstrap 95 %% CIs, the ratio and its interval), success at fixed "
                        "episode budgets, and the paper's claim. Writes DIR/results.md, DIR/summary.json, "
                        "DIR/<env>.png and DIR/panels.png (the paper's four-panel layout).")
    rp.add_argument("runs", type=Path, nargs="+", metavar="RUNS", help="directories to search for runs")
    rp.add_argument("--out", type=Path, required=True, metavar="DIR")
    rp.add_argument("--variants", nargs="+", default=None, help="only these variant labels")
    rp.add_argument("--reference", default=None,
                    help="the variant the ratios are against (default: ddpg-her, else her)")
    rp.add_argument("--levels", type=float, nargs="+", default=[0.5, 0.9], help="success levels (default: 0.5 0.9)")
    rp.add_argument("--budgets", type=_positive_int, nargs="+", default=None,
                    help="episode budgets for success at fixed budgets (default: 1/3, 2/3 and all of each "
                    "env's horizon)")
    rp.add_argument("--reps", type=_positive_int, default=5000,
                    help="bootstrap repetitions of each 95 %% interval (default: 5000)")
    rp.set_defaults(func=_cmd_report)
    from herrank.vision.cli import add_parsers

    add_parsers(sub)
    return parser


def _given_fields(args: argparse.Namespace) -> dict:
    """The config fields set on the command line."""
    return {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig) if hasattr(args, f.name)}


def _new_config(preset_name: str, given: dict) -> TrainConfig:
    """A new run's config: the preset for its env, then the flags given."""
    return TrainConfig(**{**preset(preset_name, given.get("env_id", TrainConfig.env_id)), **given})


def _cmd_train(args: argparse.Namespace) -> int:
    gc.freeze()  # see below
    from herrank.plot import PlotProcess

    # The closing plot's process is forked now, before torch is imported here, and imports
    # matplotlib on the other core meanwhile.
    with PlotProcess() as plotter:
        return _train(args, plotter)


def _train(args: argparse.Namespace, plotter: PlotProcess) -> int:
    from herrank.train import Trainer

    given = _given_fields(args)
    line = None
    if given.get("torch_threads") == "auto" or (args.resume is None and "torch_threads" not in given):
        given.pop("torch_threads", None)
        fields, line = auto_threads(given, len(os.sched_getaffinity(0)))
        given.update({k: v for k, v in fields.items() if k not in given})
    if args.resume is not None:
        extra = set(given) - set(RESUME_MAY_CHANGE)
        if extra:
            raise UsageError("--resume continues a run as configured; only "
                             f"{', '.join('--' + f.replace('_', '-') for f in RESUME_MAY_CHANGE)} "
                             f"may change (got {sorted(extra)})")
        cfg = TrainConfig.from_json(args.resume / "config.json") if (args.resume / "config.json").is_file() else None
        if cfg is None:
            raise UsageError(f"cannot resume: {args.resume} holds no herrank run (no config.json)")
        cfg = cfg.replace(**given)
        run_dir = args.resume
    else:
        if args.run_dir is None:
            raise UsageError("--run-dir is required (or --resume RUN_DIR)")
        cfg = _new_config(args.preset, given)
        run_dir = args.run_dir
    from herrank.core.runtime import skip_dynamo_wrappers

    skip_dynamo_wrappers()  # this process never compiles: save importing torch._dynamo
    trainer = Trainer(cfg, run_dir, resume=args.resume is not None, force=args.force,
                      progress=not args.no_progress, tensorboard=not args.no_tensorboard)
    # The modules and objects of imports and set-up (torch's alone are some 10^5) live as long
    # as the process: out of the collector's generations, every later full collection, and the
    # one at exit, skips them (benchmarks/gc_time.py).
    gc.freeze()
    if line is not None:  # said once the run is set up, so that a bad flag still gives one line
        print(f"[herrank] {line}", file=sys.stderr)
    row = trainer.run()
    out = plotter.plot_runs([run_dir], Path(run_dir) / "learning_curve.png", title=cfg.variant)
    print(f"[herrank] epoch {int(row.get('epoch', trainer.epoch))}: test success "
          f"{row.get('test/success_rate', float('nan')):.3f}; curve at {out}", file=sys.stderr)
    return 0


def _train_config(flags: list[str]) -> TrainConfig:
    """The config ``herrank train`` would make of ``flags``; UsageError unless it accepts them
    (and they make a valid config)."""
    import contextlib
    import io

    err = io.StringIO()
    parser = build_parser()
    try:
        with contextlib.redirect_stderr(err):
            ns = parser.parse_args(["train", "--run-dir", "x", *flags])
    except SystemExit:
        raise UsageError(" ".join(err.getvalue().split()).removeprefix("herrank train: error: ")) from None
    given = _given_fields(ns)
    if given.get("torch_threads") == "auto":
        given.pop("torch_threads")
    cfg = _new_config(ns.preset, given)
    cfg.validate()
    return cfg


def _check_train_flags(flags: list[str]) -> None:
    """UsageError unless ``herrank train`` accepts ``flags`` (and they make a valid config)."""
    _train_config(flags)


def _check_resumable(runs: Sequence[Run]) -> None:
    """UsageError when a run the sweep would resume (it has a checkpoint) was made with other
    settings than the spec's flags give now (an edited spec, or a preset that changed), since a
    resume keeps the run's own config: the run directory is left as it is."""
    from herrank.sweep import run_done

    for run in runs:
        path = run.run_dir / "config.json"
        if (not (run.run_dir / "checkpoints" / "state.pt").exists() or not path.is_file()
                or run_done(run.run_dir, run.epochs, run.target)):  # a finished run is only skipped
            continue
        have = dataclasses.asdict(TrainConfig.from_json(path))
        want = dataclasses.asdict(_train_config(["--env", run.env_id, "--seed", str(run.seed), *run.flags]))
        differ = sorted(k for k in want if k not in (*RESUME_MAY_CHANGE, "label") and have.get(k) != want[k])
        if differ:
            shown = ", ".join(f"{k} {have.get(k)!r} (spec: {want[k]!r})" for k in differ)
            raise UsageError(f"{run.run_dir} was made with other settings than the spec gives: {shown}; "
                             "move it away (or pass another --out) to start it afresh")


def _cmd_sweep(args: argparse.Namespace) -> int:
    from herrank.envs.make import check_env_id
    from herrank.sweep import load_spec, run_sweep

    spec = load_spec(args.spec, check_env=check_env_id, check_flags=_check_train_flags).select(
        args.only_variants, args.only_seeds)
    results = args.results or Path("benchmarks/results/sweeps") / spec.name
    _check_resumable(spec.runs(args.out, results))
    tally = run_sweep(spec, args.out, results, backend=args.backend, workers=args.workers,
                      address=args.address, threads=args.torch_threads, progress=not args.no_progress)
    print(f"[herrank] sweep {spec.name}: {tally.total} runs, {tally.skipped} already done, "
          f"{tally.done} finished now, {len(tally.failed)} failed; results in {results}", file=sys.stderr)
    for line in tally.failed:
        print(f"[herrank] failed: {line}", file=sys.stderr)
    return 1 if tally.failed else 0


def _cmd_report(args: argparse.Namespace) -> int:
    from herrank.report import write_report

    if not all(0 < lv <= 1 for lv in args.levels):
        raise UsageError(f"--levels must lie in (0, 1], got {args.levels}")
    summary = write_report(args.runs, args.out, args.variants, args.reference, tuple(args.levels),
                           None if args.budgets is None else tuple(args.budgets), reps=args.reps)
    n = {e: sum(len(v["seeds"]) for v in s["variants"].values()) for e, s in summary["envs"].items()}
    print(f"[herrank] report of {sum(n.values())} runs over {len(n)} envs: {args.out / 'results.md'}",
          file=sys.stderr)
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from herrank.evaluate import main_json

    print(main_json(str(args.run_dir), args.episodes, args.seed, args.which))
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from herrank.plot import plot_runs

    out = plot_runs(args.runs, args.out, metric=args.metric, title=args.title, smooth=args.smooth)
    print(out)
    return 0


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


@contextlib.contextmanager
def _stop_on_signals() -> Iterator[None]:
    """SIGINT and SIGTERM stop a command the way Ctrl-C does (the last epoch's checkpoint stands),
    also where the process was started with SIGINT ignored, as a non-interactive shell starts its
    background jobs; a sweep stops its runs with SIGINT. The old handlers come back afterwards."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    from herrank.core.io import STOP_SIGNALS

    old = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        for s, h in old.items():
            if h is not None:  # None: set outside Python, nothing to put back
                signal.signal(s, h)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; bad input gives one line on stderr and exit code 2; SIGINT or SIGTERM stops
    with exit code 130 (resume with the same command, or ``--resume``)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with _stop_on_signals():
            return int(args.func(args))
    except UsageError as exc:
        message = " ".join(str(exc).split())  # always one line
        print(f"herrank {args.command}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        hint = "run the same command again" if args.command == "sweep" else "resume with --resume"
        print(f"herrank: interrupted; {hint}", file=sys.stderr)
        return 130


def run(argv: Sequence[str] | None = None) -> NoReturn:
    """The ``herrank`` command (and ``python -m herrank.cli``): :func:`main`, then exit.

    Once :func:`main` has returned, every file it wrote is closed and every process it started
    has stopped. What is left of a normal exit is Python's teardown of the interpreter: it frees
    every module and object (some 10^5 once torch is imported), a part of every process that a
    sweep's runs and the CLI tests pay each time (``benchmarks/archive/startup_vs_commit.py``
    measures it with the rest of start-up). So this runs the ``atexit`` handlers
    and flushes stdout and stderr, as that teardown would, and then ends the process with
    ``os._exit``. If a non-daemon thread is still running (which a normal exit waits for), or
    :func:`main` raised, the exit is Python's usual one.
    """
    code = main(argv)
    if any(t is not threading.main_thread() and not t.daemon for t in threading.enumerate()):
        sys.exit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):  # closed or broken: nothing left to save
            stream.flush()
    os._exit(code)


if __name__ == "__main__":
    run()
