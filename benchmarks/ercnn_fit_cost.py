"""What fitting the paper's CNN costs per training image on this CPU, per preset, and its size.

For each fitting preset (``paper``, ``cpu``) and each head (5 groups for the ER-CNN, 2 for the
handle detector) this builds the network exactly as ``herrank fit-cnn`` does, and times the
training step of ``fit_cnn`` (forward, cross-entropy, backward, optimiser step) on random images of
the preset's input size and batch, one torch thread, median of ``--reps`` steps after one warm-up
step. Wall and process-CPU seconds are both kept: beside other work only the CPU seconds
are the step's own cost. It also counts the trainable parameters. Result: ``benchmarks/results/ercnn/fit_cost.json``.

    python benchmarks/ercnn_fit_cost.py --reps 5
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path
from typing import Any

import torch
from torch import nn

from herrank.vision.fit import PRESETS, TASK_CLASSES, make_optimizer
from herrank.vision.model import PaperCNN, feature_sizes, to_input


def step_seconds(preset: str, n_classes: int, reps: int) -> tuple[list[float], list[float], int]:
    """Wall and process-CPU seconds of ``reps`` training steps (after one warm-up) of one preset,
    and the network's trainable parameter count.

    With one thread the CPU seconds are the step's compute even when other work shares the cores
    (then the wall seconds are longer).
    """
    cfg = PRESETS[preset]
    model = PaperCNN(n_classes, cfg.batch_norm)
    opt = make_optimizer(cfg, model.parameters())
    loss_fn = nn.CrossEntropyLoss()
    gen = torch.Generator().manual_seed(0)
    images = torch.randint(0, 256, (cfg.batch_size, cfg.input_size, cfg.input_size, 3),
                           dtype=torch.uint8, generator=gen)
    labels = torch.randint(0, n_classes, (cfg.batch_size,), generator=gen)
    model.train()
    wall, cpu = [], []
    for i in range(reps + 1):
        tic, ctic = time.perf_counter(), time.process_time()
        loss = loss_fn(model(to_input(images)), labels)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if i:  # the first step is a warm-up
            wall.append(time.perf_counter() - tic)
            cpu.append(time.process_time() - ctic)
    return wall, cpu, sum(t.numel() for t in model.parameters() if t.requires_grad)


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--reps", type=int, default=5, help="timed training steps per preset and head")
    p.add_argument("--threads", type=int, default=1, help="torch threads (fit-cnn's default is 1)")
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results/ercnn/fit_cost.json")
    args = p.parse_args(argv)
    if args.reps < 1 or args.threads < 1:
        p.error("--reps and --threads must be >= 1")
    torch.set_num_threads(args.threads)
    rows: list[dict[str, Any]] = []
    for preset, cfg in PRESETS.items():
        for task, n_classes in TASK_CLASSES.items():
            secs, cpu, n_params = step_seconds(preset, n_classes, args.reps)
            med, cmed = statistics.median(secs), statistics.median(cpu)
            steps = -(-cfg.samples_per_epoch // cfg.batch_size)
            rows.append({
                "preset": preset, "task": task, "n_classes": n_classes, "input_size": cfg.input_size,
                "batch_size": cfg.batch_size, "batch_norm": cfg.batch_norm,
                "parameters": n_params,
                "feature_sizes": feature_sizes(cfg.input_size),
                "step_s": secs, "median_step_s": med, "s_per_image": med / cfg.batch_size,
                "cpu_step_s": cpu, "median_cpu_step_s": cmed, "cpu_s_per_image": cmed / cfg.batch_size,
                "cpu_hours_for_preset": cmed * steps * cfg.epochs / 3600,
            })
            r = rows[-1]
            print(f"{preset:6s} {task:6s} {r['parameters']:,} params  {r['s_per_image'] * 1e3:.1f} ms/image "
                  f"wall, {r['cpu_s_per_image'] * 1e3:.1f} ms CPU  ({r['cpu_hours_for_preset']:.2f} CPU hours "
                  f"for the preset's {cfg.epochs} epochs)", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"threads": args.threads, "reps": args.reps, "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
