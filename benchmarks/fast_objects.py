"""The `fast` preset on the other object tasks: episodes and minutes to a 5-epoch mean test
success of 0.5 and 0.9 on FetchPickAndPlace-v4 and FetchSlide-v4, against the `baselines` preset.

Runs: ``herrank sweep specs/fast-pickandplace.toml --out runs/fast`` (variants ``fast`` and
``fast-grasp``, 3 seeds each, stopping at 0.9 or at 200 epochs), the earlier `fast` with 3-step
returns (``specs/nstep3-near-pickandplace.toml``) and ``specs/fast-near-objects.toml`` on
FetchSlide. References, all on the `baselines` preset: PickAndPlace DDPG+HER's five committed
seeds (``fetchpickandplace/ddpg-her``, 200 epochs, and ``sweeps/pickandplace-reference-to-half``,
stopped at 0.5) and the near and grasped starts (``sweeps/ranking-near-baselines-pickandplace``,
stopped at 0.5: the same flags as ``fast`` and ``fast-grasp``); Slide's DDPG+HER seeds of the
Figure 4 panel (``sweeps/figure4-slide``, 200 epochs). Minutes: each run's own clock for the
runs of this page's specs; for the references, their episodes priced at the seconds per epoch
of a baselines run timed on this host beside a `fast` run (``specs/fast-pickandplace-timing.toml``,
``specs/fast-slide-timing.toml``), since the committed references ran on other hosts and loads.

    python benchmarks/fast_objects.py

Writes ``benchmarks/results/screen/fast_objects.json``, ``fast_objects.png`` (PickAndPlace),
``fast_objects_slide.png`` and the ``fast-objects`` block of ``docs/fast.md``. Every figure is
computed with :mod:`herrank.stats` (through ``herrank.report``) from the committed CSVs.
"""

from __future__ import annotations

import json
import sys
import warnings
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RES = HERE / "results"
SCREEN = RES / "screen"
LEVELS = (0.5, 0.9)
HORIZON = 20_000  #: episodes: 200 epochs, the specs' cap and the 200-epoch references' length
#: Per task: the result roots, the variants read from them, the runs whose own clocks are
#: minutes (the others are references priced at a timed baselines epoch), the pairs compared
#: (variant, reference), the spec, the plot's file name, and the timing sweep that prices a
#: baselines epoch on this host (its spec, run root, workers and results folder under SCREEN).
TASKS: dict[str, dict[str, Any]] = {
    "FetchPickAndPlace-v4": {
        "roots": (("fetchpickandplace", "ddpg-her"), ("sweeps", "pickandplace-reference-to-half"),
                  ("sweeps", "ranking-near-baselines-pickandplace"), ("sweeps", "fast-pickandplace"),
                  ("sweeps", "nstep3-near-pickandplace")),
        "variants": ("ddpg-her", "ddpg-her-near", "ddpg-her-grasp", "fast", "fast-grasp", "nstep3-near",
                     "nstep3-near-grasp"),
        "own_clock": ("fast", "fast-grasp", "nstep3-near", "nstep3-near-grasp"),
        # the second pair of each start says what 3-step returns add on top of it
        "pairs": (("fast", "ddpg-her"), ("fast-grasp", "ddpg-her"), ("nstep3-near", "ddpg-her"),
                  ("nstep3-near", "fast"), ("nstep3-near", "ddpg-her-near"),
                  ("nstep3-near-grasp", "ddpg-her"), ("nstep3-near-grasp", "ddpg-her-grasp")),
        "spec": "specs/fast-pickandplace.toml", "plot": "fast_objects.png",
        "timing": {"spec": "specs/fast-pickandplace-timing.toml", "out": "runs/timing", "workers": 1,
                   "results": "timing-pickandplace"}},
    "FetchSlide-v4": {
        "roots": (("sweeps", "figure4-slide"), ("sweeps", "fast-near-objects")),
        "variants": ("ddpg-her", "fast"), "own_clock": ("fast",), "pairs": (("fast", "ddpg-her"),),
        "spec": "specs/fast-near-objects.toml", "plot": "fast_objects_slide.png",
        "timing": {"spec": "specs/fast-slide-timing.toml", "out": "runs/timing-slide", "workers": 2,
                   "results": "timing-slide"}},
}
#: The same flags under two names (a run of the preset, and its earlier run stopped at 0.5):
#: their episodes to 0.5 on a shared seed must agree, which the page checks.
SAME_FLAGS = {"FetchPickAndPlace-v4": (("fast", "ddpg-her-near"), ("fast-grasp", "ddpg-her-grasp"))}

sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT / "src"))

from fast_screen import dress_curve_axes, median_epoch_s, timed_epoch_s  # noqa: E402

from herrank import report, stats  # noqa: E402


def timing_cmd(env_id: str) -> str:
    """The command that makes a task's timing run."""
    t = TASKS[env_id]["timing"]
    return (f"herrank sweep {t['spec']} --out {t['out']} --workers {t['workers']} "
            f"--results {SCREEN.relative_to(ROOT)}/{t['results']}")


def baselines_epoch_s(env_id: str) -> float | None:
    """Seconds per baselines epoch of a task's timing run; None before it is committed."""
    return timed_epoch_s("baselines", SCREEN / TASKS[env_id]["timing"]["results"] / env_id)


def found_runs(env_id: str, finished_only: bool = True) -> dict[str, list[report.RunRef]]:
    """The runs of the task's variants, by variant (only the finished ones by default)."""
    from summarize import finished

    task = TASKS[env_id]
    roots = [RES.joinpath(*p) for p in task["roots"] if RES.joinpath(*p).exists()]
    found = report.discover(roots, list(task["variants"])).get(env_id, {}) if roots else {}
    return {v: [r for r in refs if not finished_only or finished(r.path)] for v, refs in found.items()}


def minutes_to(run: stats.Run, level: float) -> float | None:
    """The run's own clock (minutes) at the epoch its smoothed success first reaches ``level``."""
    reach = stats.first_reach(run, level, horizon=HORIZON)
    return None if reach.censored or reach.epoch is None else float(run.wall_s[reach.epoch - 1]) / 60


def summary(env_id: str) -> dict[str, Any] | None:
    """Episodes (``herrank report``'s statistics) and minutes per variant and level, and the ratios
    of each variant to its reference; None before a run of the task's spec has finished."""
    task = TASKS[env_id]
    found = found_runs(env_id)
    if not any(found.get(v) for v in task["own_clock"]) or not found.get("ddpg-her"):
        return None
    base_s = baselines_epoch_s(env_id)
    out: dict[str, Any] = {"env_id": env_id, "horizon": HORIZON, "baselines_epoch_s_here": base_s, "pairs": [],
                           "same_flags": same_flags(env_id, found)}
    for v, ref in task["pairs"]:
        if not found.get(v) or not found.get(ref):
            continue
        s = report.summarize_env(env_id, {ref: found[ref], v: found[v]}, reference=ref, levels=LEVELS,
                                 horizon=HORIZON)
        runs = {v: [stats.load_run(r.path) for r in found[v]]}
        pair: dict[str, Any] = {"variant": v, "reference": ref, "levels": {}}
        for lv in LEVELS:
            row = s["variants"][v]["levels"][str(lv)]
            ref_row = s["variants"][ref]["levels"][str(lv)]
            mins = {ref_.seed: minutes_to(r, lv) for ref_, r in zip(found[v], runs[v], strict=True)}
            entry: dict[str, Any] = {"variant": row, "reference": ref_row, "minutes": {str(k): m for k, m in mins.items()}}
            measured = [mins[p["seed"]] for p in row["per_seed"]]
            reached = np.array([m for m in measured if m is not None], float)
            ref_ep = np.array([p["episodes"] for p in ref_row["per_seed"]], float)
            if len(reached) >= 2 and len(reached) == len(measured) and len(ref_ep) >= 2:
                entry["minutes_iqm"] = asdict(stats.iqm_ci(reached))
                if ref in task["own_clock"]:
                    got = [minutes_to(stats.load_run(r.path), lv) for r in found[ref]]
                    ref_min = np.array([m for m in got if m is not None] if None not in got else [], float)
                elif base_s:
                    ref_min = ref_ep * base_s / 100 / 60
                else:
                    ref_min = np.array([])
                if len(ref_min) >= 2:
                    entry["reference_minutes_iqm"] = asdict(stats.iqm_ci(ref_min))
                    entry["minute_ratio"] = asdict(stats.ratio_ci(ref_min, reached))
            pair["levels"][str(lv)] = entry
        pair["epoch_s"] = median_epoch_s(runs[v])
        out["pairs"].append(pair)
    return out


def same_flags(env_id: str, found: dict[str, list[report.RunRef]]) -> list[dict[str, Any]]:
    """Episodes to 0.5 of the variant pairs that ran the same flags (:data:`SAME_FLAGS`), on
    the seeds both ran: a run is reproducible when they agree."""
    out = []
    for a, b in SAME_FLAGS.get(env_id, ()):
        ra, rb = {r.seed: r for r in found.get(a, [])}, {r.seed: r for r in found.get(b, [])}
        for seed in sorted(set(ra) & set(rb)):
            ea, eb = (stats.first_reach(stats.load_run(r.path), 0.5, horizon=HORIZON).episodes for r in (ra[seed], rb[seed]))
            out.append({"variant": a, "earlier": b, "seed": seed, "episodes": ea, "earlier_episodes": eb})
    return out


def _per_seed(row: dict[str, Any], minutes: dict[str, float | None] | None = None) -> str:
    cells = []
    for p in row["per_seed"]:
        cell = f"{p['episodes']:,}" + ("*" if p["censored"] else "")
        m = None if minutes is None else minutes.get(str(p["seed"]))
        if m is not None:
            cell += f" ({m:.0f} min)"
        cells.append(cell)
    cells += [f"seed {s}: stopped below" for s in row["stopped_below"]]
    return ", ".join(cells) or "-"


def _est_text(e: dict[str, Any] | None, fmt: str = "{:,.0f}", suffix: str = "") -> str:
    if not e or e.get("value") is None:
        return "-"
    if e.get("low") is None:
        return fmt.format(e["value"]) + suffix + " (no interval)"
    return stats.Estimate(e["value"], e["low"], e["high"]).text(fmt) + suffix


def _excludes(r: dict[str, Any] | None) -> str:
    """Whether a ratio's interval excludes 1.0x, and on which side."""
    if not r or r.get("excludes_1") is None:
        return "-"
    return ("yes: fewer episodes" if r["value"] > 1 else "yes: more episodes") if r["excludes_1"] else "no"


def markdown(d: dict[str, Any] | None, env_id: str) -> str:
    """One task's part of docs/fast.md's ``fast-objects`` block."""
    task = TASKS[env_id]
    if d is None:
        return (f"**{env_id}**: no finished run yet of `herrank sweep {task['spec']} --out runs/fast` together with "
                "a finished `baselines` reference.\n")
    base_s = d["baselines_epoch_s_here"]
    head = (f"**{env_id}**: `herrank sweep {task['spec']} --out runs/fast` (two runs side by side, one core and one torch "
            "thread each), each run stopping at a 5-epoch mean test success of 0.9 or at 200 epochs "
            f"({d['horizon']:,} episodes). Episodes are exact counts (`herrank.stats`); IQM over seeds with 95 % "
            "stratified-bootstrap intervals; a ratio above 1 is fewer episodes (or minutes) than the reference. "
            "The minutes of this page's runs are their own clocks (in brackets per seed); the `baselines` references' "
            "minutes are their episodes priced at "
            + (f"{base_s:.1f} s per baselines epoch, timed on this host beside a `fast` run "
               f"(`{timing_cmd(env_id)}`)" if base_s
               else "a baselines epoch timed here (not timed for this task: no minute ratio)")
            + ". \\* censored at the horizon; \"stopped below\": a seed that stopped at 0.5 (a reference's own "
            "stop, or a run not yet resumed to 0.9), so it says nothing about 0.9.\n")
    rows = ["| variant | reference | level | variant per seed: episodes (minutes) | "
            "variant episodes: median (IQR); IQM [95 % CI] | reference per seed | reference IQM [95 % CI] | "
            "episode ratio [95 % CI] | excludes 1.0x | minutes: IQM [95 % CI] | reference minutes here | minute ratio [95 % CI] |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in d["pairs"]:
        for lv, e in p["levels"].items():
            row, ref = e["variant"], e["reference"]
            if not row["per_seed"]:
                continue
            med = f"{row['median']:,.0f} ({row['q1']:,.0f}-{row['q3']:,.0f}); {_est_text(row['iqm'])}"
            rows.append(f"| {report.name_of(p['variant'])} | {report.name_of(p['reference'])} | {lv} | "
                        f"{_per_seed(row, e['minutes'])} | {med} | {_per_seed(ref)} | {_est_text(ref['iqm'])} | "
                        f"{_est_text(row['ratio_vs_reference'], '{:.2f}', 'x')} | {_excludes(row['ratio_vs_reference'])} | "
                        f"{_est_text(e.get('minutes_iqm'), '{:.1f}')} | "
                        f"{_est_text(e.get('reference_minutes_iqm'), '{:.0f}')} | {_est_text(e.get('minute_ratio'), '{:.1f}', 'x')} |")
    epochs = ", ".join(f"`{p['variant']}` {p['epoch_s']:.1f} s" for p in d["pairs"]
                       if p["reference"] == "ddpg-her")
    same = d.get("same_flags") or []
    check = ""
    if same:
        agree = sum(x["episodes"] == x["earlier_episodes"] for x in same)
        check = (f" The same flags run twice (`fast` and its earlier run to 0.5 under the `baselines` preset's name, "
                 f"same seeds): {agree} of {len(same)} seeds reach 0.5 at the same episode ("
                 + ", ".join(f"`{x['variant']}` seed {x['seed']}: {x['episodes']:,} vs {x['earlier_episodes']:,}" for x in same)
                 + ").")
    tail = (f"\nMedian seconds per epoch: {epochs}. A ratio with censored seeds on either side "
            "counts them at the horizon, so it understates the faster side's lead." + check + " Curves (median and IQR, in "
            f"episodes and minutes): ![fast-objects](../benchmarks/results/screen/{task['plot']})\n")
    return head + "\n" + "\n".join(rows) + "\n" + tail


def plot(out: Path, env_id: str, base_s: float | None) -> None:
    """Median and IQR of the smoothed test success per variant, against episodes and minutes
    (the references' minutes at ``base_s``, the timed baselines epoch cost)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    task = TASKS[env_id]
    variants = task["variants"]
    found = found_runs(env_id)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for v in variants:
        runs = [stats.load_run(r.path) for r in found.get(v, [])]
        if not runs:
            continue
        n = max(len(r) for r in runs)
        curves = np.full((len(runs), n), np.nan)
        walls = np.full((len(runs), n), np.nan)
        for i, r in enumerate(runs):
            sm = [float(x) for x in stats.smoothed(r)]
            curves[i, :len(sm)] = sm
            if r.stopped_at is not None and r.stopped_at >= max(LEVELS):
                curves[i, len(sm):] = sm[-1]  # a run stopped at the top level holds it
            walls[i, :len(r)] = r.wall_s  # a run stopped lower drops out of the median there
        with warnings.catch_warnings():  # epochs no seed reached: nan
            warnings.simplefilter("ignore", RuntimeWarning)
            med, lo, hi = (np.nanpercentile(curves, q, axis=0) for q in (50, 25, 75))
            wall_med = np.nanmedian(walls, 0)
        ep = np.arange(1, n + 1) * int(runs[0].episodes[0])
        xs: list[tuple[Any, np.ndarray]] = [(axes[0], ep.astype(float))]
        if v in task["own_clock"]:
            xs.append((axes[1], wall_med / 60))
        elif base_s is not None:  # a reference on the minutes axis only once a baselines epoch is timed here
            xs.append((axes[1], np.arange(1, n + 1) * base_s / 60))
        for ax, x in xs:
            ok = ~np.isnan(x) & ~np.isnan(med)
            color = f"C{variants.index(v)}"
            ax.plot(x[ok], med[ok], color=color, label=f"{report.name_of(v)} ({len(runs)} seeds)")
            ax.fill_between(x[ok], lo[ok], hi[ok], alpha=0.2, color=color)
    dress_curve_axes(axes, LEVELS, "minutes (one core per run; references at a timed baselines epoch)", env_id)
    axes[0].legend(fontsize=7)
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main() -> int:
    """Entry point."""
    from summarize import splice

    d = {env_id: summary(env_id) for env_id in TASKS}
    (SCREEN / "fast_objects.json").write_text(json.dumps(d, indent=1) + "\n")
    for env_id, x in d.items():
        if x is not None:
            plot(SCREEN / TASKS[env_id]["plot"], env_id, x["baselines_epoch_s_here"])
    text = "\n".join(markdown(x, env_id) for env_id, x in d.items())
    splice(ROOT / "docs" / "fast.md", "fast-objects", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
