"""Flip: from rest, one action throws the figure through a full turn onto its foot; then
``RECOVERY_HOPS`` recovery hops, with the run's hop model at the recovery speed R(s) of the
landing: by the rule, and from a quarter into its explore with the flip's own fitted R
(``recovery.py``; the stages: ``skills/sequence.py``).

The task parameter is the flip's length, αl = x_foot(landing) − x_foot(take-off) (m). A trial
succeeds when the flight turns the figure one full turn (|Δpitch| within ``FULL_TURN_SLACK`` of
2π, either way), lands on the foot, and every recovery hop lands on the foot, the last with the
leg upright (``sequence.UPRIGHT``); a failure names its stage (``fall:body in the flip``). Its
measures also give the peak height αh (m), the turn (rad), the recovery speed (m/s), ``spread``
(the recovery hops' speeds' standard deviation, m/s: the anchor cost, as hop's) and ``lean``
(rad, the leg from vertical at the last recovery hop).
"""

from __future__ import annotations

import math

from acrocur.action import Action, Piece
from acrocur.action_space import ActionSpace
from acrocur.simulator import Simulator
from acrocur.skills.base import Skill, trial_outcome
from acrocur.skills.sequence import FULL_TURN_SLACK, Sequence, Stage
from acrocur.trial import TrialOutcome, TrialSpec

__all__ = ["FULL_TURN_SLACK", "Flip"]


class Flip(Skill):
    name = "flip"
    task_params = ("length",)
    explore_grid = {"length": (0.0, 4.0, 0.05)}
    tolerance = {"length": 0.1}  # 10 % of the paper's 1.6–2.6 m
    paper_range = {"length": (1.6, 2.6)}
    needs = ("hop",)
    # Small steps: a flip's successes lie on a thin manifold, which wide mutations leave
    # (docs/decisions.md).
    explore_scale = 0.4
    # A quarter into its explore, an R is fitted on its full-turn landings so far; the rest of
    # its trials recover with it instead of the rule (docs/decisions.md).
    refits_recovery_at = 0.25
    recovery_skills = ("flip",)

    @property
    def space(self) -> ActionSpace:
        lo, hi = self.morph.hip.range
        return ActionSpace(
            n_pieces=5,
            duration=(0.08 * self.tau, 2.4 * self.tau),
            theta=(max(lo, -2.5), min(hi, 2.5)),
            kp=(self._kp(5.0), self._kp(160.0)),
        )

    def seed_action(self) -> Action:
        """A stiff brief lean back, a slow soft fold forward that tips the figure back, a hard
        swing of the body back that throws it up and round, the body thrown forward again to
        turn the legs under, and a firm hold for the landing: a flip of about 1.3 m on C1 that
        recovers (how it was found: docs/decisions.md)."""
        t, kp = self.tau, self._kp
        return Action(
            (
                Piece(round(0.6573 * t, 4), -0.389, round(kp(40.39), 2)),
                Piece(round(1.4757 * t, 4), 2.4677, round(kp(6.78), 2)),
                Piece(round(1.6364 * t, 4), -1.2629, round(kp(41.51), 2)),
                Piece(round(2.3756 * t, 4), 0.9046, round(kp(59.67), 2)),
                Piece(0.0, 1.1156, round(kp(44.42), 2)),
            )
        )

    def run_trial(self, sim: Simulator, spec: TrialSpec) -> TrialOutcome:
        recovery = self.recovery_of(spec)  # None until one is fitted: the rule
        seq = Sequence(
            [Stage("skill", "the flip", action=spec.action, recovery=recovery)]
            + Sequence.recovery(),
            self.model_of(spec, "hop"),
        )
        sim.reset(*sim.rest_state())
        start_pitch = sim.physics.state().pitch
        ep = seq.run(sim)
        (flip,) = seq.skill_results(ep)
        if flip.landed:
            achieved = {"length": flip.length, "height": flip.height, "turn": flip.turn}
            if flip.full_turn:
                achieved["recovery_speed"] = flip.recovery_speed
                achieved["spread"] = flip.spread
        else:
            achieved = {"turn": ep.end.pitch - start_pitch}
        if (lean := seq.final_lean(ep)) is not None:
            achieved["lean"] = lean
        failure = seq.failure(ep)
        return trial_outcome(spec, ep, achieved, failure)

    def achieve_score(self, outcome: TrialOutcome) -> float:
        # How far from a full turn, then how many recovery hops landed: a flip that lands but
        # falls on hopping on is closer to a success than one that never turns. The error is
        # capped at π, not at 2π as a skill from a hop's (docs/morphologies.md).
        error = min(math.pi, abs(abs(outcome.achieved.get("turn", 0.0)) - 2 * math.pi))
        if not outcome.n_landings:
            return 20.0 + error
        if "recovery_speed" not in outcome.achieved:
            return 10.0 + error
        score = error - (self.stood(outcome) - 1)
        in_grid = outcome.success and self.descriptor(outcome) is not None
        return score - (10.0 if in_grid else 0.0)

    def quality(self, outcome: TrialOutcome) -> float:
        return -outcome.achieved["spread"]
