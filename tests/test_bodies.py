"""Other bodies than C1: a body that cannot do a skill is reported plainly, and the sweep over
bodies (scripts/body_sweep.py) prints one table."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import learn_small, load_script

from acrocur import report

REPO = Path(__file__).resolve().parent.parent


def soft_ankle_body(folder: Path) -> Path:
    """C3 with its ankle at 120 N·m/rad: C1's hop seed and every gait of C1's hop model sink
    into the ankle and never leave the ground on it (docs/morphologies.md), so a short hop
    finds no success."""
    text = (REPO / "morphologies" / "c3.toml").read_text()
    lines = ['name = "Soft"' if line.startswith("name =") else line for line in text.splitlines()]
    lines = ["stiffness = 120.0" if line.startswith("stiffness =") else line for line in lines]
    path = folder / "soft.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_skill_with_no_success_says_so_and_the_later_ones_are_not_attempted(tmp_path):
    body = soft_ankle_body(tmp_path)
    run = learn_small(tmp_path / "soft", morphology=str(body), skills=["hop", "flip"], trials=40)
    doc = report.build(run)
    hop, flip = doc["skills"]["hop"], doc["skills"]["flip"]
    assert hop["successes"] == 0 and hop["total"] > 0
    assert hop["range"] == {} and hop["reliability"] is None
    assert hop["status"] == f"no success in {hop['total']} trials: nothing to learn from"
    assert flip["status"] == "not attempted: needs hop"
    table = report.format_table(doc)
    assert f"none (no success in {hop['total']} trials: nothing to learn from)" in table


def test_the_body_sweep_prints_a_row_per_body_and_skill(tmp_path, capsys):
    sweep = load_script("body_sweep")
    body = soft_ankle_body(tmp_path)
    out = tmp_path / "sweep"
    args = [str(out), "--bodies", f"C1,{body}", "--trials", "30", "--workers", "1", "--seed", "3"]
    assert sweep.main(args) == 0
    table = capsys.readouterr().out.splitlines()
    rows = {tuple(line.split()[:2]) for line in table[1:]}
    for name in ("C1", "Soft"):
        for skill in ("hop", "flip", "hop-flip", "hop-roll", "acrobatics"):
            assert (name, skill) in rows
    soft_hop = next(line for line in table if line.split()[:2] == ["Soft", "hop"])
    assert "no success in" in soft_hop
    assert (out / "C1" / "run.toml").is_file() and (out / "Soft.log").is_file()
    # a second sweep reads the finished runs again: nothing more is learned
    before = report.build(out / "C1")["trials"]
    assert sweep.main(args) == 0
    assert report.build(out / "C1")["trials"] == before


def test_the_body_sweep_refuses_a_bad_body_before_learning_anything(tmp_path, capsys):
    sweep = load_script("body_sweep")
    with pytest.raises(SystemExit) as e:
        sweep.main([str(tmp_path / "sweep"), "--bodies", "C1,nobody.toml"])
    assert e.value.code == 2
    assert "nobody.toml does not exist" in capsys.readouterr().err
    assert not (tmp_path / "sweep").exists()


def test_a_model_is_learned_where_it_verified_a_range_even_an_empty_one():
    from acrocur.skill_model import ChainModel, ChainReliability

    assert report.status_of(ChainReliability("acrobatics", ["hop-roll"], 0.95)) == "learned"
    assert report.status_of(ChainReliability("acrobatics", ["hop-roll"], None)) != "learned"
    hop = ChainModel("hop", "speed", anchors=[], verified=None)
    assert report.status_of(hop) == "no reliable range"


def test_a_success_outside_the_searched_grid_is_none_to_learn_from():
    # the variant body's hop-roll found one success in 5,100 achieve trials: a roll 2.8 m
    # backwards, outside explore's grid, which explore cannot start from
    assert report.no_success(5100) == "no success in 5100 trials: nothing to learn from"
    assert report.no_success(5100, 1) == (
        "no success inside the searched grid in 5100 trials (1 outside it): nothing to learn from"
    )
