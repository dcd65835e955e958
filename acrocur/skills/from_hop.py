"""Skills done from a hop (hop-flip, hop-roll): ``PRE_HOPS`` hops at the speed αv, the skill's
action at the next landing, then ``RECOVERY_HOPS`` recovery hops (spec §5).

The hops at αv are on the gait at αv of the run's gait library (``gaits.py``, carried in the
skill's fitted recovery), each corrected by the gait's feedback, from that gait's own landing,
since hops from rest do not reach a fast αv. Without a fitted recovery (a skill learned by hand
alone), the hops are the hop model's, from rest.

The initial-condition parameter is αv (I, m/s); the task parameters are the skill's length αl
and height αh (T, m; ``skills/sequence.py``). A trial succeeds as a flip does (a roll: with its
body on the ground on the way), every hop before landing on the foot too. Measures: ``speed``
(the αv asked), ``approach_speed`` (COM speed over hops 2–5, m/s), ``length``, ``height``,
``turn`` (rad), ``recovery_speed`` and ``spread`` (m/s), ``lean`` (rad) as for the flip.
"""

from __future__ import annotations

import math
from typing import ClassVar

from acrocur.recovery import RECOVERY_HOPS
from acrocur.simulator import Simulator
from acrocur.skills.base import Skill, trial_outcome
from acrocur.skills.sequence import Sequence, Stage
from acrocur.trial import TrialOutcome, TrialSpec

PRE_HOPS = 5  # hops at αv before the skill (spec §5)
BACKWARD_COST = 10.0  # what an achieve score charges per metre travelled backwards
NO_ROLL = "no roll (the body never touched the ground)"


class FromHop(Skill):
    """What hop-flip and hop-roll share; a subclass gives its space, seed and body rule."""

    init_params = ("speed",)
    task_params = ("length", "height")
    model_kind = "nearest"
    # The paper's generalize phase for these skills uses no new trials; acrocur spends this
    # share on validating the model all the same, since a verified range needs trials.
    validation_share = 0.15
    fits_recovery = True
    body_contact: ClassVar[bool] = False  # the body may touch the ground in the skill (a roll)
    length_from_start: ClassVar[bool] = False  # αl from the foot at the skill's start

    def init_space(self) -> dict[str, tuple[float, float]]:
        """The hop speeds the run's hop model verified, within its gait library's where the
        skill has a fitted recovery (a slower αv would start on the slowest gait all the
        same)."""
        lo, hi = self.bound("hop").verified
        held = self._models.get(f"recovery-{self.name}")
        if held is not None:
            speeds = held[1].gaits.speeds
            lo, hi = max(lo, speeds[0]), min(hi, speeds[-1])
        return {"speed": (lo, hi)}

    def seed_init(self) -> dict[str, float]:
        # The slowest hop: a skill from a slow hop is closest to one from rest (paper, §3).
        return {"speed": self.init_space()["speed"][0]}

    def sequence(
        self, spec: TrialSpec, *, pre_hops: int = PRE_HOPS, recovery_hops: int = RECOVERY_HOPS
    ) -> Sequence:
        """The trial's stages; ``pre_hops`` and ``recovery_hops`` other than the spec's five
        make the longer sequences a diagnostic asks for (``scripts/probes/chain_probe.py``)."""
        speed = spec.init["speed"]
        recovery = self.recovery_of(spec)
        skill = Stage(
            "skill",
            f"the {self.name}",
            action=spec.action,
            body_contact=self.body_contact,
            from_start=self.length_from_start,
            recovery=recovery,
        )
        # With a fitted recovery its gait library travels along: the hops before are on the
        # gait at αv, from that gait's landing (see run_trial); else the hop model's, from rest.
        gaits = recovery.gaits if recovery is not None else None
        return Sequence(
            [
                *Sequence.hops(speed, pre_hops, on_gait=gaits is not None),
                skill,
                *Sequence.recovery(recovery_hops),
            ],
            self.model_of(spec, "hop"),
            gaits=gaits,
        )

    def run_trial(self, sim: Simulator, spec: TrialSpec) -> TrialOutcome:
        seq = self.sequence(spec)
        if seq.gaits is not None:
            # Hopping at αv already: hops from rest do not reach a fast αv
            sim.reset(*seq.gaits.landing_pose(sim, spec.init["speed"]))
        else:
            sim.reset(*sim.rest_state())
        ep = seq.run(sim)
        (r,) = seq.skill_results(ep)
        achieved = {"speed": spec.init["speed"]}
        if len(ep.landings) >= PRE_HOPS:
            a, b = ep.landings[0].state, ep.landings[PRE_HOPS - 1].state
            achieved["approach_speed"] = (b.com_x - a.com_x) / (b.time - a.time)
        if r.landed:
            achieved.update(length=r.length, height=r.height, turn=r.turn)
            if self.body_contact:
                achieved["body_touched"] = float(r.body_touched)
            if r.full_turn:
                achieved.update(recovery_speed=r.recovery_speed, spread=r.spread)
        if (lean := seq.final_lean(ep)) is not None:
            achieved["lean"] = lean
        failure = seq.failure(ep)
        if failure is None and self.body_contact and not r.body_touched:
            failure = f"{NO_ROLL} in the {self.name}"  # it flew over: a flip, not a roll
        return trial_outcome(spec, ep, achieved, failure)

    def achieve_score(self, outcome: TrialOutcome) -> float:
        # As the flip's: how far from a full turn, then how many recovery hops landed (for a
        # hop-roll, and how upright the last: ``stood``); a motion that goes backwards is no
        # start for one that goes forwards.
        # The turn's error is capped at 2π, not π: on a ladder's new rung the action first
        # thrown mostly turns the figure barely at all, and a cap at π would score them all
        # alike, leaving CMA-ES nothing to follow.
        a = outcome.achieved
        landed = outcome.n_landings
        error = min(2 * math.pi, abs(abs(a.get("turn", 0.0)) - 2 * math.pi))
        if landed <= PRE_HOPS:
            return 20.0 + error + (PRE_HOPS - landed)
        backward = BACKWARD_COST * max(0.0, -a.get("length", 0.0))
        if self.body_contact and not a.get("body_touched", 1.0):
            backward += 3.0  # a roll that flew over is three landings short of one
        if "recovery_speed" not in a:
            return 10.0 + error + backward
        score = error + backward - (self.stood(outcome) - PRE_HOPS - 1)
        in_grid = outcome.success and self.descriptor(outcome) is not None
        return score - (10.0 if in_grid else 0.0)

    def quality(self, outcome: TrialOutcome) -> float:
        return -outcome.achieved["spread"]
