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


class HopRoll(FromHop):
    name = "hop-roll"
    needs = ("hop",)
    body_contact = True
    length_from_start = True
    explore_grid = {
        "speed": (0.0, 3.0, 0.1),
        "length": (0.0, 3.0, 0.1),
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
            kp=(self._kp(5.0), self._kp(80.0)),
        )

    def seed_action(self) -> Action:
        """A placeholder until the seed search lands (see docs/decisions.md)."""
        t, kp = self.tau, self._kp
        return Action(
            (
                Piece(round(0.2 * t, 4), 1.5, round(kp(40.0), 2)),
                Piece(round(0.4 * t, 4), -1.0, round(kp(40.0), 2)),
                Piece(round(0.6 * t, 4), 2.0, round(kp(40.0), 2)),
                Piece(0.0, 0.5, round(kp(30.0), 2)),
            )
        )
