"""``herrank report`` on a handmade run set: every figure checked against numbers worked out by hand."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from herrank.cli import main
from herrank.errors import UsageError
from herrank.report import discover, summarize_env, write_report
from tests.cli_helpers import herrank_cli, one_error_line

ENV = "herrank/PointPush-v0"
# successes (of 10 test episodes) per epoch; each epoch is 100 training episodes
HER = {0: [0, 2, 4, 6, 8, 10], 1: [5, 5, 5, 5, 5, 5], 2: [0, 0, 10, 10, 10, 10], 3: [0, 10, 10, 10, 10, 10]}
RANK = {0: [10] * 6, 1: [5] * 6, 2: [0, 10, 10, 10, 10, 10], 3: [0, 0, 0, 10, 10, 10],
        4: [10, 10, 10]}  # seed 4 is still running: 3 of 6 epochs


def write_run(d: Path, variant: str, seed: int, successes: list[int], env_id: str = ENV) -> None:
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"env_id": env_id, "seed": seed, "label": variant,
                                               "n_test_rollouts": 10}))
    rows = ["epoch,episodes,env_steps,test/success_rate,time/wall_s"]
    rows += [f"{e},{100 * e},{5000 * e},{k / 10},{10.0 * e}" for e, k in enumerate(successes, 1)]
    (d / "progress.csv").write_text("\n".join(rows) + "\n")


@pytest.fixture
def runs(tmp_path: Path) -> Path:
    root = tmp_path / "runs"
    for variant, table in (("her", HER), ("rank", RANK)):
        for seed, succ in table.items():
            write_run(root / "herrank-PointPush-v0" / variant / f"seed{seed}", variant, seed, succ)
    return root


def test_report_matches_hand_computed_numbers(runs: Path) -> None:
    s = summarize_env(ENV, discover([runs])[ENV], reps=500)
    assert s["reference"] == "her" and s["horizon_episodes"] == 600 and s["n_test"] == 10
    her, rank = s["variants"]["her"], s["variants"]["rank"]
    assert rank["in_progress"] == {"seed4": 3} and rank["seeds"] == [0, 1, 2, 3]
    # her, level 0.5: seed 0 smoothed 0, .1, .2, .3, .4, .6 -> epoch 6; seed 1 .5 at epoch 1;
    # seed 2 0, 0, 10/30, 20/40 -> epoch 4; seed 3 0, 10/20 -> epoch 2
    h5 = her["levels"]["0.5"]
    assert [p["episodes"] for p in h5["per_seed"]] == [600, 100, 400, 200] and h5["censored"] == 0
    assert (h5["median"], h5["q1"], h5["q3"]) == (300, 175, 450)  # numpy's linear percentiles
    assert h5["iqm"]["value"] == 300  # mean of the middle two of four
    # the median curve: epoch 4's smoothed values .3, .5, .5, .75 -> median .5: 400 episodes
    assert h5["median_curve"] == {"episodes": 400, "censored": False}
    # level 0.9: only seed 3 reaches it (50/50 at epoch 6); the others are censored at 600
    h9 = her["levels"]["0.9"]
    assert [(p["episodes"], p["censored"]) for p in h9["per_seed"]] == [(600, True), (600, True), (600, True),
                                                                        (600, False)]
    assert h9["censored"] == 3 and h9["median_curve"]["censored"]
    # rank, level 0.5: 100, 100, 200, 600 -> IQM 150, ratio 300 / 150 = 2
    r5 = rank["levels"]["0.5"]
    assert [p["episodes"] for p in r5["per_seed"]] == [100, 100, 200, 600]
    assert r5["iqm"]["value"] == 150 and (r5["median"], r5["q1"], r5["q3"]) == (150, 100, 300)
    ratio = r5["ratio_vs_reference"]
    assert ratio["value"] == pytest.approx(2.0)
    assert 1 / 6 <= ratio["low"] <= 2.0 <= ratio["high"] <= 6  # resampled IQMs stay within [100, 600]
    assert her["levels"]["0.5"]["ratio_vs_reference"] is None
    # success at the budgets 200, 400, 600 (a third, two thirds, all of 600): exact window counts
    assert list(her["budgets"]) == ["200", "400", "600"]
    at400 = her["budgets"]["400"]["per_seed"]
    assert [(p["successes"], p["episodes"]) for p in at400] == [(12, 40), (20, 40), (20, 40), (30, 40)]
    assert her["budgets"]["400"]["median"] == 0.5
    at600 = rank["budgets"]["600"]["per_seed"]  # the trailing 5 epochs of epoch 6
    assert [(p["successes"], p["episodes"]) for p in at600] == [(50, 50), (25, 50), (50, 50), (30, 50)]


def test_cli_writes_tables_json_and_figures(runs: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    assert main(["report", str(runs), "--out", str(out), "--reps", "500"]) == 0
    assert {p.name for p in out.iterdir()} == {"results.md", "summary.json", "herrank-PointPush-v0.png",
                                               "panels.png"}
    md = (out / "results.md").read_text()
    # rank's median curve at epoch 2: smoothed 1, .5, .5, 0 -> .5 at 200 episodes
    assert "| + ranking (oracle, filter) | 4 (in progress: seed4 at epoch 3) | 0.5 | 200 | 150 (100-300) | 0 of 4 |" in md
    assert "| 2.00 [" in md and "seed0: 600 / >600; seed1: 100 / >600" in md and "seed3: 200 / 600 |" in md
    assert json.loads((out / "summary.json").read_text())["envs"][ENV]["variants"]["rank"]["seeds"] == [0, 1, 2, 3]


def test_duplicate_runs_and_missing_roots_are_errors(runs: Path, tmp_path: Path, capsys) -> None:
    write_run(tmp_path / "copy" / "seed0", "her", 0, HER[0])
    with pytest.raises(UsageError, match="two runs of"):
        discover([runs, tmp_path / "copy"])
    one_error_line(herrank_cli("report", str(tmp_path / "nope"), "--out", str(tmp_path / "o")), "no such directory")
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["report", str(empty), "--out", str(tmp_path / "o")]) == 2
    assert "no runs" in capsys.readouterr().err
    with pytest.raises(UsageError, match="reference variant"):
        write_report([runs], tmp_path / "o2", reference="ebp", reps=100)


def test_one_seed_has_no_interval(tmp_path: Path) -> None:
    for variant, succ in (("her", HER[0]), ("rank", RANK[2])):
        write_run(tmp_path / variant / "seed0", variant, 0, succ)
    s = summarize_env(ENV, discover([tmp_path])[ENV], reps=100)
    r = s["variants"]["rank"]["levels"]["0.5"]["ratio_vs_reference"]
    assert r == {"value": 3.0, "low": None, "high": None, "excludes_1": None}  # 600 / 200 episodes
    assert s["variants"]["her"]["levels"]["0.5"]["iqm"] == {"value": 600.0, "low": None, "high": None}


def test_runs_stopped_at_their_target_count_up_to_it(runs: Path) -> None:
    """Runs of ``--target-success`` stop early: they keep the reference's horizon, count at the
    levels up to their target, hold their level in the median curve, and leave later budgets."""
    from herrank.stats import load_run

    fast = {0: ([0, 10], 0.5), 1: ([0, 0, 10, 10], 0.5), 2: ([5, 10, 10, 10, 10], 0.9)}
    for seed, (succ, target) in fast.items():
        d = runs / "herrank-PointPush-v0" / "fast" / f"seed{seed}"
        write_run(d, "fast", seed, succ)
        (d / "target.json").write_text(json.dumps({"target_success": target, "epoch": len(succ)}))
    # a run resumed past an old stop (its target.json names an earlier epoch) has not stopped
    old = runs / "elsewhere" / "seed0"
    write_run(old, "other", 0, [0, 10, 10])
    (old / "target.json").write_text(json.dumps({"target_success": 0.5, "epoch": 2}))
    assert load_run(old).stopped_at is None and load_run(runs / "herrank-PointPush-v0" / "fast" / "seed0").stopped_at == 0.5

    found = discover([runs / "herrank-PointPush-v0"])[ENV]
    s = summarize_env(ENV, {"her": found["her"], "fast": found["fast"]}, reps=200)
    assert s["horizon_episodes"] == 600  # the reference's length, not the first stop
    f = s["variants"]["fast"]
    assert f["seeds"] == [0, 1, 2] and f["in_progress"] == {}
    f5, f9 = f["levels"]["0.5"], f["levels"]["0.9"]
    # 0.5: seed 0 smoothed 0, .5 -> 200; seed 1 0, 0, 1/3, .5 -> 400; seed 2 .5 at epoch 1
    assert [(p["seed"], p["episodes"], p["censored"]) for p in f5["per_seed"]] == [(0, 200, False), (1, 400, False),
                                                                                    (2, 100, False)]
    # held curves: epoch 1 medians 0, 0, .5 -> 0; epoch 2: .5, 0, .75 -> .5 at 200 episodes
    assert f5["median_curve"] == {"episodes": 200, "censored": False} and f5["stopped_below"] == []
    # 0.9: only seed 2 ran to it (.9 at epoch 5); seeds 0 and 1 stopped at 0.5, so they are not counted
    assert [(p["seed"], p["episodes"]) for p in f9["per_seed"]] == [(2, 500)] and f9["stopped_below"] == [0, 1]
    assert f9["ratio_vs_reference"]["value"] == pytest.approx(600 / 500)  # her's IQM at 0.9 is 600
    # budgets: a seed counts only up to its stop
    b = f["budgets"]
    assert [(p["seed"], p["successes"], p["episodes"]) for p in b["200"]["per_seed"]] == [(0, 10, 20), (1, 0, 20),
                                                                                          (2, 15, 20)]
    assert [p["seed"] for p in b["400"]["per_seed"]] == [1, 2] and b["600"]["per_seed"] == []
    from herrank.report import stats_markdown

    md = stats_markdown(s)
    assert "| 1 (seed 0, 1 stopped at a lower target) | 0.9 | 500 |" in md and "- (every seed stopped before)" in md


def test_a_level_neither_side_reaches_has_no_ratio(tmp_path: Path) -> None:
    from herrank.report import stats_markdown

    for variant, succ in (("her", [0, 1, 2, 3]), ("rank", [2, 2, 2, 2])):
        for seed in (0, 1):
            write_run(tmp_path / variant / f"seed{seed}", variant, seed, succ)
    s = summarize_env(ENV, discover([tmp_path])[ENV], levels=(0.1, 0.5), reps=100)
    r = s["variants"]["rank"]["levels"]
    # 0.1: her's smoothed 0, .05, .1 reaches it at epoch 3, rank's .2 at epoch 1: a ratio of 3
    assert r["0.1"]["ratio_vs_reference"]["value"] == 3.0 and not r["0.1"]["both_censored"]
    # 0.5: every seed of both censored at 400 episodes: no ratio (not 1.00x)
    assert r["0.5"]["ratio_vs_reference"] is None and r["0.5"]["both_censored"]
    assert "both sides censored" in stats_markdown(s) and "1.00 [" not in stats_markdown(s)
