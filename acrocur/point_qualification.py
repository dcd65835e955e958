"""Qualified points: a hop-flip's or hop-roll's nearest model prefers the points that hold from
the starts a sequence gives.

A point succeeded from the start it was learned in, its gait's fixed landing; from where a
sequence leaves the figure it lands a little elsewhere, and how often its recovery then holds
differs from point to point. Once the skill's recovery cases are fitted, each point is performed
``STARTS`` times, each after a start drawn as robust reliability draws one (hops from rest at a
random speed of hop's range; a seed of its own), with its own action and αv, recovering
as a sequence does, and judged on target against its own outcome (the task parameters its model
answers, within the perform's tolerance). A request then takes the nearest point with each start
a point fell from or came off its outcome from counted as one scale squared of distance more
(``skill_model.FELL_COST``): of two points near it, the one that held, and a point that fell
where no other is near. The verified box and the plain reliability stay those validated before;
robust reliability is measured after (docs/decisions.md, "Qualified points").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from acrocur import perform, robust
from acrocur.skill_model import NearestModel

STARTS = 4  # real starts each point is performed from


def qualify(
    run_dir: Path, skill: str, runner, *, seed: tuple[int, ...], starts: int = STARTS
) -> NearestModel | None:
    """The run's ``skill`` model with its points judged, each performed from ``starts`` real
    starts on ``runner``; None where it is no nearest model with a verified range (or hop has
    none to draw the starts from)."""
    drawn = performs(run_dir, skill, seed=seed, starts=starts)
    if drawn is None:
        return None
    model, specs = drawn
    return judged(model, runner.run(specs), starts=starts, seed=seed)


def performs(
    run_dir: Path, skill: str, *, seed: tuple[int, ...], starts: int = STARTS
) -> tuple[NearestModel, list] | None:
    """The run's ``skill`` model as generalize made it (``NearestModel.unqualified``), and the
    perform specs that qualify its points: ``starts`` for each point in turn, each after a start
    drawn from ``seed`` (``robust.start_link``); None as for :func:`qualify`."""
    skills = perform.run_skills(run_dir, {"hop", skill}, missing_ok=True)
    model = skills.models.get(skill)
    hop = skills.models["hop"]
    if not isinstance(model, NearestModel) or not model.range or not hop.range:
        return None
    model = model.unqualified()
    specs = point_specs(
        skill, model.points, skills, starts=starts, rng=np.random.default_rng(seed), phase="qualify"
    )
    return model, specs


def point_specs(
    skill: str, points, skills: perform.RunSkills, *, starts: int, rng, phase: str
) -> list:
    """Perform specs of ``points`` of ``skill``, ``starts`` for each in turn: its own action
    and αv, asking its own outcome, each after a start drawn from ``rng``
    (``robust.start_link``)."""
    specs = []
    model = skills.models[skill]
    for point in points:
        speed = point.values[0]  # a nearest model's initial condition comes first: αv
        # a start that lands it elsewhere misleads a request as a fall does (most robust
        # failures of a hop-flip were off target, docs/decisions.md)
        task = ",".join(
            f"{name}={value!r}"
            for name, value in zip(model.params, point.values, strict=True)
            if name not in model.init_params and name not in model.free
        )
        for _ in range(starts):
            links = [
                robust.start_link(skill, skills.models, rng),
                f"{skill}:speed={speed!r},{task}",
            ]
            chain = perform.resolve(perform.parse(links), skills.models)
            chain[1].update(action=point.action.to_list(), init={"speed": speed})
            specs.append(perform.spec_of(chain, skills, trial_id=len(specs), phase=phase))
    return specs


def judged(
    model: NearestModel, outcomes: list, *, starts: int, seed: tuple[int, ...]
) -> NearestModel:
    """``model`` with the starts each point fell from or went off target from, of the
    ``starts`` performs it had (``outcomes``, in the order :func:`performs` gave them)."""
    fell = {
        p.trial_id: starts
        - sum(robust.on_target(o, 2) for o in outcomes[k * starts : (k + 1) * starts])
        for k, p in enumerate(model.points)
    }
    record = {
        "starts": starts,
        "succeeded": 1.0 - sum(fell.values()) / len(outcomes) if outcomes else 0.0,
        "held_from_all": sum(n == 0 for n in fell.values()),
        "seed": list(seed),
    }
    return model.judged(fell, record)
