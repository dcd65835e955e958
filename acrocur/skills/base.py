"""What every skill defines: its parameters, action space, seed, trial, and phase objectives.

A skill is data plus a few small functions; the phases (``acrocur.phases``) are generic and
ask the skill only for these. Bodies enter through the constructor, so search scales can be
derived from the body rather than fixed.
"""

from __future__ import annotations

import json
import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from acrocur.action import Action
from acrocur.action_space import ActionSpace
from acrocur.mjcf import hip_inertia
from acrocur.morphology import Morphology
from acrocur.simulator import Episode, Simulator
from acrocur.skill_model import model_from_dict
from acrocur.trial import LandingRecord, TrialOutcome, TrialSpec

GRAVITY = 9.81  # m/s²

# The task parameters' units and the paper's symbols for them.
UNITS = {"speed": "m/s", "length": "m", "height": "m", "time": "s"}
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
    # task parameters a request does not set: they follow from the others, and the skill's
    # verified range leaves them out (its model's validation says what they come to)
    follows: ClassVar[tuple[str, ...]] = ()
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
    # Those of ``needs`` of which one verified range is enough: the others, unverified, are
    # left out (acrobatics chains the skills that have one).
    needs_any: ClassVar[tuple[str, ...]] = ()
    # Those of ``needs`` used where they have a verified range and left out where not (a body
    # that learned no flip still chains its hop-rolls: acrobatics only opens a chain with one).
    optional: ClassVar[tuple[str, ...]] = ()
    # Explore's steps in the unit cube, as a share of its defaults: a skill whose successes lie
    # on a thin manifold (a flip) needs smaller ones.
    explore_scale: ClassVar[float] = 1.0
    # The needed models that travel with every trial spec (None: all of them). Acrobatics needs
    # every skill's model to draw its chains, but its trials carry their actions and call on
    # hop alone.
    carried: ClassVar[tuple[str, ...] | None] = None
    # Whether an R is fitted from the log's landing states before it is learned (the skills
    # after the flip), for its trials to recover with instead of the rule.
    fits_recovery: ClassVar[bool] = False
    # Share of its explore after which an R is fitted from its own landings so far, for the
    # rest of its trials (the flip: no landing of a skill is in the log before it; the
    # hop-flip and hop-roll: their landings are unlike those of the skills before them, an R of
    # which their first trials take); None: never.
    refits_recovery_at: ClassVar[float | None] = None
    # The skills whose fitted R its trials use (a hop-flip: its own; acrobatics: the chained).
    recovery_skills: ClassVar[tuple[str, ...]] = ()
    # The model its generalize phase fits: "chain" (one task parameter, validated with a third
    # of the skill's trials) or "nearest" (several parameters, from the archive).
    model_kind: ClassVar[str] = "chain"
    # Share of the skill's budget spent validating its model (paper: a third for hop and flip).
    validation_share: ClassVar[float] = 1 / 3

    def __init__(self, morph: Morphology):
        self.morph = morph
        # Body-derived scales: a pendulum time of the body link, and the hip inertia, so seeds
        # and bounds written in them mean the same motion on a body of other proportions.
        self.tau = math.sqrt(morph.body.length / GRAVITY)  # s
        self.inertia = hip_inertia(morph)  # kg·m²
        self._models: dict[str, tuple[str, Any]] = {}  # skill -> (model JSON, parsed model)

    # --- the models of the skills this one calls on ----------------------------------------
    def model_of(self, spec: TrialSpec, name: str):
        """The frozen ``name`` model the spec carries, parsed once per model text."""
        text = spec.model_json(name)
        held = self._models.get(name)
        if held is None or held[0] != text:
            held = (text, model_from_dict(json.loads(text)))
            self._models[name] = held
        return held[1]

    def recovery_of(self, spec: TrialSpec, skill: str | None = None):
        """The R fitted for ``skill`` (this one by default) the spec carries; None where it
        carries none (the rule then)."""
        name = f"recovery-{skill or self.name}"
        if not any(n == name for n, _ in spec.context):
            return None
        return self.model_of(spec, name)

    @classmethod
    def lacking(cls, verified) -> list[str]:
        """The needed skills whose missing verified range keeps this one from running, given
        ``verified(name)``: every one of ``needs`` but ``needs_any`` and ``optional``, and
        ``needs_any`` too where none of them has one."""
        spare = (*cls.needs_any, *cls.optional)
        out = [n for n in cls.needs if n not in spare and not verified(n)]
        if cls.needs_any and not any(verified(n) for n in cls.needs_any):
            out += list(cls.needs_any)
        return out

    def bind(self, context: tuple[tuple[str, str], ...]) -> None:
        """Take the frozen models of the skills this one needs, as the run has them: seeds, the
        init parameters' ranges and acrobatics' chains are drawn from them (a hop-flip starts
        from the flip)."""
        for name, text in context:
            self._models[name] = (text, model_from_dict(json.loads(text)))

    def bound(self, name: str):
        """A model taken by :meth:`bind`."""
        try:
            return self._models[name][1]
        except KeyError:
            raise KeyError(f"{self.name} was not given a {name} model") from None

    # --- the genome the searches move in: the action's unit cube, then the init parameters -
    def init_space(self) -> dict[str, tuple[float, float]]:
        """The range of each initial-condition parameter, in its unit (none by default)."""
        return {}

    def to_genome(self, action: Action, init: dict[str, float]) -> np.ndarray:
        x = self.space.to_unit(action)
        box = self.init_space()
        if not box:
            return x
        u = [(init[k] - lo) / (hi - lo) for k, (lo, hi) in box.items()]
        return np.concatenate([x, np.clip(u, 0.0, 1.0)])

    def from_genome(self, x: np.ndarray) -> tuple[Action, dict[str, float]]:
        x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
        n = self.space.dim
        init = {
            k: float(lo + u * (hi - lo))
            for u, (k, (lo, hi)) in zip(x[n:], self.init_space().items(), strict=True)
        }
        return self.space.from_unit(x[:n]), init

    def seed_init(self) -> dict[str, float]:
        """The initial conditions the seed action is first tried from."""
        return {}

    def seed_candidates(self) -> list[tuple[Action, dict[str, float]]]:
        """(action, init) pairs the achieve phase tries first: the seed, by default."""
        return [(self.seed_action(), self.seed_init())]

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

    def stood(self, outcome: TrialOutcome) -> float:
        """How near a failure came to a success, in landings, for the searches to rank failures
        by (higher is nearer): here, the landings it stood."""
        return float(outcome.n_landings)


def trial_outcome(
    spec: TrialSpec, ep: Episode, achieved: dict[str, float], failure: str | None
) -> TrialOutcome:
    """A trial's outcome from its episode: a success where there is no ``failure``."""
    return TrialOutcome(
        trial_id=spec.trial_id,
        success=failure is None,
        failure=failure,
        achieved=achieved,
        landings=landing_records(ep),
        sim_time=ep.time,
        steps=ep.steps,
    )


def landing_records(ep: Episode) -> tuple[LandingRecord, ...]:
    return tuple(
        LandingRecord(L.index, L.state, L.takeoff_time, L.takeoff_foot_x, L.peak_height)
        for L in ep.landings
    )
