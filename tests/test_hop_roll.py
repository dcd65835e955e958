"""The hop-roll on real models: its first trials recover with the latest R fitted before it (the
flip's own, from the flips' landings); a quarter into its explore it fits its own from its rolls'
landings, which the rest of its trials recover with and its model is built from; a resume
replays both; the gallery pictures a logged roll where no box verifies; the reliability
script asks in the paper's ranges."""

from __future__ import annotations

import json

import pytest
from conftest import full_turns_before, learn_small, load_script

from acrocur import learning, recovery, run_models, skill_model
from acrocur.experience_log import connect, model_text, read_batches
from acrocur.skills import make_skill, skill_class

PLAN = dict(skills=["hop", "flip", "hop-roll"], trials=1440)


@pytest.fixture(scope="module")
def hop_roll_run(tmp_path_factory):
    """Hop (288), flip (288), then hop-roll (864 trials)."""
    return learn_small(tmp_path_factory.mktemp("runs") / "hoproll", **PLAN)


def _rolls(run):
    return [
        (s, o)
        for specs, outs in read_batches(run).values()
        for s, o in zip(specs, outs, strict=True)
        if s.skill == "hop-roll"
    ]


def _recovery(run, **kw) -> tuple[str, recovery.RecoveryModel]:
    text = run_models.recovery_path(run, "hop-roll", **kw).read_text()
    return model_text(json.loads(text)), recovery.RecoveryModel.from_dict(json.loads(text))


def test_a_quarter_into_its_explore_the_hop_roll_fits_its_own_recovery(hop_roll_run):
    before_text, before = _recovery(hop_roll_run)
    own_text, own = _recovery(hop_roll_run, own=True)
    rolls = _rolls(hop_roll_run)
    first = own.first_trial
    explore = [s for s, _ in rolls if s.phase == "explore"]
    assert any(s.trial_id < first for s in explore) and any(s.trial_id >= first for s in explore)
    # each trial carries the one R its recovery hops used: the first until its own was fitted
    for s, _ in rolls:
        carried = dict(s.context)["recovery-hop-roll"]
        assert carried == (own_text if s.trial_id >= first else before_text), s.trial_id
    # fitted on the rolls' full-turn landings before it, failed recoveries too, over 5 hops
    turned = full_turns_before(rolls, first)
    assert len(own.trial_ids) >= recovery.MIN_FIT_LANDINGS and set(own.trial_ids) <= turned
    assert own.hops == recovery.RECOVERY_HOPS
    # the R before is the flip's own, taken as it is, not fitted again on the flips' landings
    flip_own = run_models.recovery_path(hop_roll_run, "flip", own=True)
    flip = recovery.RecoveryModel.from_dict(json.loads(flip_own.read_text()))
    assert before.trial_ids == flip.trial_ids and before.held_out == flip.held_out
    assert [a.to_list() for a in before.transitions] == [a.to_list() for a in flip.transitions]
    assert before.first_trial == min(s.trial_id for s, _ in rolls) > flip.first_trial
    # the model answers with successes that recovered with its own R only
    model = skill_model.load(hop_roll_run, "hop-roll")
    assert f"trial_id >= {first}" in model.query
    assert model.points and all(p.trial_id >= first for p in model.points)


def test_later_skills_recover_from_a_roll_with_its_own_recovery_and_its_cases(c1, hop_roll_run):
    own = run_models.recovery_path(hop_roll_run, "hop-roll", own=True)
    met = run_models.recovery_path(hop_roll_run, "hop-roll", met=True)
    assert run_models.trained_recovery_path(hop_roll_run, "hop-roll") == own
    assert run_models.fitted_recovery_path(hop_roll_run, "hop-roll") == met
    # the cases are added to the roll's own R: its transitions where no case is nearer
    with_cases = skill_model.read(met, kind="recovery")
    assert with_cases.transitions == skill_model.read(own, kind="recovery").transitions
    context = dict(run_models.trial_context(hop_roll_run, make_skill("acrobatics", c1), ()))
    assert context["recovery-hop-roll"] == model_text(json.loads(met.read_text()))


def test_a_finished_hop_roll_run_resumes_from_its_log_alone(hop_roll_run):
    """The trials before its own R replay with the R before it, though its own is on disk."""

    def count():
        con = connect(hop_roll_run)
        try:
            return con.execute("SELECT count(*), max(batch) FROM experiences").fetchall()
        finally:
            con.close()

    before = count()
    learn_small(hop_roll_run, **PLAN)
    assert count() == before


def test_a_roll_after_a_repeated_ramp_hop_is_judged_by_its_own_stage():
    """In a chain an action's index runs ahead of its stage's once a ramp hop repeats until its
    gait is reached: the body rule is the stage's of the action, not the stage of that index."""
    from acrocur.action import Action, Piece
    from acrocur.skills.sequence import Sequence, Stage

    roll = Action((Piece(0.1, 1.0, 100.0), Piece(0.0, 0.0, 50.0)))
    stages = [
        Stage("skill", "the hop-roll #1", action=roll, body_contact=True),
        Stage("recover", "recovery hop 1 after hop-roll #1"),
        *Sequence.ramp(1.0, 1, before="hop-roll #2", most=3),
        Stage("gait", "hop 1 before hop-roll #2", speed=1.0),
        Stage("skill", "the hop-roll #2", action=roll, body_contact=True),
    ]
    seq = Sequence(stages, hop=None)
    seq._emitted = [0, 1, 2, 2, 2, 3, 4]  # the ramp hop (stage 2) three times
    allowed = [seq.body_contact_allowed(k) for k in range(len(seq._emitted))]
    assert allowed == [True, False, False, False, False, False, True]


def test_the_gallery_shows_a_hop_roll_with_no_verified_box(c1, hop_roll_run, tmp_path):
    """scripts/make_gallery.py replays the logged success nearest the middle of the paper's
    ranges where the model verified no box, so every skill has its picture."""
    lines = load_script("make_gallery")._nearest_the_paper(hop_roll_run, c1, tmp_path, "hop-roll")
    (picture,) = tmp_path.glob("hop-roll-nearest-the-paper-trial-*.png")
    assert picture.stat().st_size > 0 and any(picture.name in line for line in lines)
    shown = int(picture.stem.rsplit("-", 1)[1])
    paper = make_skill("hop-roll", c1).paper_range

    def distance(s, o):
        values = {"speed": s.init["speed"], **o.achieved}
        return sum(((values[k] - (lo + hi) / 2) / (hi - lo)) ** 2 for k, (lo, hi) in paper.items())

    rolls = {s.trial_id: distance(s, o) for s, o in _rolls(hop_roll_run) if o.success}
    assert rolls[shown] == min(rolls.values())


@pytest.mark.parametrize("skill", ["hop", "hop-roll"])
def test_reliability_over_the_paper_ranges_judges_every_parameter(hop_roll_run, skill, capsys):
    """scripts/probes/query_reliability.py --paper asks inside the paper's ranges, whatever box the
    model verified, and a hop-roll's hop speed (the one it was run from) is judged too."""
    reliability = load_script("query_reliability")
    assert reliability.main([str(hop_roll_run), skill, "--n", "5", "--paper"]) == 0
    doc = json.loads(capsys.readouterr().out)
    paper = skill_class(skill).paper_range
    assert doc["range"] == {k: list(v) for k, v in paper.items()}
    for r in doc["results"]:
        request = r["request"]
        assert all(lo <= request[k] <= hi for k, (lo, hi) in paper.items())
        out = learning.query(hop_roll_run, skill, request, simulate=True)["outcome"]
        on_target = out["success"] and all(
            abs(out[k] - request[k]) <= 0.1 * (hi - lo) + 1e-9 for k, (lo, hi) in paper.items()
        )
        assert r["on_target"] == on_target and r["success"] == out["success"]
    assert doc["ok"] == sum(r["on_target"] for r in doc["results"])
    if skill == "hop-roll":
        bands = [tuple(map(int, v.split("/"))) for v in doc["by_speed"].values()]
        assert sum(n for _, n in bands) == 5 and sum(a for a, _ in bands) == doc["ok"]


def test_a_hop_rolls_box_leaves_out_its_height_which_follows_its_length(c1):
    """Rolls on a curve in length × height (a C1 roll's height comes with its length): no box
    of real width in both is covered, so the hop-roll's box spans speed and length alone, the
    whole of their span; judged in all three, the box asked in is a sliver."""
    import numpy as np

    from acrocur.action import Action, Piece
    from acrocur.phases.generalize_nearest import Candidate, GeneralizeNearest
    from acrocur.skills.hop_roll import HopRoll

    action = Action((Piece(0.1, 0.2, 50.0), Piece(0.0, 0.5, 40.0)))
    rng = np.random.default_rng(5)
    speed, length = rng.uniform(0.6, 1.6, 3000), rng.uniform(0.0, 1.5, 3000)
    height = 1.6 - 0.3 * length + rng.normal(0.0, 0.005, 3000)
    candidates = [
        Candidate(i, action, tuple(map(float, v)), 0.0)
        for i, v in enumerate(zip(speed, length, height, strict=True))
    ]
    roll = GeneralizeNearest(make_skill("hop-roll", c1), seed=(0,), budget=1, candidates=candidates)
    assert roll.model.free == ("height",) and set(roll.box) == {"speed", "length"}
    assert roll.box["length"][1] - roll.box["length"][0] > 1.4
    assert roll.box["speed"][1] - roll.box["speed"][0] > 0.9

    class BothAsked(HopRoll):
        follows = ()

    both = GeneralizeNearest(BothAsked(c1), seed=(0,), budget=1, candidates=candidates)
    assert set(both.box) == {"speed", "length", "height"}
    assert both.box["length"][1] - both.box["length"][0] < 0.5


def test_a_hop_roll_is_asked_for_its_speed_and_length_and_says_its_height(hop_roll_run):
    """The model's validation asked no height, a query needs none (one given is weighed, not
    verified), and the answer, the report and the outcome say what the height came to."""
    model = skill_model.load(hop_roll_run, "hop-roll")
    assert model.free == ("height",) and model.answers == ("speed", "length")
    con = connect(hop_roll_run)
    asked = con.sql(
        "SELECT count(req_length), count(req_height) FROM experiences"
        " WHERE skill = 'hop-roll' AND phase = 'generalize'"
    ).fetchall()[0]
    assert asked[0] > 0 and asked[1] == 0
    if model.verified is not None:
        assert set(model.verified) == {"speed", "length"}
        lo, hi = model.validation["follows"]["height"]
        assert lo <= hi
    # a point that held from every real start it was qualified from: asked for its own values,
    # no other point is nearer (a point that fell may give way to a near one that held)
    point = next(p for p in model.points[len(model.points) // 2 :] + model.points if not p.fell)
    speed, length, height = point.values
    answer = learning.query(hop_roll_run, "hop-roll", {"speed": speed, "length": length})
    assert answer["follows"] == ["height"] and answer["action"] == point.action.to_list()
    assert answer["approach"] == {"speed": speed}
    weighed = learning.query(
        hop_roll_run,
        "hop-roll",
        {"speed": speed, "length": length, "height": height},
        simulate=True,
    )
    assert weighed["action"] == point.action.to_list()
    assert weighed["outcome"]["height"] == pytest.approx(height, abs=1e-9)
    with pytest.raises(learning.RunError, match="needs --length"):
        learning.query(hop_roll_run, "hop-roll", {"speed": speed, "height": height})
    from acrocur import report

    entry = report.build(hop_roll_run)["skills"]["hop-roll"]
    assert set(entry["follows"]) == {"height"}


def test_the_outcome_spread_runs_small_changes_of_logged_rolls_again(hop_roll_run, capsys):
    """scripts/probes/outcome_spread.py takes explore successes from the hop speeds asked, evenly by
    trial id, and reads the spread of their changes' outcomes; a skill not done from a hop is
    refused by name."""
    spread = load_script("outcome_spread")
    rolls = [(s, o) for s, o in _rolls(hop_roll_run) if s.phase == "explore" and o.success]
    assert (
        spread.main([str(hop_roll_run), "hop-roll", "--points", "2", "--changes", "3", "--json"])
        == 0
    )
    doc = json.loads(capsys.readouterr().out)
    logged = {s.trial_id: o for s, o in rolls}
    assert len(doc["successes"]) == min(2, len(rolls))
    for row in doc["successes"]:
        out = logged[row["trial_id"]]
        assert (row["length"], row["height"]) == (out.achieved["length"], out.achieved["height"])
        assert 0 <= row["succeeded"] <= 3
        if row["ratio"] is not None:
            assert 0.0 <= row["ratio"] <= 1.0 and len(row["singular"]) == 2
    with pytest.raises(SystemExit):
        spread.main([str(hop_roll_run), "flip"])
    assert "one done from a hop" in capsys.readouterr().err


def test_an_achieve_still_searching_a_share_in_fits_its_own_recovery_there(tmp_path, monkeypatch):
    """With the share at 15 % and 4 full-turn landings enough, the hop-roll's achieve is still
    searching when the share comes (on seed 5 its achieve runs 96 trials, and its own R is
    fitted after 49 of its 300; on seed 3 the achieve succeeds in 32): its own R is fitted there
    from its full-turn landings, the rest of the achieve and the whole explore recover with it,
    and none is fitted again. Hop and flip have the fixture's 288 trials each."""
    from acrocur.skills.hop_roll import HopRoll

    monkeypatch.setattr(HopRoll, "refits_recovery_at", 0.15)
    monkeypatch.setattr(recovery, "MIN_FIT_LANDINGS", 4)
    plan = tmp_path / "curriculum.toml"
    plan.write_text(
        '[[skill]]\nname = "hop"\nshare = 288\n'
        '[[skill]]\nname = "flip"\nuses = ["hop"]\nshare = 288\n'
        '[[skill]]\nname = "hop-roll"\nuses = ["hop"]\nshare = 300\n'
    )
    run = learn_small(tmp_path / "early", skills=None, trials=876, seed=5, curriculum=plan)
    own_text, own = _recovery(run, own=True)
    rolls = _rolls(run)
    assert len(rolls) == 300
    achieve = [s for s, _ in rolls if s.phase == "achieve"]
    first = own.first_trial
    assert achieve[0].trial_id < first <= achieve[-1].trial_id
    for s, _ in rolls:
        carried = dict(s.context)["recovery-hop-roll"]
        assert (carried == own_text) == (s.trial_id >= first), s.trial_id
    assert set(own.trial_ids) <= full_turns_before(rolls, first)
    assert len(own.trial_ids) >= recovery.MIN_FIT_LANDINGS
