"""Before / after online fine-tuning, per class: each online run's starting detector and its
fine-tuned ``handle_detector.pt`` on the run's own RL-stream hold-out set (saved in
``checkpoints/detector_state.pt``) and on the simulated data set's test split.

    python benchmarks/handle_online_eval.py --runs runs/handle/online/* \
        --sim-data runs/handle/data-sim --out benchmarks/results/handle/online_eval.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from herrank.checkpoint import safe_load
from herrank.vision.dataset import load_split
from herrank.vision.fit import load_cnn, metrics, predict


def score(model: torch.nn.Module, x: np.ndarray, y: np.ndarray) -> dict:
    """Accuracy, per-class accuracy and balanced accuracy."""
    m = metrics(y, predict(model, x), 2)
    per = [a for a in m["per_class_accuracy"] if a is not None]
    return {"n": m["n"], "accuracy": m["accuracy"], "per_class_accuracy": m["per_class_accuracy"],
            "balanced_accuracy": float(np.mean(per)), "confusion": m["confusion"]}


def main() -> None:
    """Evaluate and write JSON."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=Path, nargs="+", required=True)
    ap.add_argument("--sim-data", type=Path, required=True)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    out = {}
    sim = None
    for run in args.runs:
        cfg = json.loads((run / "config.json").read_text())
        start, _ = load_cnn(cfg["handle_detector"], "handle")
        tuned, meta = load_cnn(run / "handle_detector.pt", "handle")
        st = safe_load(run / "checkpoints" / "detector_state.pt")
        hx, hy = st["hold_x"].numpy(), st["hold_y"].numpy()
        if sim is None:
            sim = load_split(args.sim_data, "test", int(meta["input_size"]), 2)
        out[run.name] = {
            "start_detector": cfg["handle_detector"], "sgd_steps": meta["sgd_steps"],
            "stream_frames": meta["online_frames"],
            "holdout_before": score(start, hx, hy), "holdout_after": score(tuned, hx, hy),
            "sim_test_before": score(start, sim.images, sim.labels),
            "sim_test_after": score(tuned, sim.images, sim.labels),
        }
    print(json.dumps(out, indent=1))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
