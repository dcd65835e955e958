"""Flip: from rest, one action throws the figure through a full turn onto its foot; then
``RECOVERY_HOPS`` recovery hops: with the run's hop model at the recovery speed R(s) of the
landing by the rule, until a quarter into its explore the flip's own R is fitted, and with
that R after (``recovery.py``; the stages: ``skills/sequence.py``).

The task parameter is the flip's length, from the foot at take-off to the foot at landing:

    αl = x_foot(landing) − x_foot(take-off)                                         (m)

A flip trial succeeds when the flight turns the figure by one full turn (|Δpitch| within
``FULL_TURN_SLACK`` of 2π, either way round), lands on the foot, and every recovery hop lands on
the foot too, the last with the leg upright (``sequence.UPRIGHT``); a failure names its stage
(``fall:leg in recovery hop 1``, ``fall:body in the flip``, ``no full turn in the flip``,
``fall:lean in recovery hop 5``). Its measures also give the flip's peak height αh (the
figure's highest point in the flight, m), the turn (rad), the recovery speed (m/s) and
``spread``, the standard deviation of the recovery hops' speeds (m/s): how calmly the figure
hops on, the anchor cost the model's chain weighs, as hop's spread; and, where every recovery
hop landed, ``lean``: how far the leg leans from vertical at the last (rad).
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
    # Measured on C1 with a 200 N·m hip: 9 % of σ = 0.005 mutations of the seed succeed, 0 % of
    # σ = 0.05; over a 2,000-trial flip (seed 1), scale 1.0 / 0.4 / 0.2 gave verified lengths
    # 2.16–2.45 / 1.43–2.18 / 1.75–2.10 m.
    explore_scale = 0.4
    # A quarter into its explore, an R is fitted on its full-turn landings so far; the rest of
    # its trials recover with it instead of the rule (docs/decisions.md, "Flip": on C1 its
    # explore found about 45 % more successes).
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
        turn the legs under, and a firm hold for the landing: a 1.33 m flip on C1 (peak 1.98 m)
        that recovers. The first achieve success of C1 (seed 1) on the firm ground, from the
        soft ground's seed, which turns 2.5 times there and falls (docs/decisions.md)."""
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
        # falls on hopping on is closer to a success than one that never turns. (Tried, not
        # kept: the error capped at 2π, as a skill from a hop's is. C3's flip achieve, whose
        # flips barely turn, then succeeded, but C1's took 305 and 833 trials on seeds 2 and
        # 3, against 209 and 65: docs/morphologies.md.)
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
