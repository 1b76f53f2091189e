"""The sweep runner: finished runs are skipped, and a committed result is never shrunk."""

from __future__ import annotations

import shutil

import pytest

from experiments import sweep
from herrank.logger import read_progress


@pytest.mark.slow
def test_sweep_skips_and_protects_results(tmp_path, capsys) -> None:
    runs, results = tmp_path / "runs", tmp_path / "results"
    args = ["--env", "herrank/PointGoal-v0", "--epochs", "1", "--seeds", "0", "--runs", str(runs),
            "--results", str(results), "--parallel", "1", "--variant", "v=--preset smoke --no-tensorboard"]
    assert sweep.main(args) == 0
    res = results / "v" / "seed0" / "progress.csv"
    assert len(read_progress(res)) == 1
    assert sweep.main(args) == 0
    assert "skip v/seed0: finished" in capsys.readouterr().out
    # runs/ lost: the result stands for the finished run
    shutil.rmtree(runs)
    assert sweep.main(args) == 0
    assert "1 already done" in capsys.readouterr().out
    # a shorter CSV never replaces a longer result
    res.write_text(res.read_text() + res.read_text().splitlines()[-1].replace("1,", "2,", 1) + "\n")
    (runs / "v" / "seed0").mkdir(parents=True)
    (runs / "v" / "seed0" / "progress.csv").write_text(res.read_text().splitlines()[0] + "\n")
    sweep.collect(runs / "v" / "seed0", results / "v" / "seed0")
    assert len(read_progress(res)) == 2


def test_spec_order_seeds_runs_every_variant_of_a_seed_first(tmp_path) -> None:
    from herrank.sweep import load_spec

    text = '[sweep]\nenvs = ["herrank/PointPush-v0"]\nseeds = [0, 1]\nepochs = 1\norder = "{}"\n[variants]\na = ""\nb = ""\n'
    names = {}
    for order in ("variants", "seeds"):
        path = tmp_path / f"{order}.toml"
        path.write_text(text.format(order))
        names[order] = [r.name.split("/", 1)[1] for r in load_spec(path).runs(tmp_path / "r", tmp_path / "x")]
    assert names["variants"] == ["a/seed0", "a/seed1", "b/seed0", "b/seed1"]
    assert names["seeds"] == ["a/seed0", "b/seed0", "a/seed1", "b/seed1"]



def test_a_slice_of_the_grid_keeps_the_specs_run_directories_and_order(tmp_path) -> None:
    from herrank.errors import UsageError
    from herrank.sweep import load_spec

    path = tmp_path / "grid.toml"
    path.write_text('[sweep]\nenvs = ["herrank/PointPush-v0"]\nseeds = [0, 1, 2]\nepochs = 1\norder = "seeds"\n'
                    '[variants]\na = ""\nb = "--ranker oracle"\nc = ""\n')
    spec = load_spec(path)
    whole = {r.name: r for r in spec.runs(tmp_path / "r", tmp_path / "x")}
    part = spec.select(["c", "a"], [2, 0]).runs(tmp_path / "r", tmp_path / "x")
    assert [r.name.split("/", 1)[1] for r in part] == ["a/seed0", "c/seed0", "a/seed2", "c/seed2"]
    assert all(whole[r.name] == r for r in part)  # the same dirs, flags and results paths
    assert spec.select(["b"]).runs(tmp_path / "r", tmp_path / "x")[0].flags == ("--ranker", "oracle")
    with pytest.raises(UsageError, match="no variant 'd'"):
        spec.select(["d"])
    with pytest.raises(UsageError, match="seed 5 is not in"):
        spec.select(None, [5])

def test_a_run_stopped_at_its_target_counts_as_finished(tmp_path) -> None:
    from herrank.sweep import collect, run_done

    run = tmp_path / "run"
    run.mkdir()
    (run / "progress.csv").write_text("epoch,test/success_rate\n1,0.2\n2,0.6\n")
    assert not run_done(run, 10)
    (run / "target.json").write_text('{"epoch": 2}\n')
    assert run_done(run, 10)
    collect(run, tmp_path / "res")
    assert (tmp_path / "res" / "target.json").read_text() == '{"epoch": 2}\n'


def test_a_raised_target_resumes_a_run_stopped_at_a_lower_one(tmp_path) -> None:
    from herrank.sweep import Run, run_done, train_cmd

    run_dir = tmp_path / "run"
    (run_dir / "checkpoints").mkdir(parents=True)
    (run_dir / "checkpoints" / "state.pt").write_bytes(b"")
    (run_dir / "progress.csv").write_text("epoch,test/success_rate\n1,0.2\n2,0.6\n")
    (run_dir / "target.json").write_text('{"target_success": 0.5, "epoch": 2}\n')
    run = Run("herrank/PointPush-v0", "a", 0, 10, ("--n-step", "3", "--target-success", "0.9"),
              run_dir, tmp_path / "res", "x/a/seed0")
    assert run.target == 0.9
    assert run_done(run_dir, 10, 0.5) and run_done(run_dir, 10)
    assert not run_done(run_dir, 10, run.target)
    cmd = train_cmd(run)
    assert cmd[cmd.index("--resume") + 1] == str(run_dir)
    assert cmd[-2:] == ["--target-success", "0.9"]


def test_variant_flags_are_checked_with_each_env_of_the_grid(tmp_path) -> None:
    """A preset's fields depend on the env: `--preset fast` gives near starts on PickAndPlace, so
    `--grasp-starts` is valid there, and not on FetchReach, where the preset gives none."""
    from herrank.cli import _check_train_flags
    from herrank.errors import UsageError
    from herrank.sweep import load_spec

    text = '[sweep]\nenvs = [{envs}]\nseeds = [0]\nepochs = 1\n[variants]\ng = "--preset fast --grasp-starts 0.5"\n'
    ok = tmp_path / "ok.toml"
    ok.write_text(text.format(envs='"FetchPickAndPlace-v4"'))
    assert len(load_spec(ok, check_flags=_check_train_flags).runs(tmp_path / "r", tmp_path / "x")) == 1
    bad = tmp_path / "bad.toml"
    bad.write_text(text.format(envs='"FetchPickAndPlace-v4", "FetchReach-v4"'))
    with pytest.raises(UsageError, match="variant 'g' on FetchReach-v4: --grasp-starts"):
        load_spec(bad, check_flags=_check_train_flags)
