"""The command line, through click's CliRunner, on real runs."""

import json
import shutil
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from acrocur import morphology
from acrocur.cli import cli


@pytest.fixture()
def runner():
    return CliRunner()


def _commands(group: click.Group, prefix=()):
    for name, cmd in group.commands.items():
        yield (*prefix, name), cmd
        if isinstance(cmd, click.Group):
            yield from _commands(cmd, (*prefix, name))


def test_every_command_has_help_with_an_example(runner):
    for path, _ in _commands(cli):
        result = runner.invoke(cli, [*path, "--help"])
        assert result.exit_code == 0, path
        assert "Example:" in result.output, f"{' '.join(path)} --help has no example"


def test_report_json_has_the_hop_range_and_reliability(runner, learned_run):
    result = runner.invoke(cli, ["report", str(learned_run), "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["morphology"] == "C1" and doc["trials"] == 240
    hop = doc["skills"]["hop"]
    assert hop["total"] == 240 and 0 < hop["successes"] <= 240
    assert list(hop["trials"]) == ["achieve", "explore", "generalize"]  # per phase, in order
    assert sum(hop["trials"].values()) == 240
    assert hop["trials"]["generalize"] == 80  # a third of the budget validates the model
    if hop["range"]:
        lo, hi = hop["range"]["speed"]
        assert lo < hi and 0 <= hop["reliability"] <= 1


def test_query_answers_with_the_action_and_simulates_it(runner, learned_run):
    result = runner.invoke(
        cli, ["query", str(learned_run), "hop", "--speed", "0.6", "--simulate", "--json"]
    )
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["skill"] == "hop" and doc["request"] == {"speed": 0.6}
    assert isinstance(doc["in_range"], bool)
    assert [set(p) for p in doc["action"]] == [{"duration", "theta", "kp"}] * 3
    assert set(doc["outcome"]) >= {"success"}
    if doc["outcome"]["success"]:
        assert isinstance(doc["outcome"]["speed"], float)
    without = json.loads(
        runner.invoke(cli, ["query", str(learned_run), "hop", "--speed", "0.6", "--json"]).stdout
    )
    assert "outcome" not in without and without["action"] == doc["action"]


def test_a_query_far_outside_the_range_is_answered_and_flagged(runner, learned_run):
    doc = json.loads(
        runner.invoke(cli, ["query", str(learned_run), "hop", "--speed", "9", "--json"]).stdout
    )
    assert doc["in_range"] is False and doc["action"]


def test_model_provenance_names_logged_successes(learned_run):
    import duckdb

    model = json.loads((learned_run / "models" / "hop.json").read_text())
    ids = model["trial_ids"]
    assert ids and "SELECT" in model["query"]
    rows = duckdb.sql(
        f"SELECT count(*), bool_and(success) FROM '{learned_run}/experiences/**/*.parquet' "
        f"WHERE trial_id IN ({', '.join(map(str, ids))})"
    ).fetchall()[0]
    assert rows == (len(ids), True)


@pytest.mark.parametrize("fmt", ["table", "csv", "json"])
def test_sql_in_every_format(runner, learned_run, fmt):
    result = runner.invoke(
        cli,
        [
            "sql",
            str(learned_run),
            "SELECT phase, count(*) AS n FROM experiences GROUP BY ALL ORDER BY phase",
            "--format",
            fmt,
        ],
    )
    assert result.exit_code == 0, result.output
    if fmt == "json":
        assert [r["phase"] for r in json.loads(result.stdout)] == [
            "achieve",
            "explore",
            "generalize",
        ]
    else:
        assert "generalize" in result.stdout


def test_json_writes_a_nan_as_null(runner, learned_run):
    """A NaN measure (R(s) of a recovery that fell before its catch) stays valid JSON."""
    result = runner.invoke(
        cli,
        ["sql", str(learned_run), "SELECT 'nan'::DOUBLE AS x, [1.5, 'nan'::DOUBLE] AS xs"]
        + ["--format", "json"],
    )
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout) == [{"x": None, "xs": [1.5, None]}]


def test_sql_on_the_landing_states(runner, learned_run):
    result = runner.invoke(
        cli,
        [
            "sql",
            str(learned_run),
            "SELECT count(*) AS n, min(com_z) > 0 AS above FROM landings",
            "--format",
            "json",
        ],
    )
    doc = json.loads(result.stdout)[0]
    assert doc["n"] > 0 and doc["above"] is True


def test_morphology_commands(runner):
    listed = runner.invoke(cli, ["morphology", "list"]).stdout
    assert all(name in listed for name in ["C1", "C2", "C3", "C4", "C5"])
    shown = json.loads(runner.invoke(cli, ["morphology", "show", "C3", "--json"]).stdout)
    assert shown["ankle"]["stiffness"] > 0 and shown["total_mass"] == 11.0
    xml = runner.invoke(cli, ["morphology", "export", "C1"]).stdout
    assert xml.startswith("<mujoco") and 'name="hip"' in xml


# --- bad input: exit 1, one line naming the bad thing, nothing written ----------------------
def _fails(runner, args, pattern, exit_code=1):
    result = runner.invoke(cli, args)
    assert result.exit_code == exit_code, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and pattern in lines[0], result.stderr
    return lines[0]


def _bad_body(tmp_path, old, new):
    text = Path(morphology.resolve("C1").source).read_text()
    path = tmp_path / "body.toml"
    path.write_text(text.replace(old, new, 1))
    return str(path)


@pytest.mark.parametrize(
    ("case", "pattern"),
    [
        ("unknown body", "unknown body 'C9'; known bodies: C1"),
        ("missing field", "field leg.mass is missing"),
        ("unknown field", "unknown field body.colour"),
        ("negative mass", "field body.mass must be positive"),
        ("negative length", "field leg.length must be positive"),
        ("zero trials", "--trials must be in [1, "),
        ("unknown skill", "unknown skill 'cartwheel'"),
    ],
)
def test_bad_learn_requests_write_nothing(runner, tmp_path, case, pattern):
    bodies = {
        "missing field": ("mass = 5.0        # kg\nradius = 0.04", "radius = 0.04"),
        "unknown field": ("[body]\n", "[body]\ncolour = 1\n"),
        "negative mass": ("mass = 5.0        # kg\nradius = 0.05", "mass = -5.0\nradius = 0.05"),
        "negative length": ("length = 0.6", "length = -0.6"),
    }
    run = tmp_path / "run"
    args = ["learn", str(run), "--trials", "30"]
    if case == "unknown body":
        args += ["--morphology", "C9"]
    elif case in bodies:
        args += ["--morphology", _bad_body(tmp_path, *bodies[case])]
    elif case == "zero trials":
        args[-1] = "0"
    elif case == "unknown skill":
        args += ["--skills", "cartwheel"]
    line = _fails(runner, args, pattern)
    if case in bodies:
        assert "body.toml" in line  # the file is named
    assert not run.exists()


def test_learn_on_a_run_of_another_body_is_refused_and_changes_nothing(
    runner, learned_run, tmp_path
):
    run = tmp_path / "copy"
    shutil.copytree(learned_run, run)
    before = sorted((p.relative_to(run), p.stat().st_mtime_ns) for p in run.rglob("*"))
    _fails(runner, ["learn", str(run), "--morphology", "C4"], "was started with body C1")
    assert sorted((p.relative_to(run), p.stat().st_mtime_ns) for p in run.rglob("*")) == before


def test_learn_again_on_a_finished_run_replays_it_and_a_lower_budget_is_refused(
    runner, learned_run, tmp_path
):
    run = tmp_path / "again"
    shutil.copytree(learned_run, run)
    result = runner.invoke(cli, ["learn", str(run)])
    assert result.exit_code == 0, result.output
    assert "240 trials" in result.stdout
    before = sorted((p.relative_to(run), p.stat().st_mtime_ns) for p in run.rglob("*.parquet"))
    _fails(runner, ["learn", str(run), "--trials", "100"], "not lower it to 100")
    _fails(runner, ["learn", str(run), "--seed", "9"], "was started with seed 3")
    assert (
        sorted((p.relative_to(run), p.stat().st_mtime_ns) for p in run.rglob("*.parquet")) == before
    )


def test_query_without_a_model_names_the_skill(runner, tmp_path, learned_run):
    run = tmp_path / "nomodel"
    shutil.copytree(learned_run, run)
    (run / "models" / "hop.json").unlink()
    _fails(runner, ["query", str(run), "hop", "--speed", "1"], "no hop model")


def test_query_of_an_unknown_skill_or_folder(runner, tmp_path, learned_run):
    _fails(
        runner,
        ["query", str(learned_run), "cartwheel", "--speed", "1"],
        "unknown skill 'cartwheel'; known skills: hop",
    )
    _fails(
        runner, ["query", str(tmp_path / "nowhere"), "hop", "--speed", "1"], "is not a run folder"
    )


def test_sql_errors_carry_duckdbs_message(runner, learned_run):
    _fails(runner, ["sql", str(learned_run), "SELECT nope FROM experiences"], "nope")
    _fails(runner, ["sql", str(learned_run), "SELEC 1"], "syntax error")


def test_usage_errors_exit_2(runner, tmp_path):
    result = runner.invoke(cli, ["learn", str(tmp_path / "r"), "--trials", "many"])
    assert result.exit_code == 2
