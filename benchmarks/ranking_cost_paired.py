"""What the background ER-CNN ranker adds to an epoch, from paired epochs of one run.

``ranking_cost_rl.py`` compares fresh runs taking turns, and run-to-run noise on this shared
host (about +-10 % between lone runs) hides a cost of a few per cent. This benchmark pairs
epochs inside one run instead. A single in-process trainer, ``--ranker cnn:MODEL --rank-async``
on both cores (``--parallel-update --vector-mode episodes``, one torch thread in each process,
as ``--torch-threads auto`` sets on 2 cores), alternates epochs with the CNN ranker on and off
in ABBA blocks, so a linear drift of the host cancels within each block:

* **on**: each cycle's episodes go to the background ranker (render and inference in its
  forked process at idle priority), and the learner picks the groups up before the next cycle's
  updates, as in any ``--rank-async`` run;
* **off**: the background process is left idle and the oracle ranks the episodes in the
  learner's process (a few microseconds a cycle), as in a run without a CNN.

Everything else (updates, env steps, test episodes) is the same work in both. The first
``--warmup`` epochs are left out. For each pair of adjacent on and off epochs (epoch
wall-clock = ``time/train_s + time/test_s``), ``ratio = on / off``. The added share is
IQM(ratio) - 1, with a 95 % stratified-bootstrap interval (``herrank.stats.iqm_ci``, rliable).
The on-path parts (``time/rank_s``, ``time/rank_wait_s``) and the ranker's CPU seconds
(``time/rank_cpu_s``) are recorded per epoch beside it.

    python benchmarks/ranking_cost_paired.py --task fetchpush \
        --model runs/heldout/fetchpush-rank-fit-flat-sidetopnear-keypoint-more-150ep/model.pt --blocks 8

Result: ``benchmarks/results/ercnn/<task>/cost_paired.json`` (``--out``). Run it on an otherwise
idle host: it uses both cores.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from herrank.config import TrainConfig, preset
from herrank.ranking.background import IDLE_BY_DEFAULT
from herrank.stats import iqm_ci, quartiles
from herrank.train import Trainer

ENVS = {"door": "herrank/AuboDoor-v0", "fetchpush": "FetchPush-v4"}
ABBA = (True, False, False, True)


def trainer_config(task: str, model: str, seed: int, epochs: int, n_cycles: int = 0) -> TrainConfig:
    """The measured trainer: ``baselines`` schedule, the CNN ranker ``--rank-async``, both cores
    (``--parallel-update --vector-mode episodes``, one torch thread a process)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    env = ENVS[task]
    fields = {**preset("baselines", env), "env_id": env, "seed": seed, "ranker": f"cnn:{model}",
              "rank_async": True, "parallel_update": True, "vector_mode": "episodes", "torch_threads": 1,
              "epochs": epochs, "save_buffer": False}
    if n_cycles:
        fields["n_cycles"] = n_cycles
    return TrainConfig(**fields)


def model_info(cnn: Any, path: str, note: str) -> dict[str, Any]:
    """What the cost depends on: the CNN ranker's view, render, image and input sizes."""
    return {"path": path, "note": note, "view": getattr(cnn, "view", "scene"),
            "render_quality": getattr(cnn, "quality", None), "image_size": getattr(cnn, "image_size", None),
            "input_size": getattr(cnn, "input_size", None)}


def main(argv: list[str] | None = None) -> int:
    """Run the paired epochs and write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", choices=sorted(ENVS), default="fetchpush")
    ap.add_argument("--model", required=True, help="a fitted ER-CNN (herrank fit-cnn --task rank)")
    ap.add_argument("--blocks", type=int, default=8, help="ABBA blocks (2 pairs each)")
    ap.add_argument("--warmup", type=int, default=2, help="epochs run first and left out")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-cycles", type=int, default=0, help="cycles per epoch (0: the preset's)")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--model-note", default="",
                    help="what the model is, for the docs (the cost depends on its architecture, views, render and "
                         "input size, not on its weights)")
    args = ap.parse_args(argv)
    if not Path(args.model).is_file():
        ap.error(f"no model at {args.model}")
    env = ENVS[args.task]
    out = args.out or Path(f"benchmarks/results/ercnn/{args.task}/cost_paired.json")
    cfg = trainer_config(args.task, args.model, args.seed, args.warmup + 4 * args.blocks, args.n_cycles)
    order = [True] * args.warmup + [x for _ in range(args.blocks) for x in ABBA]
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        tr = Trainer(cfg, Path(tmp) / "run", progress=False, tensorboard=False)
        background, cnn = tr.background, tr.monitor
        model = model_info(cnn, args.model, args.model_note)
        try:
            for epoch, on in enumerate(order):
                # every pending group is taken at an epoch's end, so switching here is clean
                tr.background = background if on else None
                tr.monitor = cnn if on else tr.oracle
                tic = time.perf_counter()
                row = tr.train_epoch()
                rows.append({"epoch": epoch + 1, "on": on, "wall_s": time.perf_counter() - tic,
                             "epoch_s": float(row["time/train_s"]) + float(row["time/test_s"]),
                             "rank_s": float(row["time/rank_s"]), "rank_wait_s": float(row["time/rank_wait_s"]),
                             "rank_cpu_s": float(row.get("time/rank_cpu_s", 0.0))})
                print(f"[ranking_cost_paired] epoch {epoch + 1} {'on ' if on else 'off'} "
                      f"{rows[-1]['epoch_s']:.2f} s", file=sys.stderr, flush=True)
        finally:
            tr.background = background
            tr.close()
    counted = rows[args.warmup:]
    on_s = np.array([r["epoch_s"] for r in counted if r["on"]])
    off_s = np.array([r["epoch_s"] for r in counted if not r["on"]])
    ratios = on_s / off_s  # ABBA: the k-th on epoch and the k-th off epoch are adjacent
    est = iqm_ci(ratios - 1.0)
    med_off = float(np.median(off_s))

    def med(key: str, on: bool) -> float:
        return float(np.median([r[key] for r in counted if r["on"] is on]))

    summary: dict[str, Any] = {
        "pairs": len(ratios),
        "epoch_s_on": dict(zip(("median", "q1", "q3"), quartiles(on_s), strict=True)),
        "epoch_s_off": dict(zip(("median", "q1", "q3"), quartiles(off_s), strict=True)),
        "added_share": {"iqm": est.value, "low": est.low, "high": est.high},
        "ratio_minus_1": dict(zip(("median", "q1", "q3"), quartiles(ratios - 1.0), strict=True)),
        "on_path_share": (med("rank_s", True) - med("rank_s", False)) / med_off,
        "rank_wait_s_on_median": med("rank_wait_s", True),
        "rank_cpu_s_on_median": med("rank_cpu_s", True),
    }
    result = {"task": args.task, "env": env, "model": args.model, "model_info": model, "n_cycles": cfg.n_cycles, "seed": args.seed,
              "blocks": args.blocks, "warmup": args.warmup, "ranker_priority": "idle" if IDLE_BY_DEFAULT else "normal",
              "load_1min_after": os.getloadavg()[0], "epochs": rows, "summary": summary,
              "command": "python benchmarks/ranking_cost_paired.py " + shlex.join(argv if argv is not None else sys.argv[1:])
              + ("" if args.out else f" --out {out}")}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    add = summary["added_share"]
    print(f"{len(ratios)} pairs: off {med_off:.2f} s, on {float(np.median(on_s)):.2f} s; added "
          f"{100 * add['iqm']:+.2f} % [{100 * add['low']:+.2f}, {100 * add['high']:+.2f}]; on the path "
          f"{100 * summary['on_path_share']:.2f} %; ranker CPU {summary['rank_cpu_s_on_median']:.2f} s an epoch")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
