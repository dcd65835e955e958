"""acrocur perform: links in one simulation from rest, logged, replayable; robust reliability."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner
from conftest import learn_small, load_script

from acrocur import learning, perform, replay, report, robust, skill_model
from acrocur.cli import cli
from acrocur.experience_log import fetch

ROBUST = 20  # requests per skill in the fixture's run (a real run: robust.REQUESTS)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """Hop and flip, 240 trials each, their robust reliability measured."""
    return learn_small(
        tmp_path_factory.mktemp("runs") / "perform",
        skills=["hop", "flip"],
        trials=480,
        robust_requests=ROBUST,
    )


def _perform(run, *links: str):
    result = CliRunner().invoke(cli, ["perform", str(run), *links, "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.output)


def _mid(run, skill: str, param: str) -> float:
    lo, hi = skill_model.load(run, skill).range[param]
    return round((lo + hi) / 2, 3)


def test_a_perform_runs_its_links_in_order_and_says_what_each_achieved(run):
    v = _mid(run, "hop", "speed")
    doc = _perform(run, "stand:time=0.4", f"flip:length={_mid(run, 'flip', 'length')}",
                   f"hop:speed={v},hops=6")  # fmt: skip
    assert set(doc) >= {"success", "failure", "trial_id", "links", "on_target"}
    assert [link["skill"] for link in doc["links"]] == ["stand", "flip", "hop"]
    for link in doc["links"]:
        assert set(link) >= {"skill", "request", "outcome", "failure"}
        assert set(link["outcome"]) == {"success", "speed", "length", "height"}
    stand, flip, hop = doc["links"]
    assert stand["request"] == {"time": 0.4}
    assert hop["request"] == {"speed": v} and hop["hops"] == 6 and hop["in_range"]
    if flip["outcome"]["success"]:
        assert flip["outcome"]["length"] > 0 and flip["outcome"]["height"] > 1.0
    if doc["success"]:
        assert doc["failure"] is None and hop["outcome"]["speed"] > 0
        assert abs(hop["outcome"]["speed"] - v) < 0.5  # the mean over its own six hops


def test_a_perform_is_logged_apart_from_the_curriculum_and_replays_bit_for_bit(run):
    trials = report.build(run)["trials"]
    doc = _perform(run, "hop:speed=0.5", "hop:speed=1.0")
    (row,) = fetch(run, f"SELECT skill, phase, success FROM experiences WHERE trial_id = "
                        f"{doc['trial_id']}")  # fmt: skip
    assert row == ("perform", "perform", doc["success"]) and doc["trial_id"] >= perform.FIRST_ID
    after = report.build(run)
    assert after["trials"] == trials and "perform" not in after["skills"]
    assert after["performs"]["total"] >= 1
    r = replay.replay(run, doc["trial_id"])
    assert r.difference is None
    result = CliRunner().invoke(cli, ["replay", str(run), str(doc["trial_id"])])
    assert result.exit_code == 0 and "(perform, perform) replays exactly" in result.output


def test_the_same_links_give_the_same_rows(run):
    links = ["hop:speed=0.7,hops=4", f"hop:speed={_mid(run, 'hop', 'speed')}"]
    a, b = _perform(run, *links), _perform(run, *links)
    assert a["trial_id"] != b["trial_id"]
    assert {k: v for k, v in a.items() if k != "trial_id"} == {
        k: v for k, v in b.items() if k != "trial_id"
    }
    columns = "action, chain, measures, success, failure, landings, sim_time, steps, context"
    rows = fetch(run, f"SELECT {columns} FROM experiences WHERE trial_id IN "
                      f"({a['trial_id']}, {b['trial_id']})")  # fmt: skip
    assert len(rows) == 2 and rows[0] == rows[1]


@pytest.mark.parametrize(
    ("links", "named"),
    [
        (["cartwheel"], "unknown skill 'cartwheel'"),
        (["hop:sped=1.0"], "hop takes no 'sped'"),
        (["hop:speed=fast"], "speed must be a finite number, got 'fast'"),
        (["hop:speed=inf"], "speed must be a finite number"),
        (["hop:speed=1.0", "flip:length=2.0"], "a flip starts standing"),
        (["hop:speed=1.0", "stand:time=1"], "a stand comes first only"),
        (["hop:hops=0"], "hops must be a whole number"),
        (["hop-flip:speed=1.0,length=2.0"], "has learned no hop-flip"),
        (["acrobatics"], "unknown skill 'acrobatics'"),
    ],
)
def test_a_bad_link_is_a_usage_error_naming_it_and_nothing_is_logged(run, links, named):
    before = fetch(run, "SELECT count(*) FROM experiences")
    result = CliRunner().invoke(cli, ["perform", str(run), *links])
    assert result.exit_code == 2, result.output
    assert named in result.output
    assert fetch(run, "SELECT count(*) FROM experiences") == before


def test_a_request_outside_the_verified_range_runs_and_says_so(run):
    lo, _ = skill_model.load(run, "flip").range["length"]
    doc = _perform(run, f"flip:length={lo - 1.0}")
    assert doc["links"][0]["in_range"] is False


def test_a_link_left_without_its_parameter_asks_for_the_middle_of_the_range(run):
    doc = _perform(run, "hop")
    assert doc["links"][0]["request"] == {
        "speed": pytest.approx(_mid(run, "hop", "speed"), abs=1e-3)
    }


def test_report_gives_robust_reliability_beside_reliability_for_every_skill(run):
    doc = report.build(run)
    for skill in ("hop", "flip"):
        entry = doc["skills"][skill]
        assert 0.0 <= entry["robust_reliability"] <= 1.0
        assert entry["robust"]["requests"] == ROBUST
        assert entry["reliability"] is not None
    table = report.format_table(doc)
    assert "robust" in table and "from real starts" in table


def test_a_robust_request_performed_by_hand_comes_out_as_it_was_measured(run):
    kept = skill_model.load(run, "hop").robust["trials"]
    assert len(kept) == ROBUST
    trial = kept[0]
    assert trial["links"][0].startswith("hop:speed=") and ",hops=" in trial["links"][0]
    doc = _perform(run, *trial["links"])
    assert doc["success"] == trial["success"]
    assert doc["failure"] == trial["failure"]
    assert (doc["success"] and doc["links"][1]["on_target"]) == trial["on_target"]


def test_a_resumed_run_keeps_its_robust_reliability_without_measuring_again(run, monkeypatch):
    before = {s: skill_model.model_path(run, s).read_text() for s in ("hop", "flip")}

    def measured(*args, **kwargs):
        raise AssertionError("a resume measured a robust reliability again")

    monkeypatch.setattr(robust, "measure", measured)
    config, entries = learning.plan_run(
        run, morphology=None, trials=None, skills=None, seed=None, timestep=None
    )
    learning.learn(run, config, entries, workers=2, robust_requests=ROBUST)
    assert {s: skill_model.model_path(run, s).read_text() for s in before} == before


def test_the_results_page_shows_both_reliabilities_beside_the_papers_ranges(run, tmp_path):
    out = tmp_path / "results.md"
    assert load_script("make_results").main([str(run), "--out", str(out)]) == 0
    page = out.read_text()
    doc = report.build(run)
    hop = doc["skills"]["hop"]
    plain, robust_share = (
        report.share_text(hop["reliability"]),
        report.share_text(hop["robust_reliability"]),
    )
    assert f"| C1, seed {doc['seed']} |" in page and f"({plain} / {robust_share})" in page
    assert "| paper, C1 | 0.5–1.9 |" in page
