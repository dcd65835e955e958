"""A jump: one hop-flip or hop-roll point of the run's models as its rehearsal measured it.

Its motion is kept as a profile, the figure's lowest point (m) over each ``BIN`` (m) of ground
from its take-off on, so the planner can tell what ground it comes down on and what it clears;
its chance from a take-off is read from the rehearsals whose take-offs lay nearest (landing
vectors off the cruise gait, in LQR scales: :func:`off_cruise`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from acrocur.gaits import STATE_SCALE, GaitLibrary, landing_vector
from acrocur.skills.acrobatics import HOLD_HOPS
from acrocur.skills.from_hop import PRE_HOPS

HOLD = PRE_HOPS + HOLD_HOPS  # hops on the cruise gait before a jump, as a chain's later links
BIN = 0.02  # m of ground per bin of a rehearsal's profile
NEAREST = 1  # rehearsals a jump's chance from a take-off is read from


@dataclass(frozen=True)
class Jump:
    """One rehearsed point: skill, the trial it was learned in, its action; ``landing``, the
    foot's centre where it lands and ``settled``, where its recovery holds the cruise gait
    again (m from the take-off); ``low``, the figure's lowest point (m) over each ``BIN`` from
    ``start`` m on, until ``settled`` (inf where it passed nowhere near)."""

    skill: str
    trial_id: int
    request: dict[str, float]
    action: list
    start: float
    low: list[float]
    landing: float
    settled: float
    # the take-off landings it was rehearsed from (landing vectors off the cruise gait, in LQR
    # scales) and whether it succeeded from each
    takeoffs: list[list[float]] = field(default_factory=list)
    works: list[bool] = field(default_factory=list)

    @property
    def end(self) -> float:
        """m from the take-off: the far edge of the ground its motion passes over, the landing
        and the recovery's hops included (a recovery may settle back behind its landing)."""
        return self.start + len(self.low) * BIN

    @property
    def share(self) -> float:
        """The share of its rehearsals that succeeded."""
        return float(np.mean(self.works)) if self.works else 0.0

    def likely(self, e: np.ndarray) -> float:
        """The share of the ``NEAREST`` rehearsals whose take-off lay nearest ``e`` (a landing
        vector off the cruise gait, LQR scales) that succeeded: the jump's predicted chance
        from there."""
        if not self.takeoffs:
            return 1.0
        d = ((np.asarray(self.takeoffs) - e) ** 2).sum(axis=1)
        nearest = np.argsort(d, kind="stable")[:NEAREST]
        return float(np.mean(np.asarray(self.works)[nearest]))

    def lowest(self, x0: float, x1: float) -> float:
        """The figure's lowest point (m) over ground from x0 to x1 (m from the take-off)."""
        i = max(0, int(math.floor((x0 - self.start) / BIN)))
        j = min(len(self.low), int(math.ceil((x1 - self.start) / BIN)))
        return min(self.low[i:j], default=math.inf)

    def as_link(self) -> dict:
        """The jump as the chain link it was rehearsed from."""
        return {
            "skill": self.skill,
            "action": self.action,
            "request": self.request,
            "trial_id": self.trial_id,
        }


def off_cruise(gaits: GaitLibrary, cruise: float, state) -> np.ndarray:
    """A landing's state vector off the fixed landing of the gait at ``cruise`` m/s, in LQR
    scales: where a take-off lies, as :attr:`Jump.takeoffs` keeps them."""
    return (landing_vector(state) - gaits.at(cruise)[0]) / STATE_SCALE
