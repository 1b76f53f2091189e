"""What the ER-CNN ranker costs per episode on this CPU: rendering plus batched inference.

The trainer ranks the 2 episodes of each cycle as they are stored (50 calls of 2 per epoch);
this times that call shape and, for comparison, one batch of 100. Each piece (restoring the sim
state and rendering the scene camera at the data set's resolution, resizing, the CNN forward) is
timed on logged final states of a real run, one torch thread, medians of ``--reps``. The share of
an epoch is set against the median epoch wall-clock (train + test) of the committed DDPG+HER runs
of the same env. Result: ``benchmarks/results/ercnn/<task>/cost.json``.

    python benchmarks/ercnn_cost.py --task door
    python benchmarks/ercnn_cost.py --task door --log-run runs/heldout/door/ddpg-her/seed2 \
        --model runs/heldout/door-rank-fit/model.pt runs/heldout/door-rank-fit-lean/model.pt \
        --out benchmarks/results/ercnn/door/cost_render.json   # full against lean renders

With several ``--model`` files, each is timed in turn within every repetition (interleaved),
and ``models`` in the JSON holds one entry per model (its render quality included).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the repo root, for experiments/

from experiments.ercnn import TASKS, paths  # noqa: E402
from herrank.logger import read_progress  # noqa: E402
from herrank.replay.episode import Episodes  # noqa: E402
from herrank.vision.dataset import read_episode_logs, resize  # noqa: E402
from herrank.vision.ranker import CNNRanker  # noqa: E402


def episodes_of(states: np.ndarray) -> Episodes:
    """Stand-in episodes that carry only the final sim states (all the CNN ranker reads)."""
    n = len(states)
    return Episodes(np.zeros((n, 2, 1)), np.zeros((n, 2, 3)), np.zeros((n, 1, 3)), np.zeros((n, 1, 4)),
                    {"sim_state": states})


def epoch_walls(variant_dir: Path) -> list[float]:
    """Every epoch's wall-clock (train + test) of the seed runs under ``variant_dir``."""
    walls = []
    for run in sorted(variant_dir.glob("seed*")):
        rows = read_progress(run / "progress.csv")
        walls += [float(r["time/train_s"]) + float(r.get("time/test_s", 0.0)) for r in rows]
    return walls


def median_ms(fn, reps: int) -> float:  # noqa: ANN001 - any callable
    """Median wall ms of ``fn()`` over ``reps`` calls."""
    out = []
    for _ in range(reps):
        tic = time.perf_counter()
        fn()
        out.append(1e3 * (time.perf_counter() - tic))
    return statistics.median(out)


def main() -> None:
    """Measure and write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", choices=sorted(TASKS), default="door")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--model", type=Path, nargs="+", default=None, help="model.pt files (default: the task's fit)")
    ap.add_argument("--log-run", type=Path, default=None, help="a run with --log-episodes (default: the task's)")
    ap.add_argument("--out", type=Path, default=None, help="default: RESULTS/<task>/cost.json")
    ap.add_argument("--epoch-runs", type=Path, default=None,
                    help="seed runs whose median epoch the share is set against (default: the task's "
                         "committed rl/ddpg-her runs)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    p = paths(args.task)
    if args.model is not None:
        return compare(args)
    log = read_episode_logs([p["log_run"]])
    states = log.sim_state[np.random.default_rng(0).choice(len(log.sim_state), 100, replace=False)]
    ranker = CNNRanker(p["fit"] / "model.pt", TASKS[args.task][0])
    ranker.rank(episodes_of(states[:2]))  # warm-up: renderer and GL context
    renderer = ranker._renderer
    assert renderer is not None
    imgs = np.stack([resize(renderer.render(s), ranker.input_size, ranker.crop) for s in states])
    render_ms = median_ms(lambda: [renderer.render(s) for s in states[:10]], args.reps) / 10
    resize_ms = median_ms(lambda: [resize(renderer.render(s), ranker.input_size, ranker.crop) for s in states[:10]],
                          args.reps) / 10 - render_ms
    infer_2 = median_ms(lambda: ranker.classify(imgs[:2]), args.reps * 10) / 2
    infer_100 = median_ms(lambda: ranker.classify(imgs), args.reps) / 100
    call_2 = median_ms(lambda: ranker.rank(episodes_of(states[:2])), args.reps * 4) / 2
    per_epoch_s = 100 * call_2 / 1e3
    walls = epoch_walls(p["runs"] / "ddpg-her")
    epoch_s = statistics.median(walls) if walls else float("nan")
    out = {
        "command": f"python benchmarks/ercnn_cost.py --task {args.task}",
        "model": str(p["fit"] / "model.pt"), "image_size": ranker.image_size,
        "input_size": ranker.input_size, "torch_threads": 1, "reps": args.reps,
        "ms_per_episode": {"render": render_ms, "resize": resize_ms, "inference_batch2": infer_2,
                           "inference_batch100": infer_100, "rank_call_batch2_total": call_2},
        "rank_s_per_epoch_100_episodes": per_epoch_s,
        "epoch_wall_s_median_ddpg_her": epoch_s,
        "share_of_epoch": per_epoch_s / (epoch_s + per_epoch_s) if walls else None,
        "note": "epoch wall-clock: median time/train_s + time/test_s of the DDPG+HER runs; "
                "those runs, like this measurement, shared the 2 cores with other runs",
    }
    p["results"].mkdir(parents=True, exist_ok=True)
    (p["results"] / "cost.json").write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))
    ranker.close()


def compare(args: argparse.Namespace) -> None:
    """Time several models' rank calls interleaved: render, resize and inference per episode."""
    env_id = TASKS[args.task][0]
    log = read_episode_logs([args.log_run or paths(args.task)["log_run"]])
    states = log.sim_state[np.random.default_rng(0).choice(len(log.sim_state), 100, replace=False)]
    rankers = [CNNRanker(m, env_id) for m in args.model]
    times: dict[int, dict[str, list[float]]] = {i: {} for i in range(len(rankers))}
    for r in rankers:
        r.rank(episodes_of(states[:2]))  # warm-up: renderer and GL context
    for _ in range(args.reps):
        for i, r in enumerate(rankers):
            rend = r._renderer
            assert rend is not None
            imgs = np.stack([resize(rend.render(s), r.input_size, r.crop) for s in states[:10]])
            t = times[i]
            t.setdefault("render", []).append(median_ms(lambda rend=rend: [rend.render(s) for s in states[:10]], 1) / 10)
            raw = [rend.render(s) for s in states[:10]]
            t.setdefault("resize", []).append(median_ms(lambda r=r, raw=raw: [resize(x, r.input_size, r.crop) for x in raw], 1) / 10)
            t.setdefault("inference_batch2", []).append(median_ms(lambda r=r, imgs=imgs: r.classify(imgs[:2]), 10) / 2)
            t.setdefault("rank_call_batch2_total", []).append(
                median_ms(lambda r=r: r.rank(episodes_of(states[:2])), 4) / 2)
    models: list[dict[str, Any]] = []
    for i, r in enumerate(rankers):
        med = {k: statistics.median(v) for k, v in times[i].items()}
        models.append({"model": str(args.model[i]), "render_quality": r.quality, "view": r.view,
                       "image_size": r.image_size,
                       "input_size": r.input_size, "ms_per_episode": med,
                       "rank_s_per_epoch_100_episodes": 100 * med["rank_call_batch2_total"] / 1e3})
        r.close()
    epoch_dir = args.epoch_runs or paths(args.task)["results"] / "rl" / "ddpg-her"
    walls = epoch_walls(epoch_dir)
    epoch_s = statistics.median(walls) if walls else None
    for m in models:
        m["share_of_epoch"] = (m["rank_s_per_epoch_100_episodes"] / (epoch_s + m["rank_s_per_epoch_100_episodes"])
                               if epoch_s else None)
    out = {"command": "python benchmarks/ercnn_cost.py --task " + args.task + " --log-run "
           + str(args.log_run) + " --model " + " ".join(map(str, args.model)) + f" --out {args.out} --reps {args.reps}"
           + (f" --epoch-runs {args.epoch_runs}" if args.epoch_runs else ""),
           "torch_threads": 1, "reps": args.reps, "models": models, "epoch_wall_s_median_ddpg_her": epoch_s,
           "epoch_runs": (f"the committed runs in {epoch_dir}" if args.epoch_runs else
                          f"the committed DDPG+HER {args.task} runs of the ER-CNN RL comparison (rl/ddpg-her)"),
           "load_avg_1min": os.getloadavg()[0], "note": "medians over reps; the models are timed in turn within each rep"}
    dest = args.out or paths(args.task)["results"] / "cost_render.json"
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
