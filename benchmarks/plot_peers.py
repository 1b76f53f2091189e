"""FetchPush-v4 learning of herrank against its SB3 peers, per env step and per wall-clock second.

Reads the committed CSVs: herrank ``ddpg-her`` seeds (``benchmarks/results/fetchpush/ddpg-her``),
the fair SB3 DDPG+HER peer (``sb3-fair``) and RL-Zoo's TQC+HER entry (``sb3-tqc``), and draws each
seed's exact trailing-mean test success (``herrank.stats.smoothed``) in two panels: against env
steps, and against the run's own wall-clock (which depends on what shared the host; each run's
``time/wall_s``). Writes ``benchmarks/results/fetchpush/peers.png``::

    python benchmarks/plot_peers.py
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from herrank.stats import load_run, smoothed

ROOT = Path(__file__).resolve().parents[1]
RES = ROOT / "benchmarks" / "results" / "fetchpush"
PEERS = (("ddpg-her", "herrank DDPG+HER (baselines)"), ("sb3-fair", "SB3 DDPG+HER, fair peer"),
         ("sb3-tqc", "RL-Zoo TQC+HER (SB3-contrib)"))


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=RES / "peers.png")
    ap.add_argument("--max-steps", type=int, default=750_000, help="x-axis limit of the per-step panel")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a_step, a_time) = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for i, (variant, label) in enumerate(PEERS):
        dirs = sorted(p for p in (RES / variant).glob("seed*") if (p / "progress.csv").exists())
        for j, d in enumerate(dirs):
            run = load_run(d)
            y = np.array([float(f) for f in smoothed(run)])
            kw = {"color": f"C{i}", "alpha": 0.8, "lw": 1.2, "label": f"{label} ({len(dirs)} seeds)" if j == 0 else None}
            a_step.plot(run.env_steps, y, **kw)
            if np.isfinite(run.wall_s).all():
                a_time.plot(run.wall_s / 60, y, **kw)
    a_step.set_xlim(0, args.max_steps)
    a_step.set_xlabel("env steps")
    a_time.set_xlabel("wall-clock of the run (minutes, as logged on its host)")
    a_step.set_ylabel("test success, trailing 5-evaluation mean")
    for ax in (a_step, a_time):
        ax.grid(alpha=0.3)
        ax.set_ylim(-0.02, 1.02)
    a_step.legend(fontsize=8, loc="upper left")
    fig.suptitle("FetchPush-v4: one line per seed")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    plt.close(fig)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
