"""What ``--flush-denormal`` saves: denormal floats in a FetchPush learner, and the update's cost
with and without flushing them.

Trains FetchPush-v4 on the baselines schedule with ``--no-flush-denormal`` (IEEE arithmetic, as
PyTorch runs by default) for ``--epochs`` epochs in one process and one thread, counting after
each epoch the denormal entries (nonzero, below float32's smallest normal 1.2e-38) of the
optimisers' Adam moments and of the weights. Adam's moments of gradients that stay at or near
zero decay into that range (``exp_avg`` by 0.9 a step, ``exp_avg_sq`` by 0.999), and x86 does
arithmetic on denormals in microcode, many times slower.

Then, from that trained state, it times (interleaved, ``--reps`` times):

* one Adam step of the critic and of the actor, on a fresh copy of the state each rep, with
  denormals flushed and without;
* runs of 40 updates (``DDPG.update_batches``, one training cycle's worth, on batches sampled
  from the run's buffer) by two copies of the learner, one flushing and one not.

    python benchmarks/archive/denormals.py --epochs 3 --reps 5

Results: ``benchmarks/results/denormals.json``.
"""

from __future__ import annotations

import argparse
import copy
import json
import shlex
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch

from herrank.agent.ddpg import DDPG
from herrank.agent.fast.adam import adam_step
from herrank.agent.fast.precision import flush_denormal
from herrank.config import TrainConfig
from herrank.train import Trainer

TINY = torch.finfo(torch.float32).tiny


def denormal_counts(agent: DDPG) -> dict[str, list[int]]:
    """``[denormal, total]`` entries of each optimiser's moments and of the weights."""
    out: dict[str, list[int]] = {}
    for name, opt in (("actor_adam", agent.actor_opt), ("critic_adam", agent.critic_opt)):
        n = tot = 0
        for st in opt.state.values():
            for k in ("exp_avg", "exp_avg_sq"):
                t = st[k]
                n += int(((t != 0) & (t.abs() < TINY)).sum())
                tot += t.numel()
        out[name] = [n, tot]
    for name, net in (("weights", [agent.actor, agent.critic]),
                      ("target_weights", [agent.actor_target, agent.critic_target])):
        ps = [p for m in net for p in m.parameters()]
        out[name] = [sum(int(((p != 0) & (p.abs() < TINY)).sum()) for p in ps), sum(p.numel() for p in ps)]
    return out


def adam_ms(opt: torch.optim.Adam, flush: bool, n: int = 100) -> float:
    """Milliseconds per Adam step on a copy of ``opt``'s parameters and state (gradients kept)."""
    params = [p.detach().clone() for p in opt.param_groups[0]["params"]]
    for p, q in zip(params, opt.param_groups[0]["params"], strict=True):
        p.grad = q.grad.clone()
    twin = torch.optim.Adam(params, lr=opt.param_groups[0]["lr"], fused=True)
    twin.load_state_dict(copy.deepcopy(opt.state_dict()))
    with flush_denormal(flush):
        tic = time.perf_counter()
        for _ in range(n):
            adam_step(twin)
        return 1e3 * (time.perf_counter() - tic) / n


def main() -> None:
    """Train, count, time, write the JSON."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--epochs", type=int, default=3, help="training epochs without flushing")
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "results" / "denormals.json")
    p.add_argument("--note", default="", help="conditions to record in the JSON (e.g. what else ran)")
    args = p.parse_args()
    torch.set_num_threads(1)
    cfg = TrainConfig(env_id="FetchPush-v4", epochs=args.epochs, n_test_rollouts=2, save_buffer=False,
                      flush_denormal=False)
    counts = []
    with tempfile.TemporaryDirectory() as d:
        tr = Trainer(cfg, Path(d) / "run", progress=False, tensorboard=False)
        try:
            for epoch in range(args.epochs):
                row = tr.train_epoch()
                counts.append({"epoch": epoch + 1, "updates": (epoch + 1) * cfg.n_cycles * cfg.n_batches,
                               "test_success": row["test/success_rate"], **denormal_counts(tr.agent)})
                print(json.dumps(counts[-1]), flush=True)
            agents = {}
            for flush in (False, True):
                a = DDPG(tr.agent.info, cfg.replace(flush_denormal=flush), tr.agent.gamma)
                a.load_state_dict(copy.deepcopy(tr.agent.state_dict()))  # Adam state is not copied otherwise
                agents[flush] = a
            # the same batches for both learners: sampled once from the run's buffer
            batches = [tr.agent.prepare(tr.sampler.sample(tr.cfg.batch_size, tr.rng)) for _ in range(40)]
            res: dict[str, list[float]] = {k: [] for k in ("critic_adam_ieee_ms", "critic_adam_flush_ms",
                                                           "actor_adam_ieee_ms", "actor_adam_flush_ms",
                                                           "update_ieee_ms", "update_flush_ms")}
            for _ in range(args.reps):
                for flush, tag in ((False, "ieee"), (True, "flush")):
                    res[f"critic_adam_{tag}_ms"].append(adam_ms(tr.agent.critic_opt, flush))
                    res[f"actor_adam_{tag}_ms"].append(adam_ms(tr.agent.actor_opt, flush))
                    it = iter(batches)
                    tic = time.perf_counter()
                    agents[flush].update_batches(40, it.__next__)
                    res[f"update_{tag}_ms"].append(1e3 * (time.perf_counter() - tic) / 40)
            after = {("flush" if f else "ieee"): denormal_counts(a) for f, a in agents.items()}
        finally:
            tr.close()
    med = {k: statistics.median(v) for k, v in res.items()}
    out = {
        "command": shlex.join(["python", "benchmarks/archive/denormals.py", *sys.argv[1:]]),
        "env": cfg.env_id, "threads": 1, "reps": args.reps, "training_without_flush": counts,
        "median": med, "all": res,
        "speedup": {"critic_adam": med["critic_adam_ieee_ms"] / med["critic_adam_flush_ms"],
                    "actor_adam": med["actor_adam_ieee_ms"] / med["actor_adam_flush_ms"],
                    "update": med["update_ieee_ms"] / med["update_flush_ms"]},
        "denormals_after_timing": after,
    }
    if args.note:
        out["note"] = args.note
    print(json.dumps(out, indent=2))
    args.out.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
