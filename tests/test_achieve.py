"""Achieve's restarts: the search logic alone, told outcomes made here (the trials it steers run
in the curriculum tests)."""

from __future__ import annotations

import numpy as np

from acrocur.phases import achieve as achieve_mod
from acrocur.phases.achieve import Achieve
from acrocur.skills import make_skill
from acrocur.trial import TrialOutcome, TrialSpec


def _tell(phase: Achieve, landings: list[int], rng: np.random.Generator) -> list[TrialSpec]:
    """Ask a batch and tell it hops that fell after ``landings[i]`` landings, each drifting a
    little (hop's achieve score: more landings is better, then less drift; scores all alike
    would end the search by cma's own flat-fitness test)."""
    drafts = phase.ask(0)
    specs = [
        TrialSpec(trial_id=phase.used + i, skill="hop", phase="achieve", action=d.action)
        for i, d in enumerate(drafts)
    ]
    outcomes = [
        TrialOutcome(
            s.trial_id,
            False,
            "fall:body",
            {"drift": rng.uniform(0, 0.5)},
            (),
            1.0,
            2000,
            landing_count=n,
        )
        for s, n in zip(specs, landings, strict=False)
    ]
    phase.tell(specs, outcomes)
    return specs


def test_a_search_that_stops_bettering_its_best_restarts_there_with_the_first_step(c1):
    skill = make_skill("hop", c1)
    rng = np.random.default_rng(0)
    phase = Achieve(skill, seed=(3,), budget=100_000)
    _tell(phase, [1], rng)  # the seed: one landing
    pop = achieve_mod.POPSIZE
    best = _tell(phase, [9] + [2] * (pop - 1), rng)[0]  # one trial far better than the rest
    first = phase._es
    for _ in range(achieve_mod.STALL - 1):
        _tell(phase, [2] * pop, rng)  # a plateau below it
    assert phase._es is first, "no restart before STALL generations"
    _tell(phase, [2] * pop, rng)
    phase.ask(0)
    assert phase._es is not first
    assert np.allclose(phase._es.mean, skill.to_genome(best.action, {}), atol=1e-9)
    assert phase._es.sigma == achieve_mod.SIGMA0


def test_a_search_that_goes_on_bettering_its_best_is_not_restarted(c1):
    phase = Achieve(make_skill("hop", c1), seed=(3,), budget=100_000)
    rng = np.random.default_rng(0)
    _tell(phase, [1], rng)
    first = None
    for g in range(achieve_mod.STALL + 5):
        _tell(phase, [2 + g] * achieve_mod.POPSIZE, rng)
        first = first or phase._es
    assert phase._es is first
