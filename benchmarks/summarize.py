"""Turn the committed result files into plots and the README's results section.

    python benchmarks/summarize.py          # writes plots, benchmarks/results/summary.md, README.md

Definitions (:mod:`herrank.stats`, which every table here uses): test successes are counted as
integers (10 deterministic episodes an epoch); "smoothed success" is their exact trailing mean
over 5 epochs; "median success" at an epoch is the median over seeds of the smoothed success;
"episodes to X" of a seed is the episodes at the first epoch whose smoothed success reaches X
(censored at the horizon if never); across seeds, the median curve's crossing, and the per-seed
median (IQR) and IQM with a stratified-bootstrap 95 % CI (rliable). A ratio is IQM(DDPG+HER
episodes) / IQM(variant episodes) with its bootstrap 95 % CI. IQR bands in plots are the
25th-75th percentiles over seeds of the same smoothed success.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
from sb3_peer import SB3_TAU

from herrank import report, stats
from herrank.logger import read_progress
from herrank.plot import plot_runs
from herrank.sweep import run_done
from herrank.vision.fit import PRESETS

ROOT = Path(__file__).resolve().parent.parent
RES = ROOT / "benchmarks" / "results"


def result(*parts: str) -> dict[str, Any] | None:
    """The JSON result file ``RES/parts...``, or None if it has not been produced."""
    f = RES.joinpath(*parts)
    return json.loads(f.read_text()) if f.exists() else None


def seeds(variant_dir: Path) -> list[Path]:
    """Seed directories of one variant that hold a progress.csv."""
    return sorted(d for d in variant_dir.glob("seed*") if (d / "progress.csv").exists())


def n_epochs(seed_dir: Path) -> int:
    """Epochs logged by one run."""
    return len(read_progress(seed_dir / "progress.csv"))


def in_progress(behind: list[Path]) -> str:
    """'; in progress: seedN at epoch E, ...' for seeds still running, or ''."""
    return ("; in progress: " + ", ".join(f"{d.name} at epoch {n_epochs(d)}" for d in behind)
            if behind else "")


def longest_seeds(variant_dir: Path) -> tuple[list[Path], list[Path]]:
    """(seeds that reached the variant's furthest epoch, seeds still behind them)."""
    ds = seeds(variant_dir)
    n = {d: n_epochs(d) for d in ds}
    top = max(n.values(), default=0)
    return [d for d in ds if n[d] == top], [d for d in ds if n[d] < top]


def runs_of(variant_dir: Path, dirs: list[Path] | None = None) -> list[stats.Run]:
    """The runs (integer successes) of a variant's seeds, or of the seed directories ``dirs``."""
    return [stats.load_run(d) for d in (dirs if dirs is not None else seeds(variant_dir))]


def curves(variant_dir: Path, dirs: list[Path] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(epochs, episodes, per-seed smoothed success) over the epochs every seed has reached.

    For display (medians, IQR); crossings are found exactly with :mod:`herrank.stats`."""
    runs = runs_of(variant_dir, dirs)
    n = min(len(r) for r in runs)
    ys = np.stack([[float(x) for x in stats.smoothed(r.truncated(n))] for r in runs])
    return runs[0].epochs[:n], runs[0].episodes[:n], ys


def reach_at(runs: list[stats.Run], level: float) -> str:
    """``LEVEL at epoch E (N episodes)`` or ``LEVEL not reached by epoch E``."""
    text = first_reach(runs, level)
    return f"{level} {text}" if text.startswith("not") else f"{level} at {text}"


def first_reach(runs: list[stats.Run], level: float) -> str:
    """``epoch E (N episodes)`` of the median curve's first crossing, or 'not reached by epoch E'."""
    r = stats.median_reach(runs, level)
    if r.censored:
        return f"not reached by epoch {min(len(x) for x in runs)}"
    return f"epoch {r.epoch} ({r.episodes:,} episodes)"


STATS_HEADER = ("Uncertainty (`herrank.stats`): success is the exact trailing mean over 5 epochs of the "
                "integer test successes (10 episodes an epoch); \"reaches\" is the first epoch at which it is "
                ">= the level; a seed that never reaches it is censored at the horizon (the shortest run) "
                f"and counted as the horizon; IQM with stratified-bootstrap 95 % CIs (rliable, {stats.REPS:,} "
                "reps); ratio = IQM(DDPG+HER episodes) / IQM(variant episodes), above 1 is faster.")


def stats_table(base: Path, present: list[tuple[str, str]], levels: tuple[float, ...],
                ref: str = "ddpg-her", runs: dict[str, list[Path]] | None = None,
                budgets: tuple[int, ...] = (), horizon: int | None = None) -> str:
    """``herrank report``'s tables (:func:`herrank.report.summarize_env`) for the variants
    ``present`` (label, display name) of one task: episodes to each level against ``ref``, and
    success at ``budgets``. ``runs`` (variant -> seed directories) replaces the seeds found under
    ``base``; ``horizon`` cuts every run there."""
    runs = runs or {v: seeds(base / v) for v, _ in present}
    refs = {v: [report.RunRef("", v, int(d.name.removeprefix("seed")), d) for d in runs[v]]
            for v, _ in present if runs.get(v)}
    s = report.summarize_env(base.name, refs, reference=ref, levels=levels, budgets=budgets,
                             horizon=horizon, names=dict(present), longest_only=False)
    return report.stats_markdown(s)


def fetchreach() -> str:
    """The FetchReach-v4 table: test success per epoch and seed."""
    vdir = RES / "fetchreach" / "ddpg-her"
    rows = []
    for d in seeds(vdir):
        r = read_progress(d / "progress.csv")
        s = [x["test/success_rate"] for x in r]
        hit = next((int(x["epoch"]) for x in r if x["test/success_rate"] >= 0.95), None)
        rows.append(f"| {d.name} | {' '.join(f'{v:.2f}' for v in s)} | {hit if hit else 'no'} |")
    if not rows:
        return ""
    return ("### FetchReach-v4 (baselines preset, n_cycles 10, 5 epochs)\n\n"
            "`python -m experiments.sweep --env FetchReach-v4 --epochs 5 --seeds 0 1 2 "
            "--variant ddpg-her= --runs runs/fetchreach --results benchmarks/results/fetchreach`\n\n"
            "| seed | test success per epoch | first epoch >= 0.95 |\n|---|---|---|\n" + "\n".join(rows) + "\n")


def variant_cell(variant_dir: Path, dirs: list[Path] | None = None) -> tuple[str, int]:
    """A variant's (or the seed directories ``dirs``') 'median reaches 0.5 / 0.9; median (IQR) at
    its last epoch' text, and the index of that epoch (to read another variant's median there)."""
    ep, episodes, ys = curves(variant_dir, dirs)
    med, q1, q3 = np.median(ys, 0), np.percentile(ys, 25, 0), np.percentile(ys, 75, 0)
    rs = runs_of(variant_dir, dirs)
    return (f"{reach_at(rs, 0.5)}; {reach_at(rs, 0.9)}; "
            f"median (IQR) at epoch {int(ep[-1])} {med[-1]:.2f} ({q1[-1]:.2f}-{q3[-1]:.2f})"), int(ep[-1]) - 1


def fetchpush() -> str:
    """The FetchPush-v4 DDPG+HER curves and table, with the SB3 peer."""
    base = RES / "fetchpush"
    ours = base / "ddpg-her"
    done, behind = longest_seeds(ours)  # a seed still running would cut every curve short
    if not done:
        return ""
    dirs = (done + seeds(base / "ddpg-her-flush") + seeds(base / "sb3-ddpg-her") + seeds(base / "sb3-fair")
            + seeds(base / "ddpg-her-xavier") + seeds(base / "ddpg-her-bf16"))
    plot_runs(dirs, base / "fetchpush.png", title="FetchPush-v4, baselines single-worker schedule",
              smooth=5)
    ep, episodes, ys = curves(ours, done)
    med = np.median(ys, 0)
    q1, q3 = np.percentile(ys, 25, 0), np.percentile(ys, 75, 0)
    last = [read_progress(d / "progress.csv")[-1] for d in done]
    lines = [
        "### FetchPush-v4 (baselines single-worker schedule: 50 cycles x 2 episodes, 40 updates of 256)\n",
        "`python -m experiments.sweep --env FetchPush-v4 --epochs 150 --seeds 0 1 2 --variant ddpg-her= "
        "--runs runs/fetchpush --results benchmarks/results/fetchpush` and "
        "`python benchmarks/fetchpush_sb3.py --steps 750000 --seed S --run-dir runs/fetchpush/sb3-fair/seedS --threads 1` "
        "for the fair SB3 peer (a second invocation on the same run directory resumes it from its checkpoint)\n",
        "![FetchPush](benchmarks/results/fetchpush/fetchpush.png)\n",
        "| | herrank DDPG+HER (`ddpg-her`: the code of 2026-12-13, before row-by-row acting and `--flush-denormal`, on an earlier machine) |\n|---|---|",
        f"| seeds | {len(ys)} (epochs reached: {', '.join(str(int(r['epoch'])) for r in last)}){in_progress(behind)} |",
        f"| median success 0.5 | {first_reach(runs_of(ours, done), 0.5)} |",
        f"| median success 0.9 | {first_reach(runs_of(ours, done), 0.9)} |",
        f"| median (IQR) at epoch {int(ep[-1])} | {med[-1]:.2f} ({q1[-1]:.2f}-{q3[-1]:.2f}) |",
        f"| wall-clock per epoch (median over epochs and seeds) | "
        f"{np.median([x['time/train_s'] + x['time/test_s'] for d in done for x in read_progress(d / 'progress.csv')]):.0f} s |",
    ]
    fl = seeds(base / "ddpg-her-flush")
    if fl:
        flast = [read_progress(d / "progress.csv")[-1] for d in fl]
        text, k = variant_cell(base / "ddpg-her-flush")
        lines.append(f"| `ddpg-her-flush`: the present code (with `--flush-denormal`, the default since 7362a9c; "
                     f"the sweep above with `--seeds {' '.join(d.name[4:] for d in fl)} --variant ddpg-her-flush=`), "
                     f"{len(fl)} seeds (epochs reached: {', '.join(str(int(r['epoch'])) for r in flast)}) | "
                     f"{text}" + (f", `ddpg-her` there {med[k]:.2f}" if k < len(med) else "") + " |")
    same = result("same_as_1f433af.json")
    if fl and same is not None and same["first_different_epoch"] is None:
        pooled = done + fl
        text, _ = variant_cell(ours, pooled)
        lines.append(f"| both together, {len(pooled)} seeds: one algorithm (the present code acting as "
                     f"1f433af did trains bit for bit as 1f433af for {same['epochs_compared']} epochs, "
                     f"`same_as_1f433af.json`) | {text} |")
    xav = seeds(base / "ddpg-her-xavier")
    if xav:
        text, k = variant_cell(base / "ddpg-her-xavier")
        ref = ""
        if fl:
            _, _, pys = curves(ours, done + fl)
            if k < pys.shape[1]:  # the pooled seeds' median at the same epoch, where they have it
                ref = f", the {len(pys)} `ddpg-her` and `ddpg-her-flush` seeds there {np.median(pys[:, k]):.2f}"
        lines.append(f"| `--init xavier` (baselines' init: Xavier-uniform weights, zero biases; the sweep above with "
                     f"`--variant \"ddpg-her-xavier=--init xavier\"`), {len(xav)} seed(s) to epoch {k + 1} | {text}{ref} |")
    bf = seeds(base / "ddpg-her-bf16")
    if bf:
        text, k = variant_cell(base / "ddpg-her-bf16")
        lines.append(f"| `--matmul-precision bf16`, {len(bf)} seed(s) to epoch {k + 1} | {text}, "
                     f"float32 there {med[min(k, len(med) - 1)]:.2f} |")
    fair = seeds(base / "sb3-fair")
    for d in fair:
        r = stats.load_run(d)
        sm = stats.smoothed(r)
        k = min(len(r), len(med))
        lines.append(f"| fair SB3 DDPG+HER peer ({d.name}; per-step tau {SB3_TAU:.5f}, VecNormalize; "
                     f"[the table](throughput.md#the-sb3-peer-and-what-it-gets)) | {len(r)} epochs, "
                     f"{int(r.env_steps[-1]):,} steps; smoothed success {float(sm[-1]):.2f} at the last epoch, best "
                     f"{float(max(sm)):.2f}; herrank `ddpg-her` median at the same {int(r.env_steps[k - 1]):,} steps "
                     f"{med[k - 1]:.2f} |")
    for d in seeds(base / "sb3-tqc"):
        r = stats.load_run(d)
        sm = stats.smoothed(r)
        steps = int(r.env_steps[-1])
        k = int(np.searchsorted(np.asarray(run_steps(base)), steps, side="right"))
        here = f"{med[k - 1]:.2f}" if k else "no epoch yet (its first is at 5,000 steps)"
        lines.append(f"| RL-Zoo TQC+HER peer ({d.name}; 3x512, batch 2048, one update per step) | "
                     f"{len(r)} evaluations to {steps:,} steps in {r.wall_s[-1] / 3600:.2f} h of one core; "
                     f"smoothed success {float(sm[-1]):.2f} at the last; herrank `ddpg-her` median by then {here}; "
                     "curves per step and per second in [peers.png](../benchmarks/results/fetchpush/peers.png) |")
    sb3 = seeds(base / "sb3-ddpg-her")
    if sb3:
        log = read_progress(sb3[0] / "progress.csv")
        best = max(x["test/success_rate"] for x in log)
        lines.append(f"| earlier SB3 peer (tau 0.05 per step, no normaliser), seed 0 | {len(log)} evaluations up to "
                     f"{int(log[-1]['env_steps']):,} steps; best test success {best:.2f}, last "
                     f"{log[-1]['test/success_rate']:.2f} |")
        k = min(len(log), len(med))
        lines.append(f"| herrank `ddpg-her` median at the same {int(log[k - 1]['env_steps']):,} steps | {med[k - 1]:.2f} |")
    present = [(v, f"`{v}`") for v in ("ddpg-her", "ddpg-her-flush", "ddpg-her-xavier") if seeds(base / v)]
    lines += ["", per_seed_table(base, present, (0.5, 0.9))]
    groups = {"ddpg-her": done, "ddpg-her-flush": fl, "pooled": done + fl, "ddpg-her-xavier": xav, "ddpg-her-bf16": bf}
    names = [("ddpg-her", "`ddpg-her`"), ("ddpg-her-flush", "`ddpg-her-flush`"),
             ("pooled", "`ddpg-her` + `ddpg-her-flush` (one algorithm)"), ("ddpg-her-xavier", "`--init xavier`"),
             ("ddpg-her-bf16", "`--matmul-precision bf16`")]
    cut = min(stats.load_run(d).episodes[-1] for ds in groups.values() for d in ds)
    lines += ["", STATS_HEADER + f" Ratios against `ddpg-her`; every run cut at {cut:,} episodes (the shortest).", "",
              stats_table(base, [(v, n) for v, n in names if groups[v]], (0.5, 0.9),
                          runs={v: g for v, g in groups.items() if g}, budgets=(5000, 10000, int(cut)),
                          horizon=int(cut))]
    if len(fair) >= 2:  # the fair peer against the pooled herrank seeds, at the peer's horizon
        fcut = min(stats.load_run(d).episodes[-1] for d in fair)
        lines += ["", f"The fair SB3 peer against herrank, {len(fair)} peer seeds and the {len(done + fl)} pooled "
                  f"`ddpg-her` seeds, every run cut at {fcut:,} episodes (the peer's shortest; 50 env steps an "
                  "episode, 10 deterministic test episodes per 100 on both sides). " + STATS_HEADER
                  + " Here the ratio's reference is herrank, so below 1 means the peer needs more episodes.", "",
                  stats_table(base, [("ddpg-her", "herrank `ddpg-her` + `ddpg-her-flush`"),
                                     ("sb3-fair", "fair SB3 DDPG+HER peer")], (0.5, 0.9),
                              runs={"ddpg-her": done + fl, "sb3-fair": fair},
                              budgets=(2500, 5000, 10000, int(fcut)), horizon=int(fcut))]
    return "\n".join(lines) + "\n"


THROUGHPUT_SETTINGS = {
    "t1_par_episodes": "`--parallel-update --vector-mode episodes` (exact, the fastest)",
    "t1_par_episodes_rerun": "the same, a second invocation",
    "t1_par_episodes_third": "the same, a third invocation",
    "t1_par_episodes_sb3fastenv": "the same, with SB3's env given herrank's faster Fetch step too (†)",
    "t1_par_episodes_bf16_sb3ieee": "the same + `--matmul-precision bf16` (SB3 in float32) (†)",
    "t1": "1 thread (†)",
    "t2": "2 intra-op threads (†)",
    "t1_par": "`--parallel-update` (actor half in a helper process) (†)",
    "t1_par_split": "`--parallel-update --vector-mode split` (†)",
    "t1_par_split_bf16_sb3ieee": "the same + `--matmul-precision bf16` (SB3 in float32) (†)",
    "t1_par_split_bf16": "the same + `--matmul-precision bf16` (SB3 in bf16 too) (†)",
}


def throughput() -> str:
    """The throughput table against SB3, from benchmarks/results/throughput*.json."""
    out = []
    for name, label in THROUGHPUT_SETTINGS.items():
        d = result(f"throughput_{name}.json")
        if d is None:
            continue
        m = d["herrank"]["median"]
        out.append(f"| {label} | {d.get('sb3_threads', d['threads'])} | {m['steps_per_s']:.0f} | {d['sb3']['median_steps_per_s']:.0f} | "
                   f"**{d['ratio_median']:.2f}x** | {m['updates_per_s']:.0f} | {m['update_ms']:.1f} | "
                   f"{100 * m['share_env']:.0f} / {100 * m['share_inference']:.0f} / "
                   f"{100 * m['share_sample']:.0f} / {100 * m['share_update']:.0f} |")
    if not out:
        return ""
    return ("### Throughput on FetchPush-v4 (env steps/s including training)\n\n"
            "`python benchmarks/throughput.py --reps R --cycles 10 --threads T [--parallel-update] "
            "[--vector-mode episodes] [--matmul-precision bf16] [--sb3-threads T]` (the exact command is "
            "in each JSON): herrank and SB3 interleaved in one process, 3 or 5 repetitions of 1,000 "
            "timed steps, medians; nothing else ran meanwhile (training runs paused). Each row is one invocation; the shared "
            "host's speed drifts between invocations (see the SB3 column), so compare ratios. "
            "The first two rows were measured at 1898051 (with `--flush-denormal`, the default, and the "
            "update compiled by TorchScript). Rows marked † were measured at earlier commits: the first two of "
            "them at b55a0c0, before the written-out update (`herrank/agent/fast/grads.py`) and the actor's Adam "
            "step in the helper; the others also before the numpy actor for acting, the faster Fetch step "
            "(`herrank/envs/fast.py`) and, for most, `--vector-mode episodes`. "
            "The two-core settings are explained in [docs/throughput.md](docs/throughput.md).\n\n"
            "| herrank setting | SB3 threads | herrank steps/s | SB3 steps/s | ratio | herrank updates/s | "
            "ms/update | % time env / inference / sampling / update |\n|---|---|---|---|---|---|---|---|\n"
            + "\n".join(out) + "\n" + vs_commit() + denormals() + parallel_update() + env_steps()
            + update_kernels())


POOLED_INVOCATIONS = ("t1_par_episodes", "t1_par_episodes_rerun", "t1_par_episodes_third")


def throughput_doc_table() -> str:
    """docs/throughput.md's table: every invocation's median ratio and per-repetition ratios,
    and the pooled repetitions of the three invocations of the fastest exact setting."""
    rows = ["| herrank setting | ratio to SB3 (median) | per repetition | SB3 steps/s (min-max) | file |",
            "|---|---|---|---|---|"]
    for name, label in THROUGHPUT_SETTINGS.items():
        d = result(f"throughput_{name}.json")
        if d is None:
            continue
        sb3 = [r["steps_per_s"] for r in d["sb3"]["runs"]]
        rows.append(f"| {label} | **{d['ratio_median']:.2f}x** | {', '.join(f'{x:.2f}' for x in d['ratio_per_rep'])} | "
                    f"{min(sb3):.0f}-{max(sb3):.0f} | `throughput_{name}.json` |")
    pooled = [x for n in POOLED_INVOCATIONS if (d := result(f"throughput_{n}.json")) for x in d["ratio_per_rep"]]
    text = ("What each side gets: herrank runs its exact, faster Fetch step (`herrank/envs/fast.py`), "
            "its updates with denormals flushed (`--flush-denormal`, the default) and, where the setting "
            "says so, the actor's half of each update in a helper process and the second env in an "
            "episode worker; the SB3 peer runs stock gymnasium-robotics (except where marked), IEEE "
            "floats, and the torch threads given in its JSON (`sb3_threads`).\n\n")
    fair_rows = []
    for path in sorted(RES.glob("throughput_fair_*.json")) + sorted(RES.glob("throughput_tqc_*.json")):
        d = json.loads(path.read_text())
        m = d["herrank"]["median"]
        peer = "fair SB3 DDPG+HER" if d.get("peer", "ddpg") == "ddpg" else "RL-Zoo TQC+HER"
        est = stats.iqm_ci(np.array(d["ratio_per_rep"]))
        fair_rows.append(f"| `{d['command'].removeprefix('python benchmarks/throughput.py ')}` | {peer} | "
                         f"{d.get('sb3_threads', d['threads'])} | {m['steps_per_s']:.0f} | "
                         f"{d['sb3']['median_steps_per_s']:.2f} | **{d['ratio_median']:.2f}x** (IQM {est.text('{:.2f}')}x) | "
                         f"{len(d['ratio_per_rep'])} | `{path.name}` |")
    if fair_rows:
        text += ("With the peers of `sb3_peer.py` (the fair DDPG peer of the table above, and RL-Zoo's TQC), "
                 "side by side in one process, medians of the repetitions:\n\n"
                 "| arguments | peer | peer threads | herrank steps/s | peer steps/s | ratio | reps | file |\n"
                 "|---|---|---|---|---|---|---|---|\n" + "\n".join(fair_rows) + "\n\n")
        for path in sorted(RES.glob("throughput_tqc_*.json")):
            d = json.loads(path.read_text())
            sps = d["sb3"]["median_steps_per_s"]
            text += (f"At {sps:.2f} steps/s here, RL-Zoo's 1e6-step FetchPush recipe would take "
                     f"{1e6 / sps / 3600:.0f} hours ({1e6 / sps / 86400:.1f} days) of this host (`{path.name}`).\n\n")
    text += "Earlier peer (tau 0.05 per step, no normaliser):\n\n" + "\n".join(rows) + "\n"
    if pooled:
        est = stats.iqm_ci(np.array(pooled))
        text += (f"\nOver the {len(POOLED_INVOCATIONS)} invocations of `--parallel-update --vector-mode episodes`, the "
                 f"{len(pooled)} repetitions have a median ratio of {np.median(pooled):.2f}x, an IQM of "
                 f"{est.text('{:.2f}')}x (95 % CI), and range from {min(pooled):.2f}x to {max(pooled):.2f}x; "
                 f"{sum(x >= 3.0 for x in pooled)} of {len(pooled)} are at 3x or more.\n")
    return text


def sb3_peer_table() -> str:
    """What the fair SB3 peer gets, beside herrank's baselines preset (from sb3_peer.py)."""
    from sb3_peer import FAIR_PEER_TABLE

    rows = ["| setting | herrank `baselines` | SB3 DDPG + HerReplayBuffer (fair peer) |", "|---|---|---|"]
    rows += [f"| {a} | {b} | {c} |" for a, b, c in FAIR_PEER_TABLE]
    return "\n".join(rows) + "\n"


def splice(path: Path, tag: str, body: str) -> None:
    """Replace the text between ``<!-- TAG:begin -->`` and ``<!-- TAG:end -->`` in ``path``."""
    text = path.read_text()
    new = re.sub(rf"<!-- {tag}:begin -->.*<!-- {tag}:end -->",
                 lambda _: f"<!-- {tag}:begin -->\n{body}<!-- {tag}:end -->", text, flags=re.S)
    path.write_text(new)


def vs_commit() -> str:
    """herrank against an earlier commit of itself, from throughput_vs_*.json."""
    out = []
    for path in sorted(RES.glob("throughput_vs_*.json")):
        d = json.loads(path.read_text())
        pairs = ", ".join(f"{x:.2f}" for x in d["speedup_per_pair"])
        out.append(f"\nherrank at {d['new_commit']} against {d['old_commit']}, alternating in fresh processes "
                   f"(`{d['command']}`): {d['old']['median_steps_per_s']:.0f} -> {d['new']['median_steps_per_s']:.0f} "
                   f"steps/s, **{d['speedup_median']:.2f}x** (median of pairs {pairs}).\n")
    return "".join(out)


def parallel_update() -> str:
    """One update's cost in each setting, from update_kernels_parallel_t1.json."""
    d = result("update_kernels_parallel_t1.json")
    if d is None:
        return ""
    m, cap = d["median"], d["max_steps_per_s_if_only_updates"]
    return ("\nOne update on its own (`" + d["command"] + "`, medians of " + str(d["reps"]) + " interleaved reps): "
            f"{m['update_fp32_ms']:.1f} ms in float32 on one core, {m['update_fp32_parallel_ms']:.1f} ms with "
            f"the helper process ({d['parallel_speedup_fp32']:.2f}x, the same numbers); with bfloat16 GEMMs "
            f"{m['update_bf16_matmul_ms']:.1f} and {m['update_bf16_matmul_parallel_ms']:.1f} ms. At 0.4 updates "
            f"per env step the updates alone would allow {cap['update_fp32_parallel_ms']:.0f} env steps/s "
            f"in float32 ({cap['update_bf16_matmul_parallel_ms']:.0f} with bf16).\n")


def env_steps() -> str:
    """Vector-step and rollout times of the vector modes, from env_step.json."""
    d = result("env_step.json")
    if d is None:
        return ""
    m, raw = d["median_ms_per_vector_step"], d["raw_median"]
    roll = d.get("median_rollout_ms_per_step")
    return (f"\nStepping {d['envs']} FetchPush envs (`{d['command']}`, medians of {d['reps']} interleaved reps): "
            f"{m['sync']:.2f} ms per vector step in-process one after the other, {m['async']:.2f} ms with "
            f"gymnasium's `AsyncVectorEnv`, {m['split']:.2f} ms split."
            + (f" Whole exploring rollouts with the actor, per step of the batch: {roll['sync']:.2f} ms sync, "
               f"{roll['async']:.2f} async, {roll['split']:.2f} split and {roll['episodes']:.2f} with "
               f"`--vector-mode episodes` ({d['rollout_speedup_over_sync']['episodes']:.2f}x sync)." if roll else "")
            + f" One env's own step is {raw['unwrapped_step_ms']:.2f} ms"
            + (f" (stock gymnasium-robotics; {raw['unwrapped_step_fast_ms']:.2f} ms with herrank's "
               "faster Fetch step)" if "unwrapped_step_fast_ms" in raw else "")
            + f", {raw['mj_step_x_substeps_ms']:.2f} ms of it MuJoCo's 20 substeps."
            + (f" One action for one env, computed right after a MuJoCo step as in a rollout, takes "
               f"{raw['act_numpy_us']:.0f} us with herrank's numpy actor against {raw['act_torch_us']:.0f} us "
               "through torch." if "act_numpy_us" in raw else "")
            + (f" A pipe round trip to a process that sat idle for 1 ms takes {wake['blocking']:.0f} us when "
               f"both sides block and {wake['spinning']:.0f} us when they spin first (`herrank/spin.py`)."
               if (wake := d.get("pipe_round_trip_after_1ms_idle_us")) else "") + "\n")


def update_kernels() -> str:
    """The arithmetic floor of one update on one core."""
    d = result("update_kernels_t1.json")
    if d is None:
        return ""
    m, prof = d["median"], d["profile"]
    cap = 1e3 / (0.4 * prof["gemm_ms"])
    return ("\nThe floor on one core (`" + d["command"] + "`" + (f", {d['note']}" if d.get("note") else "")
            + f"): a 256^3 matmul runs at {m['gemm_fp32_gflops']:.0f} GFLOP/s in float32 and "
            f"{m['gemm_bf16_gflops']:.0f} in bfloat16; one update ({d['update_gflop']:.2f} GFLOP) takes "
            f"{m['update_fp32_ms']:.1f} ms in float32 ({100 * d['fp32_update_share_of_gemm_peak']:.0f} % of GEMM peak) "
            f"and {m['update_bf16_matmul_ms']:.1f} ms with bfloat16 GEMMs. At 0.4 updates per env step, "
            f"the updates alone cap one core at {d['max_steps_per_s_if_only_fp32_updates']:.0f} env steps/s "
            f"({d['max_steps_per_s_if_only_bf16_updates']:.0f} in bfloat16), before any env step. A profile "
            f"of the float32 update puts {100 * prof['gemm_ms'] / prof['profiled_update_ms']:.0f} % of its time "
            f"in the GEMMs themselves ({prof['gemm_ms']:.1f} of {prof['profiled_update_ms']:.1f} ms under the "
            f"profiler): with every other op gone, the updates alone would cap one core at about {cap:.0f} "
            "env steps/s.\n")


def denormals() -> str:
    """Denormals in an IEEE-mode FetchPush learner and what flushing them saves, from denormals.json."""
    d = result("denormals.json")
    if d is None:
        return ""
    last = d["training_without_flush"][-1]
    share = {k: 100 * last[k][0] / last[k][1] for k in ("critic_adam", "actor_adam", "weights")}
    m, sp = d["median"], d["speedup"]
    return ("\nDenormals (`" + d["command"] + "`" + (f", {d['note']}" if d.get("note") else "") + "): after "
            f"{last['epoch']} FetchPush epochs ({last['updates']:,} updates) in IEEE mode, "
            f"{share['critic_adam']:.0f} % of the critic's Adam moments and {share['actor_adam']:.0f} % of the "
            f"actor's are denormal ({share['weights']:.0f} % of the weights). From that state, one Adam step "
            f"takes {m['critic_adam_ieee_ms']:.2f} ms (critic) and {m['actor_adam_ieee_ms']:.2f} ms (actor) in "
            f"IEEE mode, {m['critic_adam_flush_ms']:.2f} and {m['actor_adam_flush_ms']:.2f} ms with "
            f"`--flush-denormal` ({sp['critic_adam']:.1f}x, {sp['actor_adam']:.1f}x); a one-process update, in "
            f"runs of 40, {m['update_ieee_ms']:.1f} against {m['update_flush_ms']:.1f} ms ({sp['update']:.2f}x).\n")


def memory() -> str:
    """The memory table: peak RSS and replay-buffer bytes."""
    d = result("memory.json")
    if d is None:
        return ""
    procs = "; ".join(f"{p['peak_rss_mb']:.0f} MiB" + (f" after {p['epochs']} short epochs" if "epochs" in p else "")
                      for p in d["training_processes"])
    return ("### Memory (FetchPush-v4, 1e6-transition buffer)\n\n`herrank train --env FetchPush-v4 --epochs 2 --n-cycles 5 --run-dir runs/mem_probe` then `python benchmarks/memory.py --from-run runs/mem_probe`. A full buffer adds its 144 MiB to the process.\n\n"
            f"| | MiB |\n|---|---|\n| buffer bytes, full (20,000 episodes) | {d['buffer_nbytes_mb']:.1f} |\n"
            f"| raw size of its episode arrays | {d['episode_arrays_raw_mb']:.1f} |\n"
            f"| a transition-major buffer (obs, next obs, goals, action, reward, done) | {d['transition_major_raw_mb']:.1f} |\n"
            f"| RSS growth while filling it | {d['rss_growth_on_fill_mb']:.1f} |\n"
            + (f"| peak RSS of FetchPush training processes | {procs} |\n" if procs else "")
            + door_detector_memory(d))


def door_detector_memory(d: dict[str, Any]) -> str:
    """Peak RSS and buffer-checkpoint size of door runs without and with a handle detector."""
    runs = d.get("door_handle_detector")
    if not runs:
        return ""
    rows = [f"| {name} | {r['episodes']} | {r['peak_rss_mb']:.0f} | {r['buffer_checkpoint_mb']:.2f} |"
            for name, r in runs.items()]
    return ("\nDoor runs one after the other (`" + d["command"] + "`): the handle detector's frames "
            "(10 of 128x128x3 uint8 an episode) reach the detector, not the replay buffer, so the "
            "buffer checkpoint is the same size; the difference in peak RSS lies outside the buffer (the "
            "detector, its frames and the end-effector renderer; not broken down further).\n\n"
            "| door run | episodes | peak RSS (MiB) | buffer checkpoint (MiB) |\n|---|---|---|---|\n"
            + "\n".join(rows) + "\n")


RANK_VARIANTS = (("ddpg-her", "DDPG+HER"), ("ddpg-her-rank", "+ ranking (oracle, filter)"),
                 ("ddpg-her-ebp", "+ EBP"), ("ddpg-her-soft", "+ soft rank priority"),
                 ("ddpg-her-rank-ebp", "+ ranking + EBP"), ("ddpg-her-ercnn", "+ ranking (ER-CNN, filter)"),
                 ("ddpg-her-ercnn-keypoint", "+ ranking (keypoint ER-CNN, filter)"),
                 ("ddpg-her-ercnn-focus", "+ ranking (keypoint ER-CNN on focus renders, async, filter)"))


def episodes_to(runs: list[stats.Run], level: float) -> int | None:
    """Episodes at the median curve's first crossing of ``level`` (None if never)."""
    r = stats.median_reach(runs, level)
    return None if r.censored else r.episodes


def per_seed_table(base: Path, present: list[tuple[str, str]], levels: tuple[float, ...]) -> str:
    """Episodes to each level per finished seed: with few seeds the median hides the spread."""
    done = {v: longest_seeds(base / v)[0] for v, _ in present}
    all_seeds = sorted({d.name for dirs in done.values() for d in dirs},
                       key=lambda n: int(n.removeprefix("seed")))
    lines = ["Per finished seed, episodes to a 5-epoch mean success of " + " / ".join(map(str, levels))
             + " (the same smoothing):", "",
             "| variant | " + " | ".join(all_seeds) + " |", "|---|" + "---|" * len(all_seeds)]
    for v, name in present:
        cells = {}
        for d in done[v]:
            run = stats.load_run(d)
            cells[d.name] = " / ".join(f"{x:,}" if (x := episodes_to([run], lv)) else "-"
                                       for lv in levels)
        lines.append(f"| {name} | " + " | ".join(cells.get(n, "unfinished") for n in all_seeds) + " |")
    return "\n".join(lines)


def reach_cells(reach: dict[float, int | None], ref: dict[float, int | None],
                last_epoch: int) -> tuple[list[str], list[str]]:
    """Table cells for the episodes to each level and their ratio against DDPG+HER's ``ref``."""
    cells = [f"{x:,}" if x else f"not by epoch {last_epoch}" for x in reach.values()]
    ratios = [f"{a / b:.2f}x" if (a := ref.get(lv)) and (b := x) else "n/a" for lv, x in reach.items()]
    return cells, ratios


def interim_table(base: Path, present: list[tuple[str, str]], levels: tuple[float, ...],
                  runs: dict[str, list[Path]] | None = None) -> str:
    """While some seeds still run: every seed of every variant, cut at the epoch all have reached.

    The main table uses only the seeds at each variant's furthest epoch; this one uses every seed,
    so a crossing that falls before the cut is already final. Empty when no seed is behind.
    ``runs`` (variant -> seed directories) replaces the seeds found under ``base``.
    """
    runs = runs or {v: seeds(base / v) for v, _ in present}
    lengths = {n_epochs(d) for v, _ in present for d in runs[v]}
    if len(lengths) < 2:
        return ""
    cut = min(lengths)
    lines = [f"While seeds still run: every seed of each variant, over the first {cut} epochs (the epoch "
             "every run has reached). A crossing listed here is final; one that is not reached may "
             "still come later.", "",
             "| variant | seeds | " + " | ".join(f"episodes to median {x}" for x in levels) + " | "
             + " | ".join(f"ratio vs DDPG+HER at {x}" for x in levels) + f" | median (IQR) at epoch {cut} |",
             "|---|---|" + "---|" * (2 * len(levels) + 1)]
    ref: dict[float, int | None] = {}
    for v, name in present:
        ep, episodes, ys = curves(base / v, runs[v])
        ep, episodes, ys = ep[:cut], episodes[:cut], ys[:, :cut]
        med = np.median(ys, 0)
        cut_runs = [r.truncated(cut) for r in runs_of(base / v, runs[v])]
        reach = {x: episodes_to(cut_runs, x) for x in levels}
        if v == "ddpg-her":
            ref = reach
        cells, ratios = reach_cells(reach, ref, cut)
        lines.append(f"| {name} | {len(ys)} | " + " | ".join(cells) + " | " + " | ".join(ratios)
                     + f" | {med[-1]:.2f} ({np.percentile(ys[:, -1], 25):.2f}-{np.percentile(ys[:, -1], 75):.2f}) |")
    return "\n".join(lines)


def ranking(task: str, env_id: str, levels: tuple[float, ...] = (0.5, 0.9), base: Path | None = None,
            command: str | None = None, doc: str = "docs/ranking.md", ref_variant: str = "ddpg-her") -> str:
    """The ranking comparison on one task: plot and table of every variant present, with ratios
    against ``ref_variant``."""
    base = RES / task if base is None else base
    present = [(v, name) for v, name in RANK_VARIANTS if seeds(base / v)]
    if len(present) < 2:
        return ""
    ref_name = dict(RANK_VARIANTS)[ref_variant]
    dirs = [d for v, _ in present for d in longest_seeds(base / v)[0]]
    plot_rel = base / f"ranking_{task}.png"
    plot_runs(dirs, plot_rel, title=f"{env_id}: experience ranking vs HER" + (" vs EBP" if "ebp" in str(present) else ""),
              smooth=5)
    head = "| variant | seeds (epochs reached) | " + " | ".join(
        f"episodes to median {x}" for x in levels) + " | " + " | ".join(
        f"ratio vs {ref_name} at {x}" for x in levels) + (" | final median (IQR) | mean success over the last 10 epochs, median (IQR) "
                                                        "| ranking cost per epoch | filtered (first 10 / last 10 epochs) | CNN-oracle agreement, mean over epochs |")
    rows = [head, "|" + "---|" * (7 + 2 * len(levels))]
    ref: dict[float, int | None] = {}
    for v, name in present:
        done, behind = longest_seeds(base / v)
        ep, episodes, ys = curves(base / v, done)
        med = np.median(ys, 0)
        q1, q3 = np.percentile(ys, 25, 0), np.percentile(ys, 75, 0)
        logs = [read_progress(d / "progress.csv") for d in done]
        reach = {x: episodes_to(runs_of(base / v, done), x) for x in levels}
        if v == ref_variant:
            ref = reach
        cost = np.median([r["time/rank_s"] / r["time/train_s"] for lg in logs for r in lg if "time/rank_s" in r])  \
            if any("time/rank_s" in r for lg in logs for r in lg) else float("nan")
        filt = [[r["rank/filtered_frac"] for r in lg if "rank/filtered_frac" in r] for lg in logs]
        filt_txt = (f"{np.mean([np.mean(f[:10]) for f in filt]):.2f} / {np.mean([np.mean(f[-10:]) for f in filt]):.2f}"
                    if all(filt) else "-")
        cells, ratios = reach_cells(reach, ref, int(ep[-1]))
        raw = np.stack([[r["test/success_rate"] for r in lg[:len(ep)]] for lg in logs])
        tail = raw[:, -10:].mean(1)
        agree = [r["rank/cnn_oracle_agreement"] for lg in logs for r in lg if "rank/cnn_oracle_agreement" in r]
        bal = [r["rank/cnn_oracle_balanced_agreement"] for lg in logs for r in lg
               if r.get("rank/cnn_oracle_balanced_agreement") == r.get("rank/cnn_oracle_balanced_agreement")
               and "rank/cnn_oracle_balanced_agreement" in r]
        agree_txt = (f"{np.mean(agree):.3f}" + (f" (balanced {np.mean(bal):.3f})" if bal else "")) if agree else "-"
        rows.append(f"| {name} | {len(ys)} ({', '.join(str(len(lg)) for lg in logs)}){in_progress(behind)} | " + " | ".join(cells)
                    + " | " + " | ".join(ratios) + f" | {med[-1]:.2f} ({q1[-1]:.2f}-{q3[-1]:.2f}) at epoch {int(ep[-1])} | "
                    + f"{np.median(tail):.2f} ({np.percentile(tail, 25):.2f}-{np.percentile(tail, 75):.2f}) | "
                    + (f"{100 * cost:.2f} %" if cost == cost else "-") + f" | {filt_txt} | {agree_txt} |")
    rows.append("\n" + per_seed_table(base, present, levels))
    done_runs = {v: longest_seeds(base / v)[0] for v, _ in present}
    horizon = min(stats.load_run(d).episodes[-1] for ds in done_runs.values() for d in ds)
    budgets = tuple(int(round(horizon * f / 1000) * 1000) for f in (1 / 3, 2 / 3, 1.0))
    own_ref = "" if ref_variant == "ddpg-her" else f" Here the reference of every ratio is {ref_name}, not DDPG+HER."
    rows.append("\n" + STATS_HEADER + own_ref + "\n\n" + stats_table(base, present, levels, runs=done_runs,
                                                            budgets=budgets, ref=ref_variant))
    interim = interim_table(base, present, levels)
    if interim:
        rows.append("\n" + interim)
    cost_file = RES / "ranking_cost.json"
    if cost_file.exists() and base == RES / task:
        c = json.loads(cost_file.read_text())
        full = c["sizes"][max(c["sizes"], key=int)]
        rows.append(f"\nAll that ranking adds to an epoch, weighted sampling included "
                    f"(`python benchmarks/ranking_cost.py`, buffer of {int(max(c['sizes'], key=int)):,} episodes): "
                    f"{full['added_s_per_epoch']:.2f} s, {100 * full['share_of_epoch']:.2f} % of a "
                    f"{c['median_epoch_s_ddpg_her']:.0f} s DDPG+HER epoch. Ratios above 1 mean fewer episodes "
                    "than DDPG+HER; medians over the seeds listed, so a single seed is an anecdote, not a claim.")
    command = command or f"python -m experiments.ranking --task {task}"
    return (f"### Experience ranking on {env_id}\n\n"
            f"`{command}` (see {doc})\n\n"
            f"![ranking]({plot_rel.relative_to(ROOT)})\n\n" + "\n".join(rows) + "\n")


def accuracy_triple(t: dict[str, Any]) -> tuple[float, float, float]:
    """(plain, majority-class, balanced) accuracy of an eval dict, from its confusion matrix."""
    cm = np.asarray(t["confusion"], np.int64)
    support = cm.sum(1)
    recall = [cm[k, k] / support[k] for k in range(len(cm)) if support[k]]
    return float(np.trace(cm) / cm.sum()), float(support.max() / cm.sum()), float(np.mean(recall))


def ercnn_runsplit(task: str) -> str:
    """The ER-CNN fitted and tested on disjoint runs: plain, majority-class and balanced accuracy."""
    root = RES / "ercnn" / task
    rows = []
    for fit in sorted(root.glob("fit-runsplit*/eval_test.json")):
        ev = json.loads(fit.read_text())
        meta_f = fit.parent / "dataset.json"  # the data set it was fitted on (older fits: data-runsplit's)
        if not meta_f.exists():
            meta_f = root / "data-runsplit" / "dataset.json"
        meta = json.loads(meta_f.read_text()) if meta_f.exists() else {}
        t = ev["test"]
        acc, maj, bal = accuracy_triple(t)
        pc = ", ".join(f"{a:.2f}" if a is not None else "-" for a in t["per_class_accuracy"])
        head = ", distance head" if ev["fit"].get("head") == "distance" else ""
        paper = PRESETS["paper"]
        if (ev["fit"].get("optimizer"), ev["fit"]["input_size"], ev["fit"].get("batch_size")) == \
                (paper.optimizer, paper.input_size, paper.batch_size) and ev["epochs"] < paper.epochs:
            head += (f"; the paper preset stopped at {ev['epochs']} of its {paper.epochs} epochs, "
                     f"{100 * ev['epochs'] / paper.epochs:.0f} % of its samples")
        rows.append(f"| {fit.parent.name} ({ev['fit'].get('arch', 'paper')} CNN{head}, {ev['fit'].get('optimizer')}, "
                    f"{ev['fit']['input_size']}px, {ev['epochs']} epochs, "
                    f"{meta.get('render_quality', 'full')} render, {meta.get('view', 'scene')} view) | "
                    f"{', '.join(Path(r).name for r in meta.get('test_runs', []))} | {t['n']} | **{100 * bal:.1f} %** | "
                    f"{100 * acc:.1f} % | {100 * maj:.1f} % | {pc} |")
    if not rows:
        return ""
    return ("\n\nTested on runs that gave no training image (`herrank dataset --test-run`; data set "
            f"`benchmarks/results/ercnn/{task}/data-runsplit/`): balanced accuracy is the mean per-group recall; "
            "the majority-class accuracy is what always answering this test set's most common group scores. "
            "The paper's 80.2 % is plain accuracy on its own data.\n\n"
            "| fit | test runs | test images | balanced accuracy | accuracy | majority class | recall per group 0-4 |\n"
            "|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n")


def ercnn() -> str:
    """ER-CNN data sets, held-out accuracy, ranking cost, and the door RL comparison."""
    root = RES / "ercnn"
    parts = []
    for task, env_id in (("door", "herrank/AuboDoor-v0"), ("fetchpush", "FetchPush-v4")):
        meta_f, ev_f = root / task / "dataset.json", root / task / "fit-cpu" / "eval_test.json"
        if not meta_f.exists():
            continue
        meta = json.loads(meta_f.read_text())
        text = (f"**{env_id}** data set (`python -m experiments.ercnn data --task {task}`): {meta['n_images']:,} "
                f"images ({meta['image_size']}x{meta['image_size']}) from {meta['logged_episodes']:,} logged episodes, "
                f"groups 0-4: {', '.join(f'{c:,}' for c in meta['histogram'])}; edges {meta['edges']} m; "
                f"{len(meta['skipped'])} skipped.")
        if ev_f.exists():
            ev = json.loads(ev_f.read_text())
            t = ev["test"]
            pc = ", ".join(f"{a:.2f}" if a is not None else "-" for a in t["per_class_accuracy"])
            bal = np.mean([x for x in t["per_class_accuracy"] if x is not None])
            crop = f", crop {ev['fit']['crop']}" if ev["fit"].get("crop") else ""
            _, maj, _ = accuracy_triple(t)
            text += (f" ER-CNN (`fit --task {task}`, preset cpu: {ev['fit']['input_size']}px{crop}, {ev['epochs']} epochs), "
                     f"on a split by image (test images share epochs with training images): test accuracy "
                     f"{100 * t['accuracy']:.1f} % against a majority-class floor of {100 * maj:.1f} %, balanced "
                     f"(mean per-group) accuracy {100 * bal:.1f} %, "
                     f"on {t['n']} held-out images (per group {pc}; "
                     f"within one group {100 * t['within_one_group']:.1f} %); confusion matrix "
                     f"![confusion](benchmarks/results/ercnn/{task}/fit-cpu/confusion_test.png)")
        abl = root / task / "ablation-12ep-nocrop" / "eval_test.json"
        if abl.exists():
            a = json.loads(abl.read_text())["test"]
            pcs = [x for x in a["per_class_accuracy"] if x is not None]
            text += (f" Ablation, the plain cpu preset (12 epochs, whole frame): test accuracy {100 * a['accuracy']:.1f} %, "
                     f"mean per-group accuracy {100 * np.mean(pcs):.1f} %.")
        cost_f = root / task / "cost.json"
        if cost_f.exists():
            c = json.loads(cost_f.read_text())
            ms = c["ms_per_episode"]
            text += (f"\n\nRanking cost (`python benchmarks/ercnn_cost.py --task {task}`): {ms['rank_call_batch2_total']:.1f} ms "
                     f"per episode as the trainer calls it (render {ms['render']:.1f} ms, resize {ms['resize']:.1f} ms, "
                     f"inference {ms['inference_batch2']:.1f} ms in batches of 2, {ms['inference_batch100']:.1f} ms in "
                     f"batches of 100); {c['rank_s_per_epoch_100_episodes']:.1f} s per 100-episode epoch.")
        text += ercnn_runsplit(task)
        parts.append(text)
    rl = ranking("door", "herrank/AuboDoor-v0", levels=(0.9,), base=root / "door" / "rl",
                 command="python -m experiments.ercnn rl --task door --seeds 0 1 2 3 4", doc="docs/ercnn.md")
    push_rl = ranking("fetchpush", "FetchPush-v4", levels=(0.2, 0.5), base=root / "fetchpush" / "rl-40ep",
                      command="python -m experiments.ercnn rl --task fetchpush --seeds 0 1 2 --epochs 40 "
                              "--both-cores --variants ddpg-her-rank ddpg-her-ercnn-keypoint ddpg-her-ercnn-focus",
                      doc="docs/ercnn.md",
                      ref_variant="ddpg-her-rank")
    if push_rl:
        rl += ("\n\n**FetchPush-v4, the keypoint ER-CNN (side, top and near views; flat renders ranked in "
               "the trainer, focus renders ranked in the background process) against oracle ranking**, "
               "the first 40 epochs of the baselines schedule (a run needs about 100 to reach 0.5): "
               "the same seeds and trainer, so the variants differ only where the CNN's groups differ from "
               "the oracle's (and, for the background ranker, by the groups' one-cycle lag).\n\n" + push_rl)
    if not parts and not rl:
        return ""
    return "### ER-CNN (see docs/ercnn.md)\n\n" + "\n\n".join(parts) + "\n\n" + rl


def handle() -> str:
    """Handle detector: data sets, held-out accuracy per set, cost, online fine-tuning, gating."""
    root = RES / "handle"
    if not root.exists():
        return ""
    parts = []
    for name, what in (("episodesplit", "simulated, split by approach episode (`python -m experiments.heldout handle`)"),
                       ("sim", "simulated, split by frame"), ("outside", "domain-randomised 'outside', split by frame")):
        f = root / f"data-{name}" / "dataset.json"
        if f.exists():
            m = json.loads(f.read_text())
            src = ", ".join(f"{k} {sum(v):,}" for k, v in m["by_source"].items())
            parts.append(f"- {what} set (`python -m experiments.handle data`): {m['n_images']:,} frames "
                         f"({m['histogram'][1]:,} handle / {m['histogram'][0]:,} no handle) from {m['episodes']} "
                         f"approach episodes ({src}); {m['ambiguous_dropped']} partly visible frames dropped.")
    rows = ["| detector trained on | split | test set | frames | accuracy | majority class | balanced accuracy | "
            "handle precision | handle recall |", "|---|---|---|---|---|---|---|---|---|"]
    for name in ("episodesplit", "sim", "sim-e40", "sim-cos", "outside"):
        f = root / f"fit-{name}" / "eval_test.json"
        if not f.exists():
            continue
        ev = json.loads(f.read_text())
        for key, label in (("test", f"{name.split('-')[0]} (held out)"), *[(k, f"{k[5:]} (test split)") for k in ev if k.startswith("eval:")]):
            t = ev[key]
            sched = "" if ev["fit"].get("lr_schedule", "constant") == "constant" else ", cosine lr"
            acc, maj, bal = accuracy_triple(t)
            split = ("**by episode** (test episodes and env seeds gave no training frame)" if name == "episodesplit"
                     else "by frame (test frames sit a few steps from training frames)")
            rows.append(f"| {name} (cpu preset, {ev['epochs']} epochs{sched}, augment {ev['augment']}) | {split} | {label} | {t['n']} | "
                        f"**{100 * acc:.1f} %** | {100 * maj:.1f} % | {100 * bal:.1f} % | "
                        f"{100 * t['handle_precision']:.1f} % | {100 * t['handle_recall']:.1f} % |")
    abl = root / "ablation-rule150" / "eval_test.json"
    if abl.exists():
        a = json.loads(abl.read_text())
        acc, maj, bal = accuracy_triple(a["test"])
        rows.append(f"| ablation: first label rule (150 px, centre anywhere), sim, {a['epochs']} epochs | by frame | sim (held out) | "
                    f"{a['test']['n']} | {100 * acc:.1f} % | {100 * maj:.1f} % | {100 * bal:.1f} % | "
                    f"{100 * a['test']['handle_precision']:.1f} % | {100 * a['test']['handle_recall']:.1f} % |")
    if len(rows) > 2:
        parts.append("\nAccuracy (`python -m experiments.handle fit`; paper: 95.1 % simulated, 94.5 % real photos; "
                     "goal >= 97 % simulated):\n\n" + "\n".join(rows))
    cost_f = root / "cost.json"
    if cost_f.exists():
        c = json.loads(cost_f.read_text())
        ms = c["ms_per_frame"]
        batch = next(k for k in ms if k.startswith("inference_batch") and k != "inference_batch1")
        parts.append(f"\nCost on this CPU, one thread (`python benchmarks/handle_cost.py --model runs/handle/fit-sim/model.pt "
                     f"--out benchmarks/results/handle/cost.json`): detector inference **{ms['inference_batch1']:.2f} ms per frame** "
                     f"at {c['input_size']}x{c['input_size']} (batch 1), {ms[batch]:.2f} ms batched ({batch[15:]}); rendering the "
                     f"256x256 frame {ms['render_256']:.1f} ms, labelling it (two segmentation renders) "
                     f"{ms['label_segmentation_x2']:.1f} ms; one SGD step (batch 16) {c['ms_per_sgd_step_batch16']:.0f} ms.")
    online = root / "online"
    rows = ["| run (starts from) | epochs | hold-out frames (handle share) | accuracy before | accuracy after | "
            "SGD steps | final lr | detector + frames share of RL wall-clock | test success, last epoch |",
            "|---|---|---|---|---|---|---|---|---|"]
    for run in sorted(online.glob("*/progress.csv")):
        import csv as _csv

        with open(run, newline="") as fh:
            r = list(_csv.DictReader(fh))
        if not r:
            continue
        last = r[-1]
        cost = sum(float(x["time/detector_s"]) + float(x["time/handle_render_s"]) for x in r)
        wall = sum(float(x["time/train_s"]) for x in r)
        rows.append(f"| {run.parent.name} | {len(r)} | {int(float(last['vision/holdout']))} "
                    f"({float(last['vision/holdout_handle_frac']):.2f}) | {100 * float(last['vision/handle_acc_before']):.1f} % | "
                    f"**{100 * float(last['vision/handle_acc']):.1f} %** | {int(float(last['vision/sgd_steps']))} | "
                    f"{float(last['vision/lr']):.2e} | {100 * cost / wall:.1f} % | {float(last['test/success_rate']):.2f} |")
    if len(rows) > 2:
        parts.append("\nOnline fine-tuning on the RL stream (`python -m experiments.handle online`; door DDPG+HER, seed 0, "
                     "frames every 5 steps, labelled by the simulator):\n\n" + "\n".join(rows))
    oe = root / "online_eval.json"
    if oe.exists():
        rows = ["| run | set | frames (handle / no handle) | accuracy before -> after | balanced accuracy before -> after |",
                "|---|---|---|---|---|"]
        for run, v in json.loads(oe.read_text()).items():
            for key, label in (("holdout", "RL-stream hold-out"), ("sim_test", "simulated test split")):
                b, a = v[f"{key}_before"], v[f"{key}_after"]
                cm = np.asarray(b["confusion"])
                rows.append(f"| {run} | {label} | {int(cm[1].sum())} / {int(cm[0].sum())} | "
                            f"{100 * b['accuracy']:.1f} % -> **{100 * a['accuracy']:.1f} %** | "
                            f"{100 * b['balanced_accuracy']:.1f} % -> {100 * a['balanced_accuracy']:.1f} % |")
        parts.append("\nBefore and after fine-tuning, per class (`python benchmarks/handle_online_eval.py --runs "
                     "runs/handle/online/* --sim-data runs/handle/data-sim --out benchmarks/results/handle/online_eval.json`):"
                     "\n\n" + "\n".join(rows))
    for gate_dir, label in (("gate-episodesplit", "with the episode-split detector (`python -m experiments.heldout gate`)"),
                            ("gate", "with the frame-split detectors")):
        parts.append(gate_table(root / gate_dir / "summary.json", label))
    if not parts:
        return ""
    return "### Handle detector (see docs/handle.md)\n\n" + "\n".join(p for p in parts if p) + "\n"


def gate_table(g: Path, label: str) -> str:
    """The detection-gated pushing table of one ``herrank run --gate`` summary."""
    parts = []
    if g.exists():
        rows = ["| gate | success | hand-over rate | false hand-overs | door at goal | median steps to hand-over |",
                "|---|---|---|---|---|---|"]
        for s_ in json.loads(g.read_text()):
            gate = s_["gate"] if s_["gate"] in ("none", "oracle") else "detector " + "/".join(Path(s_["gate"]).parts[-2:])
            rows.append(f"| {gate} | **{s_['success_rate']:.2f}** | {s_['handover_rate']:.2f} | {s_['false_handover_rate']:.2f} | "
                        f"{s_['door_at_goal_rate']:.2f} | {s_['median_handover_step']} |")
        first = json.loads(g.read_text())[0]
        parts.append(f"\nDetection-gated pushing {label}, {first['episodes']} seeded episodes "
                     f"per gate, the same for every gate; the handle is in view at the start in "
                     f"{100 * first['start_sees_handle_rate']:.0f} % of them; scan at most {first['scan_steps']} steps, "
                     f"then {first['push_steps']} policy steps:\n\n" + "\n".join(rows))
    return "\n".join(parts)


def pointpush() -> str:
    """The 5-seed ranking comparison on the tiny PointPush env."""
    d = result("pointpush", "ranking.json")
    if d is None:
        return ""
    n_auc = next(int(k.split("_")[3]) for k in next(iter(d["summary"].values())) if k.startswith("mean_success_first"))
    rows = ["| variant | seeds | epoch to median 0.5 | epoch to median 0.9 | "
            f"mean success over epochs 1-{n_auc}, median (IQR) | final median |", "|---|---|---|---|---|---|"]
    for v, r in d["summary"].items():
        iqr = r[f"mean_success_first_{n_auc}_epochs_iqr"]
        rows.append(f"| {v} (`{' '.join(f'--{k.replace(chr(95), chr(45))} {x}' for k, x in d['variants'][v].items()) or 'plain'}`) "
                    f"| {r['seeds']} | {r['epoch_to_median_0.5'] or '-'} | {r['epoch_to_median_0.9'] or '-'} | "
                    f"{r[f'mean_success_first_{n_auc}_epochs_median']:.2f} ({iqr[0]:.2f}-{iqr[1]:.2f}) | {r['final_median']:.2f} |")
    return (f"### Experience ranking on the tiny {d['env']} ({d['episodes_per_epoch']} episodes per epoch)\n\n"
            "`python benchmarks/pointpush_ranking.py --seeds 0 1 2 3 4 --epochs 20`\n\n"
            "![pointpush](benchmarks/results/pointpush/ranking_pointpush.png)\n\n" + "\n".join(rows) + "\n")


def door() -> str:
    """The door env facts and its DDPG+HER curve."""
    d = result("door_env.json")
    if d is None:
        return ""
    sps = d["steps_per_second"]
    text = ("### Door env (`python benchmarks/door_env.py`; details in docs/door_env.md)\n\n"
            f"AuboDoor-v0 {sps['herrank/AuboDoor-v0']['median']:.0f} env steps/s vs FetchReach-v4 "
            f"{sps['FetchReach-v4']['median']:.0f} in the same script (random actions). ")
    r = d["render_ms_256"]
    text += ("Rendering 256x256: " + ", ".join(
        f"{k} {v['median_ms']:.1f} ms" for k, v in r.items()) + ". ")
    text += (f"Scripted policy: door opened past 0.05 rad in {100 * d['scripted']['opened_frac']:.0f} % "
             f"of {d['scripted']['episodes']} seeded episodes.")
    text += "\n"
    vdir = RES / "door" / "ddpg-her"
    if seeds(vdir):
        plot_runs(seeds(vdir), RES / "door" / "door.png", title="AuboDoor-v0, DDPG+HER")
        ep, episodes, ys = curves(vdir)
        med = np.median(ys, 0)
        text += ("\nDDPG+HER on the door, baselines schedule, "
                 f"{len(ys)} seeds: median success 0.9 at {first_reach(runs_of(vdir), 0.9)}; "
                 f"median at epoch {int(ep[-1])}: {med[-1]:.2f}. "
                 "![door](benchmarks/results/door/door.png)\n")
    return text


def ranking_verdict() -> str:
    """docs/ranking.md's verdict: each ranking task's variants against DDPG+HER, with intervals."""
    out = []
    for task, env_id in (("fetchpush", "FetchPush-v4"), ("fetchpickandplace", "FetchPickAndPlace-v4")):
        base = RES / task
        present = [(v, name) for v, name in RANK_VARIANTS if seeds(base / v)]
        if len(present) < 2:
            continue
        runs = {v: longest_seeds(base / v)[0] for v, _ in present}
        out.append(f"**{env_id}** (baselines schedule)\n\n" + stats_table(base, present, (0.5, 0.9), runs=runs) + "\n")
    return "\n".join(out)


#: The goal a ranking variant is held to: (task, level, least IQM ratio, least lower end or None).
RANKING_GOALS = {("FetchPush-v4", 0.9): (2.0, 1.5), ("FetchPickAndPlace-v4", 0.5): (3.0, None)}


def _goal_cell(env_id: str, level: float, e: stats.Estimate | None) -> str:
    goal = RANKING_GOALS.get((env_id, level))
    if goal is None or e is None:
        return "-"
    least, low = goal
    met = e.value >= least and (low is None or (e.low is not None and e.low > low))
    return ("yes" if met else "no") + f" (IQM >= {least:g}x" + (f", lower end > {low:g}x" if low else "") + ")"


def finished(run_dir: Path, target: float = 0.0) -> bool:
    """``herrank.sweep.run_done`` at the run's own configured epochs."""
    return run_done(run_dir, int(json.loads((run_dir / "config.json").read_text())["epochs"]), target)


def ratio_estimate(r: dict[str, Any] | None) -> stats.Estimate | None:
    """A ``herrank report`` ratio (``ratio_vs_reference``) as an :class:`~herrank.stats.Estimate`."""
    return None if r is None else stats.Estimate(r["value"], r["low"], r["high"])


#: Run roots of near-object starts on FetchPickAndPlace-v4 (baselines preset) and their references.
PNP_NEAR_ROOTS = (("fetchpickandplace", "ddpg-her"), ("fetchpickandplace", "ddpg-her-ebp"),
                  ("sweeps", "pickandplace-reference-to-half"), ("sweeps", "ranking-near-baselines-pickandplace"))


#: Start-changing variants on FetchPickAndPlace-v4 (specs/ranking-near-baselines-pickandplace.toml).
PNP_START_VARIANTS = ("ddpg-her-near", "ddpg-her-grasp")


def near_pickandplace(reference: str = "ddpg-her") -> dict[str, Any] | None:
    """``herrank report``'s summary of near-object starts, and of near and grasped starts where
    seeds of them have finished, on FetchPickAndPlace-v4 at the baselines preset against
    ``reference`` (DDPG+HER's five seeds, or EBP's three), at 0.5; None before a near-start seed
    has finished."""
    roots = [RES.joinpath(*p) for p in PNP_NEAR_ROOTS if RES.joinpath(*p).exists()]
    found = report.discover(roots).get("FetchPickAndPlace-v4", {}) if roots else {}
    found = {v: [r for r in refs if finished(r.path)] for v, refs in found.items()}
    if not found.get(reference) or not found.get("ddpg-her-near"):
        return None
    s = report.summarize_env("FetchPickAndPlace-v4",
                             {v: found[v] for v in (reference, *PNP_START_VARIANTS) if found.get(v)},
                             reference=reference, levels=(0.5,))
    return s if s["variants"]["ddpg-her-near"]["levels"]["0.5"]["per_seed"] else None


#: Ranking variants confirmed on top of near starts (specs/fast-near-push.toml) and their names.
NEAR_CONFIRM = (("fast-transition-filter", "+ the authors' transition filter on top of near starts"),
                ("fast-soft", "+ soft rank priority (weights 16,4,2,1,1) on top of near starts"))


def near_confirm(variant: str = "fast-transition-filter") -> dict[str, Any] | None:
    """``herrank report``'s summary of a ranking variant on top of 3-step returns and near
    starts (the earlier `fast` flags, specs/fast-near-push.toml) against `nstep3-near` on the seeds both have finished, at
    0.5 and 0.9; None before two seeds of each have finished."""
    root = RES / "sweeps" / "fast-near-push"
    found = report.discover([root]).get("FetchPush-v4", {}) if root.exists() else {}
    done = {v: {r.seed: r for r in refs if finished(r.path, 0.9)} for v, refs in found.items()}
    a, b = done.get("nstep3-near", {}), done.get(variant, {})
    both = sorted(set(a) & set(b))
    if len(both) < 2:
        return None
    return report.summarize_env("FetchPush-v4", {"nstep3-near": [a[k] for k in both], variant: [b[k] for k in both]},
                                reference="nstep3-near", levels=(0.5, 0.9), longest_only=False)


def ranking_answer() -> str:
    """docs/ranking.md's answer: every ranking variant measured on Fetch, each with its episode
    ratio against DDPG+HER at the same preset, its interval, and the goal it is held to."""
    head = ["| variant | preset | task | seeds (variant vs reference) | level | episode ratio [95 % CI] | "
            "interval excludes 1.0x | meets the goal | ranking + sampling, share of train time: variant / reference |",
            "|---|---|---|---|---|---|---|---|---|"]
    rows: list[str] = []

    def share(dirs: list[Path]) -> float | None:
        """Median over every epoch of ``(time/rank_s + time/sample_s) / time/train_s``."""
        x = [(float(r["time/rank_s"]) + float(r["time/sample_s"])) / float(r["time/train_s"])
             for d in dirs for r in read_progress(d / "progress.csv")
             if "time/rank_s" in r and "time/sample_s" in r and float(r.get("time/train_s") or 0) > 0]
        return float(np.median(x)) if x else None

    def add_vs_ebp(env_id: str, n: str, level: float | str, e: stats.Estimate,
                   name: str = "+ near-object starts (rank-faded)") -> None:
        rows.append(f"| {name} against EBP | baselines | {env_id} | {n} | {level} | "
                    f"{e.text('{:.2f}')}x | {'yes' if e.excludes(1.0) else 'no'} | "
                    f"ahead of EBP: {'yes' if e.low is not None and e.low > 1.0 else 'not shown'} | - |")

    def add(name: str, preset: str, env_id: str, n: str, level: float, e: stats.Estimate | None,
            cost: tuple[list[Path], list[Path]] = ([], [])) -> None:
        ratio = "-" if e is None else (e.text("{:.2f}") + "x" if e.low is not None else f"{e.value:.2f}x (no interval)")
        excl = "-" if e is None or e.low is None else ("yes" if e.excludes(1.0) else "no")
        a, b = share(cost[0]), share(cost[1])
        c = f"{100 * a:.1f} % / {100 * b:.1f} %" if a is not None and b is not None else "-"
        rows.append(f"| {name} | {preset} | {env_id} | {n} | {level} | {ratio} | {excl} | {_goal_cell(env_id, level, e)} | {c} |")

    for task, env_id in (("fetchpush", "FetchPush-v4"), ("fetchpickandplace", "FetchPickAndPlace-v4")):
        base = RES / task
        present = [(v, name) for v, name in RANK_VARIANTS if seeds(base / v)]
        if len(present) < 2:
            continue
        refs = {v: [report.RunRef("", v, int(d.name.removeprefix("seed")), d) for d in longest_seeds(base / v)[0]]
                for v, _ in present}
        sm = report.summarize_env(env_id, refs, reference="ddpg-her", names=dict(present), longest_only=False)
        for v, d in sm["variants"].items():
            if v == "ddpg-her":
                continue
            for lv, x in d["levels"].items():
                r = x["ratio_vs_reference"]
                e = ratio_estimate(r)
                add(d["name"], "baselines", env_id, f"{len(d['seeds'])} vs {len(sm['variants']['ddpg-her']['seeds'])}",
                    float(lv), e, ([r.path for r in refs[v]], [r.path for r in refs["ddpg-her"]]))
    screen = result("screen", "screen.json") or {}
    near = near_vs_nstep3(screen)
    if near is not None:
        a, b, e, _ = near
        add("+ near-object starts (rank-faded), a screen", "baselines + 3-step returns", "FetchPush-v4",
            f"{len(b)} vs {len(a)}", 0.5, e, (seeds(RES / "screen" / "near" / "FetchPush-v4" / "nstep3-near"),
                                             seeds(RES / "screen" / "nstep" / "FetchPush-v4" / "nstep3")))
    for key, name, preset in (("near_baselines", "+ near-object starts (rank-faded; `--preset fast`)", "baselines"),
                              ("confirm", "3-step returns + near-object starts (the earlier `--preset fast`)",
                               "3-step + near vs baselines")):
        c = screen.get(key) or {}
        vdir = {"near_baselines": RES / "sweeps" / "ranking-near-baselines-push" / "FetchPush-v4" / "ddpg-her-near",
                "confirm": RES / "sweeps" / "fast-near-push" / "FetchPush-v4" / "nstep3-near"}[key]
        for lv, x in c.get("levels", {}).items():
            if "episode_ratio" in x:
                add(name, preset, "FetchPush-v4", f"{sum(x['finished'])} vs {len(x['baselines_episodes'])}", float(lv),
                    stats.Estimate(**x["episode_ratio"]), (seeds(vdir), seeds(RES / "fetchpush" / "ddpg-her")))
    fast_ref = RES / "sweeps" / "fast-near-push" / "FetchPush-v4" / "nstep3-near"
    for vdir in sorted((RES / "screen" / "ranking" / "FetchPush-v4").glob("*")):
        got = []
        for d in seeds(vdir):
            cfg = json.loads((d / "config.json").read_text())
            cap = int(cfg["epochs"]) * int(cfg["n_cycles"]) * int(cfg["rollout_batch_size"])
            r = stats.load_run(d)
            x = stats.first_reach(r, 0.5, horizon=cap)
            if (not x.censored or int(r.episodes[-1]) >= cap) and (fast_ref / d.name).exists():
                got.append((x.episodes, stats.first_reach(stats.load_run(fast_ref / d.name), 0.5, horizon=cap).episodes))
        name = report.name_of("ddpg-her-" + vdir.name.removeprefix("fast-"))
        e = stats.ratio_ci(np.array([b for _, b in got], float), np.array([a for a, _ in got], float)) if len(got) >= 2 else None
        add(f"{name} on top of near starts, a screen", "3-step + near", "FetchPush-v4", f"{len(got)} vs {len(got)} (same seeds)", 0.5, e,
            (seeds(vdir), seeds(fast_ref)))
    for variant, label in NEAR_CONFIRM:
        conf = near_confirm(variant)
        if conf is None:
            continue
        v = conf["variants"][variant]
        for lv, x in v["levels"].items():
            r = x["ratio_vs_reference"]
            e = ratio_estimate(r)
            add(label, "3-step + near", "FetchPush-v4", f"{len(v['seeds'])} vs {len(v['seeds'])} (same seeds)", float(lv), e,
                ([RES / "sweeps" / "fast-near-push" / "FetchPush-v4" / variant / f"seed{k}" for k in v["seeds"]],
                 [fast_ref / f"seed{k}" for k in v["seeds"]]))
    for ref in ("ddpg-her", "ddpg-her-ebp"):
        pnp = near_pickandplace(ref)
        if pnp is None:
            continue
        for pv in PNP_START_VARIANTS:
            if pv not in pnp["variants"]:
                continue
            x = pnp["variants"][pv]["levels"]["0.5"]
            r = x["ratio_vs_reference"]
            e = ratio_estimate(r)
            n = f"{len(x['per_seed'])} vs {len(pnp['variants'][ref]['levels']['0.5']['per_seed'])}"
            if ref == "ddpg-her":
                near_dir = RES / "sweeps" / "ranking-near-baselines-pickandplace" / "FetchPickAndPlace-v4" / pv
                add(report.name_of(pv), "baselines", "FetchPickAndPlace-v4", n, 0.5, e,
                    (seeds(near_dir), seeds(RES / "fetchpickandplace" / "ddpg-her")))
            elif e is not None and e.low is not None:
                add_vs_ebp("FetchPickAndPlace-v4", n, 0.5, e, report.name_of(pv))
    nb = screen.get("near_baselines") or {}
    ebp = longest_seeds(RES / "fetchpush" / "ddpg-her-ebp")[0]
    if nb and ebp:
        ebp_runs = runs_of(RES / "fetchpush" / "ddpg-her-ebp", ebp)
        for lv, x in nb.get("levels", {}).items():
            done = [ep for ep, f in zip(x["episodes"], x["finished"], strict=True) if f]
            if len(done) >= 2:
                xe = np.array([r.episodes for r in stats.episodes_to_level(ebp_runs, float(lv), horizon=nb["horizon"])], float)
                e = stats.ratio_ci(xe, np.array(done, float))
                add_vs_ebp("FetchPush-v4", f"{len(done)} vs {len(xe)}", lv, e)
    measured = {v for v, _ in RANK_VARIANTS if seeds(RES / "fetchpush" / v)}
    missing = [f"`{v}`" for v in ("ddpg-her-transition-filter", "ddpg-her-goal-filter", "ddpg-her-rank0", "ddpg-her-soft",
                                  "ddpg-her-rank-ebp") if v not in measured]
    return ("\n".join(head + rows) + "\n\nA ratio is IQM(reference episodes) / IQM(variant episodes), above 1 is "
            "fewer episodes. The reference is DDPG+HER at the variant's preset: the same seeds for the baselines rows, "
            "the fast screen's `nstep3` row for the near-starts screen, `nstep3-near` (3-step returns and near starts, "
            "the earlier `fast` preset, without a ranking variant, `specs/fast-near-push.toml`) on the same seeds for "
            "the rows on top of near starts (preset column `3-step + near`), and the ten baselines seeds for near "
            "starts on the baselines preset (today's `--preset fast` on FetchPush). The `3-step + near vs baselines` rows make two "
            "changes (3-step returns and near starts) against the ten baselines seeds, so they are not a ranking "
            "variant's effect alone. The last column is the median over "
            "epochs of (`time/rank_s` + `time/sample_s`) / `time/train_s` in the runs' own logs: what ranking, "
            "filtering and prioritised sampling take of each epoch; near starts also pay for their helped resets in "
            "`time/env_s` (the reset column of the contact table under near-object starts). Not yet measured on the baselines preset: "
            + ", ".join(missing) + " (specs: `specs/ranking-filters-push.toml` on the baselines preset, `specs/ranking-screen-fast-push.toml` "
            "on top of near starts).\n")


def pooled_push() -> list[stats.Run]:
    """The ten baselines-faithful FetchPush DDPG+HER seeds (`ddpg-her` and `ddpg-her-flush`:
    one algorithm), cut at their common 150 epochs."""
    push = RES / "fetchpush"
    dirs = [d for v in ("ddpg-her", "ddpg-her-flush") for d in longest_seeds(push / v)[0]]
    return [r.truncated(150) for r in runs_of(push, dirs)] if dirs else []


def near_vs_nstep3(screen: dict | None) -> tuple[list[dict], list[dict], stats.Estimate, int] | None:
    """The screen's finished seeds without and with near starts (3-step returns in both), the
    ratio of their IQM episodes to 0.5, and the cap; None until both have two seeds."""
    by = {row["variant"]: row for row in (screen or {}).get("rows", [])}
    if "nstep3-near" not in by or "nstep3" not in by:
        return None
    a = [x for x in by["nstep3"]["seeds"] if x["finished"]]
    b = [x for x in by["nstep3-near"]["seeds"] if x["finished"]]
    if len(a) < 2 or len(b) < 2:
        return None
    e = stats.ratio_ci(np.array([x["episodes"] for x in a], float), np.array([x["episodes"] for x in b], float))
    return a, b, e, int(by["nstep3"]["episodes_cap"])


def headline() -> str:
    """The README's one table: each row a result with the page that holds its details."""
    rows = ["| result | seeds | figure (IQM [95 % CI] over seeds) | details |", "|---|---|---|---|"]
    rs = pooled_push()
    if rs:
        reach = stats.episodes_to_level(rs, 0.9)
        x = np.array([r.episodes for r in reach], float)
        mc = stats.median_reach(rs, 0.9)
        rows.append(f"| FetchPush-v4 DDPG+HER (baselines, one worker): episodes to 0.9 | {len(rs)} | "
                    f"{stats.iqm_ci(x).text()} ({sum(r.censored for r in reach)} seeds censored at {min(int(r.episodes[-1]) for r in rs):,}); "
                    f"median curve {mc.text()} | [results](docs/results.md#fetchpush-v4-baselines-single-worker-schedule-50-cycles-x-2-episodes-40-updates-of-256) |")
        peer = [r for r in runs_of(RES / "fetchpush" / "sb3-fair") if len(r) >= 150]
        if len(peer) >= 3:  # seeds with the peer's whole 750,000-step curve
            cut = int(peer[0].episodes[149])
            ours = np.array([float(s) for r in rs if (s := stats.success_at(r, cut)) is not None])
            theirs = np.array([float(s) for r in peer if (s := stats.success_at(r, cut)) is not None])
            rows.append(f"| FetchPush-v4 success at {cut:,} episodes (750,000 steps): herrank DDPG+HER against the fair "
                        f"SB3 DDPG+HER peer (per-step tau {SB3_TAU:.5f}, VecNormalize) | {len(ours)} vs {len(theirs)} | "
                        f"{stats.iqm_ci(ours).text('{:.2f}')} against {stats.iqm_ci(theirs).text('{:.2f}')} | "
                        "[results](docs/results.md#fetchpush-v4-baselines-single-worker-schedule-50-cycles-x-2-episodes-40-updates-of-256) |")
    screen = result("screen", "screen.json")
    near = near_vs_nstep3(screen)
    nb = ((screen or {}).get("near_baselines") or {}).get("levels", {}).get("0.9", {})
    # FetchPush's ranking row is the `fast` preset's below (the same flags and runs); without the
    # ten baselines-preset seeds, the screen's row stands in
    if "episode_ratio" not in nb and near is not None:
        a, b, e, cap = near
        rows.append(f"| FetchPush-v4 ranking that pays: near-object starts faded by the oracle's groups vs the same "
                        f"run without (3-step returns, a screen): episode ratio at 0.5 | {len(b)} vs {len(a)} | "
                        f"{e.text('{:.2f}')}x, interval {'excludes' if e.excludes(1.0) else 'includes'} 1.0x "
                        f"({sum(x['censored'] for x in a)} seed(s) without it censored at {cap:,}) "
                        f"| [ranking](docs/ranking.md#near-object-starts-a-variant-built-on-the-diagnosis) |")
    pnp = near_pickandplace()
    # the start-changing variant with the most seeds finished, the later one on a tie
    pv = None if pnp is None else max((v for v in PNP_START_VARIANTS if v in pnp["variants"]),
                                      key=lambda v: (len(pnp["variants"][v]["levels"]["0.5"]["per_seed"]),
                                                     PNP_START_VARIANTS.index(v)))
    pn = None if pnp is None or pv is None else pnp["variants"][pv]["levels"]["0.5"]
    if pnp is not None and pn is not None and pn["ratio_vs_reference"] and pn["ratio_vs_reference"]["low"] is not None:
        r, ref = pn["ratio_vs_reference"], pnp["variants"]["ddpg-her"]["levels"]["0.5"]
        e = stats.Estimate(r["value"], r["low"], r["high"])
        least3 = RANKING_GOALS[("FetchPickAndPlace-v4", 0.5)][0]
        what = {"ddpg-her-near": "near-object starts", "ddpg-her-grasp": "near-object and grasped starts"}[str(pv)]
        rows.append(f"| FetchPickAndPlace-v4 {what} faded by the oracle's groups vs DDPG+HER (`baselines`): "
                    f"episode ratio at 0.5 | {len(pn['per_seed'])} vs {len(ref['per_seed'])} | {e.text('{:.2f}')}x; "
                    f"{stats.Estimate(**pn['iqm']).text()} episodes against {stats.Estimate(**ref['iqm']).text()}; "
                    f"{'meets' if e.value >= least3 else 'misses'} the paper's 3x (IQM >= {least3:g}x) "
                    f"| [ranking](docs/ranking.md#the-answer) |")
    hit = nb  # the `fast` preset's flags on FetchPush, at 0.9
    if "episode_ratio" in hit:
        e, m = stats.Estimate(**hit["episode_ratio"]), stats.Estimate(**hit["minutes_iqm"])
        n = sum(hit["finished"])
        port = f"; {stats.Estimate(**hit['port_ratio']).text('{:.1f}')}x the baselines port's time here" if "port_ratio" in hit else ""
        wall = result("fast_wallclock.json")
        reached = [v for v in (wall or {}).get("seeds", {}).values() if v["reached"]]
        if wall is not None and len(reached) >= 2:
            mins = np.array([v["process_s"] / 60 for v in reached], float)
            sb3 = ", ".join(f"{x:.0f}" for x in wall["sb3_steps_per_s"])
            m = stats.iqm_ci(mins)
            where = f"{m.text('{:.1f}')} minutes on both cores, whole process (SB3 {sb3} steps/s here)"
            pt = result("port_timing.json")
            if pt:
                port_min = np.array(hit["baselines_episodes"], float) * 50 / pt["port"]["steps_per_s"] / 60
                port = f"; {stats.ratio_ci(port_min, mins).text('{:.1f}')}x faster than the baselines port at its measured speed"
        else:
            where = f"{m.text('{:.1f}')} minutes on one core"
        least, low = RANKING_GOALS[("FetchPush-v4", 0.9)]
        met = e.value >= least and (low is None or (e.low is not None and e.low > low))
        rows.append(f"| FetchPush-v4 `--preset fast`: near-object starts faded by the oracle's groups (the ranking "
                    f"that pays) vs DDPG+HER (`baselines`): episodes to 0.9 | {n} vs {len(hit['baselines_episodes'])} | "
                    f"ratio {e.text('{:.2f}')}x, {'meets' if met else 'misses'} the paper's 2x (IQM >= {least:g}x, "
                    f"lower end > {low:g}x); {stats.Estimate(**hit['episodes_iqm']).text()} episodes against "
                    f"{stats.Estimate(**hit['baselines_iqm']).text()}; {where}{port} "
                    f"| [fast](docs/fast.md#confirmed-to-09-near-object-starts), [ranking](docs/ranking.md#the-answer) |")
    for task, env_id, level, anchor in (("fetchpush", "FetchPush-v4", 0.9, "experience-ranking-on-fetchpush-v4"),
                                        ("fetchpickandplace", "FetchPickAndPlace-v4", 0.5,
                                         "experience-ranking-on-fetchpickandplace-v4")):
        her, rank = longest_seeds(RES / task / "ddpg-her")[0], longest_seeds(RES / task / "ddpg-her-rank")[0]
        if her and rank:
            ra, rb = runs_of(RES / task, her), runs_of(RES / task, rank)
            h = min(int(q.episodes[-1]) for q in ra + rb)
            xa = np.array([q.episodes for q in stats.episodes_to_level(ra, level, horizon=h)], float)
            xb = np.array([q.episodes for q in stats.episodes_to_level(rb, level, horizon=h)], float)
            rr = stats.ratio_ci(xa, xb)
            verdict = "excludes 1.0x" if rr.excludes(1.0) else "includes 1.0x: no measured effect"
            rows.append(f"| {env_id} oracle ranking (paper's filter) vs DDPG+HER: episode ratio at {level} | "
                        f"{len(rb)} vs {len(ra)} | {rr.text('{:.2f}')}x, interval {verdict} | [results](docs/results.md#{anchor}) |")
    conf = near_confirm("fast-transition-filter")
    if conf is not None:
        v = conf["variants"]["fast-transition-filter"]
        fe = ratio_estimate(v["levels"]["0.9"]["ratio_vs_reference"])
        if fe is not None and fe.low is not None:
            verdict = "excludes 1.0x" if fe.excludes(1.0) else "includes 1.0x: no measured effect"
            rows.append(f"| FetchPush-v4 the authors' released transition filter on top of 3-step returns and near starts "
                        f"vs those alone, same seeds: episode ratio at 0.9 | {len(v['seeds'])} vs {len(v['seeds'])} | "
                        f"{fe.text('{:.2f}')}x, interval {verdict} | [ranking](docs/ranking.md#what-the-authors-ran-and-goal-level-ranking) |")
    f4 = result("figure4", "summary.json")
    if f4 is not None:
        cells, seeds_txt = [], []
        for env_id, e in f4["envs"].items():
            rank = e["variants"].get("ddpg-her-rank")
            her = e["variants"].get(e["reference"] or "")
            if rank is None or her is None:
                continue
            r = rank["levels"]["0.5"]["ratio_vs_reference"]
            short = env_id.removeprefix("herrank/").removesuffix("-v4").removesuffix("-v0").removeprefix("Fetch")
            none = all(x["censored"] == len(x["per_seed"]) for x in (rank["levels"]["0.5"], her["levels"]["0.5"]))
            if none:
                cells.append(f"{short}: neither reaches 0.5 by {e['horizon_episodes']:,} episodes")
            elif r["low"] is None:
                cells.append(f"{short} {r['value']:.2f}x (one seed: no interval)")
            else:
                cells.append(f"{short} {r['value']:.2f} [{r['low']:.2f}, {r['high']:.2f}]x")
            seeds_txt.append(f"{short} {len(rank['seeds'])}v{len(her['seeds'])}")
        if cells:
            rows.append("| The paper's Figure 4 (`herrank report`): oracle ranking vs DDPG+HER, episode ratio at 0.5 "
                        f"per panel | {', '.join(seeds_txt)} | {'; '.join(cells)} | "
                        "[figure 4](docs/results.md#the-papers-figure-4-four-panels-ddpgher-against-ranking) |")
    d = result("throughput_t1_par_episodes_third.json")
    pooled_r = [x for n in POOLED_INVOCATIONS if (dd := result(f"throughput_{n}.json")) for x in dd["ratio_per_rep"]]
    if d is not None and pooled_r:
        rows.append(f"| FetchPush-v4 env steps/s against SB3 DDPG+HER (earlier peer: tau 0.05 per step, no "
                    f"normaliser), `--parallel-update --vector-mode episodes` | {len(pooled_r)} repetitions | "
                    f"{stats.iqm_ci(np.array(pooled_r)).text('{:.2f}')}x | [throughput](docs/throughput.md) |")
    fair = result("throughput_fair_t1.json")
    if fair is not None:
        rows.append(f"| FetchPush-v4 env steps/s against the fair SB3 peer, one core each | {len(fair['ratio_per_rep'])} "
                    f"repetitions | {stats.iqm_ci(np.array(fair['ratio_per_rep'])).text('{:.2f}')}x | "
                    "[throughput](docs/throughput.md) |")
    tqc = result("throughput_tqc_t1.json")
    if tqc is not None:
        sps = tqc["sb3"]["median_steps_per_s"]
        rows.append(f"| FetchPush-v4 env steps/s against RL-Zoo's tuned TQC+HER, one core each | "
                    f"{len(tqc['ratio_per_rep'])} repetitions | {tqc['ratio_median']:.0f}x median ({sps:.2f} steps/s: its "
                    f"1e6-step recipe would take {1e6 / sps / 86400:.1f} days here) | [throughput](docs/throughput.md) |")
    for name, what, fits in (("door", "door, the paper's CNN on the scene camera", ("fit-runsplit",)),
                             ("door", "door, keypoint CNN on {render} renders of the side and top views",
                              ("fit-runsplit-focus-sidetop-keypoint-more", "fit-runsplit-flat-sidetop-keypoint-more")),
                             ("fetchpush", "FetchPush, the paper's CNN", ("fit-runsplit",)),
                             ("fetchpush", "FetchPush, keypoint CNN on {render} renders of the side, top and near views",
                              ("fit-runsplit-focus-sidetopnear-keypoint-more-150ep",
                               "fit-runsplit-flat-sidetopnear-keypoint-more-150ep"))):
        found = [RES / "ercnn" / name / f / "eval_test.json" for f in fits if (RES / "ercnn" / name / f / "eval_test.json").exists()]
        if found:  # the first that exists: the focus model where it was fitted
            ev = found[0]
            if "{render}" in what:  # fit-runsplit-<render>-<view>-...
                what = what.format(render=ev.parent.name.split("-")[2])
            t = json.loads(ev.read_text())["test"]
            rows.append(f"| ER-CNN ({what}), test runs unseen in training: balanced accuracy | 1 fit | "
                        f"{100 * t['balanced_accuracy']:.1f} % (plain {100 * t['accuracy']:.1f} %, majority "
                        f"class {100 * t['majority_class_accuracy']:.1f} %; the paper's 80.2 % is plain accuracy on its "
                        "own data) | [ercnn](docs/ercnn.md) |")
    for name in ("door", "fetchpush"):
        # the longer confirmatory run where it exists, else the first 12-epoch one
        cycles = result(f"ercnn/{name}/cost_cycles_48ep.json") or result(f"ercnn/{name}/cost_cycles.json")
        if cycles is not None:
            add = cycles["summary"]["added_share_mean"]
            rows.append(f"| ER-CNN ranker's added wall-clock in {'door' if name == 'door' else 'FetchPush'} RL "
                        f"(focus, async) | {cycles['summary']['pairs']:,} paired cycles | {100 * add['value']:+.2f} % "
                        f"[{100 * add['low']:+.2f}, {100 * add['high']:+.2f}] (goal: under 2 %: "
                        f"{'met' if add['high'] < 0.02 else 'not shown'}) | [ercnn](docs/ercnn.md) |")
    ev = RES / "handle" / "fit-episodesplit" / "eval_test.json"
    if ev.exists():
        t = json.loads(ev.read_text())["test"]
        rows.append(f"| handle detector, test episodes unseen in training: accuracy | 1 fit | "
                    f"{100 * t['accuracy']:.1f} % (balanced {100 * t['balanced_accuracy']:.1f} %, majority class "
                    f"{100 * t['majority_class_accuracy']:.1f} %) | [handle](docs/handle.md) |")
    return "\n".join(rows) + "\n"


def run_steps(base: Path) -> list[int]:
    """Env steps at each epoch of ``ddpg-her`` seed 0 (the schedule every herrank seed shares)."""
    first = seeds(base / "ddpg-her")
    return [int(x) for x in stats.load_run(first[0]).env_steps] if first else []


def update_reference() -> str:
    """The reference (autograd) update against the fused one, from update_reference.json."""
    d = result("update_reference.json")
    if d is None:
        return ""
    m = d["median_updates_per_s"]
    return ("### `--update-kernel reference` against `fused`\n\n"
            f"`{d['command'].replace(str(ROOT) + '/', '')}`, {d['network']}, {d['threads']} torch thread, medians of "
            f"{len(d['updates_per_s']['fused'])} interleaved repetitions: fused {m['fused']:.1f} updates/s, reference "
            f"{m['reference']:.1f} ({d['fused_over_reference']:.2f}x). From the same start, the largest weight "
            f"difference after 100 updates is {d['max_abs_weight_difference_after_100_updates']:.1e} (weights up to "
            f"{d['max_abs_weight']:.2f}): the same numbers to float32 rounding.\n")


def main_job() -> str:
    """The README's main-job block: its time on a fresh clone, the curve and the GIF."""
    d = result("main_job.json")
    if d is None:
        return ""
    run = stats.load_run(ROOT / "docs" / "quickstart")  # the run's progress.csv, copied there
    last = run.successes[-stats.WINDOW:]
    k, n = int(last.sum()), run.n_test * len(last)
    end = ("reached 0.9" if d["reached_0.9"] else "did not reach 0.9 and stopped at the epoch cap")
    return (f"Measured by `{d['command']}` on a fresh clone (set-up included): "
            f"{d['total_s'] / 60:.1f} minutes in all, {d['setup_s'] / 60:.1f} of them set-up, on "
            f"{d['host']['cores_allowed']} of a {d['host']['cores']}-core host's cores (1-minute load average "
            f"{d['host']['load_avg_1min_at_end']} at the end: other jobs shared the host); {d['epochs']} epochs ({d['episodes']:,} training episodes), "
            f"when the 5-epoch mean test success, {k}/{n}, {end}.\n\n"
            "![main job: learning curve](docs/quickstart/learning_curve.png)\n"
            "![main job: the learned policy](docs/quickstart/policy.gif)\n")


def figure4() -> str:
    """The paper's four panels through ``herrank report`` (experiments/figure4.py's roots), as a
    section of docs/results.md; writes benchmarks/results/figure4/."""
    import sys

    sys.path.insert(0, str(ROOT))
    from experiments import figure4 as f4

    rel = f4.OUT.relative_to(ROOT).as_posix()
    report.write_report([r for r in f4.ROOTS if r.exists()], f4.OUT, list(f4.VARIANTS))
    body = (f4.OUT / "results.md").read_text()
    body = re.sub(r"\]\(([\w.-]+\.png)\)", lambda m: f"]({rel}/{m.group(1)})", body)
    body = body.replace("## All panels", "### All panels").replace("\n### ", "\n#### ")
    missing = [p for p in f4.PANELS if not (RES / "sweeps" / f"figure4-{p}").exists()]
    return ("## The paper's Figure 4: four panels, DDPG+HER against ranking\n\n"
            f"`python -m experiments.figure4 --report-only` (`herrank report` over the committed runs; "
            f"`python -m experiments.figure4` first runs `specs/figure4-*.toml`, which complete every panel to "
            f"10 seeds per variant, on this machine or with `--backend ray` on a cluster). Output in `{rel}/`."
            + (f" Specs not yet started: {', '.join(missing)}." if missing else "") + "\n\n" + body)


def rank_edges() -> str:
    """docs/ranking.md's table of the default group edges, from rank_edges.json."""
    d = result("rank_edges.json")
    if d is None:
        return ""
    cuts = ("0.001", "0.005", "0.02", "0.05")
    rows = ["| episodes | " + " | ".join(f"moved > {1000 * float(c):.0f} mm" for c in cuts)
            + " | final distance quartiles, not moved (m) | default edges (m) |", "|---|" + "---|" * (len(cuts) + 2)]
    for key, v in d.items():
        if not isinstance(v, dict):
            continue
        if key.startswith("runs/"):
            run, _, epochs = key.partition(" ")
            label = f"FetchPush run, {epochs}, {run.rsplit('/', 1)[-1].replace('seed', 'seed ')}"
            edges = ""
        else:
            label = f"{key.removesuffix('-v4')}, untrained"
            edges = ", ".join(f"{x:g}" for x in v["suggested_edges_m"])
        q = ", ".join(f"{x:.3f}" for x in v["final_distance_quartiles_m_not_moved"])
        rows.append(f"| {label} ({v['episodes']:,}) | " + " | ".join(f"{100 * v['frac_moved_gt'][c]:.1f} %" for c in cuts)
                    + f" | {q} | {edges} |")
    return "\n".join(rows) + "\n"


def ranking_results() -> str:
    """docs/ranking.md's results: per task, herrank.report's episode tables of DDPG+HER, ranking
    and EBP, and rank_phases.py's phase table."""
    out = []
    for task, env_id in (("fetchpush", "FetchPush-v4"), ("fetchpickandplace", "FetchPickAndPlace-v4")):
        base = RES / task
        refs = {v: [report.RunRef(env_id, v, int(d.name.removeprefix("seed")), d) for d in seeds(base / v)]
                for v in ("ddpg-her", "ddpg-her-rank", "ddpg-her-ebp") if seeds(base / v)}
        if len(refs) < 2:
            continue
        s = report.summarize_env(env_id, refs)
        body = report.env_markdown(s).replace(f"### {env_id}", f"**{env_id}, baselines schedule**", 1)
        phases = base / "rank_phases.md"
        out.append(body + ("\n" + phases.read_text() if phases.exists() else ""))
    return "\n".join(out)


def goal_filter() -> str:
    """docs/ranking.md: the calibrated --goal-filter thresholds (goal_filter_calibration.json)."""
    d = result("goal_filter_calibration.json")
    if d is None:
        return ""
    qs = list(next(iter(d["tasks"].values()))["quantiles_m"])
    rows = ["| task | relabelled transitions | " + " | ".join(f"{float(q):.0%} quantile (m)" for q in qs)
            + " | `--goal-filter` | `--transition-filter 0.4` drops (share of all sampled) |",
            "|---|---|" + "---|" * len(qs) + "---|---|"]
    for env_id, t in d["tasks"].items():
        rows.append(f"| {env_id} | {t['relabelled']:,} | " + " | ".join(f"{t['quantiles_m'][q]:.3f}" for q in qs)
                    + f" | {t['goal_filter_m']} | {100 * t['transition_filter_0.4_drops']:.2f} % |")
    return f"`{d['command']}` (seed {d['seed']}, {d['samples']:,} sampled transitions per task):\n\n" + "\n".join(rows) + "\n"


def default_run() -> str:
    """docs/throughput.md: a plain herrank train against SB3, whole processes (default_run.json)."""
    d = result("default_run.json")
    if d is None:
        return ""
    reps = ", ".join(f"{r['herrank_steps_per_s']:.0f} vs {r['sb3_steps_per_s']:.0f} ({r['ratio']:.2f}x)" for r in d["reps"])
    est = stats.iqm_ci(np.array([r["ratio"] for r in d["reps"]]))
    return (f"`{d['command']}` on a {d['host']['cores']}-core host, {d['env_steps']:,} training steps a process: "
            f"herrank {d['median_herrank_steps_per_s']:.0f} env steps/s against SB3's "
            f"{d['median_sb3_steps_per_s']:.0f}, **{d['median_ratio']:.2f}x** (median of {len(d['reps'])} "
            f"alternating pairs: {reps}; IQM of the pairs' ratios {est.text('{:.2f}')}x). herrank said: "
            f"`{d['auto'].removeprefix('[herrank] ')}`."
            + outside_loop(d) + "\n")


def outside_loop(d: dict) -> str:
    """The default run's seconds outside its training loop (start-up, plot), where recorded."""
    if "median_herrank_outside_loop_s" not in d:
        return ""
    loop = [r["herrank_loop"] for r in d["reps"]]
    med = {k: float(np.median([x[k] for x in loop])) for k in ("loop_s", "update_s", "env_s", "test_s", "sample_s")}
    load = d.get("load_1min")
    out = (f" Of herrank's process, medians over the pairs: {d['median_herrank_outside_loop_s']:.1f} s outside its "
           f"training loop (imports, env and learner set-up, the closing plot) and {med['loop_s']:.1f} s inside it "
           f"(updates {med['update_s']:.1f} s, env steps {med['env_s']:.1f} s, test episodes {med['test_s']:.1f} s, "
           f"sampling {med['sample_s']:.1f} s)."
           + (f" 1-minute load average before and after: {load[0]:.1f}, {load[1]:.1f}." if load else ""))
    # What 3x SB3 would leave: the budget at SB3's median speed, against the two big parts.
    budget = d["env_steps"] / (3 * d["median_sb3_steps_per_s"])
    big = float(np.median([x["update_s"] + x["env_s"] for x in loop]))
    rest = float(np.median([r["herrank_s"] - x["update_s"] - x["env_s"] for r, x in zip(d["reps"], loop, strict=True)]))
    left = (f"leaving {budget - big:.1f} s for everything else" if budget >= big
            else f"{big - budget:.1f} s more than the whole budget, before everything else")
    return out + (f" 3x SB3's median speed would be a {budget:.1f} s process for these steps. The updates and env "
                  f"steps alone took {big:.1f} s, {left}, which took {rest:.1f} s (start-up, test episodes, "
                  "sampling, checkpoints, the plot).")


def port_timing() -> str:
    """docs/throughput.md: the TianhongDai port's speed beside SB3's (port_timing.json)."""
    d = result("port_timing.json")
    if d is None:
        return ""
    p, s3 = d["port"], d["sb3"]
    pooled = pooled_push()
    reach = stats.median_reach(pooled, 0.9)
    minutes = reach.episodes * 50 / p["steps_per_s"] / 60
    return (f"`{d['command']}`: the port (commit {p['commit'] or 'unrecorded'}) ran {p['epochs']} epochs of 5,000 "
            f"training steps; its epochs after the first took {', '.join(f'{x:.0f}' for x in p['epoch_s_after_first'])} s "
            f"(10 test episodes included), **{p['steps_per_s']:.0f} steps/s**, against SB3's {s3['steps_per_s']:.0f} "
            f"with {s3['threads']} threads in the same script ({d['port_over_sb3_steps_per_s']:.2f}x SB3). Its test "
            f"success per epoch: {', '.join(f'{x:.1f}' for x in p['success'])}. At that speed, the {reach.episodes:,} "
            f"episodes at which the median curve of our {len(pooled)} baselines-faithful FetchPush seeds reaches 0.9 "
            f"would take the port about {minutes:.0f} minutes here "
            f"({minutes * s3['steps_per_s'] / 130:.0f} normalised to a host where SB3 runs 130 steps/s).\n")


def sweep_scaling() -> str:
    """docs/sweeps.md's measured table: workers, Ray against the pool, and the fault test."""
    d = result("sweep_scaling.json")
    if d is None:
        return ""
    g, w, f = d["grid"], d["wall_s"], d["fault"]
    rows = [f"`{d['command']}` on a {d['cores']}-core host with nothing else running: {g['runs']} runs "
            f"({g['env']}, {' and '.join(g['variants'])}, seeds {g['seeds']}, {g['epochs']} epochs of {g['n_cycles']} cycles).",
            "", "| sweep | wall-clock | runs per hour |", "|---|---|---|"]
    label = {"local_1": "`--workers 1`", "local_2": "`--workers 2` (the default here)",
             "ray_2": "`--backend ray` (a local Ray instance, 2 CPUs)"}
    for k, v in w.items():
        rows.append(f"| {label[k]} | {v:.0f} s | {d['runs_per_hour'][k]:.0f} |")
    rows += ["", f"Two workers against one: {d['speedup_2_vs_1_workers']:.2f}x the runs per hour."]
    if "ray_vs_local" in d:
        r = d["ray_vs_local"]
        rows.append(f"Ray against the local pool with the same 2 slots: {r['extra_wall_s']:+.0f} s in all, "
                    f"{r['overhead_core_s_per_run']:+.1f} core-seconds per run (Ray's start-up and scheduling).")
    rows += ["", f"Fault test: `{f['killed_run']}` was killed (SIGKILL) {f['killed_after_s']:.0f} s into a "
             f"2-worker sweep, with {f['epochs_logged_when_killed']} epochs logged; the sweep started it again and "
             f"it resumed at epoch {f['resumed_at_epoch']}; its epochs are "
             + ("contiguous" if f["epochs_contiguous"] else "NOT contiguous")
             + f"; the sweep took {f['wall_s']:.0f} s, {f['lost_wall_s']:+.0f} s against the clean 2-worker sweep."]
    return "\n".join(rows) + "\n"


#: Figure 4's panels: (label, committed run directories, epochs of the figure's runs, variants).
PLAN_PANELS = (("door", ("ercnn/door/rl/ddpg-her", "ercnn/door/rl/ddpg-her-rank", "ercnn/door/rl/ddpg-her-ercnn"), 30, 3),
               ("FetchPickAndPlace", ("fetchpickandplace/ddpg-her", "fetchpickandplace/ddpg-her-rank"), 200, 2),
               ("FetchPush", ("fetchpush/ddpg-her", "fetchpush/ddpg-her-rank"), 150, 2),
               ("FetchSlide", ("sweeps/figure4-slide/FetchSlide-v4/ddpg-her",
                               "sweeps/figure4-slide/FetchSlide-v4/ddpg-her-rank"), 200, 2))


def makespan(durations: list[float], slots: int) -> float:
    """Wall-clock of runs (whole runs, longest first) greedily placed on ``slots`` cores."""
    import heapq

    free = [0.0] * slots
    for t in sorted(durations, reverse=True):
        heapq.heappush(free, heapq.heappop(free) + t)
    return max(free)


def run_cores(run_dir: Path) -> int:
    """The cores a committed run kept busy: its torch threads, and at least two when its update or
    its env stepping ran in a helper process (``--parallel-update``, ``--vector-mode episodes``)."""
    cfg_path = run_dir / "config.json"
    cfg = json.loads(cfg_path.read_text()) if cfg_path.exists() else {}
    helpers = bool(cfg.get("parallel_update")) or cfg.get("vector_mode") in ("episodes", "split", "async")
    return max(int(cfg.get("torch_threads") or 1), 2 if helpers else 1)


def sweep_plan() -> str:
    """docs/sweeps.md's plan for N nodes, from the committed runs' epoch wall-clock and the storage
    a baselines-size run writes (sweep_storage.json)."""
    rows = ["| panel | epochs | core-seconds per epoch (median over committed runs) | core-hours per run | runs at 10 seeds "
            "| core-hours |", "|---|---|---|---|---|---|"]
    durations: list[float] = []
    epoch_s_all = []
    for name, dirs, epochs, n_var in PLAN_PANELS:
        # core-seconds: a run on both cores (a default ``herrank train``) counts twice its wall-clock
        per_epoch = [run_cores(sd) * r.wall_s[-1] / len(r) for d in dirs for sd in seeds(RES / d)
                     if len(r := stats.load_run(sd))]
        if not per_epoch:
            rows.append(f"| {name} | {epochs} | no runs yet | - | {10 * n_var} | - |")
            continue
        sec = float(np.median(per_epoch))
        epoch_s_all.append(sec)
        run_h = sec * epochs / 3600
        durations += [run_h] * (10 * n_var)
        rows.append(f"| {name} | {epochs} | {sec:.0f} ({len(per_epoch)} runs) | {run_h:.2f} | {10 * n_var} | "
                    f"{10 * n_var * run_h:.0f} |")
    total = sum(durations)
    out = "\n".join(rows) + f"\n\nThe figure at 10 seeds per variant: {len(durations)} runs, {total:.0f} core-hours.\n\n"
    out += "| two-core nodes | slots | wall-clock (whole runs, longest first) | limited by |\n|---|---|---|---|\n"
    longest = max(durations)
    for nodes in (1, 10, 100):
        m = makespan(durations, 2 * nodes)
        why = "the longest run" if m <= longest * 1.0001 else "core-hours / slots"
        out += f"| {nodes} | {2 * nodes} | {m:.1f} h | {why} |\n"
    st = result("sweep_storage.json")
    if st is not None:
        mb = st["written_bytes_per_epoch"] / 1e6
        sec = float(np.median(epoch_s_all)) if epoch_s_all else float("nan")
        out += (f"\nStorage, measured on {st['env_id']} runs at the baselines schedule (`{st['command']}`): each "
                f"epoch a run appends a {st['replay_chunk_bytes_per_epoch'] / 1e6:.1f} MB replay chunk and rewrites "
                f"its {st['state_bytes'] / 1e6:.1f} MB state checkpoint and {st['policy_bytes'] / 1e6:.2f} MB policy: "
                f"about {mb:.1f} MB per run per epoch, and a 200-epoch run directory ends near "
                f"{200 * st['replay_chunk_bytes_per_epoch'] / 1e9 + st['state_bytes'] / 1e9:.1f} GB. At the median "
                f"epoch of {sec:.0f} core-seconds, 200 one-core runs at once (100 nodes) write about {200 * mb / sec:.0f} MB/s to the "
                "shared storage. The figure needs "
                f"{sum(10 * nv for _, _, _, nv in PLAN_PANELS)} runs, so beyond "
                f"{sum(10 * nv for _, _, _, nv in PLAN_PANELS) // 2} nodes extra nodes sit idle and the longest "
                "run sets the wall-clock. Shortening that needs shorter runs (the `fast` preset), not more nodes.\n")
    return out


def main() -> None:
    """Write docs/results.md (every table), the README's headline table and docs/throughput.md's."""
    parts = [p for p in (fetchreach(), fetchpush(), ranking("fetchpush", "FetchPush-v4"),
                         ranking("fetchpickandplace", "FetchPickAndPlace-v4"), pointpush(), ercnn(), handle(),
                         throughput(), update_reference(), memory(), door(), figure4()) if p]
    body = "\n".join(parts)
    (RES / "summary.md").write_text(body)
    page = ("# Results\n\nGenerated by `python benchmarks/summarize.py` from the committed files under "
            "`benchmarks/results/`; do not edit by hand. Definitions (smoothing, episodes to a level, "
            "censoring, IQM, intervals, ratios) are in `herrank.stats` and in each table's header.\n\n"
            + re.sub(r"\]\((benchmarks|docs)/", lambda m: f"](../{m.group(1)}/", body))
    (ROOT / "docs" / "results.md").write_text(page)
    splice(ROOT / "docs" / "throughput.md", "throughput-table", throughput_doc_table())
    splice(ROOT / "docs" / "throughput.md", "sb3-peer", sb3_peer_table())
    head = headline()
    splice(ROOT / "README.md", "headline", head)
    splice(ROOT / "README.md", "main-job", main_job())
    import plot_peers

    plot_peers.main([])
    splice(ROOT / "docs" / "ranking.md", "ranking-verdict", ranking_verdict())
    splice(ROOT / "docs" / "ranking.md", "ranking-answer", ranking_answer())
    splice(ROOT / "docs" / "sweeps.md", "sweep-scaling", sweep_scaling())
    splice(ROOT / "docs" / "throughput.md", "default-run", default_run())
    splice(ROOT / "docs" / "ranking.md", "goal-filter", goal_filter())
    splice(ROOT / "docs" / "ranking.md", "ranking-results", ranking_results())
    splice(ROOT / "docs" / "ranking.md", "rank-edges", rank_edges())
    splice(ROOT / "docs" / "throughput.md", "port-timing", port_timing())
    splice(ROOT / "docs" / "sweeps.md", "sweep-plan", sweep_plan())
    import doc_figures
    import fast_screen

    doc_figures.main()
    splice(ROOT / "docs" / "fast.md", "fast-screen", fast_screen.markdown(fast_screen.load()))
    print(head)


if __name__ == "__main__":
    main()
