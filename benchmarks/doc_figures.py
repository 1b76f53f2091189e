"""The measured figures of the docs' narratives (docs/throughput.md, ercnn.md, handle.md),
generated from the committed result files.

Each function returns one block of a page (spliced between ``<!-- NAME:begin -->`` and
``<!-- NAME:end -->``), so that no figure in the narrative is typed by hand. ``python
benchmarks/summarize.py`` calls :func:`main`; it also runs on its own:

    python benchmarks/doc_figures.py
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
RES = ROOT / "benchmarks" / "results"
DOCS = ROOT / "docs"


def _json(name: str) -> dict[str, Any] | None:
    """``summarize.result`` of a path under benchmarks/results (None if not produced)."""
    from summarize import result

    return result(*name.split("/"))


def _frac(pair: list[int]) -> str:
    return f"{100 * pair[0] / pair[1]:.0f} %"


def denormal_figures() -> str:
    """Denormal Adam moments after IEEE training, and the Adam and update times with and
    without flushing (``denormals.json``)."""
    d = _json("denormals.json")
    if d is None:
        return ""
    ep = d["training_without_flush"]
    first, last = ep[0], ep[-1]
    m, s = d["median"], d["speedup"]
    return (f"Training FetchPush in IEEE mode, {_frac(first['critic_adam'])} of the critic's Adam moments and "
            f"{_frac(first['actor_adam'])} of the actor's were denormal after epoch {first['epoch']}, and "
            f"{_frac(last['critic_adam'])} and {_frac(last['actor_adam'])} after epoch {last['epoch']} "
            f"({last['updates']:,} updates; the weights had {last['weights'][0]}). From that state one Adam step took "
            f"{m['critic_adam_ieee_ms']:.2f} ms (critic) and {m['actor_adam_ieee_ms']:.2f} ms (actor) against "
            f"{m['critic_adam_flush_ms']:.2f} and {m['actor_adam_flush_ms']:.2f} ms with the flags "
            f"({s['critic_adam']:.1f}x and {s['actor_adam']:.1f}x), and a one-process update, in runs of 40, "
            f"{m['update_ieee_ms']:.1f} against {m['update_flush_ms']:.1f} ms ({s['update']:.2f}x; `{d['command']}`, "
            f"`benchmarks/results/denormals.json`, medians of {d['reps']} interleaved reps, {d.get('note', '')}).\n")


def _pairs_spread(pairs: list[float]) -> str:
    """``from LO to HI, K of N above 1`` for per-pair speed-ups."""
    above = sum(1 for x in pairs if x > 1)
    return f"from {min(pairs):.2f} to {max(pairs):.2f}, {above} of {len(pairs)} above 1"


def _vs_commit(d: dict[str, Any]) -> str:
    """``OLD -> NEW env steps/s, **Rx**, the median of N pairs (spread`` of a
    ``throughput_vs_commit.py`` result (the caller closes the parenthesis)."""
    pairs = d["speedup_per_pair"]
    return (f"{d['old']['median_steps_per_s']:.0f} -> {d['new']['median_steps_per_s']:.0f} env steps/s, "
            f"**{d['speedup_median']:.3f}x**, the median of {len(pairs)} pairs ({_pairs_spread(pairs)}")


def helper_placement() -> str:
    """The Adam-placement comparison of the helper process (``helper_adam_placement.json``)."""
    d = _json("helper_adam_placement.json")
    if d is None:
        return ""
    pairs = d["speedup_per_pair"]
    return (f"With the critic's step back in the learner and the actor's in the helper (this version), herrank "
            f"ran {d['speedup_median']:.2f}x as fast as with both in the helper: the median of {len(pairs)} "
            f"alternating pairs in fresh processes (pairs {_pairs_spread(pairs)}; "
            "`benchmarks/results/helper_adam_placement.json`).\n")


def helper_overlap() -> str:
    """The overlapped-updates comparison against the lockstep protocol (``throughput_vs_870ab26.json``)."""
    d = _json("throughput_vs_870ab26.json")
    if d is None:
        return ""
    return (f"Measured against the lockstep version (`{d['command']}`, FetchPush-v4, {d['cycles']} timed cycles "
            f"of the training loop per fresh process, alternating): {_vs_commit(d)}; "
            "`benchmarks/results/throughput_vs_870ab26.json`).\n")


def batch_pass() -> str:
    """A cycle's batches in one pass against one at a time, with the helper and in one process
    (``throughput_vs_b023d91*.json``), and the check that it changes no number
    (``same_numbers_bulk_sampling.json``)."""
    same = _json("same_numbers_bulk_sampling.json")
    parts = []
    for name, setting in (("throughput_vs_b023d91.json", "with `--parallel-update --vector-mode episodes`"),
                          ("throughput_vs_b023d91_one_core.json", "in one process on one core (`taskset -c 0`)")):
        d = _json(name)
        if d is None:
            continue
        share = [statistics.median(r["share_sample"] for r in d[side]["runs"]) for side in ("old", "new")]
        parts.append(f"{setting} (`{d['command']}`): {_vs_commit(d)}), with sampling and preparing at "
                     f"{share[0]:.1%} and then {share[1]:.1%} of the loop's time (`benchmarks/results/{name}`)")
    out = ""
    if parts:
        out = ("Measured against the version that sampled one batch at a time, FetchPush-v4, 20 timed cycles of "
               "the training loop per fresh process, alternating: " + "; ".join(parts) + ".")
    if same is not None:
        names = ", ".join(f"`{v}`" for v in same["variants"])
        verdict = "every logged number identical" if same["all_identical"] else "SOME NUMBERS DIFFERENT"
        out += (f" Short runs against the commit before (`{same['command']}`; variants {names}, "
                f"{same['epochs']} epochs of {same['n_cycles']} cycles each, one torch thread): {verdict}.")
    return out + "\n" if out else ""


def _startup_vs(name: str, what: str) -> str:
    """Seconds outside the training loop at a commit against an earlier one (``name``, written by
    ``benchmarks/archive/startup_vs_commit.py``); ``what`` names the earlier commit."""
    d = _json(name)
    if d is None:
        return ""
    saved = d["saved_s_per_pair"]
    return (f"Measured against {what} (`{d['command']}`: `herrank "
            f"{' '.join(d['train_flags'][:3])} ...`, 1 epoch of 2 cycles, whole fresh processes, alternating): "
            f"{d['old']['median_outside_s']:.2f} -> {d['new']['median_outside_s']:.2f} s outside the training "
            f"loop (medians); **{d['saved_s_median']:.2f} s** saved per process, the median of {len(saved)} pairs "
            f"(from {min(saved):.2f} to {max(saved):.2f} s, {sum(x > 0 for x in saved)} of {len(saved)} above 0; "
            f"`benchmarks/results/{name}`)." + _exit_and_help(d) + "\n")


def _exit_and_help(d: dict) -> str:
    """The exit's and ``herrank --help``'s medians, where the file has them."""
    old, new = d["old"], d["new"]
    if "median_exit_s" not in old:
        return ""
    pairs = list(zip(old["runs"], new["runs"], strict=True))
    faster = sum(n["exit_s"] < o["exit_s"] for o, n in pairs)
    return (f" Of that, the exit (from `main`'s return to the end of the process): {old['median_exit_s']:.2f} -> "
            f"**{new['median_exit_s']:.2f} s** ({faster} of {len(pairs)} pairs shorter); `herrank --help`: "
            f"{old['median_help_s']:.2f} -> **{new['median_help_s']:.2f} s** (medians).")


def startup_vs() -> str:
    """The plot process and the skipped dynamo wrappers against the commit before them."""
    return _startup_vs("startup_vs_b023d91.json", "the commit before these changes")


def exit_vs() -> str:
    """The torch-free parser and the command's exit against the commit before them."""
    return _startup_vs("startup_vs_78f8dd8.json", "the commit before the parser and exit changes")


def parallel_halves() -> str:
    """Each half of the update in one process and in the learner/helper pair
    (``parallel_halves.json``)."""
    d = _json("parallel_halves.json")
    if d is None:
        return ""
    m, one = d["median_ms"], d["one_process_halves_ms"]
    ratios = d["helper_half_vs_one_process_per_block"]
    return (f"Measured by `{d['command']}` (`benchmarks/results/parallel_halves.json`; {d['setting']}, medians of "
            f"{len(ratios)} interleaved blocks per mode, 1-minute load {d['load_avg_1min']:.2f}): in one process "
            f"an update took {d['one_process_update_ms']:.2f} ms, its critic's half {one['critic']:.2f} ms and its "
            f"actor's half {one['actor']:.2f} ms (each with its Adam step). A perfect split would take "
            f"{d['perfect_split_ms']:.2f} ms an update; with the helper it took **{d['parallel_update_ms']:.2f} ms**. "
            f"In the pair the learner's critic gradient took {m['parallel:critic_grad']:.2f} ms (against "
            f"{m['single:critic_grad']:.2f} in one process), and the helper's half "
            f"{m['helper:helper_half']:.2f} ms: {m['helper:actor_grad_to_pi']:.2f} ms to `pi`, "
            f"{m['helper:actor_grad_from_pi']:.2f} ms through the actor and {m['helper:actor_adam']:.2f} ms of Adam, "
            f"against {m['single:actor_grad_to_pi']:.2f} and {m['single:actor_grad_from_pi']:.2f} ms for the same "
            f"ops in one process. The helper's half ran **{d['helper_half_vs_one_process_median']:.2f}x** as long as "
            f"the same ops in one process (median of the blocks' ratios, {min(ratios):.2f} to {max(ratios):.2f}), "
            "and it sets the period.\n")


def critic_crossing() -> str:
    """The helpers that read the critic's weights from private memory (``parallel_halves.json``)."""
    d = _json("parallel_halves.json")
    if d is None or "update_vs_parallel_per_block" not in d:
        return ""
    m, vs = d["median_ms"], d["update_vs_parallel_per_block"]
    parts = []
    for name, what in (("parallel_copy", "copying the critic's weights into private tensors before each "
                        "update's half (the same numbers)"),
                       ("parallel_stale", "reading a private copy made at the fork (wrong numbers, a diagnostic)")):
        key = "helper_" + name.removeprefix("parallel_")
        parts.append(f"{what}: {m[f'{name}:update']:.2f} ms an update against {m['parallel:update']:.2f}, "
                     f"**{statistics.median(vs[name]):.3f}x** (median of the blocks' ratios, "
                     f"{_pairs_spread(vs[name])}), with the helper's half at {m[f'{key}:helper_half']:.2f} ms, "
                     f"its part to `pi` at {m[f'{key}:actor_grad_to_pi']:.2f} ms and the learner's critic "
                     f"gradient at {m[f'{name}:critic_grad']:.2f} ms")
    return (f"In the same script (`{d['command']}`), helpers " + "; ".join(parts) + ". So the learner's "
            f"half is slower ({m['parallel:critic_grad']:.2f} ms) while the helper reads the weights it shares, but "
            "the helper's half sets the period, and even on private weights its part to `pi` took longer than "
            f"the same ops in one process ({m['single:actor_grad_to_pi']:.2f} ms).\n")


def page_faults() -> str:
    """The update's page faults with glibc's defaults and with freed memory kept
    (``page_faults.json``), and the training loop with that setting (``throughput_vs_b295499.json``)."""
    d = _json("page_faults.json")
    if d is None:
        return ""
    m = d["median"]
    pairs = d["speedup_per_pair"]
    out = (f"Measured by `{d['command']}` (`benchmarks/results/page_faults.json`; {d['setting']}; "
           f"{len(pairs)} alternating pairs of fresh processes): with glibc's defaults the helper took "
           f"{m['default']['helper_faults_per_update']:.0f} minor page faults an update and the learner "
           f"{m['default']['learner_faults_per_update']:.0f}; with freed memory kept, "
           f"{m['keep']['helper_faults_per_update']:.1f} and {m['keep']['learner_faults_per_update']:.1f}. "
           f"An update took {m['default']['ms_per_update']:.2f} against {m['keep']['ms_per_update']:.2f} ms "
           f"(medians; per pair {_pairs_spread(pairs)}, median {d['speedup_median']:.2f}x); "
           f"{'the same numbers' if d['same_numbers'] else 'DIFFERENT NUMBERS'} in every pair.")
    t = _json("throughput_vs_b295499.json")
    if t is not None:
        out += (f" In the training loop, with the setting made by the `Trainer` (commit {t['new_commit']}, "
                f"against {t['old_commit']}; `{t['command']}`): {_vs_commit(t)}; "
                "`benchmarks/results/throughput_vs_b295499.json`). The setting was reverted.")
    return out + "\n"


def env_step_figures() -> str:
    """Env step, acting, rollouts per vector mode and pipe round trips (``env_step.json``)."""
    d = _json("env_step.json")
    if d is None:
        return ""
    raw, roll, pipe = d["raw_median"], d["median_rollout_ms_per_step"], d["pipe_round_trip_after_1ms_idle_us"]
    sp = d["rollout_speedup_over_sync"]
    return (f"Measured by `{d['command']}` (`benchmarks/results/env_step.json`, medians of {d['reps']} reps, "
            f"{d.get('note', '')}):\n\n"
            f"- one FetchPush step, both envs given the same actions from the same states: "
            f"{raw['unwrapped_step_ms']:.2f} ms stock, {raw['unwrapped_step_fast_ms']:.2f} ms with herrank's Fetch "
            f"step, {raw['mj_step_x_substeps_ms']:.2f} ms of it MuJoCo's substeps;\n"
            f"- one action right after a MuJoCo step: {raw['act_numpy_us']:.0f} us with `RowActor` against "
            f"{raw['act_torch_us']:.0f} us through torch;\n"
            f"- a whole exploring rollout of {d['envs']} envs, per step of the batch: "
            + ", ".join(f"{roll[k]:.2f} ms `{k}`" for k in ("sync", "async", "split", "episodes") if k in roll)
            + f" (`episodes` {sp['episodes']:.2f}x `sync`);\n"
            f"- a pipe round trip to a process that sat idle for 1 ms: {pipe['blocking']:.0f} us when both "
            f"sides block, {pipe['spinning']:.0f} us when they spin first.\n")


def actor_rounding() -> str:
    """How far the row-by-row actor is from the batched torch forward (``numbers_by_commit.json``)."""
    d = _json("numbers_by_commit.json")
    if d is None or "actor_rounding" not in d:
        return ""
    a = d["actor_rounding"]
    return (f"On the same weights and inputs, torch on a batch of two rows and `RowActor` differ by at most "
            f"{a['max_abs_diff']:.1e} in an action (median {a['median_abs_diff']:.1e}; {a['calls']:,} calls on "
            f"random weights; `actor_rounding` in `benchmarks/results/numbers_by_commit.json`).\n")


def bf16_figures() -> str:
    """GEMM rates and update times in float32 and bf16 (``update_kernels_parallel_t1.json``)."""
    d = _json("update_kernels_parallel_t1.json")
    if d is None:
        return ""
    m = d["median"]
    return (f"A bfloat16 256^3 GEMM ran at {m['gemm_bf16_gflops']:.0f} GFLOP/s against {m['gemm_fp32_gflops']:.0f} "
            f"in float32 ({m['gemm_bf16_gflops'] / m['gemm_fp32_gflops']:.1f}x). A whole update gains less: "
            f"{m['update_fp32_ms']:.1f} -> {m['update_bf16_matmul_ms']:.1f} ms on one core "
            f"({m['update_fp32_ms'] / m['update_bf16_matmul_ms']:.2f}x), {m['update_fp32_parallel_ms']:.1f} -> "
            f"{m['update_bf16_matmul_parallel_ms']:.1f} ms with the helper (`{d['command']}`, "
            f"`benchmarks/results/update_kernels_parallel_t1.json`).\n")


def cost_breakdown() -> str:
    """Where a cycle's time goes in the exact two-core setting, and the update's GEMM share."""
    t = _json("throughput_t1_par_episodes_third.json")
    k = _json("update_kernels_parallel_t1.json")
    p = _json("update_kernels_t1.json")
    if t is None or k is None or p is None:
        return ""
    h = t["herrank"]["median"]
    km, prof = k["median"], p["profile"]
    gemm_half_ms = k["update_gflop"] / 2 / km["gemm_fp32_gflops"] * 1e3
    return (f"In the exact setting (`benchmarks/results/throughput_t1_par_episodes_third.json`), a cycle's time is "
            f"{100 * h['share_update']:.0f} % updates ({h['update_ms']:.1f} ms each in that invocation; "
            f"{100 * h['share_helper_wait']:.1f} % of the time is the learner waiting for the helper), "
            f"{100 * h['share_sample']:.0f} % sampling and preparing the next batch, {100 * h['share_env']:.0f} % env "
            f"steps and {100 * h['share_inference']:.0f} % the actor. One update in one process takes "
            f"{km['update_fp32_ms']:.1f} ms (`update_kernels_parallel_t1.json`), and a profile of it "
            f"(`update_kernels_t1.json`) puts {100 * prof['gemm_ms'] / prof['profiled_update_ms']:.0f} % of its time "
            f"under the profiler ({prof['gemm_ms']:.1f} of {prof['profiled_update_ms']:.1f} ms) in the GEMMs. With "
            f"the helper an update takes {km['update_fp32_parallel_ms']:.1f} ms ({k['parallel_speedup_fp32']:.2f}x; "
            f"that benchmark has no sampling on the learner's side). Each process's half is about "
            f"{k['update_gflop'] / 2:.2f} GFLOP of GEMMs, {gemm_half_ms:.1f} ms at that run's GEMM rate "
            f"({km['gemm_fp32_gflops']:.0f} GFLOP/s), plus its share of the other ops.\n")


def fit_cost() -> str:
    """CPU per training image of each ER-CNN fit preset (``ercnn/fit_cost.json``)."""
    d = _json("ercnn/fit_cost.json")
    if d is None:
        return ""
    rows = [r for r in d["rows"] if r["task"] == "rank"]
    by = {r["preset"]: r for r in rows}
    if "paper" not in by or "cpu" not in by:
        return ""
    p, c = by["paper"], by["cpu"]
    return (f"Measured by `python benchmarks/ercnn_fit_cost.py --reps {d['reps']}` (`benchmarks/results/ercnn/fit_cost.json`: "
            f"forward, loss, backward and optimiser step at each preset's batch and input size, medians of {d['reps']} steps, "
            f"{d['threads']} thread): the `paper` preset ({p['input_size']}x{p['input_size']}, batch {p['batch_size']}) costs "
            f"{1e3 * p['cpu_s_per_image']:.0f} ms of CPU per training image ({1e3 * p['s_per_image']:.0f} ms of wall-clock "
            f"in that measurement), so its samples take about {p['cpu_hours_for_preset']:.0f} CPU hours; "
            f"the `cpu` preset ({c['input_size']}x{c['input_size']}, batch {c['batch_size']}) "
            f"{1e3 * c['cpu_s_per_image']:.0f} ms ({c['cpu_hours_for_preset']:.2f} CPU hours).\n")


def handle_rule150() -> str:
    """The accuracy of the first handle-labelling rule's fit (``handle/ablation-rule150``)."""
    d = _json("handle/ablation-rule150/eval_test.json")
    if d is None:
        return ""
    v = d["val"]
    return (f"A first rule (150 px, centre anywhere) made the task ill-posed at the boundary: a detector fitted on it "
            f"reached {100 * v['accuracy']:.1f} % on {v['n']} held-out frames "
            f"(`benchmarks/results/handle/ablation-rule150/eval_test.json`), its errors on tiny handles and handles "
            f"cut by the frame edge (read off its per-frame predictions at the time, which were not kept).\n")


def render_cost() -> str:
    """Render, resize and inference of each CNN ranker model (``ercnn/<task>/cost_render.json``)."""
    parts = []
    for task, name in (("door", "cost_render.json"), ("door", "cost_render_focus.json"),
                       ("fetchpush", "cost_render.json"), ("fetchpush", "cost_render_focus.json")):
        d = _json(f"ercnn/{task}/{name}")
        if d is None:
            continue
        rows = ["| model | render | image | render (ms) | resize (ms) | inference, batch 2 (ms) | rank call per episode (ms) "
                "| per 100-episode epoch (s) | share of a DDPG+HER epoch |", "|---|---|---|---|---|---|---|---|---|"]
        for m in d["models"]:
            t = m["ms_per_episode"]
            share = f"{100 * m['share_of_epoch']:.1f} %" if m.get("share_of_epoch") is not None else "-"
            views = "" if m.get("view", "scene") == "scene" else f", {m['view']}"
            rows.append(f"| `{m['model']}` | {m['render_quality']}{views} | {m['image_size']} px -> {m['input_size']} | "
                        f"{t['render']:.1f} | {t['resize']:.1f} | {t['inference_batch2']:.1f} | "
                        f"{t['rank_call_batch2_total']:.1f} | {m['rank_s_per_epoch_100_episodes']:.2f} | {share} |")
        epoch = d.get("epoch_wall_s_median_ddpg_her")
        parts.append(f"**{task}**: `{d['command']}` (one torch thread, medians of {d['reps']} interleaved repetitions; "
                     f"1-minute load average {d['load_avg_1min']:.1f} when it ended: other runs shared the cores)"
                     + (f"; the share is against the median {epoch:.0f} s epoch of {d['epoch_runs']}" if epoch else "")
                     + ":\n\n" + "\n".join(rows) + "\n")
    return "\n".join(parts)


def rl_cost() -> str:
    """The CNN ranker's added epoch wall-clock measured in RL (``ercnn/<task>/cost_rl.json``)."""
    rows = ["| task | model | setting | epoch (s), median [IQR] | ranking on the learner's path (s / epoch) "
            "| share of a DDPG+HER epoch on the path | added epoch wall-clock, IQM ratio - 1 [95 % CI] "
            "| ranker process CPU (s / epoch) | path + CPU, share of a DDPG+HER epoch | ranker priority "
            "| in-loop agreement / balanced |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    notes = []
    for task, name in (("door", "cost_rl.json"), ("door", "cost_rl_keypoint.json"),
                       ("fetchpush", "cost_rl.json"), ("fetchpush", "cost_rl_keypoint.json"),
                       ("door", "cost_rl_keypoint_cpu.json"), ("fetchpush", "cost_rl_near_cpu.json"),
                       ("fetchpush", "cost_rl_near_idle.json"), ("door", "cost_rl_keypoint_idle.json")):
        d = _json(f"ercnn/{task}/{name}")
        if d is None:
            continue
        notes.append(f"`{d['command']}` ({d['epochs_counted_per_setting']} epochs per setting after each run's first, "
                     f"1-minute load {d['load_1min_after']:.1f} at the end)")
        for s, e in d["summary"].items():
            add = e.get("added_share")
            added = f"{100 * add['value']:+.1f} % [{100 * add['low']:+.1f}, {100 * add['high']:+.1f}]" if add else "-"
            agree = (f"{100 * e['agreement_median']:.0f} % / {100 * e['balanced_agreement_median']:.0f} %"
                     if e.get("agreement_median") is not None else "-")
            q1, q3 = e["epoch_s_iqr"]
            rows.append(f"| {task} | `{Path(d['model']).parent.name}` | {s} | {e['epoch_s_median']:.1f} [{q1:.1f}, {q3:.1f}] "
                        f"| {e['rank_s_median']:.3f} | {100 * e['critical_path_share']:.2f} % | {added} | "
                        + (f"{e['rank_cpu_s_median']:.3f} | {100 * share:.2f} %"
                           if (share := e.get("cpu_share", e.get("cpu_bound_share"))) is not None else "- | -")
                        + f" | {d.get('ranker_priority', 'normal') if s == 'async' else '-'} | {agree} |")
    if not notes:
        return ""
    return ("Measured by " + "; ".join(notes) + ". Each setting's runs are fresh processes taking turns on an "
            "otherwise idle host, seed 0, the default (`baselines`) schedule; `none` is DDPG+HER (the oracle ranks for "
            "the logs only), `sync` ranks in the learner's process, `async` is `--rank-async`. Path + CPU (async, files "
            "measured since the ranker process counts its CPU time) is the share the ranker would add if every CPU second "
            "it used delayed the learner by one second; it is not a bound, because the learner, its helper and the "
            "episode worker hand work to each other by spinning briefly, and a process that takes a core from one of "
            "them costs more than its own CPU time. Ranker priority: `normal`, or `idle` (Linux `SCHED_IDLE`, the "
            "default since it was measured: the ranker runs only when a core would otherwise idle):\n\n"
            + "\n".join(rows) + "\n")


def cycle_cost() -> str:
    """The background ER-CNN ranker's added share of a cycle from paired adjacent cycles
    (``ercnn/<task>/cost_cycles*.json``, ``benchmarks/ranking_cost_cycles.py``)."""
    rows = ["| task | model (view, render, image -> input) | pairs | cycle off (s), median [IQR] | cycle on (s), median [IQR] "
            "| added share, mean [95 % CI] | added share, IQM [95 % CI] | under 2 % (upper end of the mean's interval) "
            "| ranker CPU (s / epoch, half the cycles on) | 1-minute load after |", "|---|---|---|---|---|---|---|---|---|---|"]
    notes = []
    # cost_cycles.json: the first 12-epoch run; cost_cycles_48ep.json: the longer confirmatory run
    for task, name in (("door", "cost_cycles.json"), ("door", "cost_cycles_48ep.json"),
                       ("fetchpush", "cost_cycles.json"), ("fetchpush", "cost_cycles_48ep.json")):
        d = _json(f"ercnn/{task}/{name}")
        if d is None:
            continue
        m, sm = d["model_info"], d["summary"]
        mean, iq, off, on = sm["added_share_mean"], sm["added_share_iqm"], sm["cycle_s_off"], sm["cycle_s_on"]
        rows.append(f"| {task}, {d['epochs']} epochs | {m['view']}, {m['render_quality']}, {m['image_size']} -> {m['input_size']} px | {sm['pairs']} | "
                    f"{off['median']:.3f} [{off['q1']:.3f}, {off['q3']:.3f}] | {on['median']:.3f} [{on['q1']:.3f}, {on['q3']:.3f}] | "
                    f"{100 * mean['value']:+.2f} % [{100 * mean['low']:+.2f}, {100 * mean['high']:+.2f}] | "
                    f"{100 * iq['value']:+.2f} % [{100 * iq['low']:+.2f}, {100 * iq['high']:+.2f}] | "
                    f"{'yes' if mean['high'] < 0.02 else 'no'} | {sm['rank_cpu_s_per_epoch_median']:.2f} | {d['load_1min_after']:.1f} |")
        notes.append(f"`{d['command']}` ({d['epochs']} epochs after {d['warmup']} warm-up epochs, {d['n_cycles']} cycles an "
                     f"epoch, ranker priority {d['ranker_priority']}; model: {m['note']})")
    if not notes:
        return ("Not run yet on an otherwise idle host: `python benchmarks/ranking_cost_cycles.py --task door|fetchpush "
                "--model MODEL`.\n")
    return ("Measured by " + "; ".join(notes) + ". The same trainer as above, with the CNN ranker switched on and off "
            "between adjacent cycles in ABBA blocks; a cycle runs from its store to the next, the learner's wait for an "
            "on cycle's groups (at the next store) is moved to the on cycle, and each epoch's last cycle (with the test "
            "episodes) is left out. Added share = mean (the share of wall-clock) and IQM of (cycle on / cycle off) - 1 over "
            "the pairs, with 95 % bootstrap intervals (rliable):\n\n" + "\n".join(rows) + "\n")


def paper_preset() -> str:
    """The paper's fit preset on the run-split scene data, as far as it was run on this CPU
    (``ercnn/<task>/fit-runsplit-paper*/``, ``python -m experiments.heldout rank --fit-preset paper``)."""
    from summarize import accuracy_triple

    from herrank.logger import read_progress
    from herrank.vision.fit import PRESETS

    paper = PRESETS["paper"]
    rows = ["| task | epochs run (of the preset's) | training images seen | wall-clock per epoch (s), median | "
            "val balanced accuracy: first epoch, best, last | test: balanced accuracy | accuracy | majority class "
            "| recall per group 0-4 | the whole preset at this pace (CPU hours) |", "|---|---|---|---|---|---|---|---|---|---|"]
    notes = []
    for task in ("door", "fetchpush"):
        for ev_f in sorted((RES / "ercnn" / task).glob("fit-runsplit-paper*/eval_test.json")):
            ev, prog = json.loads(ev_f.read_text()), read_progress(ev_f.parent / "progress.csv")
            t, fit = ev["test"], ev["fit"]
            acc, maj, bal = accuracy_triple(t)
            epoch_s = statistics.median(r["time/epoch_s"] for r in prog)
            val = [r["val/balanced_accuracy"] for r in prog]
            pc = ", ".join(f"{a:.2f}" if a is not None else "-" for a in t["per_class_accuracy"])
            hours = epoch_s * paper.epochs * fit["threads"] / 3600
            rows.append(f"| {task} | {ev['epochs']} ({paper.epochs}) | {ev['epochs'] * fit['samples_per_epoch']:,} | {epoch_s:.0f} | "
                        f"{100 * val[0]:.1f} %, {100 * max(val):.1f} %, {100 * val[-1]:.1f} % | **{100 * bal:.1f} %** | "
                        f"{100 * acc:.1f} % | {100 * maj:.1f} % | {pc} | {hours:.1f} ({fit['threads']} thread) |")
            notes.append(f"`{ev_f.parent.name}` ({t['n']} test images from "
                         f"{', '.join(Path(r).name for r in json.loads((ev_f.parent / 'dataset.json').read_text()).get('test_runs', []))})")
    if not notes:
        return ("Not run yet: `python -m experiments.heldout rank --fit-preset paper --fit-epochs 30` "
                "(`--task fetchpush` for FetchPush).\n")
    return ("The paper's preset (its CNN table, 256x256 scene camera, SGD at 0.001, batch 16, "
            f"{paper.samples_per_epoch} samples an epoch, {paper.epochs} epochs, no class balancing), fitted on the same run-split "
            "data as the cpu preset's row and stopped early on this CPU: " + "; ".join(notes)
            + ". Validation is the training runs' held-out images; the test images come from the run that gave none. "
            "The last column prices the whole preset at the measured epoch time (wall-clock x threads):\n\n"
            + "\n".join(rows) + "\n")


def paired_cost() -> str:
    """The background ER-CNN ranker's added share of an epoch from paired epochs of one run
    (``ercnn/<task>/cost_paired.json``, ``benchmarks/ranking_cost_paired.py``)."""
    rows = ["| task | model (view, render, image -> input) | pairs | epoch off (s), median [IQR] | epoch on (s), median [IQR] "
            "| added share, IQM [95 % CI] | under 2 % (upper end of the interval) | on the learner's path | ranker CPU (s / epoch) "
            "| 1-minute load after |", "|---|---|---|---|---|---|---|---|---|---|"]
    notes = []
    for task, name in (("door", "cost_paired.json"), ("door", "cost_paired_focus.json"),
                       ("fetchpush", "cost_paired.json"), ("fetchpush", "cost_paired_focus.json")):
        d = _json(f"ercnn/{task}/{name}")
        if d is None:
            continue
        m, sm = d.get("model_info", {}), d["summary"]
        add, off, on = sm["added_share"], sm["epoch_s_off"], sm["epoch_s_on"]
        desc = (f"{m['view']}, {m['render_quality']}, {m['image_size']} -> {m['input_size']} px" if m else Path(d["model"]).parent.name)
        rows.append(f"| {task} | {desc} | {sm['pairs']} | {off['median']:.2f} [{off['q1']:.2f}, {off['q3']:.2f}] | "
                    f"{on['median']:.2f} [{on['q1']:.2f}, {on['q3']:.2f}] | {100 * add['iqm']:+.2f} % "
                    f"[{100 * add['low']:+.2f}, {100 * add['high']:+.2f}] | {'yes' if add['high'] < 0.02 else 'no'} | "
                    f"{100 * sm['on_path_share']:.2f} % | {sm['rank_cpu_s_on_median']:.2f} | {d['load_1min_after']:.1f} |")
        notes.append(f"`{d['command']}` ({d['blocks']} ABBA blocks after {d['warmup']} warm-up epochs, {d['n_cycles']} cycles "
                     f"an epoch, ranker priority {d['ranker_priority']}"
                     + (f"; model: {m['note']}" if m.get("note") else "") + ")")
    if not notes:
        return ("Not run yet on an otherwise idle host: `python benchmarks/ranking_cost_paired.py --task door|fetchpush "
                "--model MODEL`.\n")
    return ("Measured by " + "; ".join(notes) + ". One `--rank-async` trainer on both cores (`--parallel-update "
            "--vector-mode episodes`, one torch thread a process), nothing else running; the CNN ranker is switched on "
            "and off between adjacent epochs (off: the oracle ranks in the learner's process). Added share = IQM over "
            "pairs of (epoch on / epoch off) - 1, with a 95 % stratified-bootstrap interval (rliable); on the learner's "
            "path = the median on-epoch `time/rank_s` (which includes `time/rank_wait_s`) less the off-epoch one, over "
            "the median off epoch:\n\n" + "\n".join(rows) + "\n")


def startup() -> str:
    """The learner's set-up with and without the dynamo wrappers (``startup.json``)."""
    d = _json("startup.json")
    if d is None:
        return ""
    m = d["median_s"]
    return (f"`herrank train` skips the optimiser's dynamo wrappers, which import `torch._dynamo` on first use "
            f"(`herrank.core.runtime.skip_dynamo_wrappers`; the first Adam step creates its state directly): building "
            f"a FetchPush learner, one update and a state round trip take {m['skip']:.2f} s against {m['plain']:.2f} s "
            f"in a fresh process ({d['saved_s']:.1f} s saved per run; medians of {len(d['seconds']['skip'])} alternating "
            f"pairs, `{d['command']}`, `benchmarks/results/startup.json`, 1-minute load {d['load_avg_1min']:.1f}).\n")


def near_baselines(c: dict[str, Any]) -> str:
    """Near starts alone on the baselines preset (one-step returns, the paper's setting) against
    the ten committed DDPG+HER seeds: episodes to 0.5 and 0.9, the ratio and the issue's goal."""
    from fast_screen import per_seed_text

    from herrank import stats

    rows = ["| level | per seed: episodes | IQM [95 % CI] | DDPG+HER (10 seeds): IQM [95 % CI] | ratio [95 % CI] | interval excludes 1.0x |",
            "|---|---|---|---|---|---|"]
    for level, r in c["levels"].items():
        per = per_seed_text(r)
        if "episode_ratio" not in r:
            rows.append(f"| {level} | {per} | - | - | - | - |")
            continue
        e = stats.Estimate(**r["episode_ratio"])
        rows.append(f"| {level} | {per} | {stats.Estimate(**r['episodes_iqm']).text()} | "
                    f"{stats.Estimate(**r['baselines_iqm']).text()} | {e.text('{:.2f}')}x | "
                    f"{'yes' if e.excludes(1.0) else 'no'} |")
    done = sum(c["levels"]["0.9"]["finished"])
    return (f"On the paper's own setting (`herrank sweep specs/ranking-near-baselines-push.toml --out runs/ranking`: "
            f"the `baselines` preset, one-step returns, `{c['changes']}`), {done} of {len(c['seeds'])} seeds finished, "
            f"each stopping at a 5-epoch mean test success of 0.9 or censored at {c['horizon']:,} episodes, against "
            "the ten committed baselines DDPG+HER seeds on the same horizon (`benchmarks/results/screen/screen.json`, "
            "`near_baselines`; curves in `benchmarks/results/screen/near_baselines.png`):\n\n" + "\n".join(rows)
            + "\n\n\\* censored at the horizon. The ratio is IQM(DDPG+HER episodes) / IQM(near-start episodes); "
            "the bar for a ranking variant that pays the paper's 2x at 0.9 is an IQM of at least 2x with the "
            "interval's lower end above 1.5x.\n")


def near_pickandplace() -> str | None:
    """Near starts on FetchPickAndPlace-v4 (baselines preset) against DDPG+HER and EBP at 0.5."""
    from summarize import near_pickandplace as summary

    from herrank import stats

    s = {ref: summary(ref) for ref in ("ddpg-her", "ddpg-her-ebp")}
    if s["ddpg-her"] is None:
        return None

    def per(x: dict[str, Any]) -> str:
        return ", ".join(f"{p['episodes']:,}" + ("*" if p["censored"] else "") for p in x["per_seed"])

    def ratio(x: dict[str, Any]) -> str:
        r = x["ratio_vs_reference"]
        if r is None or r["low"] is None:
            return "-"
        e = stats.Estimate(r["value"], r["low"], r["high"])
        return f"{e.text('{:.2f}')}x ({'excludes' if e.excludes(1.0) else 'includes'} 1.0x)"

    def iqm(d: dict[str, Any]) -> str:
        return f"{d['value']:,.0f} (one seed)" if d["low"] is None else stats.Estimate(**d).text()

    rows = ["| variant | seeds | episodes to 0.5, per seed | IQM [95 % CI] | ratio vs DDPG+HER | ratio vs EBP |",
            "|---|---|---|---|---|---|"]
    for v, sm in (("ddpg-her", s["ddpg-her"]), ("ddpg-her-ebp", s["ddpg-her-ebp"])):
        if sm is None:
            continue
        x = sm["variants"][v]["levels"]["0.5"]
        rows.append(f"| {sm['variants'][v]['name']} | {len(x['per_seed'])} | {per(x)} | "
                    f"{iqm(x['iqm'])} | - | - |")
    for pv, sv in s["ddpg-her"]["variants"].items():
        if pv == "ddpg-her":
            continue
        x = sv["levels"]["0.5"]
        ebp = s["ddpg-her-ebp"]
        vs_ebp = "-" if ebp is None or pv not in ebp["variants"] else ratio(ebp["variants"][pv]["levels"]["0.5"])
        rows.append(f"| {sv['name']} | {len(x['per_seed'])} | {per(x)} | {iqm(x['iqm'])} | {ratio(x)} | {vs_ebp} |")
    return ("On FetchPickAndPlace-v4 in the same setting (`herrank sweep specs/ranking-near-baselines-pickandplace.toml "
            "--out runs/ranking`, each seed stopping at a 5-epoch mean test success of 0.5, the level of the paper's "
            "PickAndPlace claim of a third of the episodes), against DDPG+HER (the three committed 200-epoch seeds and "
            "`specs/pickandplace-reference-to-half.toml`'s seeds 3-4) and the three committed EBP seeds, horizon "
            f"{s['ddpg-her']['horizon_episodes']:,} episodes (`benchmarks/summarize.py`'s `near_pickandplace`, through "
            "`herrank report`'s statistics; curves: `herrank report benchmarks/results/fetchpickandplace/ddpg-her "
            "benchmarks/results/fetchpickandplace/ddpg-her-ebp benchmarks/results/sweeps/pickandplace-reference-to-half "
            "benchmarks/results/sweeps/ranking-near-baselines-pickandplace --levels 0.5 --out "
            "benchmarks/results/screen/near-pickandplace-report`):\n\n" + "\n".join(rows)
            + "\n\n\\* censored at the horizon. The issue's PickAndPlace goal is an IQM ratio of at least 3x at 0.5. "
            "Near and grasped starts are `--near-starts 0.5 --grasp-starts 0.5`: half of the helped episodes start with "
            "the cube held (the spec's `ddpg-her-grasp`).\n")


def near_starts() -> str:
    """docs/ranking.md: what near-object starts change at the start of training
    (``near_starts_contact.json``) and on PointPush (``pointpush/ranking.json``)."""
    d = _json("near_starts_contact.json")
    out = []
    if d is not None:
        rows = ["| task | starts | episodes | moved the object | with the object in the air | steps with the object in the air | reset (ms) |",
                "|---|---|---|---|---|---|---|"]
        kinds = {(0.0, 0.0): "env's own", (1.0, 0.0): "near", (1.0, 1.0): "grasped"}
        for r in d["rows"]:
            n = r["episodes"]
            air = (f"{r['air_episodes']} ({100 * r['air_episodes'] / n:.0f} %) | {100 * r['air_step_frac']:.1f} %"
                   if "air_episodes" in r else "- | -")
            rows.append(f"| {r['env']} | {kinds[(r['near_start_prob'], r.get('grasp_start_prob', 0.0))]} | {n} | "
                        f"{r['moved']} ({100 * r['moved'] / n:.0f} %) | {air} | {r['reset_ms']:.1f} |")
        out.append(f"The exploring, untrained policy (`{d['command']}`, `benchmarks/results/near_starts_contact.json`; "
                   "baselines' exploration around a zero action): episodes that moved the object by more than 0.02 m, "
                   "and episodes and steps (after the first) with the object more than 0.03 m above its resting "
                   "height, the only steps that give HER's relabelling a goal in the air:\n\n"
                   + "\n".join(rows) + "\n")
    from summarize import near_vs_nstep3

    near = near_vs_nstep3(_json("screen/screen.json"))
    if near is not None:
        a, b, r, cap = near

        def per(xs: list[dict[str, Any]]) -> str:
            return ", ".join(f"{x['episodes']:,}" + ("*" if x["censored"] else "") for x in xs)

        out.append(f"FetchPush-v4 screen (`specs/ranking-near-push.toml` against the fast screen's `nstep3`, the same "
                   f"seeds, 3-step returns in both, cap {cap:,} episodes; `benchmarks/results/screen/screen.json`): "
                   f"episodes to a 5-epoch mean test success of 0.5 are {per(b)} with near starts and {per(a)} "
                   f"without (\\* censored at the cap); ratio of IQMs {r.text('{:.2f}')}x (95 % stratified-bootstrap "
                   "interval). The run continued to 0.9 in [docs/fast.md](fast.md#confirmed-to-09-near-object-starts).\n")
    nb = (_json("screen/screen.json") or {}).get("near_baselines")
    if nb is not None:
        out.append(near_baselines(nb))
    pnp = near_pickandplace()
    if pnp is not None:
        out.append(pnp)
    pp = _json("pointpush/ranking.json")
    if pp is not None and "ddpg-her-near" in pp["summary"]:
        rows = ["| variant | seeds | epoch to median 0.5 | epoch to median 0.9 | mean success over epochs 1-10, median (IQR) |",
                "|---|---|---|---|---|"]
        for v in ("ddpg-her", "ddpg-her-rank", "ddpg-her-rank0", "ddpg-her-near"):
            r = pp["summary"].get(v)
            if r is None:
                continue
            iqr = r["mean_success_first_10_epochs_iqr"]
            rows.append(f"| `{v}` | {r['seeds']} | {r['epoch_to_median_0.5'] or '-'} | {r['epoch_to_median_0.9'] or '-'} | "
                        f"{r['mean_success_first_10_epochs_median']:.2f} ({iqr[0]:.2f}-{iqr[1]:.2f}) |")
        out.append("On the tiny PointPush (`python benchmarks/pointpush_ranking.py --variants ddpg-her-near`, "
                   f"{len(pp['seeds'])} seeds, {pp['episodes_per_epoch']} episodes an epoch; the same seeds as the "
                   "other rows):\n\n" + "\n".join(rows) + "\n")
    return "\n".join(out)


#: (page, block tag, generator) of every generated narrative figure.
BLOCKS = (("throughput.md", "denormal-figures", denormal_figures), ("throughput.md", "helper-placement", helper_placement),
          ("throughput.md", "helper-overlap", helper_overlap), ("throughput.md", "batch-pass", batch_pass),
          ("throughput.md", "startup-vs", startup_vs), ("throughput.md", "exit-vs", exit_vs), ("throughput.md", "parallel-halves", parallel_halves),
          ("throughput.md", "critic-crossing", critic_crossing),
          ("throughput.md", "page-faults", page_faults),
          ("throughput.md", "env-step-figures", env_step_figures), ("throughput.md", "actor-rounding", actor_rounding),
          ("throughput.md", "bf16-figures", bf16_figures), ("throughput.md", "cost-breakdown", cost_breakdown),
          ("throughput.md", "startup", startup), ("ercnn.md", "fit-cost", fit_cost), ("ercnn.md", "render-cost", render_cost),
          ("ercnn.md", "rl-cost", rl_cost), ("ercnn.md", "paired-cost", paired_cost), ("ercnn.md", "cycle-cost", cycle_cost),
          ("ercnn.md", "paper-preset", paper_preset),
          ("handle.md", "handle-rule150", handle_rule150), ("ranking.md", "near-starts", near_starts))


def main() -> None:
    """Splice every block into its page."""
    from summarize import splice

    for page, tag, fn in BLOCKS:
        splice(DOCS / page, tag, fn())


if __name__ == "__main__":
    main()
