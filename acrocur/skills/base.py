"""What every skill defines: its parameters, action space, seed, trial, and phase objectives.

A skill is data plus a few small functions; the phases (``acrocur.phases``) are generic and
ask the skill only for these. Bodies enter through the constructor, so search scales can be
derived from the body rather than fixed.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import ClassVar

from acrocur.action import Action
from acrocur.action_space import ActionSpace
from acrocur.model import hip_inertia
from acrocur.morphology import Morphology
from acrocur.simulator import Episode, Simulator
from acrocur.trial import LandingRecord, TrialOutcome, TrialSpec

GRAVITY = 9.81  # m/s²

# The task parameters' units and the paper's symbols for them.
UNITS = {"speed": "m/s", "length": "m", "height": "m"}
SYMBOLS = {"speed": "αv", "length": "αl", "height": "αh"}


def describe(values: dict[str, float], params) -> str:
    """'speed 1.05 m/s, height 1.60 m': the task parameters among ``values``, with units."""
    return ", ".join(
        f"{k} {values[k]:.2f} {UNITS.get(k, '')}".rstrip() for k in params if k in values
    )


class Skill(ABC):
    name: ClassVar[str]
    task_params: ClassVar[tuple[str, ...]]  # T, e.g. ("speed",)
    init_params: ClassVar[tuple[str, ...]] = ()  # I
    # Explore's behaviour space: parameter -> (lo, hi, cell width), in the parameter's unit.
    explore_grid: ClassVar[dict[str, tuple[float, float, float]]]
    # How close an achieved parameter must come to the request, in its unit (spec §9: 10 % of
    # the paper's range).
    tolerance: ClassVar[dict[str, float]]
    # The paper's range of each parameter, for reports.
    paper_range: ClassVar[dict[str, tuple[float, float]]]
    # Skills whose learned models this skill's trials call on (a flip recovers by hopping): they
    # must be learned first, and their frozen models travel with every trial spec.
    needs: ClassVar[tuple[str, ...]] = ()
    # Explore's steps in the unit cube, as a share of its defaults: a skill whose successes lie
    # on a thin manifold (a flip) needs smaller ones.
    explore_scale: ClassVar[float] = 1.0

    def __init__(self, morph: Morphology):
        self.morph = morph
        # Body-derived scales: a pendulum time of the body link, and the hip inertia, so seeds
        # and bounds written in them mean the same motion on a body of other proportions.
        self.tau = math.sqrt(morph.body.length / GRAVITY)  # s
        self.inertia = hip_inertia(morph)  # kg·m²

    def _kp(self, omega: float) -> float:
        """N·m/rad giving the hip a natural frequency ``omega`` (rad/s)."""
        return self.inertia * omega**2

    @property
    @abstractmethod
    def space(self) -> ActionSpace: ...

    @abstractmethod
    def seed_action(self) -> Action:
        """The hand-made first attempt of the achieve phase."""

    @abstractmethod
    def run_trial(self, sim: Simulator, spec: TrialSpec) -> TrialOutcome: ...

    @abstractmethod
    def achieve_score(self, outcome: TrialOutcome) -> float:
        """Lower is better; guides the achieve search toward a first success."""

    def descriptor(self, outcome: TrialOutcome) -> tuple[float, ...] | None:
        """Where a success lands in explore's behaviour space, or None outside it."""
        values = []
        for p, (lo, hi, _) in self.explore_grid.items():
            v = outcome.achieved.get(p)
            if v is None or not lo <= v < hi:
                return None
            values.append(v)
        return tuple(values)

    @abstractmethod
    def quality(self, outcome: TrialOutcome) -> float:
        """Higher is better, among successes in one explore cell."""


def landing_records(ep: Episode) -> tuple[LandingRecord, ...]:
    return tuple(
        LandingRecord(L.index, L.state, L.takeoff_time, L.takeoff_foot_x, L.peak_height)
        for L in ep.landings
    )
