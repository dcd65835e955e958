"""Hop-roll: from a hop at speed αv, the figure pitches forward onto its body, rolls over it
and lands on its foot (the trial: ``skills/from_hop.py``). The body may touch the ground in
the roll's stage, and the roll's length counts from the foot at its start: the body's touch
ends the flight the roll began with.

Its achieve phase starts from a shipped seed action (spec §6), found by a short search on C1
and written in the body's own scales (see docs/decisions.md).
"""

from __future__ import annotations

from acrocur.action import Action, Piece
from acrocur.action_space import ActionSpace
from acrocur.skills.from_hop import FromHop
from acrocur.skills.sequence import stood
from acrocur.trial import TrialOutcome


class HopRoll(FromHop):
    name = "hop-roll"
    needs = ("hop",)
    recovery_skills = ("hop-roll",)  # its trials recover with the R fitted for it
    # A roll lands unlike the flips and hop-flips whose R its first trials take: a quarter into
    # its explore it fits one on its own landings (docs/decisions.md).
    refits_recovery_at = 0.25
    body_contact = True
    # A roll's height follows from its length: small changes of a roll's action move the two
    # along one line (scripts/probes/outcome_spread.py; docs/decisions.md). So a request gives
    # the hop speed and the length, and the report gives the heights reached.
    follows = ("height",)
    length_from_start = True
    # Lengths to 6 m: a short-footed body's rolls land far further on than C1's.
    explore_grid = {
        "speed": (0.0, 3.0, 0.1),
        "length": (0.0, 6.0, 0.1),
        "height": (0.5, 3.0, 0.05),
    }
    tolerance = {"speed": 0.14, "length": 0.15, "height": 0.03}  # 10 % of the paper's ranges
    paper_range = {"speed": (0.5, 1.9), "length": (0.5, 2.0), "height": (1.2, 1.5)}
    explore_scale = 0.4

    @property
    def space(self) -> ActionSpace:
        lo, hi = self.morph.hip.range
        return ActionSpace(
            n_pieces=4,
            duration=(0.05 * self.tau, 2.4 * self.tau),
            theta=(max(lo, -2.5), min(hi, 2.5)),
            kp=(self._kp(5.0), self._kp(160.0)),
        )

    def seed_action(self) -> Action:
        """A stiff fold forward (the body down in front); a soft pull back past straight,
        which vaults the leg over the planted body; a soft fold for the landing; a stiff hold
        the other way. Made for C1, on a softer ground, from a 1.0 m/s gait by a short CMA-ES
        search; on the firm ground it falls short of the full turn, a start for achieve's
        search (docs/decisions.md)."""
        t, kp = self.tau, self._kp
        return Action(
            (
                Piece(round(0.8110 * t, 4), 2.4571, round(kp(47.45), 2)),
                Piece(round(2.1487 * t, 4), -0.6939, round(kp(13.71), 2)),
                Piece(round(2.3506 * t, 4), 0.6558, round(kp(14.44), 2)),
                Piece(0.0, -2.4992, round(kp(139.5), 2)),
            )
        )

    def seed_init(self) -> dict[str, float]:
        # The seed was made from 1.0 m/s hops; where the run's hops do not reach it, the nearest.
        lo, hi = self.init_space()["speed"]
        return {"speed": min(hi, max(lo, 1.0))}

    def stood(self, outcome: TrialOutcome) -> float:
        # A roll that lands its recovery hops leaning ranks by how far it leans; the flip and
        # hop-flip do not, it cost them more than it gave (docs/decisions.md).
        return stood(outcome)
