"""Runs that a resume can always go on from: a bad seed, time step or budget is refused before
anything is written, an edited run.toml is named, and a batch of another run is never counted."""

import json
import shutil
import subprocess
import sys

import pytest
from click.testing import CliRunner
from conftest import learn_small

from acrocur import learning, run_folder
from acrocur.cli import cli
from acrocur.experience_log import batch_files


@pytest.fixture()
def runner():
    return CliRunner()


def _one_line_error(result, code: int, *patterns) -> str:
    assert result.exit_code == code, result.output
    assert "Traceback" not in result.output
    for pattern in patterns:
        assert pattern in result.output, result.output
    return result.output


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("--seed", "-1"),
        ("--seed", "100000000000000000000000"),
        ("--timestep", "1e-9"),
        ("--timestep", "nan"),
        ("--timestep", "0.5"),
    ],
)
def test_a_seed_or_time_step_out_of_range_is_a_usage_error_writing_nothing(
    runner, tmp_path, option, value
):
    run = tmp_path / "run"
    result = runner.invoke(
        cli, ["learn", str(run), "--skills", "hop", "--trials", "20", option, value]
    )
    _one_line_error(result, 2, option)
    assert not run.exists()


def test_plan_run_refuses_them_too_and_a_budget_toml_cannot_hold(tmp_path):
    plan = dict(morphology="C1", skills=["hop"], timestep=None, seed=None, trials=20)
    for bad, says in (
        ({"seed": -1}, "--seed"),
        ({"seed": 2**63}, "--seed"),
        ({"timestep": 1e-9}, "--timestep"),
        ({"trials": 10**30}, "--trials"),
    ):
        with pytest.raises(run_folder.RunError, match=says):
            learning.plan_run(tmp_path / "run", **{**plan, **bad})
    assert not (tmp_path / "run").exists()


def _edit(run, old: str, new: str) -> None:
    path = run / run_folder.RUN_TOML
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


@pytest.mark.parametrize(
    ("old", "new", "says"),
    [
        ("seed = 3", 'seed = "one"', "field 'seed' is 'one'"),
        ("seed = 3", "seed = 4", "its run_id"),  # a whole number, but not the rows'
        ("timestep = 0.0005", "timestep = 1e-09", "field 'timestep'"),
        ("trials = 240", "trials = -5", "field 'trials'"),
    ],
)
def test_an_edited_run_toml_is_named_and_no_batch_is_called_another_runs(
    runner, learned_run, tmp_path, old, new, says
):
    run = tmp_path / "run"
    shutil.copytree(learned_run, run)
    _edit(run, old, new)
    before = sorted(p.name for p in batch_files(run))
    for args in (["learn", str(run)], ["report", str(run)], ["sql", str(run), "SELECT 1"]):
        output = _one_line_error(runner.invoke(cli, args), 1, "run.toml", says, "edited")
        assert "another run" not in output and "Move them out" not in output
    assert sorted(p.name for p in batch_files(run)) == before


def test_a_non_utf8_run_toml_is_named(runner, learned_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(learned_run, run)
    (run / run_folder.RUN_TOML).write_bytes(b"seed = \xff\xfe\n")
    _one_line_error(runner.invoke(cli, ["report", str(run)]), 1, "run.toml", "UTF-8")


def test_a_batch_of_a_run_with_another_budget_is_not_counted(runner, learned_run, tmp_path):
    """Same body, seed and time step, another budget: other rows, so another run's."""
    other = learn_small(tmp_path / "other", trials=60)
    run = tmp_path / "run"
    shutil.copytree(learned_run, run)
    stray = batch_files(other)[-1]
    last = batch_files(run)[-1]
    copied = last.with_name(f"batch-{int(last.stem.split('-')[1]) + 1:06d}.parquet")
    shutil.copy(stray, copied)
    result = runner.invoke(cli, ["report", str(run), "--json"])
    _one_line_error(result, 1, str(copied), "rows of another run")


def test_a_resume_that_raises_the_budget_keeps_the_runs_id(learned_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(learned_run, run)
    before = run_folder.read(run)["run_id"]
    config, _ = learning.plan_run(
        run, morphology=None, trials=300, skills=None, seed=None, timestep=None
    )
    assert config.run_id == before and config.budget_rounds == (240, 300)


def test_a_full_disk_before_learn_starts_is_one_line(tmp_path):
    """The lock's note is the first thing learn writes; RLIMIT_FSIZE 0 makes it fail."""
    run = tmp_path / "run"
    script = (
        "import resource, signal, sys;"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN);"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (0, 0));"
        "from acrocur.cli import cli; sys.exit(cli())"
    )
    done = subprocess.run(
        [sys.executable, "-c", script, "learn", str(run), "--skills", "hop", "--trials", "20"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 1, done.stderr
    assert "cannot write" in done.stderr and ".lock" in done.stderr
    assert "Traceback" not in done.stderr
    assert not (run / run_folder.RUN_TOML).exists()
    assert json.dumps(sorted(p.name for p in run.iterdir())) in ('[".lock"]', "[]")
