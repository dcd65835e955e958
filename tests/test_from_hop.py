"""Hop-flip, hop-roll and acrobatics: the trial's stages, the nearest-success model, the chain,
all on the real MuJoCo, a real log and real DuckDB."""

from __future__ import annotations

import itertools
import json
import math
import shutil

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import tomli_w
from conftest import HOP_FLIP_PLAN, full_turns_before, learn_small, load_script

from acrocur import learning, report, run_folder, skill_model
from acrocur.action import Action, Piece
from acrocur.curriculum_plan import DEFAULT_PLAN, load_plan, split_budget
from acrocur.experience_log import batch_files, fetch, read_trial
from acrocur.mjcf import DEFAULT_TIMESTEP
from acrocur.phases.generalize_nearest import (
    BOX_TOLERANCE,
    CUTS,
    MIN_INSIDE,
    _best_box,
    _inside,
    _judged,
)
from acrocur.recovery import RECOVERY_HOPS
from acrocur.run_folder import RunError
from acrocur.run_models import trial_context
from acrocur.simulator import Simulator
from acrocur.skill_model import ChainReliability, NearestModel, Point
from acrocur.skills import make_skill
from acrocur.skills.from_hop import PRE_HOPS
from acrocur.skills.sequence import LEANING
from acrocur.trial import TrialSpec


def test_the_default_curriculum_is_the_papers_order_and_split():
    plan = load_plan(DEFAULT_PLAN)
    assert [e.name for e in plan] == ["hop", "flip", "hop-flip", "hop-roll", "acrobatics"]
    assert split_budget(plan, 20_000) == {
        "hop": 2000,
        "flip": 2000,
        "hop-flip": 8000,
        "hop-roll": 6000,
        "acrobatics": 2000,
    }
    assert learning.DEFAULT_TRIALS == 20_000


def test_hop_flip_starts_from_the_flip_at_the_slowest_hop_and_moves_its_speed(
    hop_flip_skill_run,
):
    run = hop_flip_skill_run
    flip = skill_model.load(run, "flip")
    hop = skill_model.load(run, "hop")
    ((first_batch,),) = fetch(run, "SELECT min(batch) FROM experiences WHERE skill = 'hop-flip'")
    tried = fetch(
        run,
        f"SELECT DISTINCT init_speed FROM experiences WHERE batch = {first_batch}",
    )
    # the achieve phase's first batch: all from the slowest hop, on the slowest gait it has
    recovery = json.loads((run / "models" / "recovery-hop-flip.json").read_text())
    slowest = max(hop.verified[0], recovery["gaits"]["speeds"][0])
    assert tried == [(slowest,)]
    ((n_first,),) = fetch(run, f"SELECT count(*) FROM experiences WHERE batch = {first_batch}")
    assert n_first == len(flip.anchors)  # every flip anchor is tried
    ((lo, hi),) = fetch(
        run, "SELECT min(init_speed), max(init_speed) FROM experiences WHERE skill = 'hop-flip'"
    )
    assert hop.verified[0] <= lo < hi <= hop.verified[1]  # explore varies the hop speed
    ((n,),) = fetch(
        run,
        "SELECT count(*) FROM experiences WHERE skill = 'hop-flip' AND success "
        "AND (length IS NULL OR height IS NULL OR measures['speed'] != init_speed)",
    )
    assert n == 0  # every success measures its length and height, and the speed it was asked


def test_a_hop_flip_failure_names_its_stage_and_the_hops_before_come_first(hop_flip_skill_run):
    rows = fetch(
        hop_flip_skill_run,
        "SELECT failure, landings FROM experiences WHERE skill = 'hop-flip' AND NOT success",
    )
    assert rows
    for failure, landings in rows:
        where = failure.split(" in ", 1)[1]
        if where.startswith("hop "):
            assert landings == int(where.split()[1]) - 1 < PRE_HOPS
        elif where == "the hop-flip":
            # it fell in the flip, or landed without turning fully
            assert landings == PRE_HOPS + failure.startswith("no full turn")
        elif failure.startswith(LEANING):
            # every recovery hop landed, the last leaving the figure leaning over
            assert where == f"recovery hop {RECOVERY_HOPS}"
            assert landings == PRE_HOPS + 1 + RECOVERY_HOPS
        else:
            assert where.startswith("recovery hop ")
            assert landings == PRE_HOPS + int(where.split()[2])


def test_hop_flip_trials_replay_bit_for_bit_from_the_log(hop_flip_skill_run):
    from acrocur import replay

    ids = fetch(
        hop_flip_skill_run,
        "SELECT trial_id FROM experiences WHERE skill = 'hop-flip' ORDER BY trial_id DESC LIMIT 6",
    )
    for (tid,) in ids:
        result = replay.replay(hop_flip_skill_run, tid)
        assert result.difference is None, result.difference


def test_the_report_gives_hop_flip_its_phases_and_three_parameters(hop_flip_skill_run):
    doc = report.build(hop_flip_skill_run)
    entry = doc["skills"]["hop-flip"]
    assert sum(entry["trials"].values()) == entry["total"] == 960
    assert set(entry["trials"]) == {"achieve", "explore", "generalize"}
    assert entry["paper"] == {"speed": [0.5, 1.9], "length": [1.2, 2.3], "height": [1.5, 1.7]}
    model = skill_model.load(hop_flip_skill_run, "hop-flip")
    assert isinstance(model, NearestModel) and model.params == ("speed", "length", "height")
    assert entry["range"] == (model.range or {})  # empty where no box reached the bar


def test_a_hop_flip_query_answers_speed_and_length_and_weighs_a_height(hop_flip_skill_run):
    answer = learning.query(
        hop_flip_skill_run,
        "hop-flip",
        {"speed": 0.4, "length": 1.6, "height": 1.4},
        simulate=True,
    )
    assert answer["request"] == {"speed": 0.4, "length": 1.6, "height": 1.4}
    model = skill_model.load(hop_flip_skill_run, "hop-flip")
    assert answer["action"] == model.nearest(answer["request"]).action.to_list()
    assert set(answer["outcome"]) >= {"success", "speed", "failure"}
    # run from the nearest learned approach, not the asked speed: the outcome says which
    point = model.nearest(answer["request"])
    assert answer["approach"] == {"speed": point.values[0]}
    assert answer["outcome"]["speed"] == point.values[0]
    # its height follows from its length: a query may leave it out, not the length
    assert model.free == ("height",) and model.answers == ("speed", "length")
    unweighed = learning.query(hop_flip_skill_run, "hop-flip", {"speed": 0.4, "length": 1.6})
    assert unweighed["follows"] == ["height"]
    with pytest.raises(RunError, match="needs --length"):
        learning.query(hop_flip_skill_run, "hop-flip", {"speed": 1.0, "height": 1.6})


def test_the_nearest_model_answers_a_stored_success_exactly_and_round_trips():
    def action(theta):
        return Action((Piece(0.1, theta, 50.0), Piece(0.0, 0.5, 40.0)))

    points = [
        Point((1.0, 1.5, 1.6), action(0.1), 10),
        Point((1.0, 2.0, 1.6), action(0.2), 11),
        Point((1.5, 1.5, 1.62), action(0.3), 12),
    ]
    m = NearestModel(
        "hop-flip",
        ("speed", "length", "height"),
        {"speed": 0.14, "length": 0.11, "height": 0.02},
        points,
        verified={"speed": (1.0, 1.5), "length": (1.5, 2.0), "height": (1.6, 1.62)},
    )
    assert m.answer({"speed": 1.0, "length": 2.0, "height": 1.6}) == action(0.2)
    assert m.answer({"speed": 1.4, "length": 1.55, "height": 1.61}) == action(0.3)
    assert m.covers({"speed": 1.2, "length": 1.7, "height": 1.61})
    assert not m.covers({"speed": 1.2, "length": 2.1, "height": 1.61})
    again = skill_model.model_from_dict(json.loads(json.dumps(m.to_dict())))
    assert again.to_dict() == m.to_dict()


def test_the_verified_box_is_the_best_the_validation_supports():
    """The box search over real-looking validation results: successes only where length ≤ 2."""
    rng = np.random.default_rng(0)
    x = rng.uniform([0.5, 1.0, 1.4], [1.5, 3.0, 1.8], size=(600, 3))
    ok = x[:, 1] <= 2.0
    paper = {"speed": (0.5, 1.9), "length": (1.2, 2.3), "height": (1.5, 1.7)}
    box = _best_box(x, ok, ("speed", "length", "height"), paper, 0.9)
    assert 1.7 < box["length"][1] <= 2.0 + 0.3
    assert box["speed"][1] - box["speed"][0] > 0.8  # the other parameters keep their width
    inside = ok[_inside(x, box, ("speed", "length", "height"))]
    assert inside.mean() >= 0.9


def test_the_box_that_covers_most_of_the_papers_beats_a_wider_one_beside_it():
    """Rolls succeed at every height where they are short of the paper's 0.5 m, and at low
    heights only where they are long: the widest box (short rolls, every height) holds none of
    the paper's lengths, so the box chosen spans every length at the low heights."""
    rng = np.random.default_rng(0)
    x = rng.uniform([-2.0, 1.2], [2.0, 1.5], size=(2000, 2))
    ok = (x[:, 0] < 0.5) | (x[:, 1] <= 1.3)
    paper = {"length": (0.5, 2.0), "height": (1.2, 1.5)}
    box = _best_box(x, ok, ("length", "height"), paper, 0.9)
    assert box["length"][1] > 1.9 and box["height"][1] < 1.35
    inside = _inside(x, box, ("length", "height"))
    assert ok[inside].mean() >= 0.9
    # a wider box qualifies too, short rolls at every height, but holds none of the paper's
    wide = {"length": (-2.0, 0.5), "height": (1.2, 1.5)}
    assert ok[_inside(x, wide, ("length", "height"))].mean() >= 0.9
    volume = lambda b: np.prod([(b[k][1] - b[k][0]) / np.ptp(paper[k]) for k in b])  # noqa: E731
    assert volume(wide) > volume(box)


def test_a_verified_box_judges_its_requests_within_a_tenth_of_its_own_width():
    """Every request succeeds, 0.03 m off in height: a box is verified only where that is within
    10 % of its height's width (spec §9), so 0.3 m at least; 0.05 m off needs 0.5 m, more than
    the 0.4 m asked in, and nothing is verified."""
    rng = np.random.default_rng(0)
    params = ("speed", "length", "height")
    x = rng.uniform([0.5, 1.0, 1.4], [1.5, 3.0, 1.8], size=(600, 3))
    paper = {"speed": (0.5, 1.9), "length": (1.2, 2.3), "height": (1.5, 1.7)}
    success = np.ones(len(x), dtype=bool)
    errors = np.zeros_like(x)
    errors[:, 2] = 0.03
    box = _best_box(x, success, params, paper, 0.9, errors=errors)
    assert box["height"][1] - box["height"][0] >= 0.3
    assert _judged(success, errors, box, params)[_inside(x, box, params)].mean() >= 0.9
    errors[:, 2] = 0.05
    assert _best_box(x, success, params, paper, 0.9, errors=errors) is None


def _best_box_by_loop(x, ok, params, paper, share, errors, min_inside):
    """The box search written as the plain loop over every box: most of the paper's box first,
    then widest, ties to the earliest in product order."""
    per_dim = []
    for i in range(len(params)):
        cuts = np.unique(np.quantile(x[:, i], np.linspace(0, 1, CUTS)))
        per_dim.append(list(itertools.combinations(cuts, 2)))
    units = [np.ptp(paper[k]) for k in params]
    best, best_rank = None, (-1.0, -1.0)
    for combo in itertools.product(*per_dim):
        overlap = 1.0
        for k, u, (a, b) in zip(params, units, combo, strict=True):
            overlap *= max(0.0, min(b, paper[k][1]) - max(a, paper[k][0])) / u
        volume = float(np.prod([(b - a) / u for u, (a, b) in zip(units, combo, strict=True)]))
        rank = (overlap, volume)
        inside = np.logical_and.reduce(
            [(x[:, i] >= a) & (x[:, i] <= b) for i, (a, b) in enumerate(combo)]
        )
        width = np.array([b - a for a, b in combo])
        good = ok & (errors <= BOX_TOLERANCE * width + 1e-12).all(axis=1)
        n = inside.sum()
        if rank > best_rank and n >= min_inside and good[inside].sum() >= share * n:
            best, best_rank = combo, rank
    return None if best is None else dict(zip(params, best, strict=True))


def test_a_verified_box_needs_the_points_to_bear_out_its_trials():
    """Every trial in the box succeeds on target, but of many more requests judged from the
    points a quarter land off target: the box is not verified, where with them on target it
    is."""
    rng = np.random.default_rng(5)
    params = ("speed", "length", "height")
    paper = {"speed": (0.5, 1.9), "length": (1.2, 2.3), "height": (1.5, 1.7)}
    x = rng.uniform([0.5, 1.2, 1.5], [1.9, 2.3, 1.7], size=(60, 3))
    success, errors = np.ones(len(x), dtype=bool), np.zeros_like(x)
    many = rng.uniform([0.5, 1.2, 1.5], [1.9, 2.3, 1.7], size=(4000, 3))
    off = np.zeros_like(many)
    off[rng.random(len(many)) < 0.25, 1] = 1.0  # a metre off in length
    verified = _best_box(x, success, params, paper, 0.9, errors=errors, min_inside=40)
    assert verified is not None
    assert (
        _best_box(x, success, params, paper, 0.9, errors=errors, min_inside=40, also=(many, off))
        is None
    )
    on = np.zeros_like(many)
    assert (
        _best_box(x, success, params, paper, 0.9, errors=errors, min_inside=40, also=(many, on))
        == verified
    )


def test_the_box_search_finds_what_a_loop_over_every_box_finds():
    """The search judges boxes many at a time, best first; it must give the loop's answer, ties
    included (values on a coarse grid give boxes of equal volume), or none as it does."""
    rng = np.random.default_rng(3)
    params = ("length", "height")
    paper = {"length": (1.2, 2.3), "height": (1.5, 1.7)}
    answers = []
    for case in range(12):
        x = rng.uniform([1.0, 1.3], [2.5, 1.8], size=(int(rng.integers(40, 400)), 2))
        if case % 3 == 0:
            x = np.round(x, 1)
        ok = rng.random(len(x)) < rng.uniform(0.6, 1.0)
        errors = np.abs(rng.normal(0.0, rng.uniform(0.005, 0.1), size=x.shape))
        share, min_inside = float(rng.choice([0.5, 0.9])), int(rng.choice([20, 40]))
        box = _best_box(x, ok, params, paper, share, errors=errors, min_inside=min_inside)
        assert box == _best_box_by_loop(x, ok, params, paper, share, errors, min_inside)
        answers.append(box is None)
    assert 0 < sum(answers) < len(answers)  # both kinds of answer were compared
    # A grid cut at eighths, failing along length 0.5: the widest boxes are the two of equal
    # volume either side of it, and the first of them in product order is the answer.
    g = np.linspace(0.0, 1.0, 17)
    x = np.array([(a, b) for a in g for b in g])
    ok, errors = x[:, 0] != 0.5, np.zeros_like(x)
    unit = {"length": (0.0, 1.0), "height": (0.0, 1.0)}
    box = _best_box(x, ok, params, unit, 1.0, errors=errors)
    assert box == _best_box_by_loop(x, ok, params, unit, 1.0, errors, MIN_INSIDE)
    assert box == {"length": (0.0, 0.375), "height": (0.0, 1.0)}


def test_an_acrobatics_chain_runs_its_stages_and_its_row_keeps_the_chain(
    c1, hop_flip_skill_run, tmp_path
):
    """A chain of a flip from rest and a hop-flip (a success from the log), through the log."""
    from acrocur.experience_log import ExperienceLog

    run = hop_flip_skill_run
    ((tid,),) = fetch(
        run, "SELECT min(trial_id) FROM experiences WHERE skill = 'hop-flip' AND success"
    )
    hf, _, _ = read_trial(run, tid)
    flip = skill_model.load(run, "flip")
    acro = make_skill("acrobatics", c1)
    length = sum(flip.verified) / 2
    chain = [
        {
            "skill": "flip",
            "init": {},
            "request": {"length": length},
            "action": flip.action_for(length).to_list(),
        },
        {
            "skill": "hop-flip",
            "init": dict(hf.init),
            "request": {"length": 1.5, "height": 1.5},
            "action": hf.action.to_list(),
        },
    ]
    spec = TrialSpec(
        0,
        "acrobatics",
        "chains",
        flip.action_for(length),
        context=trial_context(run, acro, acro.carried),
        chain=acro.chain_text(chain),
    )
    # the chain carries its own actions: of the models, hop's and the chained skills' R only
    assert [n for n, _ in spec.context] == ["hop", "recovery-flip", "recovery-hop-flip"]
    out = acro.run_trial(Simulator(c1, timestep=DEFAULT_TIMESTEP), spec)
    assert out.achieved["skills"] == 2
    assert out.achieved["landed"] >= 1 and "length_1" in out.achieved  # the flip from rest
    if not out.success:
        assert out.failure.endswith(("flip #1", "hop-flip #2"))
    log = ExperienceLog(
        tmp_path, run_id="t", morphology="C1", digest="d", seed=0, timestep=DEFAULT_TIMESTEP
    )
    log.append(0, "acrobatics", [spec], [out])
    stored, stored_out, _ = read_trial(tmp_path, 0)
    assert stored.chain == spec.chain and stored_out.failure == out.failure


def test_an_acrobatics_query_without_a_verified_skill_to_chain_is_refused(
    hop_flip_skill_run, tmp_path
):
    # hop-roll was not learned here; a copy of the run whose hop-flip verified no box has
    # nothing to chain, and the refusal names both
    run = tmp_path / "run"
    shutil.copytree(hop_flip_skill_run, run)
    model = skill_model.load(run, "hop-flip")
    model.verified, model.reliability = None, 0.0
    skill_model.save(run, model)
    with pytest.raises(RunError, match="no hop-flip or hop-roll model with a verified range"):
        learning.query_chain(run, 5)
    with pytest.raises(RunError, match="--seed"):
        learning.query_chain(run, None)
    # planned with hop-roll and acrobatics, the report names what acrobatics lacks: not hop
    # and flip, which verified ranges
    _plan_also(run, ["hop-roll", "acrobatics"])
    acrobatics = report.build(run)["skills"]["acrobatics"]
    assert acrobatics["status"] == "not attempted: needs hop-flip or hop-roll"


def _plan_also(run, skills: list[str]) -> None:
    """Make ``run`` one that planned ``skills`` too, as if it stopped before them: its
    run.toml lists them, and its id and its rows' are of that plan."""
    doc = run_folder.read(run)
    doc["skills"] = [*doc["skills"], *skills]
    body = doc["morphology"]["digest"]
    plan = doc.get("curriculum", [])
    doc["run_id"] = run_folder.identity(
        body, doc["seed"], doc["timestep"], doc["rounds"][0], doc["skills"], plan
    )
    (run / run_folder.RUN_TOML).write_text(tomli_w.dumps(doc))
    for path in batch_files(run):  # the experiences: landings carry no run id
        rows = pq.read_table(path)
        ids = pa.array([doc["run_id"]] * len(rows))
        pq.write_table(rows.set_column(rows.schema.get_field_index("run_id"), "run_id", ids), path)


def test_a_finished_hop_flip_run_resumes_from_its_log_alone(hop_flip_skill_run):
    """Every phase (the ladder, the nearest model's validation) replays from the logged batches
    to the same asks: learning again adds no trial and finds no difference."""
    before = fetch(hop_flip_skill_run, "SELECT count(*), max(batch) FROM experiences")
    learn_small(hop_flip_skill_run, **HOP_FLIP_PLAN)
    assert fetch(hop_flip_skill_run, "SELECT count(*), max(batch) FROM experiences") == before


def _acrobatics_of(c1, run):
    """The acrobatics skill bound to ``run``'s hop, flip and hop-flip models, and those."""
    from acrocur.experience_log import model_text

    models = {n: skill_model.load(run, n) for n in ("hop", "flip", "hop-flip")}
    if not models["hop-flip"].range:
        # a run this small may verify no box: draw the chains in the box it validated in
        asked = models["hop-flip"].validation["asked_in"]
        models["hop-flip"].verified = {k: tuple(v) for k, v in asked.items()}
    acro = make_skill("acrobatics", c1)
    acro.bind(tuple((n, model_text(m.to_dict())) for n, m in models.items()))
    return acro, models


def test_chains_qualify_their_points_first_then_draw_only_those_inside_the_verified_ranges(
    c1, hop_flip_skill_run
):
    """The chains phase runs each candidate point once with a long recovery ("qualify"), then
    random chains of the points that qualified ("chains"), whose share is the reliability."""
    from acrocur.experience_log import model_text
    from acrocur.phases.chains import Chains
    from acrocur.skills.acrobatics import HOLD_HOPS, QUALIFY_HOPS

    acro, models = _acrobatics_of(c1, hop_flip_skill_run)
    # the candidates: the flip's anchors in its range, the hop-flip points answering its box
    points = {p.trial_id: p for p in models["hop-flip"].points}
    for link in acro.candidates("hop-flip"):
        p = points[link["trial_id"]]
        assert link["init"] == {"speed": p.values[0]}
        assert link["request"] == {"length": p.values[1], "height": p.values[2]}
    flips = {a.trial_id: a for a in models["flip"].anchors}
    for link in acro.candidates("flip"):
        assert models["flip"].in_range(flips[link["trial_id"]].s)

    phase = Chains(acro, seed=(1, 4, 0), budget=6)
    assert phase.name == "qualify" and len(phase.candidates) == 3  # half the budget at most
    sim = Simulator(c1, timestep=DEFAULT_TIMESTEP)
    hop_only = (("hop", model_text(models["hop"].to_dict())),)

    def run_batch(batch: int):
        drafts = phase.ask(batch)
        specs = [
            TrialSpec(
                10 * batch + i, "acrobatics", phase.name, d.action, context=hop_only, chain=d.chain
            )
            for i, d in enumerate(drafts)
        ]
        outs = [acro.run_trial(sim, spec) for spec in specs]
        phase.tell(specs, outs)
        told.append((specs, outs))
        return [json.loads(d.chain) for d in drafts], outs

    told = []

    chains, outs = run_batch(0)
    assert [c[0]["trial_id"] for c in chains] == [c["trial_id"] for c in phase.candidates]
    for chain, link in zip(chains, phase.candidates, strict=True):
        # as a chain does it; a skill from a hop twice, the second after a ramp back to its
        # speed; then the long recovery
        assert len(chain) == (1 if link["skill"] == "flip" else 2)
        assert all(c["action"] == link["action"] for c in chain)
        last = chain[-1]
        assert last["recovery_hops"] == QUALIFY_HOPS and last["toward"] == acro.chain_speed()
        stages = [s.label for s in acro.stages(chain)]
        after = f"after {link['skill']} #{len(chain)}"
        assert sum(x.startswith("recovery hop") and x.endswith(after) for x in stages) == (
            QUALIFY_HOPS
        )
    qualified = {c[0]["trial_id"] for c, o in zip(chains, outs, strict=True) if o.success}
    assert phase.name == "chains"
    assert sorted(qualified) == sorted(sum(phase.qualified.values(), []))

    assert phase.pruning  # the first of the 3 chains may drop points, the other 2 measure
    pruning, _ = run_batch(1)
    assert len(pruning) == 1 and not phase.pruning
    chains, outs = run_batch(2)
    assert len(chains) == 2
    later = any(phase.qualified[n] for n in phase.qualified if n != "flip")
    for chain in pruning + chains:
        assert len(chain) == 5 and all(c["skill"] != "flip" for c in chain[1:])
        for i, c in enumerate(chain):
            box = models[c["skill"]].range
            assert all(box[k][0] <= v <= box[k][1] for k, v in c["request"].items())
            if later:  # only qualified points; where none of a hop-flip did, every point
                assert c["trial_id"] in phase.qualified[c["skill"]]
            if i > 0:  # the gait held HOLD_HOPS more hops before a skill from a hop
                label = f"before {c['skill']} #{i + 1}"
                hops = [
                    s
                    for s in acro.stages(chain)
                    if s.label.startswith("hop ") and s.label.endswith(label)
                ]
                assert len(hops) == PRE_HOPS + HOLD_HOPS
    assert phase.model.reliability == sum(o.success for o in outs) / 2
    assert phase.model.validation["trials"] == 2
    assert phase.model.validation["pruning"]["trials"] == 1
    assert phase.model.validation["candidates"] == 3
    again = skill_model.model_from_dict(json.loads(json.dumps(phase.model.to_dict())))
    assert again.to_dict() == phase.model.to_dict()
    # a resumed run replays the logged batches: the same asks, phase names and model
    replayed = Chains(acro, seed=(1, 4, 0), budget=6)
    for batch, (specs, outs) in enumerate(told):
        assert replayed.name == specs[0].phase
        assert [d.chain for d in replayed.ask(batch)] == [s.chain for s in specs]
        replayed.tell(specs, outs)
    assert replayed.model.to_dict() == phase.model.to_dict()


def test_a_chain_failure_is_charged_to_the_skill_that_fell_or_whose_landing_the_ramp_lost():
    from acrocur.skills.acrobatics import Acrobatics

    charged = Acrobatics.charged_link
    assert charged("fall:body in the hop-flip #3") == 2
    assert charged("no full turn in the hop-flip #2") == 1
    assert charged("fall:leg in recovery hop 4 after hop-flip #2") == 1
    assert charged("fall:leg in speed-change hop 1 before hop-flip #4") == 2  # #3's landing
    assert charged("fall:leg in hop 7 before hop-flip #2") == 0
    assert charged("fall:leg in hop 2 before hop-flip #1") == 0  # nothing before the first
    assert charged(None) is None and charged("diverged at action 3") is None


def _chains_phase_run(acro, fail, seed=(1, 4, 0)):
    """A chains phase over ``acro``'s points with made-up outcomes (no simulation): every
    candidate qualifies, and a chain fails as ``fail(chain)`` says (a failure text, or None).
    Returns the phase and each chain drawn, with whether it was drawn while pruning."""
    from acrocur.phases.chains import Chains
    from acrocur.trial import TrialOutcome

    n_candidates = len(Chains(acro, seed=seed, budget=10_000).candidates)
    phase = Chains(acro, seed=seed, budget=n_candidates + 400)  # 200 chains a half
    outcome = lambda t, failure: TrialOutcome(t, failure is None, failure, {}, (), 0.0, 0)  # noqa: E731
    trial, batch, seen = 0, 0, []
    while phase.model is None:
        qualifying, pruning = phase.qualifying, phase.pruning
        drafts = phase.ask(batch)
        stage = "qualify" if qualifying else "chains"
        specs = [
            TrialSpec(trial + i, "acrobatics", stage, d.action, chain=d.chain)
            for i, d in enumerate(drafts)
        ]
        chains = [json.loads(d.chain) for d in drafts]
        if not qualifying:
            seen += [(pruning, chain) for chain in chains]
        fails = [None if qualifying else fail(chain) for chain in chains]
        phase.tell(specs, [outcome(s.trial_id, f) for s, f in zip(specs, fails, strict=True)])
        trial, batch = trial + len(specs), batch + 1
    return phase, seen


def _openings(chains: list[list[dict]]) -> set[tuple[int, int]]:
    """The pairs of points that open ``chains`` more than twice."""
    pairs = [(c[0].get("trial_id"), c[1].get("trial_id")) for c in chains]
    return {k for k in pairs if None not in k and pairs.count(k) > 2}


def _margin(chains: list[list[dict]], pair: tuple[int, int], rate: float) -> float:
    """How far under ``rate`` of its later point's chains the failures of ``pair`` stay, were
    every chain it opens to fail at its second link: the least, at the ends of the batches of
    ``chains`` (as drawn with none failing) up to the one of its second failure."""
    from acrocur.phases.chains import BATCH, DROP_AFTER

    chained = charged = 0
    least = float("inf")
    for start in range(0, len(chains), BATCH):
        for c in chains[start : start + BATCH]:
            opens = (c[0].get("trial_id"), c[1].get("trial_id")) == pair
            charged += opens
            reached = c[:2] if opens else c
            chained += sum(link.get("trial_id") == pair[1] for link in reached)
        if charged:
            least = min(least, rate * chained - charged)
        if charged >= DROP_AFTER:
            break
    return least


def _after(chain, i) -> str:
    return f"fall:leg in recovery hop 1 after {chain[i]['skill']} #{i + 1}"


def test_chains_drop_the_qualified_points_that_make_them_fail_then_measure_the_rest(
    c1, hop_flip_skill_run
):
    """The first half of the chains charges each failure to a link; a point charged with more
    than DROP_RATE of its chains is drawn no more, and the second half, drawn from the rest,
    is the reliability. One point fails every chain it is in, another only the first, which
    is too few failures to trust its rate."""
    from acrocur.phases.chains import DROP_AFTER

    acro, _ = _acrobatics_of(c1, hop_flip_skill_run)
    hop_flips = sorted(
        {link["trial_id"] for link in acro.candidates("hop-flip") if "trial_id" in link}
    )
    assert len(hop_flips) >= 2
    bad, once = hop_flips[0], hop_flips[1]
    failed_once = []

    def fail(chain):
        at = [j for j, c in enumerate(chain) if c.get("trial_id") in (bad, once)]
        for j in at:
            if chain[j]["trial_id"] == bad or not failed_once:
                if chain[j]["trial_id"] == once:
                    failed_once.append(j)
                return _after(chain, j)
        return None

    phase, seen = _chains_phase_run(acro, fail)
    in_bad = [(pruning, any(c.get("trial_id") == bad for c in ch)) for pruning, ch in seen]
    assert failed_once and DROP_AFTER > 1
    assert phase.dropped["hop-flip"] == [bad] and not phase.dropped["flip"]
    assert sum(b for pruning, b in in_bad if pruning) >= DROP_AFTER
    assert not any(b for pruning, b in in_bad if not pruning)  # drawn no more
    model = phase.model
    assert model.reliability >= 199 / 200 and model.validation["trials"] == 200
    assert model.validation["pruning"]["dropped"]["hop-flip"] == [bad]
    assert bad not in model.qualified["hop-flip"] and once in model.qualified["hop-flip"]
    assert sorted(model.qualified["hop-flip"] + [bad]) == sorted(phase.qualified["hop-flip"])


def test_chains_drop_a_pair_of_points_that_fails_one_after_the_other(c1, hop_flip_skill_run):
    """A chain's first link starts where its point was learned, so what follows it is the same
    every time: a pair of points can fail every time it opens a chain, the later point holding
    elsewhere. The pair is charged as a point is, dropped, and not drawn again, a query's
    chains neither; the later point is still drawn after other points."""
    from acrocur.phases.chains import DROP_RATE

    acro, _ = _acrobatics_of(c1, hop_flip_skill_run)
    # a pair whose failures stay under DROP_RATE of its later point's chains, batch by batch,
    # until the two that drop it; whether a draw has one depends on the points the small run
    # found, so the draw is the first of a few seeds' that does
    for k in range(60):
        seed = (1, 4, k)
        _, drawn = _chains_phase_run(acro, lambda chain: None, seed)
        pruning = [chain for prunes, chain in drawn if prunes]  # only these can drop anything
        margins = {p: _margin(pruning, p, DROP_RATE) for p in _openings(pruning)}
        if margins and max(margins.values()) > 0:
            break
    pair = max(margins, key=lambda p: (margins[p], p))
    assert margins[pair] > 0

    def opens(chain) -> bool:
        return (chain[0].get("trial_id"), chain[1].get("trial_id")) == pair

    def follows(chain) -> bool:
        pairs = zip(chain, chain[1:], strict=False)
        return any((a.get("trial_id"), b.get("trial_id")) == pair for a, b in pairs)

    phase, seen = _chains_phase_run(acro, lambda ch: _after(ch, 1) if opens(ch) else None, seed)
    assert phase.avoid == [pair] and not any(phase.dropped.values())
    measured = [ch for pruning, ch in seen if not pruning]
    assert any(opens(ch) for pruning, ch in seen if pruning)
    assert not any(follows(ch) for ch in measured)
    assert any(ch[i].get("trial_id") == pair[1] for ch in measured for i in range(1, len(ch)))
    assert phase.model.reliability == 1.0
    restored = skill_model.ChainReliability.from_dict(phase.model.to_dict())
    assert restored.avoid == [pair]
    rng = np.random.default_rng(0)
    assert not any(
        follows(acro.sample_chain(rng, qualified=restored.qualified, avoid=set(restored.avoid)))
        for _ in range(200)
    )


def test_an_acrobatics_query_draws_the_points_its_chains_phase_qualified(
    hop_flip_skill_run, tmp_path
):
    """acrobatics.json keeps the qualified points; a query chains those alone, and where no
    hop-flip or hop-roll point qualified, every point (a flip alone makes no chain)."""
    run = tmp_path / "run"
    shutil.copytree(hop_flip_skill_run, run)
    model = skill_model.load(run, "hop-flip")
    if not model.range:  # a run this small may verify no box: chain in the box it asked in
        model.verified = {k: tuple(v) for k, v in model.validation["asked_in"].items()}
        skill_model.save(run, model)
    flip = skill_model.load(run, "flip")
    anchor = next(a for a in flip.anchors if flip.in_range(a.s))
    point = model.points[len(model.points) // 2]

    def drawn(qualified):
        skill_model.save(
            run, ChainReliability("acrobatics", ["flip", "hop-flip"], 0.5, qualified=qualified)
        )
        links = []
        for seed in range(8):
            links += learning.query_chain(run, seed)["chain"]
        return links

    links = drawn({"flip": [anchor.trial_id], "hop-flip": [point.trial_id]})
    assert {c["skill"] for c in links} >= {"hop-flip"}
    for c in links:
        if c["skill"] == "hop-flip":
            assert c["approach"] == {"speed": point.values[0]}
        assert c["trial_id"] == (point if c["skill"] == "hop-flip" else anchor).trial_id
    speeds = {
        c["approach"]["speed"]
        for c in drawn({"flip": [anchor.trial_id], "hop-flip": []})
        if c["skill"] == "hop-flip"
    }
    assert len(speeds) > 1  # no hop-flip qualified: every point again


def test_acrobatics_has_no_phase_to_run_by_hand(hop_flip_skill_run):
    with pytest.raises(RunError, match="acrobatics has no explore phase"):
        learning.run_phase(hop_flip_skill_run, "acrobatics", "explore", trials=10)


def test_hop_flip_recovers_first_with_the_flips_own_recovery_then_with_its_own(
    c1, hop_flip_skill_run
):
    """Its first trials take the flip's own R as it is, on the hop model's gait library; a
    quarter into its explore it fits its own from its full-turn landings, over its 5 recovery
    hops, which the rest of its trials carry; a held-out landing hopped on again stands as long
    as the fit says."""
    from acrocur import recovery
    from acrocur.experience_log import model_text, read_batches
    from acrocur.gaits import GaitLibrary

    run = hop_flip_skill_run

    def read(name):
        text = (run / "models" / f"{name}.json").read_text()
        return model_text(json.loads(text)), recovery.RecoveryModel.from_dict(json.loads(text))

    before_text, before = read("recovery-hop-flip")
    _, flip = read("recovery-flip-own")
    own_text, own = read("recovery-hop-flip-own")
    library = GaitLibrary.from_dict(json.loads((run / "models" / "gaits.json").read_text()))
    assert own.gaits.to_dict() == before.gaits.to_dict() == library.to_dict()
    lo, hi = skill_model.load(run, "hop").verified
    assert lo - 0.1 <= library.speeds[0] and library.learned_top <= hi + 0.1
    assert library.speeds == sorted(library.speeds)
    # the R before is the flip's own, taken as it is, not fitted again on the flips' landings
    assert [a.to_list() for a in before.transitions] == [a.to_list() for a in flip.transitions]
    assert before.trial_ids == flip.trial_ids and before.held_out == flip.held_out
    hop_flips = [
        (s, o)
        for specs, outs in read_batches(run).values()
        for s, o in zip(specs, outs, strict=True)
        if s.skill == "hop-flip"
    ]
    assert before.first_trial == min(s.trial_id for s, _ in hop_flips)
    # its own: on its full-turn landings before it, failed recoveries too, over 5 hops
    first = own.first_trial
    explore = [s for s, _ in hop_flips if s.phase == "explore"]
    assert any(s.trial_id < first for s in explore) and any(s.trial_id >= first for s in explore)
    assert len(own.trial_ids) >= recovery.MIN_FIT_LANDINGS
    assert set(own.trial_ids) <= full_turns_before(hop_flips, first)
    assert len(own.transitions) == recovery.TRANSITIONS and own.hops == RECOVERY_HOPS
    assert len(own.held_out) == len(own.trial_ids) // 2
    # each trial carries the one R its recovery hops used
    for s, _ in hop_flips:
        assert [n for n, _ in s.context] == ["hop", "flip", "recovery-hop-flip"]
        carried = dict(s.context)["recovery-hop-flip"]
        assert carried == (own_text if s.trial_id >= first else before_text), s.trial_id
    # the first held-out landing, hopped on again
    k = 1 + PRE_HOPS  # the landing that ends a hop-flip's own stage
    (landing,) = [L for L in read_trial(run, own.trial_ids[1])[1].landings if L.index == k]
    sim = Simulator(c1, timestep=DEFAULT_TIMESTEP)
    assert recovery.hops_stood(sim, own, landing.state, own.hops) == own.held_out[0]
    # a success's R(s) is the speed of the gait its recovery caught
    caught = fetch(
        run,
        "SELECT measures['recovery_speed'] FROM experiences WHERE skill = 'hop-flip' AND success",
    )
    assert caught and all(v in library.speeds for (v,) in caught)


def _steady_hop_and_recovery(c1, run):
    """(simulator, hop model, the run's hop-flip recovery, the fastest gait of 1 m/s or less,
    the steady landing of that gait)."""
    from acrocur import gait_search, recovery

    r = recovery.RecoveryModel.from_dict(
        json.loads((run / "models" / "recovery-hop-flip.json").read_text())
    )
    hop = skill_model.load(run, "hop")
    sim = Simulator(c1, timestep=DEFAULT_TIMESTEP)
    lib = r.gaits
    fast = lib.speeds[lib.index(min(1.0, lib.learned_top))]
    return sim, hop, r, fast, gait_search.GaitFinder(sim, hop).steady(fast)


def test_a_ramp_repeats_until_its_gait_is_at_the_next_skills_speed(c1, hop_flip_skill_run):
    """From a steady hop caught by the fitted recovery, the recovery heads for a slower speed
    and the last ramp hop repeats until the gait held is the one at that speed; then the hops
    at that speed follow, open loop."""
    from acrocur import recovery
    from acrocur.skills.sequence import Sequence

    sim, hop, r, fast, landing = _steady_hop_and_recovery(c1, hop_flip_skill_run)
    lib = r.gaits
    slow = 0.5
    stages = [
        *Sequence.recovery(2, toward=slow),
        *Sequence.ramp(slow, 2, most=30),
        *Sequence.hops(slow, 3),
    ]
    seq = Sequence(stages, hop, recovering=recovery.Recovering(r, [], r.target))
    sim.reset(np.array(landing.qpos), np.array(landing.qvel))
    ep = seq.run(sim)
    assert ep.completed, ep.reason
    assert seq._emitted == sorted(seq._emitted)
    ramp_end = len(seq._emitted) - 1 - seq._emitted[::-1].index(3)
    assert seq.held[0] == fast  # caught at once on the gait it hops in
    assert seq.held[ramp_end] == lib.speeds[lib.index(slow)]
    steps = round((fast - lib.speeds[lib.index(slow)]) / recovery.RAMP_STEP)
    # two hops a step of 0.1 m/s, the last repeated until the gait is held
    assert ramp_end >= steps * recovery.RAMP_DWELL
    assert all(h != h for h in seq.held[ramp_end + 1 :])  # the hops at the speed: open loop


def test_a_chains_ramp_moves_only_from_landings_on_its_gait(c1, hop_flip_skill_run):
    """A chain's recovery (``SettlingRecovery``): from a steady hop it heads for a slower
    speed, ``RAMP_RATE`` a hop at most and only from a landing on the gait held, and the last
    ramp hop repeats until it holds the gait at that speed and lands on it."""
    from acrocur import recovery
    from acrocur.skills.sequence import Sequence

    sim, hop, r, fast, landing = _steady_hop_and_recovery(c1, hop_flip_skill_run)
    slow = 0.55  # between the library's gaits
    assert isinstance(r.start(landing, settling=True), recovery.SettlingRecovery)
    assert type(r.start(landing)) is recovery.Recovering  # a skill's own trial keeps its R
    settling = recovery.SettlingRecovery(r, [], r.target)
    stages = [
        *Sequence.recovery(2, toward=slow),
        *Sequence.ramp(slow, 2, most=40),
        *Sequence.hops(slow, 3),
    ]
    seq = Sequence(stages, hop, recovering=settling)
    was_settled: list[bool] = []
    control = seq._control

    def watched(landing, k, start):
        action = control(landing, k, start)
        was_settled.append(settling.settled)
        return action

    seq._control = watched
    sim.reset(np.array(landing.qpos), np.array(landing.qvel))
    ep = seq.run(sim)
    assert ep.completed, ep.reason
    ramp_end = len(seq._emitted) - 1 - seq._emitted[::-1].index(3)
    held = np.array(seq.held[: ramp_end + 1])  # m/s, the gait held after each landing
    rate = recovery.RAMP_RATE
    assert abs(held[0] - fast) <= rate + 1e-12  # caught on the gait it hops in
    moves = np.abs(np.diff(np.concatenate([[fast], held])))
    assert np.all(moves <= rate + 1e-12)
    assert all(ok for ok, m in zip(was_settled, moves, strict=False) if m > 0)
    assert abs(held[-1] - slow) < 1e-9 and was_settled[ramp_end]
    assert ramp_end + 1 >= math.ceil((fast - slow) / rate - 1e-9)
    assert all(h != h for h in seq.held[ramp_end + 1 :])  # the hops at the speed: open loop


def test_a_verified_box_holds_forty_validation_requests_at_least():
    """Successes only in a corner that holds about 32 of 600 requests: a box of them is found
    where 20 requests may be judged, and none is verified where 40 must be."""
    from acrocur.phases.generalize_nearest import MIN_VERIFIED

    rng = np.random.default_rng(1)
    params = ("speed", "length", "height")
    paper = {"speed": (0.5, 1.9), "length": (1.2, 2.3), "height": (1.5, 1.7)}
    x = rng.uniform(0.0, 1.0, size=(600, 3))
    # the corner up to a box edge the search can cut at (a quantile of the requests)
    ok = (x <= np.quantile(x, 3 / 8, axis=0)).all(axis=1)
    assert 20 <= ok.sum() < MIN_VERIFIED
    small = _best_box(x, ok, params, paper, 0.9, min_inside=20)
    assert small is not None and ok[_inside(x, small, params)].mean() >= 0.9
    assert _best_box(x, ok, params, paper, 0.9, min_inside=MIN_VERIFIED) is None


def test_points_spread_thin_still_get_a_validation_box_where_they_are_dense(c1):
    """A dense block of successes among far outliers: no box of the span is 97 % covered, and
    the validation trials are asked in a box around the block, not over the whole span."""
    from acrocur.phases.generalize_nearest import Candidate, GeneralizeNearest

    action = Action((Piece(0.1, 0.2, 50.0), Piece(0.0, 0.5, 40.0)))
    rng = np.random.default_rng(3)
    block = rng.uniform([0.6, 1.4, 1.50], [1.4, 2.2, 1.62], size=(3000, 3))
    outliers = rng.uniform([0.0, -2.0, 1.0], [3.0, 4.0, 2.5], size=(40, 3))
    candidates = [
        Candidate(i, action, tuple(float(v) for v in x), 0.0)
        for i, x in enumerate(np.vstack([block, outliers]))
    ]
    phase = GeneralizeNearest(
        make_skill("hop-flip", c1), seed=(0,), budget=64, candidates=candidates
    )
    box = phase.box
    assert box["length"][0] > -1.0 and box["length"][1] < 3.0  # not the span's −2…4 m
    assert box["speed"][0] < 1.4 and box["speed"][1] > 0.6  # it overlaps the block
    assert "height" not in box  # a hop-flip's height follows its length


def test_the_box_densified_is_nearly_covered_and_the_one_validated_lies_inside_it(c1):
    """Successes everywhere in a box but a stripe of lengths, 0.3 m wide: the box validated
    without densifying keeps out of the stripe (it is not 97 % covered); the box densified
    spans it (about nine tenths covered), for the densifying trials to fill."""
    from acrocur.phases.generalize_nearest import (
        BOX_TOLERANCE,
        DENSIFY_SIGMA,
        Candidate,
        GeneralizeNearest,
    )

    action = Action((Piece(0.1, 0.2, 50.0), Piece(0.0, 0.5, 40.0)))
    rng = np.random.default_rng(4)
    x = rng.uniform([0.8, 1.5, 1.5], [1.2, 2.5, 1.7], size=(5000, 3))
    x = x[(x[:, 1] < 1.6) | (x[:, 1] > 1.9)]
    candidates = [Candidate(i, action, tuple(map(float, v)), 0.0) for i, v in enumerate(x)]
    skill = make_skill("hop-flip", c1)
    validated = GeneralizeNearest(skill, seed=(0,), budget=1, candidates=candidates)
    assert validated.densify_n == 0 and validated.densified_in is None
    assert validated.box["length"][0] > 1.75 or validated.box["length"][1] < 1.75
    densified = GeneralizeNearest(skill, seed=(0,), budget=64, candidates=candidates)
    assert densified.densified_in == densified.box
    assert densified.box["length"][0] < 1.6 and densified.box["length"][1] > 1.9
    inside = densified._covered_box(within=densified.box)
    for k, (lo, hi) in inside.items():
        assert densified.box[k][0] <= lo < hi <= densified.box[k][1]
    # the densifying trials: small variations of a point's action, asked in the stripe
    space = skill.space
    one = space.from_unit(np.full(space.dim, 0.5))
    candidates = [Candidate(c.trial_id, one, c.values, c.spread) for c in candidates]
    densified = GeneralizeNearest(skill, seed=(0,), budget=64, candidates=candidates)
    drafts = densified.ask(0)
    assert drafts and all(
        np.abs(space.to_unit(d.action) - 0.5).max() <= 6 * DENSIFY_SIGMA for d in drafts
    )
    lo, hi = densified.box["length"]
    stripe = [1.6 - BOX_TOLERANCE * (hi - lo), 1.9 + BOX_TOLERANCE * (hi - lo)]
    assert all(stripe[0] <= d.request["length"] <= stripe[1] for d in drafts)


def test_the_nearest_model_is_densified_before_it_is_validated(c1, hop_flip_skill_run):
    """The first half of the generalize trials vary a point's action a little, from that
    point's own hop speed; their successes in new cells became points. The rest replay a point
    exactly, as a query does."""
    from acrocur.experience_log import read_batches
    from acrocur.phases.generalize_nearest import DENSIFY_SHARE, DENSIFY_SIGMA

    model = skill_model.load(hop_flip_skill_run, "hop-flip")
    trials = [
        (s, o)
        for specs, outs in read_batches(hop_flip_skill_run).values()
        for s, o in zip(specs, outs, strict=True)
        if s.skill == "hop-flip" and s.phase == "generalize"
    ]
    # the densifying trials stop early where the points come to cover the box (a small run's
    # box may be covered from the start: its densifying is tested on made-up points too)
    n = model.validation["densifying_trials"]
    assert 0 <= n <= int(DENSIFY_SHARE * len(trials))
    assert model.validation["trials"] == len(trials) - n
    space = make_skill("hop-flip", c1).space
    units = {p.trial_id: space.to_unit(p.action) for p in model.points}
    speeds = {p.values[0] for p in model.points}
    densify, validate = trials[:n], trials[n:]
    added = {p.trial_id for p in model.points} & {s.trial_id for s, _ in densify}
    assert len(added) == model.validation["points_added"]
    assert all(o.success for s, o in densify if s.trial_id in added)
    for s, _ in densify:
        # a small step from one point (one earlier than it), run from that point's hop speed
        x = space.to_unit(s.action)
        nearest = min(
            (t for t in units if t < s.trial_id), key=lambda t: np.abs(units[t] - x).max()
        )
        assert np.abs(units[nearest] - x).max() <= 6 * DENSIFY_SIGMA
        assert s.init["speed"] in speeds
    actions = {p.action for p in model.points}
    assert validate and all(s.action in actions for s, _ in validate)
    if model.verified is not None:  # the points bear the verified box out
        assert model.validation["predicted_within"] >= 0.9
    # densified in the box chosen first, validated in one chosen again inside it
    densified_in, asked_in = model.validation["densified_in"], model.validation["asked_in"]
    for k, (lo, hi) in asked_in.items():
        assert densified_in[k][0] <= lo < hi <= densified_in[k][1]
    for s, _ in densify:
        assert all(lo <= s.request[k] <= hi for k, (lo, hi) in densified_in.items())
    for s, _ in validate:
        assert all(lo <= s.request[k] <= hi for k, (lo, hi) in asked_in.items())


def test_the_hops_before_a_hop_flip_are_hops_at_its_speed(hop_flip_skill_run):
    """The five hops start on the gait at αv, from its landing, and hold it: the COM speed
    over them is the speed asked (from rest, five hops reached about 0.5 m/s whatever αv)."""
    rows = fetch(
        hop_flip_skill_run,
        "SELECT init_speed, measures['approach_speed'] FROM experiences "
        f"WHERE skill = 'hop-flip' AND landings >= {PRE_HOPS}",
    )
    assert len(rows) > 100
    asked, approach = np.array(rows).T
    errors = np.abs(approach - asked)
    assert np.median(errors) < 0.05
    # On the library's own gaits the hops hold the speed asked. A speed between two gaits hops
    # on their blend, which may be no gait: this small run's hops asked at 0.3-0.4 and
    # 0.5-0.7 m/s, between gaits of far-apart actions, came up to 0.17 m/s off.
    speeds = json.loads((hop_flip_skill_run / "models" / "gaits.json").read_text())["speeds"]
    on_gait = np.abs(asked[:, None] - np.array(speeds)[None, :]).min(axis=1) <= 0.01
    assert on_gait.sum() > 50 and np.quantile(errors[on_gait], 0.9) < 0.05


def test_acrobatics_runs_on_the_chained_skills_that_have_a_verified_range(c1):
    """A hop-roll that verified no box leaves acrobatics its flips and hop-flips, a flip that
    verified none its hop-flips and hop-rolls (on C5 its achieve found none); with neither
    hop-flip nor hop-roll verified there is nothing to chain."""
    acro = make_skill("acrobatics", c1)
    assert acro.lacking(lambda n: n != "hop-roll") == []
    assert acro.lacking(lambda n: n in ("hop", "flip")) == ["hop-flip", "hop-roll"]
    assert acro.lacking(lambda n: n != "flip") == []
    assert acro.lacking(lambda n: n in ("hop", "hop-roll")) == []
    assert acro.lacking(lambda n: n in ("flip", "hop-roll")) == ["hop"]
    assert make_skill("hop-flip", c1).lacking(lambda n: n != "flip") == ["flip"]


def test_the_chain_probe_takes_the_points_that_answer_the_box_not_those_inside_it():
    """A box of 0.28-0.34 m/s hops answered by points learned at 0.2 m/s (within one scale of
    speed): those are the points its queries replay, though none lies inside it."""
    action = Action((Piece(0.1, 0.2, 50.0), Piece(0.0, 0.5, 40.0)))
    points = [Point((0.2, 1.9 + 0.1 * i, 1.4), action, 10 + i) for i in range(6)]
    points.append(Point((1.5, 2.0, 1.4), action, 99))  # too fast to answer any request there
    m = NearestModel(
        "hop-flip",
        ("speed", "length", "height"),
        {"speed": 0.14, "length": 0.11, "height": 0.02},
        points,
        verified={"speed": (0.28, 0.34), "length": (1.9, 2.4), "height": (1.36, 1.53)},
        init_params=("speed",),
    )
    probe = load_script("chain_probe")
    assert not any(m.covers(dict(zip(m.params, p.values, strict=True))) for p in m.points)
    assert probe.answering_points(m, 10) == [10, 11, 12, 13, 14, 15]
    assert probe.answering_points(m, 3) == [10, 12, 15]  # thinned evenly by id
    m.verified = None  # no box: every point
    assert probe.answering_points(m, 10) == [10, 11, 12, 13, 14, 15, 99]


def test_the_chain_probe_replays_model_points_and_holds_the_gaits(c1, hop_flip_skill_run, capsys):
    from acrocur.gaits import GaitLibrary
    from acrocur.runner import SerialRunner

    probe = load_script("chain_probe")
    run = hop_flip_skill_run
    ids, _ = probe.model_points(run, "hop-flip", 3)
    assert ids, "the small run's hop-flip model has points"
    runner = SerialRunner(c1, DEFAULT_TIMESTEP)
    got = probe.probe_points(runner, run, ids, later=1, hops=5)
    # From the approach it was learned on, each point is its logged success again: every one
    # of the trial's five recovery hops lands.
    assert got["standing_by_approach"][0] == 1.0
    assert all(0 <= h <= 5 for row in got["hops_stood"].values() for h in row)
    # Its start not moved, each point succeeds again from every direction; moved, it may not.
    jitter = probe.probe_jitter(runner, run, ids, radii=(0.0, 0.1), directions=2)
    assert jitter["success_by_radius"][0] == 1.0
    assert jitter["points_from_every_direction"][0] == len(ids)
    assert 0.0 <= jitter["success_by_radius"][1] <= 1.0
    library = GaitLibrary.from_dict(json.loads((run / "models" / "gaits.json").read_text()))
    gaits = probe.probe_gaits(runner, library, hold=12)
    assert [g["speed"] for g in gaits] == library.speeds
    slowest = gaits[0]
    assert not slowest["falls"] and slowest["settles"] == (slowest["change"] < probe.SETTLED)
    json.dumps(gaits, allow_nan=False)  # plain JSON, whatever falls
    # Bad input is refused by name, before any simulation.
    for argv, says in (
        ([str(run), "--skill", "flip"], "done from a hop"),
        ([str(run), "--skill", "cartwheel"], "unknown skill 'cartwheel'"),
        ([str(run), "--hops", "2"], "--hops must be at least 5"),
        ([str(run), "--jitter", "0.1,far"], "--jitter must be distances"),
        ([str(run), "--jitter", "-0.1"], "not negative"),
        ([str(run / "nothing")], "nothing"),
    ):
        with pytest.raises(SystemExit) as stop:
            probe.main(argv)
        assert stop.value.code == 2
        assert says in capsys.readouterr().err
