"""Qualified points: a nearest model prefers the points that held from real starts."""

from __future__ import annotations

import dataclasses
import json

from conftest import HOP_FLIP_PLAN, learn_small

from acrocur import point_qualification, run_folder, skill_model
from acrocur.action import Action, Piece
from acrocur.runner import make_runner
from acrocur.skill_model import NearestModel, Point


def _action(theta: float) -> Action:
    return Action((Piece(0.1, theta, 50.0), Piece(0.0, 0.5, 40.0)))


def _model() -> NearestModel:
    points = [
        Point((1.0, 1.9, 1.6), _action(0.4), 9),
        Point((1.0, 1.5, 1.6), _action(0.1), 10),
        Point((1.0, 2.0, 1.6), _action(0.2), 11),
        Point((1.5, 1.5, 1.62), _action(0.3), 12),
    ]
    return NearestModel(
        "hop-flip",
        ("speed", "length", "height"),
        {"speed": 0.14, "length": 0.11, "height": 0.02},
        points,
        verified={"speed": (1.0, 1.5), "length": (1.5, 2.0)},
        init_params=("speed",),
        free=("height",),
        robust={"reliability": 0.5},
    )


def test_a_point_that_fell_from_real_starts_answers_only_where_no_steadier_one_is_near():
    m = _model()
    # point 11 (2.0 m) fell from 3 of its 4 starts: a request at it goes to point 9, 0.1 m
    # short, which held; a request 0.3 m past it has no other point as near, and gets it still
    judged = m.judged({9: 0, 10: 0, 11: 3, 12: 0}, {"starts": 4})
    assert judged.robust == {}  # to be measured again, as the model now answers
    assert m.answer({"speed": 1.0, "length": 2.0}) == _action(0.2)
    assert judged.answer({"speed": 1.0, "length": 2.0}) == _action(0.4)
    assert judged.answer({"speed": 1.0, "length": 2.3}) == _action(0.2)
    again = skill_model.model_from_dict(json.loads(json.dumps(judged.to_dict())))
    assert again.to_dict() == judged.to_dict()
    assert again.unqualified().to_dict() == {**m.to_dict(), "robust": {}}
    # a model answering from some of its points (an acrobatics chain's) keeps their falls
    some = dataclasses.replace(judged, points=[p for p in judged.points if p.trial_id != 9])
    assert some.answer({"speed": 1.0, "length": 2.0}) == _action(0.2)


def test_a_learned_hop_flip_weighs_each_point_by_the_real_starts_it_fell_or_went_off_from(
    hop_flip_skill_run,
):
    run = hop_flip_skill_run
    model = skill_model.load(run, "hop-flip")
    assert model.range, "the fixture's hop-flip verified no box: qualification did not run"
    record = model.qualified
    # performed again from the same starts, each point falls as often as the model says
    whole, specs = point_qualification.performs(
        run, "hop-flip", seed=tuple(record["seed"]), starts=record["starts"]
    )
    assert whole.to_dict() == {**model.unqualified().to_dict(), "robust": {}}
    runner = _runner(run, workers=2)
    try:
        outcomes = runner.run(specs)
    finally:
        runner.close()
    k = record["starts"]
    held = [o.success and bool(o.achieved.get("on_target_2")) for o in outcomes]
    fell = [k - sum(held[i : i + k]) for i in range(0, len(specs), k)]
    assert fell == [p.fell for p in model.points]
    # each perform asks the point's own length (its height follows): one that lands the point
    # elsewhere counts as a fall
    for i, point in enumerate(model.points):
        link = json.loads(specs[i * k].chain)[1]
        own = dict(zip(model.params, point.values, strict=True))
        assert link["request"] == {"speed": own["speed"], "length": own["length"]}
    assert 0 < record["held_from_all"] < len(model.points)  # some held, some fell: a choice


def test_the_qualification_comes_out_the_same_on_one_worker_as_on_two(hop_flip_skill_run):
    run = hop_flip_skill_run
    model = skill_model.load(run, "hop-flip")
    runner = _runner(run, workers=1)
    try:
        again = point_qualification.qualify(
            run, "hop-flip", runner, seed=tuple(model.qualified["seed"])
        )
    finally:
        runner.close()
    assert again.to_dict() == {**model.to_dict(), "robust": {}}


def test_a_resumed_run_keeps_its_qualified_points_without_performing_them_again(
    hop_flip_skill_run, monkeypatch
):
    path = skill_model.model_path(hop_flip_skill_run, "hop-flip")
    before = path.read_text()

    def performed(*args, **kwargs):
        raise AssertionError("a resume qualified the points again")

    monkeypatch.setattr(point_qualification, "qualify", performed)
    learn_small(hop_flip_skill_run, **HOP_FLIP_PLAN)
    assert path.read_text() == before


def _runner(run, workers: int):
    doc = run_folder.read(run)
    return make_runner(run_folder.stored_morphology(doc), doc["timestep"], workers)
