"""The scripts a user runs, and the probes kept beside them: each answers ``--help`` with an
example, every probe has its line in scripts/probes/README.md, and replay_check replays a run."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"
TOOLS = sorted(SCRIPTS.glob("*.py"))
PROBES = sorted((SCRIPTS / "probes").glob("*.py"))


def _run(script: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(script), *args], capture_output=True, text=True, timeout=300
    )


@pytest.mark.parametrize("script", TOOLS + PROBES, ids=lambda p: p.relative_to(SCRIPTS).as_posix())
def test_every_script_answers_help_with_an_example(script):
    done = _run(script, "--help")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage: ")
    assert "Example" in done.stdout


def test_every_probe_has_its_line_in_the_probes_readme():
    readme = (SCRIPTS / "probes" / "README.md").read_text()
    assert PROBES
    for probe in PROBES:
        assert f"`{probe.name}`" in readme, probe.name


def test_replay_check_replays_a_learned_run_bit_for_bit(learned_run):
    done = _run(SCRIPTS / "replay_check.py", str(learned_run), "--n", "12")
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"12/12 trials of {learned_run} replay bit for bit" in done.stdout


def test_takeoff_speeds_runs_a_success_again_from_its_own_hop_and_from_others(
    hop_flip_skill_run,
):
    """The probe's first row is the logged success run again from its own hop speed, which
    succeeds again (the simulation is deterministic); each other speed says how it turned."""
    done = _run(
        SCRIPTS / "probes" / "takeoff_speeds.py",
        str(hop_flip_skill_run),
        "hop-flip",
        "--speeds",
        "0.2",
        "0.6",
        "0.2",
        "--workers",
        "1",
        "--json",
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["own"]["success"] and result["own"]["speed"] == round(result["own_speed"], 4)
    assert [r["speed"] for r in result["speeds"]] == [0.2, 0.4, 0.6]
    for r in result["speeds"]:
        assert r["success"] == (r["failure"] is None)
        assert r["success"] <= (r["turn"] is not None and abs(abs(r["turn"]) - 1) < 0.2)


@pytest.mark.parametrize("probe", ["takeoff_speeds.py", "point_robustness.py", "outcome_spread.py"])
def test_a_probe_of_a_skill_done_from_a_hop_refuses_another_by_name(probe, tmp_path):
    done = _run(SCRIPTS / "probes" / probe, str(tmp_path), "flip")
    assert done.returncode == 2
    assert "the skill must be one done from a hop (hop-flip, hop-roll), not 'flip'" in done.stderr
