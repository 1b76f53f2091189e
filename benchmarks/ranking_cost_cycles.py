"""What the background ER-CNN ranker adds to a cycle, from paired adjacent cycles of one run.

``ranking_cost_paired.py`` pairs adjacent epochs, and on this shared host adjacent epochs of one
run differ by several per cent, so its intervals are a few per cent wide: wider than a 2 % goal.
This benchmark pairs adjacent *cycles* instead (one store, 40 updates and the next episodes'
generation, about a third of a second at the ``baselines`` schedule): the same trainer as
``ranking_cost_paired.py`` switches the CNN ranker on and off between cycles in ABBA blocks,
so an hour of host drift cancels within 1.3 s and an epoch gives 25 pairs instead of half a one.

* **on** cycle: the cycle's episodes go to the background ranker (render and inference in its
  forked process at idle priority, beside the cycle's updates);
* **off** cycle: the oracle ranks them in the learner's process.

With ``--rank-async`` the groups of an on cycle are taken at the next cycle's store; the time
the learner waits there belongs to the on cycle, so it is moved there. A cycle's time runs from
its store to the next store; the last cycle of each epoch (which holds the test episodes) and
the first ``--warmup`` epochs are left out. For each ABBA block the pairs are (1st, 2nd) and
(4th, 3rd); ``ratio = on / off``. The added share is the mean and the IQM of ``ratio - 1``, each
with a 95 % bootstrap interval (``herrank.stats``: rliable's stratified bootstrap for the IQM).
The mean is the share of wall-clock; the IQM is the robust check.

    python benchmarks/ranking_cost_cycles.py --task door \\
        --model benchmarks/results/ercnn/door/fit-runsplit-focus-sidetop-keypoint-more/model.pt --epochs 12

Result: ``benchmarks/results/ercnn/<task>/cost_cycles.json`` (``--out``). Run it on an otherwise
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

sys.path.insert(0, str(Path(__file__).resolve().parent))  # ranking_cost_paired beside this file

from ranking_cost_paired import ABBA, ENVS, model_info, trainer_config  # noqa: E402

from herrank.ranking.background import IDLE_BY_DEFAULT  # noqa: E402
from herrank.stats import iqm_ci, mean_ci, quartiles  # noqa: E402
from herrank.train import Trainer  # noqa: E402


def pair_cycles(stamps: list[float], waits: list[float], on: list[bool], valid: list[bool]) -> np.ndarray:
    """``(n, 2)`` (on, off) seconds of the paired cycles of one epoch.

    ``stamps[i]``: when cycle ``i``'s store began; ``waits[i]``: how long it then waited for the
    previous cycle's groups (which belongs to cycle ``i - 1``); ``stamps`` has one more entry
    than cycles (the end). ``on[i]``: whether cycle ``i`` ranked with the CNN, in ABBA order from
    ``i = 0``; ``valid[i]``: whether cycle ``i`` counts. A pair needs both cycles valid."""
    n = len(on)
    if len(stamps) != n + 1 or len(waits) != n + 1 or len(valid) != n:
        raise ValueError("stamps and waits need one entry more than the cycles")
    secs = [stamps[i + 1] - stamps[i] - waits[i] + waits[i + 1] for i in range(n)]
    pairs = []
    for b in range(0, n - 3, 4):
        for a, c in ((b, b + 1), (b + 3, b + 2)):
            if valid[a] and valid[c]:
                if not (on[a] and not on[c]):
                    raise ValueError(f"cycles {a} and {c} are not an (on, off) pair")
                pairs.append((secs[a], secs[c]))
    return np.array(pairs, np.float64).reshape(-1, 2)


def main(argv: list[str] | None = None) -> int:
    """Run the paired cycles and write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", choices=sorted(ENVS), default="door")
    ap.add_argument("--model", required=True, help="a fitted ER-CNN (herrank fit-cnn --task rank)")
    ap.add_argument("--epochs", type=int, default=12, help="measured epochs (after --warmup)")
    ap.add_argument("--warmup", type=int, default=2, help="epochs run first (ranker on) and left out")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-cycles", type=int, default=0, help="cycles per epoch (0: the preset's)")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--model-note", default="", help="what the model is, for the docs")
    args = ap.parse_args(argv)
    if not Path(args.model).is_file():
        ap.error(f"no model at {args.model}")
    out = args.out or Path(f"benchmarks/results/ercnn/{args.task}/cost_cycles.json")
    cfg = trainer_config(args.task, args.model, args.seed, args.warmup + args.epochs, args.n_cycles)
    pairs: list[np.ndarray] = []
    cpu_on: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        tr = Trainer(cfg, Path(tmp) / "run", progress=False, tensorboard=False)
        background, cnn, oracle = tr.background, tr.monitor, tr.oracle
        info = model_info(cnn, args.model, args.model_note)
        store = tr._store
        state: dict[str, Any] = {}

        def paired_store(episodes: Any) -> None:  # noqa: ANN401 - the trainer's Episodes
            i = len(state["on"])
            state["stamps"].append(time.perf_counter())
            tr.background = background  # the previous cycle's groups, if it was an on cycle
            w0 = tr.timers["rank_wait"]
            tr._take_ranks(refresh=False)
            state["waits"].append(tr.timers["rank_wait"] - w0)
            on = state["measure"] and ABBA[i % 4]
            tr.background, tr.monitor = (background, cnn) if on or not state["measure"] else (None, oracle)
            state["on"].append(on)
            store(episodes)

        tr._store = paired_store  # type: ignore[method-assign]
        try:
            for epoch in range(args.warmup + args.epochs):
                state.update(stamps=[], waits=[], on=[], measure=epoch >= args.warmup)
                cpu0 = background.cpu_s if background is not None else 0.0
                tr.train_epoch()
                tr.background = background
                if not state["measure"]:
                    continue
                n = len(state["on"])
                state["stamps"].append(state["stamps"][-1])  # the last cycle (test episodes) is left out
                state["waits"].append(0.0)
                valid = [True] * (n - 1) + [False]
                pairs.append(pair_cycles(state["stamps"], state["waits"], state["on"], valid))
                cpu_on.append(background.cpu_s - cpu0 if background is not None else 0.0)
                p = pairs[-1]
                print(f"[ranking_cost_cycles] epoch {epoch + 1}: {len(p)} pairs, mean on/off - 1 "
                      f"{100 * float(np.mean(p[:, 0] / p[:, 1] - 1)):+.2f} %", file=sys.stderr, flush=True)
        finally:
            tr.background = background
            tr.close()
    allp = np.concatenate(pairs)
    ratios = allp[:, 0] / allp[:, 1] - 1.0
    iq, mean = iqm_ci(ratios), mean_ci(ratios)
    summary = {"pairs": len(ratios), "cycle_s_on": dict(zip(("median", "q1", "q3"), quartiles(allp[:, 0]), strict=True)),
               "cycle_s_off": dict(zip(("median", "q1", "q3"), quartiles(allp[:, 1]), strict=True)),
               "added_share_mean": {"value": mean.value, "low": mean.low, "high": mean.high},
               "added_share_iqm": {"value": iq.value, "low": iq.low, "high": iq.high},
               "rank_cpu_s_per_epoch_median": float(np.median(cpu_on)),
               "cpu_cycles_on_per_epoch": "half the cycles of a measured epoch rank with the CNN"}
    result = {"task": args.task, "env": ENVS[args.task], "model": args.model, "model_info": info, "n_cycles": cfg.n_cycles,
              "seed": args.seed, "epochs": args.epochs, "warmup": args.warmup,
              "ranker_priority": "idle" if IDLE_BY_DEFAULT else "normal", "load_1min_after": os.getloadavg()[0],
              "pairs_s": allp.tolist(), "summary": summary,
              "command": "python benchmarks/ranking_cost_cycles.py " + shlex.join(argv if argv is not None else sys.argv[1:])
              + ("" if args.out else f" --out {out}")}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"{len(ratios)} pairs: added {100 * mean.value:+.2f} % [{100 * mean.low:+.2f}, {100 * mean.high:+.2f}] (mean), "
          f"{100 * iq.value:+.2f} % [{100 * iq.low:+.2f}, {100 * iq.high:+.2f}] (IQM)")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
