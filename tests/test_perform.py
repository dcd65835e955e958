"""acrocur perform: links in one simulation from rest, logged, replayable; robust reliability."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROBUST, load_script

from acrocur import (
    gaits,
    learning,
    perform,
    performed_range,
    recovery_cases,
    replay,
    report,
    robust,
    run_folder,
    run_models,
    skill_model,
)
from acrocur.action import Action, Piece
from acrocur.cli import cli
from acrocur.curriculum import CASES_SEED
from acrocur.experience_log import CONTEXTS, fetch
from acrocur.physics import FigureState
from acrocur.recovery import Case, RecoveryModel
from acrocur.runner import SerialRunner
from acrocur.skills import make_skill
from acrocur.skills.acrobatics import HOLD_HOPS, RAMP_HOPS
from acrocur.skills.perform import RUN_UP, perform_stages


@pytest.fixture
def run(hop_and_flip_run):
    """conftest's hop and flip run, their robust reliability measured."""
    return hop_and_flip_run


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
    kept = ("hop", "flip", "recovery-flip-met")  # and the flip's recovery cases, fitted once
    before = {s: skill_model.model_path(run, s).read_text() for s in kept}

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


# --- hop's performed range (performed_range.py) -----------------------------------------------


def test_hops_range_is_the_speeds_performs_reach_and_hop_on_from(run):
    hop = skill_model.load(run, "hop")
    fastest = skill_model.read(skill_model.model_path(run, run_models.GAITS), "gaits").speeds[-1]
    lo, top = hop.verified
    performed = hop.performed
    assert performed["requests"] == performed_range.REQUESTS and performed["seed"][-1] == 9
    low, high = performed["range"]  # of the speeds asked: the model's and the gaits' together
    assert lo <= low < high <= max(top, fastest)
    # performs, the robust requests and the report take it; the model's answers keep theirs
    assert hop.range == {"speed": [low, high]} and hop.verified == (lo, top)
    doc = report.build(run)
    entry = doc["skills"]["hop"]
    assert entry["range"] == hop.range and entry["verified"] == {"speed": [lo, top]}
    assert f"its actions {lo:.2f}–{top:.2f}" in report.format_table(doc)
    query = learning.query(run, "hop", {"speed": top + 0.01})
    assert query["range"] == {"speed": [lo, top]} and query["in_range"] is False
    assert query["performed"] == hop.range  # and the CLI says a perform holds it
    drawn = robust.draw("hop", {"hop": hop}, np.random.default_rng(0), n=200)
    asked = [float(links[-1].split("=")[1]) for links in drawn]
    assert all(low <= v <= high for v in asked)
    # a speed in it comes on target from rest, and one after it, as the range was verified
    speeds = (low + 0.3 * (high - low), low + 0.7 * (high - low))
    skills = perform.run_skills(run, {"hop"})
    links = [f"hop:speed={v!r}" for v in speeds]
    chain = perform.resolve(perform.parse(links), skills.models)
    assert chain[0]["in_range"] and chain[1]["in_range"]
    doc = run_folder.read(run)
    runner = SerialRunner(run_folder.stored_morphology(doc), doc["timestep"])
    (outcome,) = runner.run([perform.spec_of(chain, skills)])
    assert performed_range.on_target(outcome, *speeds)


def test_a_faster_hop_from_rest_runs_up_at_the_models_top_then_ramps_on_the_gait():
    def stages(speed):
        chain = [{"skill": "hop", "request": {"speed": speed}, "hops": 5}]
        made, _ = perform_stages(chain, {}, on_gait=True, run_up_top=1.2)
        return [(s.kind, s.speed) for s in made]

    fast = stages(1.6)
    assert fast[:RUN_UP] == [("hop", 1.2)] * RUN_UP
    assert fast[RUN_UP : RUN_UP + HOLD_HOPS] == [("gait", 1.2)] * HOLD_HOPS
    assert fast[RUN_UP + HOLD_HOPS : -5] == [("ramp", 1.6)] * RAMP_HOPS
    assert fast[-5:] == [("gait", 1.6)] * 5
    # a speed the model's own hops reach runs up at it and hops on its gait, as before
    assert stages(0.8) == [("hop", 0.8)] * RUN_UP + [("gait", 0.8)] * 5


# --- the recovery's cases (recovery_cases.py) ------------------------------------------------


def _landing(pitch: float, vx: float) -> FigureState:
    """A landing state of that pitch (rad) and forward speed (m/s)."""
    q, v = (0.0, 0.5, pitch, 0.3), (vx, -1.0, 2.0, 0.0)
    return FigureState(0.0, q, v, 0.0, 0.5, vx, -1.0, 0.0, pitch, 0.3)


def test_a_landing_takes_the_transitions_of_its_nearest_case_and_without_cases_the_rs_own():
    library = gaits.GaitLibrary([1.0], [[0.0] * 6], [[0.0] * 8], [[[0.0] * 6] * 8], 1.0)
    own, slow, fast = (
        (Action((Piece(0.1, t, 100.0), Piece(0.1, t, 100.0), Piece(0.0, t, 100.0))),) * 2
        for t in (0.0, 0.1, 0.2)
    )
    near_slow, near_fast = _landing(2 * math.pi + 0.1, 0.5), _landing(2 * math.pi - 0.1, 2.0)
    cases = [
        Case(tuple(gaits.landing_vector(s)), moves)
        for s, moves in ((near_slow, slow), (near_fast, fast))
    ]
    model = RecoveryModel(list(own), library, 1.0, cases=cases)
    assert tuple(model.transitions_for(_landing(2 * math.pi + 0.05, 0.7))) == slow
    assert tuple(model.transitions_for(_landing(2 * math.pi, 1.8))) == fast
    assert RecoveryModel.from_dict(json.loads(json.dumps(model.to_dict()))).cases == cases
    assert tuple(RecoveryModel(list(own), library, 1.0).transitions_for(near_fast)) == own


def test_a_learned_flip_fits_cases_from_the_landings_its_requests_make_and_performs_use_them(run):
    met = run_models.recovery_path(run, "flip", met=True)
    fitted = skill_model.read(met, kind="recovery")
    trained = skill_model.read(run_models.trained_recovery_path(run, "flip"), kind="recovery")
    check = fitted.cases_check
    assert check["landings"] > 0 and check["kept"] == bool(fitted.cases)
    if check["kept"]:
        assert check["recovered_by_cases"] > check["recovered_by_transitions"]
    # the cases are added to the R the flip's trials recovered with, nothing else of it changes
    assert fitted.transitions == trained.transitions and fitted.gaits == trained.gaits
    context = dict(perform.run_skills(run, {"flip"}).context)
    assert json.loads(context["recovery-flip"]) == json.loads(met.read_text())
    # the flip's own trials carried the R without cases
    digests = fetch(run, "SELECT DISTINCT context FROM experiences WHERE skill = 'flip'")
    carried = [json.loads((run / CONTEXTS / f"{d}.json").read_text()) for (d,) in digests]
    assert carried and all("cases" not in c.get("recovery-flip", {}) for c in carried)


def test_the_cases_come_out_the_same_on_one_worker_as_on_two(run):
    met = run_models.recovery_path(run, "flip", met=True)
    stored = json.loads(met.read_text())
    doc = run_folder.read(run)
    runner = SerialRunner(run_folder.stored_morphology(doc), doc["timestep"])
    seed = (doc["seed"], 1, CASES_SEED)  # the flip is the run's second skill
    # the fixture's 480 trials split evenly between hop and flip: 240 of flip
    landings = recovery_cases.met_landings(
        run, "flip", runner, seed=seed, n=recovery_cases.landings_for(240)
    )
    trained = skill_model.read(run_models.trained_recovery_path(run, "flip"), kind="recovery")
    space = make_skill("hop", run_folder.stored_morphology(doc)).space
    again = recovery_cases.fit(runner, trained, space, landings, seed=seed).to_dict()
    assert again["cases_check"] == {k: v for k, v in stored["cases_check"].items() if k != "model"}
    assert again.get("cases") == stored.get("cases")


def test_a_case_is_solved_to_stand_from_the_landings_about_its_own(run):
    doc = run_folder.read(run)
    morph = run_folder.stored_morphology(doc)
    runner = SerialRunner(morph, doc["timestep"])
    sim = runner.evaluator.sim
    landings = recovery_cases.met_landings(run, "flip", runner, seed=(doc["seed"], 1, 99), n=12)
    assert landings
    landing = landings[0]
    around = recovery_cases.nearby(sim, landing, recovery_cases.NEARBY, (3, 1))
    # about a fifth of a scale off on each axis, the sole where it was, the same from the seed
    e = gaits.landing_vector(landing)
    assert (
        0.1
        < float(np.std([(gaits.landing_vector(s) - e) / gaits.STATE_SCALE for s in around]))
        < 0.3
    )

    def sole_z(state: FigureState) -> float:
        sim.reset(np.array(state.qpos), np.array(state.qvel))
        return float(sim.physics.data.site_xpos[gaits.sole_ids(sim), 2].min())

    assert all(sole_z(s) == pytest.approx(sole_z(landing), abs=1e-9) for s in around)
    assert [gaits.landing_vector(s).tolist() for s in around] == [
        gaits.landing_vector(s).tolist()
        for s in recovery_cases.nearby(sim, landing, recovery_cases.NEARBY, (3, 1))
    ]
    trained = skill_model.read(run_models.trained_recovery_path(run, "flip"), kind="recovery")
    space = make_skill("hop", morph).space
    goal = recovery_cases.HOPS + 1

    def nearby_stood(model: RecoveryModel) -> float:
        return float(np.mean([recovery_cases.stands(sim, model, s) for s in around]))

    moves = recovery_cases._solve(sim, (trained.to_dict(), space, landing, (3,)))
    assert moves is not None
    solved = dataclasses.replace(trained, transitions=[Action.from_list(a) for a in moves])
    assert recovery_cases.stands(sim, solved, landing) >= goal
    # of what stands from the landing, the solve keeps what stands most from those about it
    if recovery_cases.stands(sim, trained, landing) >= goal:
        assert nearby_stood(solved) >= nearby_stood(trained)
