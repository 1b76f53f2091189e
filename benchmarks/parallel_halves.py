"""Where ``--parallel-update`` loses against a perfect two-way split: each half of the DDPG update
timed in one process and in the learner/helper pair, interleaved in one script.

Four FetchPush-sized learners (batch 256, 3x256 actor and critic, weights from seed 0) run blocks
of 80 updates (``DDPG.update_batches`` on one prepared batch) in turn:

- one process (no helper): the critic's gradient (``critic_grads``), the actor's
  (``actor_grad_to_pi`` then ``actor_grad_from_pi``) and the two Adam steps, timed one by one;
- ``--parallel-update``: the learner's critic gradient, and in the helper its half of each update
  from the start of ``actor_grad_to_pi`` to the end of the actor's Adam step, split into its
  three parts (the helper writes its timings to a shared tensor);
- two diagnostic helpers (``HELPERS``) that read the critic's weights otherwise: copied first
  into private tensors (the same numbers), or from a private copy never refreshed (wrong numbers),
  to see what the weights' crossing between cores costs.

With a perfect split, an update would take as long as the longer half does in one process.
The script reports each part's median over blocks, the update period of each mode, and the
helper's half in the pair against the same ops in one process. Writes
``benchmarks/results/parallel_halves.json``.

    python benchmarks/parallel_halves.py --reps 12
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from update_kernels import fixed_batch, fresh_agent

import herrank.agent.fast as fused
import herrank.agent.fast.parallel as parallel

HERE = Path(__file__).resolve().parent
#: Columns of the helper's shared timing row: to_pi, from_pi, adam, whole half (seconds), count.
TO_PI, FROM_PI, ADAM, HALF, COUNT = range(5)


def timed_calls(owner: Any, name: str, sink: Callable[[float], None]) -> None:
    """Replace ``owner.name`` by a wrapper that passes each call's seconds to ``sink``."""
    fn = getattr(owner, name)

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        tic = time.perf_counter()
        out = fn(*args, **kwargs)
        sink(time.perf_counter() - tic)
        return out

    setattr(owner, name, wrapper)


#: Helper variants: how the helper's half reads the critic's weights.
HELPERS = {
    "parallel": "herrank's: the shared weights the learner's Adam step just wrote",
    "parallel_copy": "copies the shared weights into private tensors first (the same values and numbers)",
    "parallel_stale": "a private copy made at the fork, never refreshed (WRONG numbers: a diagnostic only)",
}


def instrument_helper(rows: torch.Tensor, current: list[int]) -> None:
    """Make helpers forked from now on add their parts' seconds to the shared ``rows[current[0]]``
    and read the critic's weights as ``HELPERS``' entry ``current[0]`` says (``current`` is the
    parent's list, as it was at the fork)."""
    to_pi, from_pi, adam = parallel.actor_grad_to_pi, parallel.actor_grad_from_pi, parallel.adam_step
    start = [0.0]
    private: list[tuple[list[torch.Tensor], list[torch.Tensor]]] = []

    def critic_weights(shared: tuple[list[torch.Tensor], list[torch.Tensor]]) -> Any:
        variant = list(HELPERS)[current[0]]
        if variant == "parallel":
            return shared
        if not private:
            private.append(([w.clone() for w in shared[0]], [b.clone() for b in shared[1]]))
        if variant == "parallel_copy":
            for dst, src in zip(private[0][0] + private[0][1], shared[0] + shared[1], strict=True):
                dst.copy_(src)
        return private[0]

    def timed_to_pi(actor: Any, critic: Any, *args: Any) -> Any:
        start[0] = time.perf_counter()
        out = to_pi(actor, critic_weights(critic), *args)
        rows[current[0], TO_PI] += time.perf_counter() - start[0]
        return out

    def timed_from_pi(*args: Any) -> Any:
        tic = time.perf_counter()
        out = from_pi(*args)
        rows[current[0], FROM_PI] += time.perf_counter() - tic
        return out

    def timed_adam(opt: torch.optim.Adam) -> None:
        tic = time.perf_counter()
        adam(opt)
        toc = time.perf_counter()
        row = rows[current[0]]
        row[ADAM] += toc - tic
        row[HALF] += toc - start[0]
        row[COUNT] += 1

    parallel.actor_grad_to_pi, parallel.actor_grad_from_pi = timed_to_pi, timed_from_pi
    parallel.adam_step = timed_adam


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--reps", type=int, default=12, help="blocks of 80 updates per mode")
    p.add_argument("--out", type=Path, default=HERE / "results" / "parallel_halves.json")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    calls: defaultdict[str, list[float]] = defaultdict(list)
    mode = ["single"]

    def sink(name: str) -> Callable[[float], None]:
        return lambda s: calls[f"{mode[0]}:{name}"].append(s)

    for owner, name in ((fused.FusedUpdate, "critic_grad"), (fused, "actor_grad_to_pi"),
                        (fused, "actor_grad_from_pi"), (fused, "adam_step")):
        timed_calls(owner, name, sink(name))
    rows = torch.zeros(len(HELPERS), 5, dtype=torch.float64).share_memory_()
    current = [0]
    instrument_helper(rows, current)
    batch = fixed_batch()
    modes = ("single", *HELPERS)
    agents = {name: fresh_agent(parallel_update=name != "single") for name in modes}
    prepared = {name: a.prepare(batch) for name, a in agents.items()}

    def feed(name: str) -> Callable[[], Any]:
        return lambda: prepared[name]

    for name, a in agents.items():
        if name in HELPERS:
            current[0] = list(HELPERS).index(name)  # the helper is forked at the first update
        a.update_batches(40, feed(name))
    blocks: defaultdict[str, list[float]] = defaultdict(list)
    for rep in range(args.reps):
        for name in modes if rep % 2 == 0 else modes[::-1]:
            mode[0] = name
            calls.clear()
            before = rows.clone()
            tic = time.perf_counter()
            agents[name].update_batches(80, feed(name))
            blocks[f"{name}:update"].append(1e3 * (time.perf_counter() - tic) / 80)
            blocks[f"{name}:critic_grad"].append(1e3 * statistics.median(calls[f"{name}:critic_grad"]))
            if name == "single":
                for part in ("actor_grad_to_pi", "actor_grad_from_pi"):
                    blocks[f"single:{part}"].append(1e3 * statistics.median(calls[f"single:{part}"]))
                # both optimisers' steps, per update
                blocks["single:adam_both"].append(1e3 * sum(calls["single:adam_step"]) / 80)
            else:
                d = (rows - before)[list(HELPERS).index(name)]
                n = float(d[COUNT])
                helper = "helper" if name == "parallel" else f"helper_{name.removeprefix('parallel_')}"
                for col, part in ((TO_PI, "actor_grad_to_pi"), (FROM_PI, "actor_grad_from_pi"),
                                  (ADAM, "actor_adam"), (HALF, "helper_half")):
                    blocks[f"{helper}:{part}"].append(1e3 * float(d[col]) / n)
                blocks[f"{name}:critic_adam"].append(1e3 * sum(calls[f"{name}:adam_step"]) / 80)
        print(f"[halves] rep {rep}: one process {blocks['single:update'][-1]:.2f} ms/update, "
              + ", ".join(f"{name} {blocks[f'{name}:update'][-1]:.2f}" for name in HELPERS), flush=True)
    for a in agents.values():
        a.close()
    med = {k: statistics.median(v) for k, v in blocks.items()}
    # The helper's half against the same ops in one process (its actor gradient and one Adam step).
    actor_alone = med["single:actor_grad_to_pi"] + med["single:actor_grad_from_pi"] + med["single:adam_both"] / 2
    critic_alone = med["single:critic_grad"] + med["single:adam_both"] / 2
    pair_ratio = [h / (a + f + s / 2) for h, a, f, s in zip(
        blocks["helper:helper_half"], blocks["single:actor_grad_to_pi"], blocks["single:actor_grad_from_pi"],
        blocks["single:adam_both"], strict=True)]
    result = {
        "command": shlex.join(["python", "benchmarks/parallel_halves.py", *(argv if argv is not None else sys.argv[1:])]),
        "setting": "batch 256, 3x256 networks, 1 torch thread per process, blocks of 80 updates",
        "median_ms": med,
        "one_process_halves_ms": {"critic": critic_alone, "actor": actor_alone},
        "perfect_split_ms": max(critic_alone, actor_alone),
        "parallel_update_ms": med["parallel:update"],
        "one_process_update_ms": med["single:update"],
        "helper_half_vs_one_process_per_block": pair_ratio,
        "helper_half_vs_one_process_median": statistics.median(pair_ratio),
        "helpers": HELPERS,
        "update_vs_parallel_per_block": {
            name: [p / q for p, q in zip(blocks["parallel:update"], blocks[f"{name}:update"], strict=True)]
            for name in HELPERS if name != "parallel"},
        "blocks": dict(blocks), "load_avg_1min": os.getloadavg()[0],
    }
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: result[k] for k in ("one_process_halves_ms", "perfect_split_ms", "parallel_update_ms",
                                             "one_process_update_ms", "helper_half_vs_one_process_median")}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
