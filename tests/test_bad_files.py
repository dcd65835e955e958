"""Files a user or a damaged run hands in: bodies, curricula, terrains, run.toml, model files.

Each bad one is refused through the real CLI with exit 1 and one line naming the file and the
field, no traceback, and nothing written.
"""

import dataclasses
import json
import math
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import SMALL_RUN, load_script

from acrocur import learning, morphology, run_folder
from acrocur.cli import cli
from acrocur.curriculum_plan import DEFAULT_PLAN

NOT_UTF8 = b'name = "C\xff1"\n'  # Latin-1 bytes, as a text editor on another system may save
HUGE = "1" + "0" * 399  # a 400-digit integer: TOML reads it, no float holds it


def _fails(args, *named, exit_code=1):
    """The CLI's one line of error for ``args``; each of ``named`` is in it."""
    result = CliRunner().invoke(cli, args)
    assert isinstance(result.exception, SystemExit), result.exception  # not a crash
    assert result.exit_code == exit_code, result.output
    assert "Traceback" not in result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    for name in named:
        assert name in lines[0], lines[0]
    return lines[0]


def _files(folder: Path) -> list:
    return sorted((p.relative_to(folder), p.stat().st_mtime_ns) for p in folder.rglob("*"))


def _c1_with(tmp_path, old, new, body="C1") -> Path:
    text = Path(morphology.resolve(body).source).read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    return path


# --- 1, 2: every number of a body file finite and within a bound ------------------------------
@pytest.mark.parametrize(
    ("old", "new", "field", "body"),
    [
        ("mass = 5.0", "mass = inf", "field leg.mass", "C1"),
        ("mass = 5.0", "mass = 1e300", "field leg.mass", "C1"),
        ("mass = 5.0", f"mass = {HUGE}", "field leg.mass", "C1"),
        ("length = 0.6", "length = 1e300", "field leg.length", "C1"),
        ("length = 0.6", f"length = -{HUGE}", "field leg.length", "C1"),
        ("torque_limit = 600.0", "torque_limit = inf", "field hip.torque_limit", "C1"),
        ("range = [-2.6, 2.6]", "range = [-inf, inf]", "field hip.range", "C1"),
        ("range = [-2.6, 2.6]", f"range = [-2.6, {HUGE}]", "field hip.range", "C1"),
        ("offset = 0.0", "offset = 1e300", "field foot.offset", "C1"),
        ("armature = 0.01", "armature = inf", "field hip.armature", "C1"),
        ("friction = 1.0", "friction = nan", "field contact.friction", "C1"),
        ("timeconst = 0.002", "timeconst = inf", "field contact.timeconst", "C1"),
        ("stiffness = ", "stiffness = inf #", "field ankle.stiffness", "C3"),
    ],
)
def test_a_body_number_out_of_bounds_is_refused_before_a_run_is_made(
    tmp_path, old, new, field, body
):
    path = _c1_with(tmp_path, old, new, body)
    run = tmp_path / "run"
    _fails(["learn", str(run), "--morphology", str(path), "--trials", "30"], str(path), field)
    assert not run.exists()


def test_a_body_file_not_in_utf8_is_named(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(NOT_UTF8)
    run = tmp_path / "run"
    _fails(["learn", str(run), "--morphology", str(path)], str(path), "not UTF-8")
    assert not run.exists()


def test_an_unreadable_body_among_the_known_ones_is_skipped_by_name(tmp_path, monkeypatch):
    (tmp_path / "latin1.toml").write_bytes(NOT_UTF8)
    monkeypatch.setenv("ACROCUR_MORPHOLOGIES", str(tmp_path))
    _fails(["learn", str(tmp_path / "run"), "--morphology", "C9"], "unknown body 'C9'", "C1")
    listed = CliRunner().invoke(cli, ["morphology", "list"])
    assert listed.exit_code == 0 and "C1" in listed.stdout
    assert f"(skipped: {tmp_path / 'latin1.toml'}: not UTF-8" in listed.stderr


def test_an_integer_too_long_for_python_is_named(tmp_path):
    path = _c1_with(tmp_path, "mass = 5.0", "mass = 1" + "0" * 5000)
    _fails(["morphology", "show", str(path)], str(path), "too long")


# --- 5, 2, 3: a curriculum ------------------------------------------------------------------
def _curriculum(tmp_path, text: str | bytes) -> Path:
    path = tmp_path / "plan.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


def _default_with(old: str, new: str) -> str:
    text = DEFAULT_PLAN.read_text()
    assert old in text
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ("skill = 5\n", "skill must be [[skill]] tables"),
        ('skill = "hop"\n', "skill must be [[skill]] tables"),
        ("skill = [5]\n", "skill[0] must be a [[skill]] table"),
        (_default_with("share = 0.10", "share = nan"), "skill[0].share"),
        (_default_with("share = 0.10", "share = inf"), "skill[0].share"),
        (_default_with("share = 0.10", "share = -0.1"), "skill[0].share"),
        (_default_with("share = 0.10", f"share = {HUGE}"), "skill[0].share"),
        (_default_with("share = 0.10", "share = true"), "skill[0].share"),
        (_default_with('name = "hop"', 'name = ["hop"]'), "skill[0] names unknown skill"),
        (_default_with('uses = ["hop"]', 'uses = "hop"'), "skill[1].uses"),
        (_default_with('name = "flip"', 'name = "hop"'), "hop is in the curriculum twice"),
        (_default_with("share = 0.10", "shares = 0.10"), "unknown field 'shares'"),
        ("[[skil]]\nname = 'hop'\nshare = 1.0\n", "unknown field 'skil'"),
        (NOT_UTF8, "not UTF-8"),
    ],
)
def test_a_bad_curriculum_is_refused_before_a_run_is_made(tmp_path, text, named):
    path = _curriculum(tmp_path, text)
    run = tmp_path / "run"
    _fails(["learn", str(run), "--curriculum", str(path), "--trials", "30"], str(path), named)
    assert not run.exists()


def test_a_run_started_with_a_nan_share_is_refused_on_resume_with_nothing_changed(tmp_path):
    """What a run started before shares were checked left in its run.toml: every resume
    crashed in the budget's split; now it is named."""
    run = tmp_path / "run"
    config, _ = learning.plan_run(run, **SMALL_RUN)
    nan_plan = ({"name": "hop", "uses": [], "share": math.nan},)
    run_folder.write(run, dataclasses.replace(config, plan=nan_plan))
    before = _files(run)
    _fails(["learn", str(run)], str(run / "run.toml"), "skill[0].share", "nan")
    assert _files(run) == before


# --- 3: run.toml ----------------------------------------------------------------------------
@pytest.mark.parametrize("command", [["learn"], ["report"], ["query", "hop", "--speed", "1"]])
def test_a_run_toml_not_in_utf8_is_named_and_left_alone(tmp_path, command):
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.toml").write_bytes(NOT_UTF8)
    before = _files(run)
    _fails([command[0], str(run), *command[1:]], str(run / "run.toml"), "UTF-8")
    assert _files(run) == before


# --- 3, 4: model files ----------------------------------------------------------------------
PIECE = {"duration": 0.2, "theta": 0.3, "kp": 60.0}
HOP = {
    "kind": "chain",
    "skill": "hop",
    "param": "speed",
    "range": {"speed": [0.5, 1.5]},
    "reliability": 1.0,
    "anchors": [
        {"s": 0.5, "trial_id": 1, "action": [PIECE] * 3},
        {"s": 1.5, "trial_id": 2, "action": [PIECE] * 3},
    ],
}


@pytest.fixture()
def run(tmp_path) -> Path:
    """A run folder as learn writes it before its first trial: run.toml, and a hop model."""
    run = tmp_path / "run"
    config, _ = learning.plan_run(run, **SMALL_RUN)
    run_folder.write(run, config)
    (run / "models").mkdir()
    (run / "models" / "hop.json").write_text(json.dumps(HOP))
    return run


def test_the_hand_made_model_is_a_good_one(run):
    result = CliRunner().invoke(cli, ["query", str(run), "hop", "--speed", "1.0", "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["in_range"] is True


@pytest.mark.parametrize(
    ("content", "named"),
    [
        (b"\xff\xfe[]", "not UTF-8"),
        (b"[1, 2]", "JSON object"),
        (b'"hop"', "JSON object"),
        (b"{", "not valid JSON"),
        (json.dumps({**HOP, "kind": ["chain"]}).encode(), "not a model"),
        (json.dumps({**HOP, "anchors": "none"}).encode(), "not a model"),
        (json.dumps({**HOP, "anchors": []}).encode(), "anchors"),
        (json.dumps({**HOP, "range": {"speed": ["a", "b"]}}).encode(), "range.speed"),
        (json.dumps({**HOP, "range": {"speed": 5}}).encode(), "not a model"),
        (json.dumps({**HOP, "reliability": "high"}).encode(), "reliability"),
        (json.dumps({**HOP, "skill": 5}).encode(), "skill"),
        (json.dumps({k: v for k, v in HOP.items() if k != "param"}).encode(), "'param'"),
        (json.dumps(HOP).replace("0.2", HUGE).encode(), "not a model"),
    ],
)
def test_a_model_file_that_holds_no_model_is_named(run, content, named):
    path = run / "models" / "hop.json"
    path.write_bytes(content)
    before = _files(run)
    line = _fails(["query", str(run), "hop", "--speed", "1.0"], str(path), named)
    assert f"acrocur learn {run}" in line  # what to do
    assert _files(run) == before


def test_a_gait_library_that_is_no_object_is_named_not_taken_for_no_gait(run):
    path = run / "models" / "gaits.json"
    path.write_text("[]")
    before = _files(run)
    _fails(["perform", str(run), "hop:speed=1.0"], str(path), "JSON object")
    assert _files(run) == before


def test_a_damaged_model_is_reported_as_such_not_as_no_model_yet(learned_run, tmp_path):
    """A report that said "no model yet" for a damaged file gave a wrong answer."""
    run = tmp_path / "copy"
    shutil.copytree(learned_run, run)
    (run / "models" / "hop.json").write_text("[]")
    _fails(["report", str(run)], str(run / "models" / "hop.json"), "JSON object")


# --- 2, 3: terrain files ----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "named"),
    [
        (f"length = {HUGE}\n", "length must be a finite number"),
        ("length = 1e300\n", "length must be a finite number"),
        (f"length = 20.0\n[[gap]]\nstart = 5.0\nwidth = {HUGE}\n", "gap 1: width"),
        (f"length = 20.0\nseed = {HUGE}\n", "seed must be a whole number"),
        ("length = 20.0\nseed = 'three'\n", "seed must be a whole number"),
        ("length = 20.0\ndifficulty = 3\n", "difficulty must be a string"),
        (NOT_UTF8, "not UTF-8"),
    ],
)
def test_a_bad_terrain_file_is_named_before_anything_runs(tmp_path, text, named):
    path = tmp_path / "course.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    run = tmp_path / "run"
    _fails(["traverse", str(run), "--terrain", str(path)], str(path), named)
    assert not run.exists()


# --- 6: a body's name names a sweep's run folder ----------------------------------------------
@pytest.mark.parametrize("name", ["../../elsewhere", "ABSOLUTE", "a/b", "a\\b", "..", ".x"])
def test_a_sweep_refuses_a_body_whose_name_is_no_folder_name(tmp_path, capsys, name):
    name = str(tmp_path / "elsewhere") if name == "ABSOLUTE" else name
    body = _c1_with(tmp_path, 'name = "C1"', f"name = {json.dumps(name)}")
    out = tmp_path / "sweep" / "out"
    before = _files(tmp_path)
    sweep = load_script("body_sweep")
    with pytest.raises(SystemExit) as exit_:
        sweep.main([str(out), "--bodies", str(body), "--trials", "1"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert str(body) in err and repr(name) in err and "plain name" in err
    assert _files(tmp_path) == before  # not OUT, nor elsewhere, nor a log
