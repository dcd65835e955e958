"""Generalize: fit a chain model T → A from the log, and validate it with new trials.

1. **Choose.** The skill's successes in the log (DuckDB), binned ``BIN`` wide along the task
   parameter; over the widest run of non-empty bins, dynamic programming picks one per bin so
   that neighbours are close in the action cube (their blend stays on the manifold of
   successes) and steady (low spread).
2. **Repair** (rounds of ``ROUND`` trials) at uniform requests over the chain's span: a success
   landing between the two anchors it was blended from becomes an anchor; a segment whose blend
   failed returns its nearest anchor from then on.
3. **Verify** (the last ``VERIFY_SHARE`` of the budget, at least ``VERIFY_MIN`` trials) the frozen
   model at uniform random requests: the verified range is the widest interval in which at least
   ``RELIABILITY`` succeeded within tolerance, the reliability that share.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from acrocur.action import Action
from acrocur.phases.base import Draft, Phase
from acrocur.skill_model import Anchor, ChainModel
from acrocur.skills.base import Skill
from acrocur.trial import TrialOutcome, TrialSpec

BIN = 0.05  # task-parameter bin of the initial chain, in its unit
PER_BIN = 16  # candidates per bin considered by the chain search
SPREAD_WEIGHT = 2.0  # cost of an anchor's spread against squared action distance
ROUND = 64  # trials per repair round
VERIFY_SHARE = 0.4  # of the phase budget, spent on verifying the frozen model
VERIFY_MIN = 64
RELIABILITY = 0.9  # the bar of spec §9
MIN_SPACING = 0.01  # closest two anchors may be, in the parameter's unit


@dataclass(frozen=True)
class Candidate:
    trial_id: int
    action: Action
    value: float  # achieved task parameter
    spread: float


class Generalize(Phase):
    name = "generalize"

    def __init__(
        self,
        skill: Skill,
        *,
        seed: tuple[int, ...],
        budget: int,
        candidates: Sequence[Candidate],
        query: str = "",
    ):
        super().__init__(seed=seed, budget=budget)
        self.skill = skill
        self.param = skill.task_params[0]
        self.tol = skill.tolerance[self.param]
        self.candidates = list(candidates)
        self.verify_n = min(budget, max(VERIFY_MIN, int(VERIFY_SHARE * budget)))
        self.model = self._initial_chain(query) if candidates else None
        self.verification: list[tuple[float, bool, float | None]] = []
        self._asked_verification = False

    @property
    def done(self) -> bool:
        return super().done or self.model is None or len(self.model.anchors) < 2

    @property
    def verifying(self) -> bool:
        return self.remaining <= self.verify_n

    # --- the initial chain ---------------------------------------------------------------
    def _initial_chain(self, query: str) -> ChainModel:
        space = self.skill.space
        bins: dict[int, list[Candidate]] = {}
        for c in self.candidates:
            bins.setdefault(int(np.floor(c.value / BIN)), []).append(c)
        # Neighbouring anchors may skip empty bins while the nearer of two is within tolerance:
        # anchors m bins apart differ by at most (m + 1)·BIN.
        run = _longest_run(sorted(bins), max_step=max(1, int(2 * self.tol / BIN) - 1))
        layers = [sorted(bins[b], key=lambda c: (c.spread, c.trial_id))[:PER_BIN] for b in run]
        xs = [[space.to_unit(c.action) for c in layer] for layer in layers]
        # cost[i][k]: best chain cost ending in candidate k of layer i
        cost = [np.array([SPREAD_WEIGHT * c.spread for c in layers[0]])]
        back: list[np.ndarray] = []
        for i in range(1, len(layers)):
            prev = np.array(xs[i - 1])
            cur = np.array(xs[i])
            d2 = ((cur[:, None, :] - prev[None, :, :]) ** 2).sum(axis=2)
            total = d2 + cost[-1][None, :]
            back.append(total.argmin(axis=1))
            node = np.array([SPREAD_WEIGHT * c.spread for c in layers[i]])
            cost.append(total.min(axis=1) + node)
        k = int(cost[-1].argmin())
        chosen = [layers[-1][k]]
        for i in range(len(layers) - 1, 0, -1):
            k = int(back[i - 1][k])
            chosen.append(layers[i - 1][k])
        anchors = [Anchor(c.value, c.action, c.trial_id) for c in reversed(chosen)]
        return ChainModel(self.skill.name, self.param, anchors, query=query, tolerance=self.tol)

    # --- ask / tell ----------------------------------------------------------------------
    def ask(self, batch: int) -> list[Draft]:
        rng = self.rng(batch)
        lo, hi = self.model.span
        self._asked_verification = self.verifying
        n = min(ROUND, self.remaining if self.verifying else self.remaining - self.verify_n)
        values = rng.uniform(lo, hi, size=n)
        return [
            Draft(self.model.action_for(float(v)), request={self.param: float(v)}) for v in values
        ]

    def _tell(self, specs: Sequence[TrialSpec], outcomes: Sequence[TrialOutcome]) -> None:
        if self._asked_verification:
            for spec, out in zip(specs, outcomes, strict=True):
                self.verification.append(self._judge(spec, out))
            if self.remaining <= 0:
                self._conclude()
            return
        failing: set[int] = set()
        for spec, out in zip(specs, outcomes, strict=True):
            request = spec.request[self.param]
            i = self.model.segment(request)
            a, b = self.model.anchors[i], self.model.anchors[i + 1]
            achieved = out.achieved.get(self.param) if out.success else None
            if achieved is None or abs(achieved - request) > self.tol:
                failing.add(a.trial_id)
            elif a.blend and a.s < achieved < b.s and self._room_for(achieved):
                self.model.insert(Anchor(achieved, spec.action, spec.trial_id))
        for i, anchor in enumerate(self.model.anchors[:-1]):
            if anchor.trial_id in failing:
                self.model.stop_blending(i)

    def _judge(self, spec: TrialSpec, out: TrialOutcome) -> tuple[float, bool, float | None]:
        request = spec.request[self.param]
        achieved = out.achieved.get(self.param) if out.success else None
        ok = achieved is not None and abs(achieved - request) <= self.tol
        return (request, ok, achieved)

    def _room_for(self, value: float) -> bool:
        s = [a.s for a in self.model.anchors]
        return all(abs(value - v) >= MIN_SPACING for v in s)

    def _conclude(self) -> None:
        """Verified range and reliability from the verification trials."""
        results = sorted(self.verification)
        lo_hi = widest_reliable(results, RELIABILITY)
        m = self.model
        if lo_hi is None:
            m.verified, m.reliability = None, 0.0
        else:
            i, j = lo_hi
            inside = results[i : j + 1]
            m.verified = self._to_end_anchors(results[i][0], results[j][0])
            m.reliability = sum(ok for _, ok, _ in inside) / len(inside)
        m.validation = {
            "blend_share": m.blend_share,
            "trials": len(results),
            "in_range": 0 if lo_hi is None else lo_hi[1] - lo_hi[0] + 1,
            "successes": sum(ok for _, ok, _ in results),
            "requests": [[r, ok] for r, ok, _ in results],
        }

    def _to_end_anchors(self, lo: float, hi: float) -> tuple[float, float]:
        """Extend a verified interval that reaches the chain's end segment to the end anchor:
        a request at an anchor gets that anchor's own action, a stored success from rest."""
        s = [a.s for a in self.model.anchors]
        if lo <= s[1]:
            lo = s[0]
        if hi >= s[-2]:
            hi = s[-1]
        return (lo, hi)


def _longest_run(keys: list[int], *, max_step: int) -> list[int]:
    """The widest run of sorted bin keys in which neighbours are at most ``max_step`` apart."""
    best: list[int] = []
    run: list[int] = []
    for k in keys:
        run = run + [k] if run and k - run[-1] <= max_step else [k]
        if run[-1] - run[0] > (best[-1] - best[0] if best else -1):
            best = run
    return best


def widest_reliable(results, share: float) -> tuple[int, int] | None:
    """Indices (i, j) of the widest request interval whose success share is ≥ ``share``."""
    n = len(results)
    ok = np.cumsum([0] + [int(r[1]) for r in results])
    best, width = None, -1.0
    for i in range(n):
        for j in range(i, n):
            count = j - i + 1
            if count >= 5 and (ok[j + 1] - ok[i]) >= share * count:
                w = results[j][0] - results[i][0]
                if w > width:
                    best, width = (i, j), w
    return best
