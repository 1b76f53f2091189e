"""``herrank report``: tables, JSON and figures from whatever runs exist below some directories.

Every run directory with a ``progress.csv`` and a ``config.json`` counts; it belongs to the env of
its config and to the variant of its label (``--label``, which ``herrank sweep`` sets to the
variant's name). For each env the report compares every variant against a reference variant
(DDPG+HER) with the definitions of :mod:`herrank.stats`:

- test successes are integers; smoothed success is their exact trailing mean over 5 epochs;
- episodes to a level per seed, censored at the env's horizon (its shortest counted run);
- the median curve's crossing, per-seed median (IQR) and IQM with a stratified-bootstrap 95 % CI;
- the ratio IQM(reference episodes) / IQM(variant episodes) with its 95 % CI;
- smoothed success at fixed episode budgets, as exact counts and IQM [95 % CI].

A variant's counted seeds are those that reached its furthest epoch; shorter ones are listed as
in progress. Outputs: ``results.md``, ``summary.json``, one PNG per env and ``panels.png``, the
paper's four-panel layout (door, PickAndPlace, Push, Slide; a panel without runs says so).
"""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from herrank import stats
from herrank.errors import UsageError
from herrank.logger import read_progress

#: The paper's Figure 4, panel by panel: env id, title, and what the paper claims for it.
PAPER_PANELS: tuple[tuple[str, str, str], ...] = (
    ("herrank/AuboDoor-v0", "(a) door pushing, AUBO-i5",
     "ranking (perfect classifier) rises faster than DDPG+HER and stays at 100 % after convergence; "
     "the ER-CNN ranker is slower than the perfect one but still faster than DDPG+HER"),
    ("FetchPickAndPlace-v4", "(b) FetchPickAndPlace",
     "ranking needs a third of DDPG+HER's episodes to converge (3x)"),
    ("FetchPush-v4", "(c) FetchPush", "ranking needs half of DDPG+HER's episodes to converge (2x)"),
    ("FetchSlide-v4", "(d) FetchSlide", "ranking learns faster and more stably after convergence (no number given)"),
)
#: Display names of the variant labels herrank's experiments use.
NAMES = {"ddpg-her": "DDPG+HER", "her": "DDPG+HER", "ddpg-her-rank": "+ ranking (oracle, filter)",
         "rank": "+ ranking (oracle, filter)", "ddpg-her-ercnn": "+ ranking (ER-CNN, filter)",
         "ddpg-her-ebp": "+ EBP", "ddpg-her-soft": "+ soft rank priority",
         "ddpg-her-rank-ebp": "+ ranking + EBP", "ddpg-her-rank0": "+ ranking (oracle, threshold 0)",
         "ddpg-her-transition-filter": "+ the authors' transition filter",
         "ddpg-her-goal-filter": "+ goal-level filter", "ddpg-her-near": "+ near-object starts (rank-faded)",
         "ddpg-her-grasp": "+ near-object and grasped starts (rank-faded)",
         "fast": "`fast` preset (near-object starts)",
         "fast-grasp": "`fast` preset + grasped starts",
         "nstep3-near": "3-step returns + near-object starts (the earlier `fast`)",
         "nstep3-near-grasp": "3-step returns + near-object and grasped starts"}
#: Reference variants, in order of preference, when none is named.
REFERENCES = ("ddpg-her", "her")
LEVELS = (0.5, 0.9)


@dataclass(frozen=True)
class RunRef:
    """A run directory found below a report root."""

    env_id: str
    variant: str
    seed: int
    path: Path


def discover(roots: list[Path], variants: list[str] | None = None) -> dict[str, dict[str, list[RunRef]]]:
    """``{env_id: {variant: [runs, by seed]}}`` of every run below ``roots`` (only ``variants``
    if given); :class:`UsageError` when a root is missing or two runs claim one env, variant and
    seed."""
    found: dict[tuple[str, str, int], RunRef] = {}
    for root in roots:
        if not root.exists():
            raise UsageError(f"no such directory: {root}")
        for csv in sorted(root.rglob("progress.csv")):
            cfg_file = csv.parent / "config.json"
            if not cfg_file.exists():
                continue
            cfg = json.loads(cfg_file.read_text())
            if "env_id" not in cfg or not read_progress(csv):
                continue
            variant = str(cfg.get("label") or csv.parent.parent.name)
            if variants is not None and variant not in variants:
                continue
            ref = RunRef(str(cfg["env_id"]), variant, int(cfg.get("seed", 0)), csv.parent)
            key = (ref.env_id, ref.variant, ref.seed)
            if key in found and found[key].path.resolve() != ref.path.resolve():
                raise UsageError(f"two runs of {ref.env_id} {ref.variant} seed {ref.seed}: "
                                 f"{found[key].path} and {ref.path}; pass roots that hold one of them")
            found[key] = ref
    out: dict[str, dict[str, list[RunRef]]] = defaultdict(lambda: defaultdict(list))
    for key in sorted(found):
        ref = found[key]
        out[ref.env_id][ref.variant].append(ref)
    return {env: dict(vs) for env, vs in out.items()}


def name_of(variant: str) -> str:
    """A variant's display name."""
    return NAMES.get(variant, variant)


def _window_counts(run: stats.Run, idx: int, window: int = stats.WINDOW) -> tuple[int, int]:
    """(successes, test episodes) in the smoothing window that ends at epoch index ``idx``."""
    lo = max(0, idx + 1 - window)
    return int(run.successes[lo:idx + 1].sum()), run.n_test * (idx + 1 - lo)


def _est(e: stats.Estimate) -> dict[str, float | None]:
    return {"value": e.value, "low": e.low, "high": e.high}


def _iqm(x: np.ndarray, reps: int) -> dict[str, float | None]:
    """IQM with its bootstrap interval; no interval (None) from a single seed."""
    if len(x) < 2:
        return {"value": float(x[0]), "low": None, "high": None}
    return _est(stats.iqm_ci(x, reps=reps))


def default_budgets(horizon: int) -> tuple[int, ...]:
    """A third, two thirds and all of the horizon, rounded down to 100 episodes."""
    return tuple(sorted({max(100, horizon * k // 300 * 100) for k in (1, 2, 3)}))


def summarize_env(env_id: str, variants: dict[str, list[RunRef]], reference: str | None = None,
                  levels: tuple[float, ...] = LEVELS, budgets: tuple[int, ...] | None = None,
                  horizon: int | None = None, names: dict[str, str] | None = None,
                  longest_only: bool = True, reps: int = stats.REPS) -> dict[str, Any]:
    """Every statistic of one env, JSON-ready (see the module docstring for the definitions).
    ``horizon``: cut and censor every run there (default: the shortest counted run); ``names``:
    display names of the variants (default: :data:`NAMES`); ``longest_only``: count only the
    seeds at a variant's furthest epoch, listing the others as in progress (False: count all);
    ``reps``: bootstrap repetitions of every interval."""
    loaded: dict[str, list[stats.Run]] = {}
    behind: dict[str, dict[int, int]] = {}
    seeds_of: dict[str, list[int]] = {}
    for v, refs in variants.items():
        runs = [stats.load_run(r.path) for r in refs]
        counted = _counted(runs) if longest_only else [True] * len(runs)
        loaded[v] = [r for r, c in zip(runs, counted, strict=True) if c]
        seeds_of[v] = [ref.seed for ref, c in zip(refs, counted, strict=True) if c]
        behind[v] = {ref.seed: len(r) for ref, r, c in zip(refs, runs, counted, strict=True) if not c}
    ref = reference if reference is not None else next((r for r in REFERENCES if r in loaded), None)
    if ref is not None and ref not in loaded:
        raise UsageError(f"{env_id}: no runs of the reference variant {ref!r} (have {sorted(loaded)})")
    shortest = stats.common_horizon([r for rs in loaded.values() for r in rs])
    horizon = shortest if horizon is None else min(horizon, shortest)
    loaded = {v: [r.truncated(int(np.searchsorted(r.episodes, horizon, side="right"))) for r in rs]
              for v, rs in loaded.items()}
    budgets = default_budgets(horizon) if budgets is None else tuple(b for b in budgets if b <= horizon)
    known = list(NAMES)
    order = ([ref] if ref else []) + sorted((v for v in loaded if v != ref),
                                            key=lambda v: (known.index(v) if v in known else len(known), v))
    measured = {(v, lv): [i for i, r in enumerate(loaded[v]) if r.measures(lv)] for v in order for lv in levels}
    per_seed = {(v, lv): stats.episodes_to_level([loaded[v][i] for i in measured[v, lv]], lv, horizon=horizon)
                for v in order for lv in levels if measured[v, lv]}
    out_variants: dict[str, Any] = {}
    for v in order:
        rs = loaded[v]
        lv_out: dict[str, Any] = {}
        for lv in levels:
            stopped_below = [seeds_of[v][i] for i, r in enumerate(rs) if not r.measures(lv)]
            if (v, lv) not in per_seed:
                lv_out[str(lv)] = {"median_curve": None, "per_seed": [], "stopped_below": stopped_below,
                                   "median": None, "q1": None, "q3": None, "censored": 0,
                                   "iqm": None, "ratio_vs_reference": None, "both_censored": False}
                continue
            reach = per_seed[v, lv]
            x = np.array([r.episodes for r in reach], float)
            med, q1, q3 = stats.quartiles(x)
            mc = stats.median_reach([rs[i] for i in measured[v, lv]], lv)
            ratio, both_censored = None, False
            if ref is not None and v != ref and (ref, lv) in per_seed:
                xr = np.array([r.episodes for r in per_seed[ref, lv]], float)
                # every seed of both sides censored at the horizon: the ratio says nothing
                both_censored = all(r.censored for r in reach) and all(r.censored for r in per_seed[ref, lv])
                if not both_censored:
                    if min(len(xr), len(x)) < 2:  # one seed: no spread to bootstrap
                        ratio = {"value": stats.iqm(xr) / stats.iqm(x), "low": None, "high": None,
                                 "excludes_1": None}
                    else:
                        est = stats.ratio_ci(xr, x, reps=reps)
                        ratio = {**_est(est), "excludes_1": est.excludes(1.0)}
            lv_out[str(lv)] = {
                "median_curve": {"episodes": mc.episodes, "censored": mc.censored},
                "per_seed": [{"seed": seeds_of[v][i], "episodes": r.episodes, "censored": r.censored}
                             for i, r in zip(measured[v, lv], reach, strict=True)],
                "stopped_below": stopped_below,
                "median": med, "q1": q1, "q3": q3, "censored": sum(r.censored for r in reach),
                "iqm": _iqm(x, reps), "ratio_vs_reference": ratio, "both_censored": both_censored,
            }
        b_out: dict[str, Any] = {}
        for b in budgets:
            counts: list[tuple[int, int, int]] = []  # (seed, successes, episodes)
            for s_, r in zip(seeds_of[v], rs, strict=True):
                idx = np.nonzero(r.episodes <= b)[0]
                if len(idx) and (r.stopped_at is None or int(r.episodes[-1]) >= b):  # not past a stop
                    counts.append((s_, *_window_counts(r, int(idx[-1]))))
            if not counts:
                b_out[str(b)] = {"per_seed": [], "median": None, "q1": None, "q3": None, "iqm": None}
                continue
            vals = np.array([k / n for _, k, n in counts])
            med, q1, q3 = stats.quartiles(vals)
            b_out[str(b)] = {"per_seed": [{"seed": s_, "successes": k, "episodes": n} for s_, k, n in counts],
                             "median": med, "q1": q1, "q3": q3, "iqm": _iqm(vals, reps)}
        out_variants[v] = {"name": (names or {}).get(v, name_of(v)), "seeds": seeds_of[v], "epochs": max(len(r) for r in rs),
                           "in_progress": {f"seed{s}": e for s, e in behind[v].items()},
                           "levels": lv_out, "budgets": b_out}
    claim = next((c for e, _, c in PAPER_PANELS if e == env_id), None)
    return {"env_id": env_id, "reference": ref, "horizon_episodes": horizon, "window": stats.WINDOW, "reps": reps,
            "n_test": loaded[order[0]][0].n_test, "paper_claim": claim, "variants": out_variants}


def _cell(e: dict[str, Any], fmt: str = "{:,.0f}") -> str:
    if e["low"] is None:
        return f"{fmt.format(e['value'])} (one seed: no interval)"
    return f"{fmt.format(e['value'])} [{fmt.format(e['low'])}, {fmt.format(e['high'])}]"


HEADER = ("Success is the exact trailing mean over {window} epochs of the integer test successes "
          "({n_test} deterministic episodes an epoch). A seed reaches a level at the first epoch whose "
          "smoothed success is at least the level; a seed that never does is censored at the horizon "
          "({horizon:,} episodes, at most the shortest counted run that did not stop at a `--target-success`) and "
          "counts as the horizon. A seed that stopped at its target counts at the levels up to that target, "
          "not above it nor at budgets past its stop, and holds its last smoothed success in the median "
          "curve and the plots. Medians (IQR) and "
          "IQMs with stratified-bootstrap 95 % CIs are over seeds (rliable, {reps:,} repetitions); the ratio is "
          "IQM(reference episodes) / IQM(variant episodes), above 1 is fewer episodes.")


def env_markdown(s: dict[str, Any], figure: str | None = None) -> str:
    """One env's section of ``results.md``."""
    lines = [f"### {s['env_id']}", ""]
    if figure:
        lines += [f"![{s['env_id']}]({figure})", ""]
    if s["paper_claim"]:
        lines += [f"The paper's claim: {s['paper_claim']}.", ""]
    lines += [HEADER.format(window=s["window"], n_test=s["n_test"], horizon=s["horizon_episodes"], reps=s["reps"]), "",
              stats_markdown(s)]
    lines += ["", "Per seed, episodes to " + " / ".join(next(iter(s["variants"].values()))["levels"])
              + " (`>` censored, `stopped` a seed that stopped at a lower target):", "", "| variant | per seed |", "|---|---|"]
    for d in s["variants"].values():
        by_seed = [{p["seed"]: p for p in x["per_seed"]} for x in d["levels"].values()]
        cells = [f"seed{seed}: " + " / ".join(((">" if p["censored"] else "") + f"{p['episodes']:,}")
                                              if (p := lv.get(seed)) else "stopped" for lv in by_seed)
                 for seed in d["seeds"]]
        lines.append(f"| {d['name']} | {'; '.join(cells)} |")
    return "\n".join(lines) + "\n"


def stats_markdown(s: dict[str, Any]) -> str:
    """The two tables of one env's summary: episodes to each level, and success at the budgets."""
    lines = ["| variant | seeds | level | median curve reaches | per seed: median (IQR) | censored | "
              "IQM [95 % CI] | ratio vs reference [95 % CI] | interval excludes 1.0x |",
              "|---|---|---|---|---|---|---|---|---|"]
    for d in s["variants"].values():
        seeds = f"{len(d['seeds'])}" + (f" (in progress: {', '.join(f'{k} at epoch {e}' for k, e in d['in_progress'].items())})"
                                        if d["in_progress"] else "")
        for lv, x in d["levels"].items():
            mc = x["median_curve"]
            below = x.get("stopped_below") or []
            if mc is None:
                lines.append(f"| {d['name']} | {seeds} | {lv} | not measured: every seed stopped at a lower target "
                             "| - | - | - | - | - |")
                continue
            if below:
                seeds_lv = f"{len(x['per_seed'])} (seed {', '.join(map(str, below))} stopped at a lower target)"
            else:
                seeds_lv = seeds
            reach = f">{mc['episodes']:,} (not reached)" if mc["censored"] else f"{mc['episodes']:,}"
            ratio, excl = ("- (both sides censored: not reached)", "-") if x.get("both_censored") else ("-", "-")
            if x["ratio_vs_reference"] is not None:
                ratio = _cell(x["ratio_vs_reference"], "{:.2f}") + "x"
                excl = {True: "yes", False: "no", None: "-"}[x["ratio_vs_reference"]["excludes_1"]]
            lines.append(f"| {d['name']} | {seeds_lv} | {lv} | {reach} | {x['median']:,.0f} "
                         f"({x['q1']:,.0f}-{x['q3']:,.0f}) | {x['censored']} of {len(x['per_seed'])} | "
                         f"{_cell(x['iqm'])} | {ratio} | {excl} |")
    budgets = list(next(iter(s["variants"].values()))["budgets"])
    if budgets:
        lines += ["", "| variant | " + " | ".join(f"success at {int(b):,} episodes: median (IQR); IQM [95 % CI]"
                                                   for b in budgets) + " |",
                  "|---|" + "---|" * len(budgets)]
        for d in s["variants"].values():
            cells = [f"{x['median']:.2f} ({x['q1']:.2f}-{x['q3']:.2f}); {_cell(x['iqm'], '{:.2f}')}"
                     + (f" ({len(x['per_seed'])} seeds)" if len(x["per_seed"]) < len(d["seeds"]) else "")
                     if x["per_seed"] else "- (every seed stopped before)" for x in d["budgets"].values()]
            lines.append(f"| {d['name']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _counted(runs: list[stats.Run]) -> list[bool]:
    """Which runs count: those stopped at their target (finished) and those as long as the
    longest run still going; shorter ones are in progress."""
    top = max((len(r) for r in runs if r.stopped_at is None), default=0)
    return [r.stopped_at is not None or len(r) >= top for r in runs]


def _curves(refs: list[RunRef], horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """(episodes, seeds x epochs smoothed success) over the epochs every counted run has, up to
    ``horizon``; a run stopped at its target holds its last value (:func:`herrank.stats.held_curve`)."""
    runs = [stats.load_run(r.path) for r in refs]
    runs = [r.truncated(int(np.searchsorted(r.episodes, horizon, side="right")))
            for r, c in zip(runs, _counted(runs), strict=True) if c]
    n = stats.common_epochs(runs)
    full = next(r for r in runs if len(r) >= n)
    ys = np.array([[float(f) for f in stats.held_curve(r, n)] for r in runs])
    return full.episodes[:n], ys


def draw_env(ax: Any, curves: dict[str, tuple[np.ndarray, np.ndarray]], title: str) -> None:  # noqa: ANN401
    """Median and IQR band of the smoothed test success per variant (``curves``: variant ->
    :func:`_curves`, in drawing order), against episodes."""
    for v, (x, ys) in curves.items():
        med = np.median(ys, 0)
        line, = ax.plot(x, med, label=f"{name_of(v)} (n={len(ys)})")
        if len(ys) > 1:
            ax.fill_between(x, np.percentile(ys, 25, 0), np.percentile(ys, 75, 0), color=line.get_color(), alpha=0.2)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("training episodes")
    ax.set_ylabel(f"test success ({stats.WINDOW}-epoch mean)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(title, fontsize=10)


def write_report(roots: list[Path], out: Path, variants: list[str] | None = None, reference: str | None = None,
                 levels: tuple[float, ...] = LEVELS, budgets: tuple[int, ...] | None = None,
                 link_prefix: str = "", reps: int = stats.REPS) -> dict[str, Any]:
    """Write ``results.md``, ``summary.json``, ``<env>.png`` per env and ``panels.png`` to ``out``;
    returns the summary. ``link_prefix`` goes before figure names in ``results.md`` (for a page
    that embeds it from elsewhere)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    found = discover(roots, variants)
    if not found:
        raise UsageError("no runs (a progress.csv beside a config.json) below " + ", ".join(map(str, roots)))
    out.mkdir(parents=True, exist_ok=True)
    paper = [e for e, _, _ in PAPER_PANELS]
    envs = sorted(found, key=lambda e: (paper.index(e) if e in paper else len(paper), e))
    summary: dict[str, Any] = {"definitions": HEADER.split(" Medians")[0], "envs": {}}
    sections = []
    titles = {e: t for e, t, _ in PAPER_PANELS}
    curves: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    for env_id in envs:
        s = summarize_env(env_id, found[env_id], reference, levels, budgets, reps=reps)
        summary["envs"][env_id] = s
        curves[env_id] = {v: _curves(found[env_id][v], s["horizon_episodes"]) for v in s["variants"]}
        png = env_id.replace("/", "-") + ".png"
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        draw_env(ax, curves[env_id], titles.get(env_id, env_id))
        fig.tight_layout()
        fig.savefig(out / png, dpi=110)
        plt.close(fig)
        sections.append(env_markdown(s, link_prefix + png))
    panels = paper if any(e in found for e in paper) else envs
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels), 4.0), squeeze=False)
    for ax, env_id in zip(axes[0], panels, strict=True):
        if env_id in found:
            draw_env(ax, curves[env_id], titles.get(env_id, env_id))
        else:
            ax.set_title(titles.get(env_id, env_id), fontsize=10)
            ax.text(0.5, 0.5, "no runs yet", ha="center", va="center", transform=ax.transAxes)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(out / "panels.png", dpi=100)
    plt.close(fig)
    table = ["| env | variants (seeds) | horizon, episodes | ratio at " + " | ratio at ".join(map(str, levels))
             + " | the paper's claim |", "|---|---|---|" + "---|" * len(levels) + "---|"]
    for env_id in panels:
        if env_id not in summary["envs"]:
            table.append(f"| {env_id} | no runs yet | - |" + " - |" * len(levels) + " - |")
            continue
        s = summary["envs"][env_id]
        vs = "; ".join(f"{d['name']} ({len(d['seeds'])})" for d in s["variants"].values())
        cells = []
        for lv in levels:
            rs = [(d["name"], d["levels"][str(lv)]["ratio_vs_reference"]) for d in s["variants"].values()
                  if d["levels"][str(lv)]["ratio_vs_reference"] is not None]
            cells.append("; ".join(f"{n}: {_cell(r, '{:.2f}')}x" for n, r in rs) or "-")
        table.append(f"| {env_id} | {vs} | {s['horizon_episodes']:,} | " + " | ".join(cells)
                     + f" | {s['paper_claim'] or '-'} |")
    body = ("## All panels\n\n" + f"![panels]({link_prefix}panels.png)\n\n" + "\n".join(table) + "\n\n"
            + "\n".join(sections))
    (out / "results.md").write_text(body)
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    return summary
