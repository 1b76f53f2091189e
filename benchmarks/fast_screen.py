"""The `fast` preset's screen on FetchPush-v4: episodes and wall-clock to a 5-epoch mean test
success of 0.5, per screened configuration, against the baselines preset.

Screened runs come from ``herrank sweep specs/fast-screen-*.toml`` (each stops at 0.5 with
``--target-success 0.5``, or is censored at its epoch cap); their CSVs are committed under
``benchmarks/results/screen/<screen>/FetchPush-v4/<variant>/seed<k>/``. The baselines
reference is the ten committed baselines-faithful FetchPush seeds (episodes) and, for minutes,
the seconds per epoch of a baselines run measured on this host beside a screened run
(``specs/fast-screen-timing.toml``, results in ``screen/timing``), since the committed seeds
ran on other hosts and loads.

    python benchmarks/fast_screen.py                 # table, JSON, plot and docs/fast.md
    python benchmarks/fast_screen.py --measure-sb3   # first time the SB3 peer on this host

Writes ``benchmarks/results/screen/screen.json``, ``screen.png`` and the generated block of
``docs/fast.md``. Every figure is computed with :mod:`herrank.stats` from the CSVs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RES = HERE / "results"
SCREEN = RES / "screen"
ENV = "FetchPush-v4"
LEVEL = 0.5
#: SB3 speed of the issue's reference host (steps/s); normalised minutes = minutes x (SB3 here / this).
SB3_REFERENCE = 130.0
#: Fields that say how a run was executed or named, not what it learns.
NOT_LEARNING = {"seed", "epochs", "label", "target_success", "torch_threads", "parallel_update",
                "vector_mode", "fast_env", "save_buffer", "env_id", "log_episodes"}

sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT / "src"))

from herrank import stats  # noqa: E402
from herrank.config import TrainConfig, preset  # noqa: E402


def changes(config: dict[str, Any]) -> str:
    """What a run's config changes from the baselines preset, as flags."""
    base = dataclasses.asdict(TrainConfig(env_id=ENV).replace(**preset("baselines", ENV)))
    diff = [f"--{k.replace('_', '-')} {v}" for k, v in config.items()
            if k not in NOT_LEARNING and k in base and base[k] != v]
    return " ".join(diff) or "(baselines)"


def seed_dirs(variant_dir: Path) -> list[Path]:
    """The seed directories of one screened variant, in seed order."""
    return sorted((d for d in variant_dir.glob("seed*") if (d / "progress.csv").exists()),
                  key=lambda d: int(d.name.removeprefix("seed")))


def median_epoch_s(runs: list[stats.Run]) -> float:
    """Median seconds per epoch over every epoch of ``runs``."""
    return float(np.median(np.concatenate([r.epoch_seconds() for r in runs])))


def timed_epoch_s(variant: str, root: Path = SCREEN / "timing" / ENV) -> float | None:
    """Median seconds per epoch of ``variant``'s timing run under ``root`` (by default
    specs/fast-screen-timing.toml's)."""
    dirs = sorted((root / variant).glob("seed*"))
    return median_epoch_s([stats.load_run(d) for d in dirs]) if dirs else None


def dress_curve_axes(axes: Any, levels: tuple[float, ...], minutes_label: str, title: str) -> None:  # noqa: ANN401
    """The two panels of a success curve, against episodes and against minutes: labels and the
    levels' guide lines."""
    for ax, xl in zip(axes, ("training episodes", minutes_label), strict=True):
        for level in levels:
            ax.axhline(level, color="grey", lw=0.8, ls=":")
        ax.set_xlabel(xl)
        ax.set_ylabel("test success, 5-epoch mean (median, IQR)")
        ax.set_title(title)


def reference() -> dict[str, Any]:
    """The baselines preset: the ten committed seeds' episodes to the level, and this host's
    measured seconds per epoch."""
    from summarize import pooled_push

    runs = pooled_push()
    reach = [stats.first_reach(r, LEVEL) for r in runs]
    timing = sorted(SCREEN.glob(f"timing/{ENV}/baselines/seed*"))
    epoch_s = timed_epoch_s("baselines")
    return {"runs": len(runs), "episodes": [r.episodes for r in reach], "censored": [r.censored for r in reach],
            "epoch_s_here": epoch_s, "timing_runs": [d.relative_to(ROOT).as_posix() for d in timing]}


def screened(ref: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per screened configuration."""
    rows = []
    ref_ep = np.array(ref["episodes"], float)
    for vdir in sorted(SCREEN.glob(f"*/{ENV}/*")):
        if vdir.parent.parent.name == "timing":
            continue
        dirs = seed_dirs(vdir)
        if not dirs:
            continue
        runs = [stats.load_run(d) for d in dirs]
        cfg = json.loads((dirs[0] / "config.json").read_text())
        cap = int(cfg["epochs"]) * int(cfg["n_cycles"]) * int(cfg["rollout_batch_size"])
        seeds = []
        for d, r in zip(dirs, runs, strict=True):
            reach = stats.first_reach(r, LEVEL, horizon=cap)
            done = reach.censored is False or int(r.episodes[-1]) >= cap
            idx = (reach.epoch or len(r)) - 1
            seeds.append({"seed": d.name, "episodes": reach.episodes, "censored": reach.censored,
                          "finished": bool(done), "minutes": float(r.wall_s[idx]) / 60,
                          "epoch_s": float(np.median(r.epoch_seconds())), "epochs_logged": len(r)})
        fin = [s for s in seeds if s["finished"]]
        row: dict[str, Any] = {"screen": vdir.parent.parent.name, "variant": vdir.name, "changes": changes(cfg),
                               "episodes_cap": cap, "seeds": seeds}
        if len(fin) >= 2 and not all(x["censored"] for x in fin):  # all at the cap: nothing to compare
            ep = np.array([s["episodes"] for s in fin], float)
            mins = np.array([s["minutes"] for s in fin], float)
            row["episodes_iqm"] = dataclasses.asdict(stats.iqm_ci(ep))
            row["minutes_iqm"] = dataclasses.asdict(stats.iqm_ci(mins))
            # one horizon for both sides (herrank.stats' rule): the baselines seeds censored at this cap
            ref_cap = np.minimum(ref_ep, cap)
            row["baselines_at_cap_iqm"] = dataclasses.asdict(stats.iqm_ci(ref_cap))
            row["episode_ratio"] = dataclasses.asdict(stats.ratio_ci(ref_cap, ep))
            timed = timed_epoch_s(vdir.name)
            if ref["epoch_s_here"] and timed:
                # both sides' episodes at their epoch cost measured under the same load
                row["timed_epoch_s"] = timed
                row["timed_minutes_iqm"] = dataclasses.asdict(stats.iqm_ci(ep * timed / 100 / 60))
                row["minute_ratio"] = dataclasses.asdict(
                    stats.ratio_ci(ref_cap * ref["epoch_s_here"] / 100 / 60, ep * timed / 100 / 60))
        rows.append(row)
    return rows


def measure_sb3(cycles: int) -> dict[str, Any]:
    """The throughput benchmark's SB3 peer (fair DDPG + HER, 2 threads) on this host."""
    from throughput import bench_sb3

    os.environ.setdefault("OMP_NUM_THREADS", "2")
    r = bench_sb3(cycles, threads=2)
    return {"steps_per_s": r["steps_per_s"], "cycles": cycles, "threads": 2, "measured_unix": time.time(),
            "host": {"cpu": platform.processor() or platform.machine(),
                     "load_avg_1min": os.getloadavg()[0]},
            "command": f"python benchmarks/fast_screen.py --measure-sb3 --sb3-cycles {cycles}"}


def plot(rows: list[dict[str, Any]], ref: dict[str, Any], out: Path) -> None:
    """Median and IQR of the smoothed success of each screened variant, per episode and per
    minute (epochs x each configuration's epoch cost timed under one load), beside the baselines
    seeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from summarize import pooled_push

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))

    def band(runs: list[stats.Run], label: str, per_epoch_min: float | None) -> None:
        n = max(len(r) for r in runs)
        curves = np.full((len(runs), n), np.nan)
        for i, r in enumerate(runs):
            s = [float(x) for x in stats.smoothed(r)]
            curves[i, :len(s)] = s
            curves[i, len(s):] = s[-1] if r.episodes[-1] < n * 100 else np.nan  # a stopped run holds its level
        med, lo, hi = (np.nanpercentile(curves, q, axis=0) for q in (50, 25, 75))
        ep = np.arange(1, n + 1) * int(runs[0].episodes[0])
        minutes = (np.arange(1, n + 1) * per_epoch_min if per_epoch_min is not None else
                   np.nanmedian([np.pad(r.wall_s, (0, n - len(r)), constant_values=np.nan) for r in runs], 0) / 60)
        for ax, x in zip(axes, (ep, minutes), strict=True):
            (line,) = ax.plot(x, med, label=label)
            ax.fill_between(x, lo, hi, alpha=0.2, color=line.get_color())

    band([r.truncated(100) for r in pooled_push()], f"baselines ({ref['runs']} seeds)",
         ref["epoch_s_here"] / 60 if ref["epoch_s_here"] else None)
    for row in rows:
        dirs = [SCREEN / row["screen"] / ENV / row["variant"] / s["seed"] for s in row["seeds"]]
        timed = timed_epoch_s(row["variant"])
        band([stats.load_run(d) for d in dirs], f"{row['variant']} ({len(dirs)} seeds)", timed / 60 if timed else None)
    for ax, xl in zip(axes, ("training episodes", "minutes at the timed epoch cost (one core per run)"), strict=True):
        ax.axhline(LEVEL, color="grey", lw=0.8, ls=":")
        ax.set_xlabel(xl)
        ax.set_ylabel("test success, 5-epoch mean (median, IQR)")
        ax.set_title(ENV)
    axes[0].set_xlim(0, 10_000)
    axes[1].set_xlim(0, 100 * (ref["epoch_s_here"] or 60) / 60)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def markdown(d: dict[str, Any]) -> str:
    """docs/fast.md's generated block."""
    ref, sb3 = d["reference"], d.get("sb3")
    ref_ep = np.array(ref["episodes"], float)
    rq = stats.quartiles(ref_ep)
    lines = []
    if sb3:
        lines.append(f"SB3 peer on this host (the throughput benchmark's fair DDPG + HER, 2 threads, "
                     f"`{sb3['command']}`): **{sb3['steps_per_s']:.0f} steps/s**; normalised minutes = "
                     f"minutes x {sb3['steps_per_s']:.0f} / {SB3_REFERENCE:.0f}.\n")
    epoch_s = ref["epoch_s_here"]
    lines.append(f"Episodes and minutes to a 5-epoch mean test success of {LEVEL} (`herrank.stats`: exact "
                 "trailing mean of the integer test successes, 10 test episodes per 100 training episodes). "
                 "Screened runs ran two at a time, one core and one torch thread each; their own minutes are "
                 "each run's wall-clock at the crossing, which also saw other work on the host at times. "
                 "`specs/fast-screen-timing.toml` timed 5 epochs of each configuration one after the other beside "
                 "the same other run, so the timed costs share one load; minutes at the timed cost and the minute "
                 f"ratio use them. baselines: the {ref['runs']} committed seeds' episodes"
                 + (f" at {epoch_s:.1f} s per epoch timed that way" if epoch_s else "")
                 + ". A censored seed (never reached within the cap) counts as the cap, and the ratios put both sides "
                 "on one horizon (`herrank.stats`' rule): the baselines seeds are censored at the row's cap too, "
                 "so a row whose seeds all hit the cap has ratio 1. Ratio = IQM(baselines) / IQM(variant), above 1 "
                 "is faster; 95 % stratified-bootstrap intervals (rliable).\n")
    lines.append("| configuration | changes from baselines | seeds | episodes per seed | episodes: median (IQR); IQM [95 % CI] "
                 "| own minutes: median (IQR); IQM [95 % CI] | s per epoch (own; timed) | minutes at the timed cost: IQM [95 % CI] "
                 "| episode ratio [95 % CI] | minute ratio [95 % CI] |")
    lines.append("|---|---|---|---|---|---|---|---|---|---|")
    ref_min = ref_ep * epoch_s / 100 / 60 if epoch_s else None
    per_ref = ", ".join(f"{int(e):,}" + ("*" if c else "") for e, c in zip(ref["episodes"], ref["censored"], strict=True))
    minutes = stats.iqm_ci(ref_min).text('{:.1f}') if ref_min is not None else "-"
    lines.append(f"| baselines | (baselines) | {ref['runs']} | {per_ref} | {rq[0]:,.0f} ({rq[1]:,.0f}-{rq[2]:,.0f}); "
                 f"{stats.iqm_ci(ref_ep).text()} | - | {f'-; {epoch_s:.1f}' if epoch_s else '-'} | {minutes} | 1 | 1 |")
    for row in d["rows"]:
        fin = [s for s in row["seeds"] if s["finished"]]
        per = ", ".join((f"{s['episodes']:,}" + ("*" if s["censored"] else "")) if s["finished"]
                        else f"running ({s['epochs_logged']} epochs)" for s in row["seeds"])
        if "episodes_iqm" in row:
            ep = np.array([s["episodes"] for s in fin], float)
            mi = np.array([s["minutes"] for s in fin], float)
            q, qm = stats.quartiles(ep), stats.quartiles(mi)
            e = stats.Estimate(**row["episodes_iqm"])
            m = stats.Estimate(**row["minutes_iqm"])
            er = stats.Estimate(**row["episode_ratio"])
            mr = stats.Estimate(**row["minute_ratio"]) if "minute_ratio" in row else None
            tm = stats.Estimate(**row["timed_minutes_iqm"]) if "timed_minutes_iqm" in row else None
            own_s = np.median([s["epoch_s"] for s in row["seeds"]])
            timed_s = f"{row['timed_epoch_s']:.1f}" if "timed_epoch_s" in row else "-"
            cells = (f"{q[0]:,.0f} ({q[1]:,.0f}-{q[2]:,.0f}); {e.text()} | {qm[0]:.1f} ({qm[1]:.1f}-{qm[2]:.1f}); "
                     f"{m.text('{:.1f}')} | {own_s:.1f}; {timed_s} | {tm.text('{:.1f}') if tm else '-'} | {er.text('{:.2f}')}x | "
                     + (f"{mr.text('{:.2f}')}x" if mr else "-"))
        else:
            cells = "- | - | - | - | - | -"
        lines.append(f"| `{row['variant']}` | `{row['changes']}` | {len(fin)} of {len(row['seeds'])} (cap "
                     f"{row['episodes_cap']:,}) | {per} | {cells} |")
    lines.append("\n\\* censored at the run's cap (never reached). ![screen](../benchmarks/results/screen/screen.png)\n")
    return "\n".join(lines) + "\n"


#: The confirmation of the screen's best to 0.9 (specs/fast-near-push.toml's results tree):
#: 3-step returns and near starts, the earlier `fast` preset.
CONFIRM = RES / "sweeps" / "fast-near-push" / ENV / "nstep3-near"
#: Near starts alone on the paper's own setting (``specs/ranking-near-baselines-push.toml``):
#: the flags of today's `fast` preset on FetchPush.
NEAR_BASELINES = RES / "sweeps" / "ranking-near-baselines-push" / ENV / "ddpg-her-near"
#: The spec command of each confirmation, by its results key.
CONFIRM_SPECS = {"confirm": "herrank sweep specs/fast-near-push.toml --out runs/screen",
                 "near_baselines": "herrank sweep specs/ranking-near-baselines-push.toml --out runs/ranking"}
CONFIRM_LEVELS = (0.5, 0.9)
CONFIRM_HORIZON = 15_000  #: episodes; the baselines seeds' common horizon


def confirm(sb3: dict[str, Any] | None, variant_dir: Path = CONFIRM) -> dict[str, Any] | None:
    """Episodes and minutes to 0.5 and 0.9 of a target-stopped sweep variant (by default the
    confirmed configuration) against the ten baselines seeds, with the ratio to the baselines
    port's time at its speed measured here."""
    from summarize import pooled_push

    dirs = seed_dirs(variant_dir) if variant_dir.exists() else []
    if not dirs:
        return None
    runs = [stats.load_run(d) for d in dirs]
    ref = pooled_push()
    cfg = json.loads((dirs[0] / "config.json").read_text())
    epoch_s_here = timed_epoch_s("baselines")
    port = json.loads((RES / "port_timing.json").read_text()) if (RES / "port_timing.json").exists() else None
    out: dict[str, Any] = {"variant": variant_dir.name, "changes": changes(cfg), "seeds": [d.name for d in dirs],
                           "horizon": CONFIRM_HORIZON, "levels": {}}
    for level in CONFIRM_LEVELS:
        reach = [stats.first_reach(r, level, horizon=CONFIRM_HORIZON) for r in runs]
        done = [x.censored is False or int(r.episodes[-1]) >= CONFIRM_HORIZON for x, r in zip(reach, runs, strict=True)]
        ref_reach = [stats.first_reach(r, level, horizon=CONFIRM_HORIZON) for r in ref]
        ep = np.array([x.episodes for x, d in zip(reach, done, strict=True) if d], float)
        mins = np.array([float(r.wall_s[(x.epoch or len(r)) - 1]) / 60
                         for x, r, d in zip(reach, runs, done, strict=True) if d], float)
        ref_ep = np.array([x.episodes for x in ref_reach], float)
        row: dict[str, Any] = {"episodes": [x.episodes for x in reach], "censored": [x.censored for x in reach],
                               "finished": done, "minutes": [float(r.wall_s[(x.epoch or len(r)) - 1]) / 60
                                                             for x, r in zip(reach, runs, strict=True)],
                               "baselines_episodes": ref_ep.tolist(),
                               "baselines_censored": [x.censored for x in ref_reach]}
        if len(ep) >= 2:
            row["episodes_iqm"] = dataclasses.asdict(stats.iqm_ci(ep))
            row["minutes_iqm"] = dataclasses.asdict(stats.iqm_ci(mins))
            row["baselines_iqm"] = dataclasses.asdict(stats.iqm_ci(ref_ep))
            row["episode_ratio"] = dataclasses.asdict(stats.ratio_ci(ref_ep, ep))
            if epoch_s_here:
                row["baselines_minutes_iqm"] = dataclasses.asdict(stats.iqm_ci(ref_ep * epoch_s_here / 100 / 60))
                row["minute_ratio"] = dataclasses.asdict(stats.ratio_ci(ref_ep * epoch_s_here / 100 / 60, mins))
            if port:
                steps = int(runs[0].env_steps[0]) / int(runs[0].episodes[0])  # steps per episode
                port_min = ref_ep * steps / port["port"]["steps_per_s"] / 60
                row["port_minutes_iqm"] = dataclasses.asdict(stats.iqm_ci(port_min))
                row["port_ratio"] = dataclasses.asdict(stats.ratio_ci(port_min, mins))
            if sb3:
                row["normalised_minutes_iqm"] = dataclasses.asdict(stats.iqm_ci(mins * sb3["steps_per_s"] / SB3_REFERENCE))
        out["levels"][str(level)] = row
    out["own_epoch_s"] = median_epoch_s(runs)
    out["baselines_epoch_s_here"] = epoch_s_here
    out["port_steps_per_s"] = port["port"]["steps_per_s"] if port else None
    return out


def confirm_markdown(c: dict[str, Any] | None, sb3: dict[str, Any] | None, key: str = "confirm") -> str:
    """A confirmation table of docs/fast.md (``key``: which confirmation, for its spec)."""
    command = CONFIRM_SPECS[key]
    if c is None:
        return f"Not run yet: `{command}`.\n"
    lines = [f"`{command}` (`{c['variant']}`: `{c['changes']}`), "
             f"{len(c['seeds'])} seeds, each stopping at a 5-epoch mean test success of 0.9 or censored at "
             f"{c['horizon']:,} episodes, two runs side by side, one core and one torch thread each (median "
             f"{c['own_epoch_s']:.1f} s per epoch). Against the {len(c['levels']['0.9']['baselines_episodes'])} "
             "committed baselines seeds on the same horizon"
             + (f", whose minutes are their episodes at the {c['baselines_epoch_s_here']:.1f} s per epoch timed on this host "
                "beside another run" if c["baselines_epoch_s_here"] else "")
             + (f"; the baselines port (TianhongDai/hindsight-experience-replay, single worker) at its "
                f"{c['port_steps_per_s']:.0f} steps/s measured here (`benchmarks/results/port_timing.json`), with the baselines "
                "seeds' episodes (the same algorithm)" if c["port_steps_per_s"] else "")
             + (f"; normalised minutes = minutes x {sb3['steps_per_s']:.0f} / {SB3_REFERENCE:.0f} (SB3 steps/s here)" if sb3 else "")
             + ". A ratio above 1 is faster (IQM over seeds, 95 % stratified-bootstrap intervals).\n",
             "| level | per seed: episodes (minutes) | episodes: median (IQR); IQM [95 % CI] | baselines episodes: IQM [95 % CI] "
             "| episode ratio | own minutes: IQM [95 % CI] | normalised minutes | baselines minutes here | minute ratio | port minutes here | ratio to the port |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for level, r in c["levels"].items():
        per = ", ".join((f"{e:,}" + ("*" if cen else "") + f" ({m:.1f})") if d else "running"
                        for e, cen, m, d in zip(r["episodes"], r["censored"], r["minutes"], r["finished"], strict=True))
        if "episodes_iqm" not in r:
            lines.append(f"| {level} | {per} | - | - | - | - | - | - | - | - | - |")
            continue
        ep = np.array([e for e, d in zip(r["episodes"], r["finished"], strict=True) if d], float)
        q = stats.quartiles(ep)

        def est(key: str, fmt: str = "{:,.0f}", suffix: str = "", r: dict[str, Any] = r) -> str:
            return stats.Estimate(**r[key]).text(fmt) + suffix if key in r else "-"

        lines.append(f"| {level} | {per} | {q[0]:,.0f} ({q[1]:,.0f}-{q[2]:,.0f}); {est('episodes_iqm')} | {est('baselines_iqm')} | "
                     f"{est('episode_ratio', '{:.2f}', 'x')} | {est('minutes_iqm', '{:.1f}')} | {est('normalised_minutes_iqm', '{:.1f}')} | "
                     f"{est('baselines_minutes_iqm', '{:.1f}')} | {est('minute_ratio', '{:.2f}', 'x')} | "
                     f"{est('port_minutes_iqm', '{:.1f}')} | {est('port_ratio', '{:.2f}', 'x')} |")
    lines.append("\n\\* censored at the horizon (never reached).\n")
    return "\n".join(lines) + "\n"


def confirm_plot(out: Path, variant_dirs: tuple[tuple[Path, str], ...] = ((CONFIRM, "nstep3-near"),)) -> None:
    """Target-stopped sweep variants (by default the 3-step confirmation) against the baselines
    seeds, per episode and per minute; each variant is a (results dir, legend label) pair."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from summarize import pooled_push

    sides: list[tuple[list[stats.Run], str, float | None]] = [
        ([r.truncated(150) for r in pooled_push()], "baselines", timed_epoch_s("baselines"))]
    for variant_dir, label in variant_dirs:
        own = [stats.load_run(d) for d in (seed_dirs(variant_dir) if variant_dir.exists() else [])]
        own = [r for r in own if r.stopped_at is not None or int(r.episodes[-1]) >= CONFIRM_HORIZON]  # finished seeds
        if own:
            sides.append((own, label, None))
    if len(sides) < 2:
        return
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for runs, label, per_epoch in sides:
        n = max(len(r) for r in runs)
        curves = np.full((len(runs), n), np.nan)
        for i, r in enumerate(runs):
            sm = [float(x) for x in stats.smoothed(r)]
            curves[i, :len(sm)] = sm
            curves[i, len(sm):] = sm[-1]  # a run stopped at its target holds its level
        med, lo, hi = (np.nanpercentile(curves, q, axis=0) for q in (50, 25, 75))
        ep = np.arange(1, n + 1) * int(runs[0].episodes[0])
        if per_epoch is not None:
            minutes = np.arange(1, n + 1) * per_epoch / 60
        else:
            minutes = np.nanmedian([np.pad(r.wall_s, (0, n - len(r)), constant_values=np.nan) for r in runs], 0) / 60
        for ax, x in zip(axes, (ep, minutes), strict=True):
            (line,) = ax.plot(x, med, label=f"{label} ({len(runs)} seeds)")
            ax.fill_between(x, lo, hi, alpha=0.2, color=line.get_color())
    dress_curve_axes(axes, CONFIRM_LEVELS, "minutes (one core per run; baselines at its timed epoch cost)", ENV)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def wallclock_markdown(path: Path = RES / "fast_wallclock.json") -> str:
    """docs/fast.md's block from ``fast_wallclock.json`` (or an earlier preset's file at
    ``path``): minutes to 0.9 of fresh whole-machine runs, against the baselines seeds priced at
    a lone baselines epoch here and the port."""
    from summarize import pooled_push

    if not path.exists():
        return "Not run yet.\n"
    d = json.loads(path.read_text())
    seeds = {int(k): v for k, v in d["seeds"].items()}
    if not seeds:
        return "Not run yet.\n"
    sb3 = float(np.mean(d["sb3_steps_per_s"])) if d.get("sb3_steps_per_s") else None
    reached = [v for v in seeds.values() if v["reached"]]
    mins = np.array([v["process_s"] / 60 for v in reached], float)
    eps = np.array([v["episodes"] for v in reached], float)
    rows = ["| seed | episodes to 0.9 | minutes, whole process | minutes at the crossing (run clock) |", "|---|---|---|---|"]
    for k in sorted(seeds):
        v = seeds[k]
        episodes = f"{v['episodes']:,}" if v["reached"] else "not reached"
        at = f"{v['run_wall_s'] / 60:.1f}" if v["reached"] else "-"
        rows.append(f"| {k} | {episodes} | {v['process_s'] / 60:.1f} | {at} |")
    out = [f"`{d.get('command', 'python benchmarks/fast_wallclock.py')}` on {d.get('cores', '?')} cores"
           + (f", SB3 peer {', '.join(f'{x:.0f}' for x in d['sb3_steps_per_s'])} steps/s before and after" if sb3 else "")
           + ":\n", "\n".join(rows) + "\n"]
    if len(reached) >= 2:
        q = stats.quartiles(mins)
        m = stats.iqm_ci(mins)
        line = (f"{len(reached)} of {len(seeds)} seeds reached 0.9: minutes median {q[0]:.1f} (IQR {q[1]:.1f}-{q[2]:.1f}), "
                f"IQM {m.text('{:.1f}')}; episodes IQM {stats.iqm_ci(eps).text()}")
        if sb3:
            line += (f"; normalised to the goal's reference host (x {sb3:.0f} / {SB3_REFERENCE:.0f}): IQM "
                     f"{stats.iqm_ci(mins * sb3 / SB3_REFERENCE).text('{:.1f}')} minutes")
        ref = [stats.first_reach(r, 0.9, horizon=CONFIRM_HORIZON) for r in pooled_push()]
        ref_ep = np.array([x.episodes for x in ref], float)
        if d.get("baselines_epoch_s"):
            base_min = ref_ep * d["baselines_epoch_s"] / 100 / 60
            line += (f". The {len(ref)} baselines seeds ({sum(x.censored for x in ref)} censored at {CONFIRM_HORIZON:,}) at "
                     f"{d['baselines_epoch_s']:.1f} s per epoch of a lone baselines run here: IQM "
                     f"{stats.iqm_ci(base_min).text('{:.0f}')} minutes; ratio {stats.ratio_ci(base_min, mins).text('{:.1f}')}x")
        port = json.loads((RES / "port_timing.json").read_text()) if (RES / "port_timing.json").exists() else None
        if port:
            port_min = ref_ep * 50 / port["port"]["steps_per_s"] / 60
            line += (f". The baselines port at its {port['port']['steps_per_s']:.0f} steps/s here "
                     f"(`port_timing.json`), with the same seeds' episodes: IQM {stats.iqm_ci(port_min).text('{:.0f}')} "
                     f"minutes; ratio {stats.ratio_ci(port_min, mins).text('{:.1f}')}x")
        out.append(line + ". Ratios above 1 are faster; 95 % stratified-bootstrap intervals.\n")
    return "\n".join(out)


def per_seed_text(row: dict[str, Any]) -> str:
    """A confirmation level's episodes per seed: ``*`` censored, ``running`` not finished."""
    return ", ".join(f"{e:,}" + ("*" if cen else "") if f else "running"
                     for e, cen, f in zip(row["episodes"], row["censored"], row["finished"], strict=True))


def nstep_given_near_markdown(d: dict[str, Any]) -> str:
    """docs/fast.md: what 3-step returns add once near starts are on, from the confirmation
    (3-step + near starts) and near starts alone on the baselines preset (one-step returns)."""
    c, nb = d.get("confirm") or {}, d.get("near_baselines") or {}
    rows = ["| level | near starts alone (1-step; today's `fast`): per seed | IQM [95 % CI] | 3-step + near starts "
            "(the earlier `fast`): IQM [95 % CI] | ratio, near alone / 3-step + near [95 % CI] | the same, on the seeds "
            "both ran | own minutes: near alone; 3-step + near (IQM [95 % CI]) | minute ratio [95 % CI] |",
            "|---|---|---|---|---|---|---|---|"]
    for level in map(str, CONFIRM_LEVELS):
        a, b = nb.get("levels", {}).get(level, {}), c.get("levels", {}).get(level, {})
        if not a or not b:
            continue
        ea = [e for e, f in zip(a["episodes"], a["finished"], strict=True) if f]
        eb = [e for e, f in zip(b["episodes"], b["finished"], strict=True) if f]
        per = per_seed_text(a)
        if len(ea) < 2 or len(eb) < 2:
            rows.append(f"| {level} | {per} | - | - | - | - | - | - |")
            continue
        r = stats.ratio_ci(np.array(ea, float), np.array(eb, float))
        by_a = {s: e for s, e, f in zip(nb["seeds"], a["episodes"], a["finished"], strict=True) if f}
        by_b = {s: e for s, e, f in zip(c["seeds"], b["episodes"], b["finished"], strict=True) if f}
        both = sorted(set(by_a) & set(by_b))
        same = (f"{stats.ratio_ci(np.array([by_a[s] for s in both], float), np.array([by_b[s] for s in both], float)).text('{:.2f}')}x "
                f"({len(both)} seeds)") if len(both) >= 2 else "-"
        ma = np.array([m for m, f in zip(a["minutes"], a["finished"], strict=True) if f], float)
        mb = np.array([m for m, f in zip(b["minutes"], b["finished"], strict=True) if f], float)
        minutes = f"{stats.iqm_ci(ma).text('{:.1f}')}; {stats.iqm_ci(mb).text('{:.1f}')}"
        # the episode ratio's orientation: below 1, near starts alone take fewer minutes
        rows.append(f"| {level} | {per} | {stats.iqm_ci(np.array(ea, float)).text()} | {stats.iqm_ci(np.array(eb, float)).text()} "
                    f"| {r.text('{:.2f}')}x | {same} | {minutes} | {stats.ratio_ci(ma, mb).text('{:.2f}')}x |")
    if len(rows) == 2:
        return "Not run yet: `herrank sweep specs/ranking-near-baselines-push.toml --out runs/ranking`.\n"
    return ("Near starts alone on the `baselines` preset (`herrank sweep specs/ranking-near-baselines-push.toml --out runs/ranking`, "
            "one-step returns) against the confirmation above: above 1, 3-step returns save episodes on top of near "
            "starts, below 1 they cost episodes, and an interval that includes 1.0x shows neither. The first ratio "
            "takes every finished seed of each side (unpaired); the next column keeps only the seeds both ran. "
            "The minutes are each run's own clock at the crossing; both sweeps ran two runs side by side, one core "
            f"each (median {nb.get('own_epoch_s', float('nan')):.1f} and {c.get('own_epoch_s', float('nan')):.1f} s "
            "per epoch), in different sessions. Stratified-bootstrap 95 % intervals; \\* censored at 15,000 episodes.\n\n"
            + "\n".join(rows) + "\n")


def load() -> dict[str, Any]:
    """The committed screen.json (what :func:`main` last wrote)."""
    return json.loads((SCREEN / "screen.json").read_text())


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--measure-sb3", action="store_true", help="time the SB3 peer here first (about 1 minute)")
    p.add_argument("--sb3-cycles", type=int, default=20, help="100-step cycles the SB3 peer is timed over")
    args = p.parse_args(argv)
    out = SCREEN / "screen.json"
    old = json.loads(out.read_text()) if out.exists() else {}
    sb3 = measure_sb3(args.sb3_cycles) if args.measure_sb3 else old.get("sb3")
    ref = reference()
    d: dict[str, Any] = {"level": LEVEL, "env_id": ENV, "reference": ref, "rows": screened(ref), "sb3": sb3,
         "confirm": confirm(sb3), "near_baselines": confirm(sb3, NEAR_BASELINES)}
    out.write_text(json.dumps(d, indent=1) + "\n")
    plot(d["rows"], ref, SCREEN / "screen.png")
    confirm_plot(SCREEN / "near_baselines.png", ((NEAR_BASELINES, "ddpg-her-near"),))
    from summarize import splice

    splice(ROOT / "docs" / "fast.md", "fast-screen", markdown(d))
    confirm_plot(SCREEN / "confirm.png", ((NEAR_BASELINES, "fast (near starts)"),
                                          (CONFIRM, "3-step + near starts (earlier fast)")))
    splice(ROOT / "docs" / "fast.md", "fast-confirm",
           confirm_markdown(d["near_baselines"], sb3, "near_baselines")
           + "\nThe earlier `fast` preset, 3-step returns and near starts, confirmed the same way:\n\n"
           + confirm_markdown(d["confirm"], sb3, "confirm")
           + "\n![confirm](../benchmarks/results/screen/confirm.png)\n")
    splice(ROOT / "docs" / "fast.md", "fast-wallclock",
           wallclock_markdown() + "\nThe earlier `fast` preset (3-step returns and near starts), timed the same way "
           "(`benchmarks/results/fast_wallclock_nstep3.json`, its runs' files under `benchmarks/results/fast-wall/FetchPush-v4/nstep3-near/`):\n\n"
           + wallclock_markdown(RES / "fast_wallclock_nstep3.json"))
    splice(ROOT / "docs" / "fast.md", "fast-nstep-given-near", nstep_given_near_markdown(d))
    print(markdown(d))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
