"""Acrobatics: a random chain of flips, hop-flips and hop-rolls, recovery hops between (spec §5).

A chain of ``CHAIN_LENGTH`` skills is drawn from the run's learned models: each skill with a
verified range, its parameters uniform in that range, its action the model's answer. A flip
starts from rest, so it may open a chain only; each hop-flip or hop-roll is done as it was
learned, after ``PRE_HOPS`` hops at its speed αv. Between them the skill before recovers
(``recovery.py``; each with the R it was learned with) heading for that speed αv, and
then ramps on at the recovery's pace until it is there (``RAMP_MOST`` hops at most; a jump from
a 3 m/s landing to a slow hop falls). Without a fitted recovery, ``RAMP_HOPS`` hops change the
speed evenly from the rule's. A chain succeeds when every stage lands on its foot and every
skill turns fully; its measures say how many skills landed (``landed``) and how many came within
tolerance of their request (``on_target``), and each skill's length and height (``length_1``,
``height_1``, …).

The trial's spec carries the chain with the actions as drawn (``TrialSpec.chain``), so a row
replays without the models.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from acrocur.action import Action
from acrocur.action_space import ActionSpace
from acrocur.recovery import RecoveryModel
from acrocur.simulator import Simulator
from acrocur.skills.base import Skill, trial_outcome
from acrocur.skills.from_hop import PRE_HOPS
from acrocur.skills.sequence import Sequence, Stage
from acrocur.trial import TrialOutcome, TrialSpec

CHAIN_LENGTH = 5  # skills per chain (spec §9: random chains of 5 skills)
CHAINED = ("flip", "hop-flip", "hop-roll")
RAMP_HOPS = 3  # hops between one skill's recovery and the next one's hops at αv
RAMP_MOST = 60  # hops the last may take to reach αv: 3 m/s to 0.1 m/s, 0.1 m/s every 2 hops
ROLLS = ("hop-roll",)  # skills whose body may touch the ground, length from their start


class Acrobatics(Skill):
    name = "acrobatics"
    task_params = ()
    needs = ("hop", "flip", "hop-flip", "hop-roll")
    needs_any = ("hop-flip", "hop-roll")  # it chains those with a verified range
    carried = ("hop",)
    # each recovers with the R it was learned with (the flip: its own, fitted mid-explore)
    recovery_skills = ("flip", "hop-flip", "hop-roll")
    explore_grid: dict = {}
    tolerance: dict = {}
    paper_range: dict = {}
    model_kind = "chains"
    validation_share = 0.0  # every trial measures the chaining; none fits anything

    @property
    def space(self) -> ActionSpace:
        raise NotImplementedError("acrobatics has no action space: it chains other skills'")

    def seed_action(self) -> Action:
        raise NotImplementedError("acrobatics has no seed: it chains other skills' actions")

    def achieve_score(self, outcome: TrialOutcome) -> float:
        return -float(outcome.achieved.get("landed", 0))

    def quality(self, outcome: TrialOutcome) -> float:
        return float(outcome.achieved.get("on_target", 0))

    # --- chains ----------------------------------------------------------------------------
    def chainable(self) -> list[str]:
        """The chained skills whose bound models have a verified range."""
        return [n for n in CHAINED if n in self._models and self.bound(n).range]

    def sample_chain(self, rng: np.random.Generator, n: int = CHAIN_LENGTH) -> list[dict]:
        """A random chain of ``n`` skills from the bound models: [{skill, init, request,
        action}], parameters uniform in each model's verified range."""
        usable = self.chainable()
        later = [s for s in usable if s != "flip"]
        if not later:
            raise ValueError("no hop-flip or hop-roll model with a verified range to chain")
        chain = []
        for i in range(n):
            pool = usable if i == 0 else later
            name = pool[int(rng.integers(len(pool)))]
            model = self.bound(name)
            values = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in model.range.items()}
            chain.append(
                {
                    "skill": name,
                    "init": model.approach(values),  # the learned approach nearest the request
                    "request": values,
                    "action": model.answer(values).to_list(),
                }
            )
        return chain

    @staticmethod
    def chain_text(chain: list[dict]) -> str:
        return json.dumps(chain, sort_keys=True)

    def stages(self, chain: list[dict[str, Any]], recoveries: dict | None = None) -> list[Stage]:
        """The chain's stages; ``recoveries``: the fitted R of each chained skill that has one."""
        recoveries = recoveries or {}
        stages: list[Stage] = []
        fallback = self._fallback(recoveries)
        for i, link in enumerate(chain):
            label = f"{link['skill']} #{i + 1}"
            if link["skill"] != "flip":
                speed = link["init"]["speed"]
                if i > 0:  # from the recovery hops' speed to this skill's, a step at a time
                    stages += Sequence.ramp(speed, RAMP_HOPS, before=label, most=RAMP_MOST)
                # as it was learned: on the gait at αv where a fitted recovery brings a library
                stages += Sequence.hops(speed, PRE_HOPS, before=label, on_gait=fallback is not None)
            stages.append(
                Stage(
                    "skill",
                    f"the {label}",
                    action=Action.from_list(link["action"]),
                    body_contact=link["skill"] in ROLLS,
                    from_start=link["skill"] in ROLLS,
                    recovery=recoveries.get(link["skill"]) or fallback,
                )
            )
            after = chain[i + 1]["init"].get("speed") if i + 1 < len(chain) else None
            stages += Sequence.recovery(after=label, toward=after)
        return stages

    def _fallback(self, recoveries: dict) -> RecoveryModel | None:
        """The first fitted R of the chained skills: the recovery of a skill that has none of
        its own (a flip of a run whose flip fitted none), and the bearer of the run's gait
        library."""
        return next((recoveries[n] for n in self.recovery_skills if recoveries.get(n)), None)

    def run_trial(self, sim: Simulator, spec: TrialSpec) -> TrialOutcome:
        chain = json.loads(spec.chain)
        recoveries = {n: self.recovery_of(spec, n) for n in self.recovery_skills}
        fitted = self._fallback(recoveries)
        gaits = fitted.gaits if fitted is not None else None  # every fitted R carries the library
        seq = Sequence(self.stages(chain, recoveries), self.model_of(spec, "hop"), gaits=gaits)
        first = chain[0]
        if gaits is not None and first["skill"] != "flip":  # its hops start on their gait
            sim.reset(*gaits.landing_pose(sim, first["init"]["speed"]))
        else:
            sim.reset(*sim.rest_state())
        ep = seq.run(sim)
        results = seq.skill_results(ep)
        achieved: dict[str, float] = {"skills": float(len(chain))}
        landed = on_target = 0
        for i, (link, r) in enumerate(zip(chain, results, strict=True), start=1):
            if not (r.landed and r.full_turn):
                continue
            landed += 1
            achieved[f"length_{i}"], achieved[f"height_{i}"] = r.length, r.height
            tol = _tolerance(link["skill"])
            got = {"length": r.length, "height": r.height}
            on_target += all(
                abs(got[k] - v) <= tol[k] for k, v in link["request"].items() if k in got
            )
        achieved.update(landed=float(landed), on_target=float(on_target))
        failure = seq.failure(ep)
        return trial_outcome(spec, ep, achieved, failure)


def _tolerance(skill: str) -> dict[str, float]:
    from acrocur.skills import skill_class  # the registry imports this module

    return skill_class(skill).tolerance
