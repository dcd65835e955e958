"""Trials as plain data: what to run (a :class:`TrialSpec`) and what came of it.

A spec carries everything a worker needs, so a batch of specs can be evaluated anywhere (a
process pool, a cluster) and gives the same outcome there: the simulation is deterministic and
nothing in a trial is random.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from acrocur.action import Action
from acrocur.physics import FigureState


@dataclass(frozen=True)
class TrialSpec:
    trial_id: int
    skill: str
    phase: str  # achieve | explore | generalize | query
    action: Action
    batch: int = 0  # index of the batch it was asked in, within the run
    init: dict[str, float] = field(default_factory=dict)  # I: initial-condition parameters
    request: dict[str, float] = field(default_factory=dict)  # T asked for, where there was one
    # The frozen models of the skills the trial calls on, (skill, model JSON) pairs: a flip's
    # recovery hops use the run's hop model. Logged by digest (experience_log.py).
    context: tuple[tuple[str, str], ...] = ()
    # An acrobatics trial's chain: JSON of [{"skill", "init", "request", "action"}, ...]; the
    # other skills' trials have none.
    chain: str = ""

    def model_json(self, skill: str) -> str:
        for name, text in self.context:
            if name == skill:
                return text
        raise KeyError(f"trial {self.trial_id} carries no {skill} model")


@dataclass(frozen=True)
class LandingRecord:
    """A landing state as kept in the log (the hop-recovery mapping learns from these)."""

    index: int
    state: FigureState
    takeoff_time: float  # s
    takeoff_foot_x: float  # m
    peak_height: float | None  # m, None where not tracked


@dataclass(frozen=True)
class TrialOutcome:
    trial_id: int
    success: bool
    failure: str | None  # why it failed: "fall:body at action 4", "no-landing at action 1", …
    achieved: dict[str, float]  # achieved task parameters and measures (speed, spread, …)
    landings: tuple[LandingRecord, ...]
    sim_time: float  # s simulated
    steps: int  # physics steps
    wall_s: float = 0.0  # s of wall-clock the trial took (volatile)
    # How many landings, where ``landings`` was left out: a resume replays outcomes without
    # their landing states (the phases need only the count, and a long run's states would
    # fill the memory). None: ``len(landings)``.
    landing_count: int | None = None

    @property
    def n_landings(self) -> int:
        return len(self.landings) if self.landing_count is None else self.landing_count
