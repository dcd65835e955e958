"""Hop recovery: after a flip (or a roll) lands, hop takes over (paper, section 3: R : s → αv).

Two forms. The **rule** (:func:`recovery_speed`), while the log holds no landing to learn from:
the hop model's action at the speed nearest the landing's forward COM speed (m/s), so the first
hop neither brakes nor pushes much. The **fitted recovery** (:class:`RecoveryModel`,
:func:`fit`), from the log's landing states: a quarter into the explore of each skill that
lands a turn (flip, hop-flip, hop-roll), from its own landings; before that its trials take
the R fitted before them, or fit one where there is none to take. A flip lands at 2.5–3 m/s,
hip bent far forward and still turning, far from any hop gait, so R is a short controller
rather than one hop speed (docs/decisions.md):

1. ``TRANSITIONS`` fixed transition hops, by CMA-ES over landings, to stand the most hops after;
2. the **catch**: the library's gait (``gaits.py``) nearest the landing after them, each hop
   corrected by its LQR gain, p = p* − K (e − e*); R(s) is its speed;
3. the **ramp**: the gait one ``RAMP_STEP`` nearer a target speed every ``RAMP_DWELL`` hops; a
   chain's (:class:`SettlingRecovery`) moves ``RAMP_RATE`` a hop, only from a landing on its gait.

A learned skill's R also keeps **cases** (``recovery_cases.py``): landings its model makes from
the starts a sequence gives, each with the transition hops found to recover it. A landing takes
the transitions of the case nearest it (in LQR scales); an R without cases takes ``transitions``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from acrocur import gaits
from acrocur.action import Action
from acrocur.action_space import ActionSpace
from acrocur.chain_model import ChainModel, ModelError
from acrocur.gaits import GaitLibrary
from acrocur.phases import cmaes
from acrocur.physics import FigureState

RECOVERY_HOPS = 5  # hops after the skill's landing (spec §5)
TRANSITIONS = 2  # fixed hops between a fast landing and the catch
RAMP_STEP = 0.1  # m/s: a ramp's change of gait
RAMP_DWELL = 2  # hops at each gait of a ramp
# A chain's ramp (SettlingRecovery) moves the gait it holds RAMP_RATE a hop, and only from a
# landing on that gait: within SETTLED of its fixed landing, or where the landings have stopped
# moving (within STILL of the one before or the one before that; a gait's LQR may hold a
# landing a little off its fixed one for good, or in a cycle of two). A landing a whole gait
# off the one held may never come back, so the ramp is slow (docs/decisions.md, "The chain
# ramp's rate").
RAMP_RATE = 0.05  # m/s a hop
SETTLED = 1.0  # LQR scales
STILL = 0.1  # LQR scales
STATES = 300  # landing states drawn from the log at most
# The fit
FIT_STATES = 24  # landings a candidate is scored on (and as many held out)
FIT_HOPS = 20  # hops after the landing a candidate is scored over
FIT_GENERATIONS = 40
FIT_POPSIZE = 12
FIT_SIGMA = 0.1  # unit-cube step of the CMA-ES over the transition hops
MIN_FIT_LANDINGS = 8  # landings a skill's own R is fitted from at least, mid-explore


def recovery_speed(hop: ChainModel, landing: FigureState) -> float:
    """m/s: R(s) by the rule, the hop speed to recover from landing state ``landing``."""
    lo, hi = hop.verified
    return min(hi, max(lo, landing.com_vx))


@dataclass(frozen=True)
class Case:
    """A landing (its landing vector ``e``, ``gaits.landing_vector``) and the transition hops
    found to recover it."""

    e: tuple[float, ...]
    transitions: tuple[Action, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"e": list(self.e), "transitions": [a.to_list() for a in self.transitions]}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Case:
        return cls(tuple(d["e"]), tuple(Action.from_list(a) for a in d["transitions"]))


@dataclass
class RecoveryModel:
    """The fitted recovery: ``transitions`` (hop actions), the gait library, the ramp's
    default ``target`` (m/s); ``hops``, the hops after a landing it was fitted to stand, and
    the hops stood (of those) from each held-out landing; the landings' trials;
    ``first_trial``, the id of the first trial that recovers with it; ``cases``, where a
    landing's transitions are its nearest case's, and ``cases_check``, how they were kept
    (``recovery_cases.fit``)."""

    transitions: list[Action]
    gaits: GaitLibrary
    target: float
    held_out: list[int] = field(default_factory=list)
    trial_ids: list[int] = field(default_factory=list)
    first_trial: int = 0
    hops: int = FIT_HOPS
    cases: list[Case] = field(default_factory=list)
    cases_check: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._case_e = np.array([c.e for c in self.cases], dtype=float).reshape(-1, 6)

    def start(self, landing: FigureState, settling: bool = False) -> Recovering:
        """The controller of the hops after ``landing``; with ``settling``, the one whose ramp
        waits for each gait (:class:`SettlingRecovery`, a chain's). Every landing gets the
        transition hops first: a flip's or roll's landing lies far from any gait's."""
        kind = SettlingRecovery if settling else Recovering
        return kind(self, self.transitions_for(landing), self.target)

    def transitions_for(self, landing: FigureState) -> Sequence[Action]:
        """The transition hops from ``landing``: its nearest case's, or ``transitions``."""
        if not self.cases:
            return self.transitions
        return self.cases[gaits.nearest(self._case_e, landing)].transitions

    @property
    def recovered(self) -> float:
        """Share of the held-out landings it hopped on from for all its ``hops``."""
        return float(np.mean([h >= self.hops for h in self.held_out])) if self.held_out else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "recovery",
            "skill": "recovery",
            "transitions": [a.to_list() for a in self.transitions],
            "gaits": self.gaits.to_dict(),
            "target": self.target,
            "held_out": self.held_out,
            "recovered": self.recovered,
            "trial_ids": self.trial_ids,
            "first_trial": self.first_trial,
            "hops": self.hops,
            **({"cases": [c.to_dict() for c in self.cases]} if self.cases else {}),
            **({"cases_check": self.cases_check} if self.cases_check else {}),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RecoveryModel:
        if "transitions" not in d and "speeds" in d:
            raise ModelError(
                "this run's recovery is the earlier kind (one hop speed per landing, from "
                "acrocur before the transition hops and gaits); its trials cannot be run by "
                "this version: learn a new run"
            )
        return cls(
            [Action.from_list(a) for a in d["transitions"]],
            GaitLibrary.from_dict(d["gaits"]),
            d["target"],
            d.get("held_out", []),
            d["trial_ids"],
            int(d.get("first_trial", 0)),
            d.get("hops", FIT_HOPS),
            [Case.from_dict(c) for c in d.get("cases", [])],
            d.get("cases_check", {}),
        )


class Recovering:
    """One recovery under way: call :meth:`next` at each landing after the skill's."""

    def __init__(self, model: RecoveryModel, transitions: Sequence[Action], target: float):
        self.model = model
        self.transitions = list(transitions)
        self.target = target
        self.hops = 0  # hops emitted so far
        self.gait: int | None = None  # the library's gait being held, once caught
        self._dwell = 0

    @property
    def speed(self) -> float:
        """m/s: the gait caught, or NaN before the catch."""
        return math.nan if self.gait is None else self.model.gaits.speeds[self.gait]

    def next(self, state: FigureState, toward: float | None = None) -> Action:
        """The hop from landing ``state``, the ramp heading for ``toward`` m/s (default: the
        recovery's target)."""
        self.hops += 1
        if self.hops <= len(self.transitions):
            return self.transitions[self.hops - 1]
        library = self.model.gaits
        if self.gait is None:
            self.gait = library.nearest_state(state)
        else:
            self._dwell += 1
            if self._dwell >= RAMP_DWELL:
                self._dwell = 0
                target = self.target if toward is None else toward
                self.gait = library.step_toward(self.gait, target, RAMP_STEP)
        return library.hop(self.gait, state)

    def holds(self, speed: float) -> bool:
        """Whether the recovery holds the library's gait nearest ``speed`` m/s."""
        return self.gait == self.model.gaits.index(speed)


class SettlingRecovery(Recovering):
    """A recovery whose ramp waits for each gait: the gait held (any speed, between the
    library's by :meth:`GaitLibrary.at`) moves ``RAMP_RATE`` toward the target from each
    landing on it, and no further from any other. A chain's: its ramp to the next skill's hop
    speed ends when the figure hops on that gait, not when the gait is switched to it. (The
    skills' own trials keep :class:`Recovering`, the recovery their points were judged with.)"""

    def __init__(self, model: RecoveryModel, transitions: Sequence[Action], target: float):
        super().__init__(model, transitions, target)
        self.held: float | None = None  # m/s: the gait held, once caught
        self._last: np.ndarray | None = None  # the landing vector before, in LQR scales
        self._before: np.ndarray | None = None  # and the one before that
        self.settled = False  # whether the last landing was on the gait held

    @property
    def speed(self) -> float:
        return math.nan if self.held is None else self.held

    def next(self, state: FigureState, toward: float | None = None) -> Action:
        self.hops += 1
        if self.hops <= len(self.transitions):
            return self.transitions[self.hops - 1]
        library = self.model.gaits
        if self.held is None:  # the catch
            self.gait = library.nearest_state(state)
            self.held = library.speeds[self.gait]
        e = gaits.landing_vector(state) / gaits.STATE_SCALE
        # still: where the landing before, or the one before that, was this one (a recovery can
        # lock into a cycle of a hop and a stumble, never still from one hop to the next)
        still = any(
            x is not None and float(np.linalg.norm(e - x)) <= STILL
            for x in (self._last, self._before)
        )
        self._before, self._last = self._last, e
        self.settled = library.off(self.held, state) <= SETTLED or still
        if self.settled:
            target = self.target if toward is None else toward
            self.held += max(-RAMP_RATE, min(RAMP_RATE, target - self.held))
            self.gait = library.index(self.held)
        return library.hop_at(self.held, state)

    def holds(self, speed: float) -> bool:
        """Whether the gait held is the one at ``speed`` m/s and the last landing was on it."""
        return self.held is not None and abs(self.held - speed) < 1e-9 and self.settled


def hops_stood(sim, model: RecoveryModel, landing: FigureState, hops: int | None = None) -> int:
    """Hops ``model`` stands from ``landing``, of ``hops`` (``FIT_HOPS``; one more when all of
    them land)."""
    hops = FIT_HOPS if hops is None else hops
    sim.reset(np.array(landing.qpos), np.array(landing.qvel))
    recovering = model.start(landing)
    ep = sim.run(lambda L, k: recovering.next(L.state if L else landing) if k < hops else None)
    return len(ep.landings) + int(ep.completed)


def _score(sim, item) -> float:
    """Mean hops stood (of the model's ``hops``) over landings: ``item`` = (model dict,
    landing states)."""
    model_dict, landings = item
    model = RecoveryModel.from_dict(model_dict)
    return float(np.mean([hops_stood(sim, model, s, model.hops) for s in landings]))


def fit(
    runner,
    library: GaitLibrary,
    space: ActionSpace,
    target: float,
    landings: Sequence[tuple[int, FigureState]],
    *,
    seed: tuple[int, ...],
    starts: Sequence[Sequence[Action]] = (),
    hops: int = FIT_HOPS,
    progress=None,
) -> RecoveryModel:
    """The transition hops, by CMA-ES in the hop's unit cube ``space``, that stand most hops
    (of ``hops``) over every other of ``FIT_STATES * 2`` landings drawn evenly from
    ``landings``; scored on the rest. The search starts at whichever of the library's fastest
    gait's action hopped twice and ``starts`` (earlier fits' transitions) stands most hops on
    the landings it is fitted on. ``runner`` evaluates the candidates (``runner.map``)."""
    picked = list(landings)
    if len(picked) > 2 * FIT_STATES:
        picked = [picked[i] for i in np.linspace(0, len(picked) - 1, 2 * FIT_STATES).astype(int)]
    train, held = [s for _, s in picked[0::2]], [s for _, s in picked[1::2]]
    fastest = gaits.action(np.array(library.p[-1]))
    dim = space.dim

    def model_of(x: np.ndarray) -> RecoveryModel:
        x = np.clip(x, 0.0, 1.0)
        moves = [space.from_unit(x[i * dim : (i + 1) * dim]) for i in range(TRANSITIONS)]
        return RecoveryModel(moves, library, target, trial_ids=[t for t, _ in picked], hops=hops)

    candidates = [
        np.concatenate([space.to_unit(a) for a in moves])
        for moves in ([fastest] * TRANSITIONS, *starts)
    ]
    best = (math.inf, candidates[0])
    if train and len(candidates) > 1:
        # Each start scored once on the training landings: an earlier R is a start only where
        # it stands them better (one fitted over 5 hops may not over 20), and the best start is
        # kept if no candidate of the search beats it (docs/decisions.md, "The fit").
        scores = runner.map(_score, [(model_of(x).to_dict(), train) for x in candidates])
        k = int(np.argmax(scores))  # ties: the earliest
        best = (-scores[k], candidates[k])
    if train:
        es = cmaes.start(best[1], FIT_SIGMA, FIT_POPSIZE, seed)
        for generation in range(FIT_GENERATIONS):
            xs = [np.asarray(x) for x in es.ask()]
            scores = runner.map(_score, [(model_of(x).to_dict(), train) for x in xs])
            costs = [-s for s in scores]
            es.tell(xs, costs)
            i = int(np.argmin(costs))
            if costs[i] < best[0]:
                best = (costs[i], xs[i])
            if progress:
                progress(generation + 1, FIT_GENERATIONS, -best[0])
    model = model_of(best[1])
    model.held_out = [int(h) for h in runner.map(_held_out, [(model.to_dict(), s) for s in held])]
    return model


def _held_out(sim, item) -> int:
    model_dict, landing = item
    model = RecoveryModel.from_dict(model_dict)
    return hops_stood(sim, model, landing, model.hops)
