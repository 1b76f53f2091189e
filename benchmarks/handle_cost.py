"""Handle-detector cost on this CPU: inference per frame (batch 1, as the gate calls it, and
batched, as online fine-tuning scores the stream), and the render + label cost per frame.

    python benchmarks/handle_cost.py --model runs/handle/fit-sim/model.pt \
        --out benchmarks/results/handle/cost.json

Medians over ``--repeats`` timings of ``--frames`` frames each, one torch thread.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

import herrank  # noqa: F401  (registers the envs)
from herrank.envs.make import make_goal_env
from herrank.vision.dataset import resize
from herrank.vision.fit import load_cnn
from herrank.vision.handle import HandleLabeler, random_start
from herrank.vision.model import to_input


def median_ms(fn: Callable[[], object], n: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean milliseconds per item of ``fn()`` doing ``n`` items."""
    out = []
    for _ in range(repeats):
        tic = time.perf_counter()
        fn()
        out.append(1000 * (time.perf_counter() - tic) / n)
    return float(np.median(out))


def main() -> None:
    """Time and write JSON."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", type=Path, required=True)
    ap.add_argument("--frames", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    model, meta = load_cnn(args.model, "handle")
    size = int(meta["input_size"])
    env = make_goal_env("herrank/AuboDoor-v0")
    env.reset(seed=0)
    u = env.unwrapped
    labeler = HandleLabeler(u.model, 256)  # type: ignore[attr-defined]
    rng = np.random.default_rng(0)
    frames = []
    for _ in range(args.frames):
        random_start(env, rng)
        frames.append(u.render_camera("ee_cam", 256, 256))  # type: ignore[attr-defined]
    small = np.stack([resize(f, size) for f in frames])

    def render() -> None:
        for _ in range(args.frames):
            u.render_camera("ee_cam", 256, 256)  # type: ignore[attr-defined]

    def label() -> None:
        for _ in range(args.frames):
            labeler.evidence(u.data)  # type: ignore[attr-defined]

    def shrink() -> None:
        for f in frames:
            resize(f, size)

    @torch.no_grad()
    def infer1() -> None:
        for i in range(args.frames):
            model(to_input(torch.from_numpy(small[i:i + 1].copy())))

    @torch.no_grad()
    def infer_batch() -> None:
        model(to_input(torch.from_numpy(small.copy())))

    def sgd_step() -> None:  # one fine-tuning step on a batch of 16
        model.train()
        opt = torch.optim.SGD(model.parameters(), lr=1e-4)
        x = to_input(torch.from_numpy(small[:16].copy()))
        loss = torch.nn.functional.cross_entropy(model(x), torch.zeros(16, dtype=torch.long))
        opt.zero_grad()
        loss.backward()
        opt.step()
        model.eval()

    result = {
        "model": str(args.model), "input_size": size, "frames": args.frames, "repeats": args.repeats,
        "torch_threads": 1,
        "ms_per_frame": {
            "render_256": median_ms(render, args.frames, args.repeats),
            "label_segmentation_x2": median_ms(label, args.frames, args.repeats),
            "resize": median_ms(shrink, args.frames, args.repeats),
            "inference_batch1": median_ms(infer1, args.frames, args.repeats),
            f"inference_batch{args.frames}": median_ms(infer_batch, args.frames, args.repeats),
        },
        "ms_per_sgd_step_batch16": median_ms(sgd_step, 1, args.repeats),
    }
    labeler.close()
    env.close()
    print(json.dumps(result, indent=1))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
