"""Generalize for a skill of several parameters (hop-flip, hop-roll): a nearest-success model.

1. **Choose** the steadiest success in the log of each cell ``THIN`` tolerances wide; a request
   gets the action of the one nearest it, run from its own initial conditions (``NearestModel``).
2. **The box**, from the points alone: the best (:func:`_best_box`) in which ``COVERAGE`` (else
   the next of ``COVERAGES``) of random requests have a point within ``BOX_TOLERANCE`` of its width.
3. **Densify** (the first ``DENSIFY_SHARE`` of the budget) the best box covered
   ``DENSIFY_COVERAGE``: variations of the points nearest uncovered requests add points.
4. **Validate** (the rest; the paper spends none here) at uniform random requests in that box: the
   verified box is the best inside it where ``RELIABILITY`` succeeded within ``BOX_TOLERANCE`` of
   its width (spec §9), as the points bear out too.

A task parameter that follows from the others (``Skill.follows``: a height) is left out of the
boxes and the requests; the validation says what it came to. Why so: docs/decisions.md.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from acrocur.action import Action
from acrocur.phases.base import Draft, Phase
from acrocur.skill_model import NearestModel, Point
from acrocur.skills.base import Skill
from acrocur.trial import TrialOutcome, TrialSpec

THIN = 0.5  # cell of the model's points, in tolerances of each parameter
ROUND = 64  # validation trials per batch
RELIABILITY = 0.9  # the bar of spec §9
BOX_TOLERANCE = 0.1  # a verified request's error, as a share of its box's width (spec §9)
COVERAGE = 0.97  # share of a box's requests the points must cover for it to be validated
COVERAGES = (COVERAGE, 0.9, 0.8, 0.7, 0.6, 0.5)  # the shares tried in turn, where none is met
# The box densified is the best the points cover this share of (then the lower COVERAGES):
# its holes are what the densifying trials fill (why three quarters: docs/decisions.md).
DENSIFY_COVERAGE = 0.75
DENSIFY_COVERAGES = (DENSIFY_COVERAGE, *(c for c in COVERAGES if c < DENSIFY_COVERAGE))
COVER_SAMPLES = 4000
CUTS = 9  # candidate box edges per parameter: quantiles of the requests
BOXES_AT_ONCE = 256  # candidate boxes _best_box judges in one array operation
MIN_INSIDE = 20  # requests a box must hold to be judged
# Validation trials a verified box must hold. Not 20: the best of many candidate boxes is
# picked, and one of 20 requests at 90 % is a weak claim.
MIN_VERIFIED = 40
DENSIFY_SHARE = 0.5  # of the phase's budget, spent adding successes where the box lacks them
DENSIFY_SIGMA = 0.01  # step of a densifying variation, in the action's unit cube
DENSIFY_DRAWS = 8  # requests drawn per densifying trial, to find one no point covers


@dataclass(frozen=True)
class Candidate:
    trial_id: int
    action: Action
    values: tuple[float, ...]  # in the order of (init params, task params)
    spread: float


class GeneralizeNearest(Phase):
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
        self.params = (*skill.init_params, *skill.task_params)  # of the model's points
        # those the box spans and a request gives: all but the task parameters that follow
        # from the others (Skill.follows)
        self.box_params = tuple(k for k in self.params if k not in skill.follows)
        self.box_task = tuple(k for k in self.box_params if k in skill.task_params)
        self.tol = {k: skill.tolerance[k] for k in self.params}
        self._cells: set[tuple[int, ...]] = set()
        self.model = self._thin(candidates, query) if candidates else None
        self.densify_n = int(DENSIFY_SHARE * budget)
        self.densified_in: dict[str, tuple[float, float]] | None = None
        self.added = 0  # successes the densifying trials added to the model
        self._asked_densify = False
        # per validation trial: the request (all parameters), whether it succeeded, and the
        # error of each task parameter (m; inf where it was not achieved)
        self.results: list[tuple[tuple[float, ...], bool, tuple[float, ...]]] = []
        self.box: dict[str, tuple[float, float]] | None = None
        if self.model is not None:
            # the box to densify, nearly covered; without densifying trials, the one to validate
            self.box = self._covered_box(DENSIFY_COVERAGES if self.densify_n else COVERAGES)
            self.densified_in = self.box if self.densify_n else None

    @property
    def done(self) -> bool:
        return super().done or self.model is None

    def _thin(self, candidates: Sequence[Candidate], query: str) -> NearestModel:
        cells: dict[tuple[int, ...], Candidate] = {}
        for c in sorted(candidates, key=lambda c: (c.spread, c.trial_id)):
            cells.setdefault(self._cell(c.values), c)
        self._cells = set(cells)
        points = [Point(c.values, c.action, c.trial_id) for c in cells.values()]
        return NearestModel(
            self.skill.name,
            self.params,
            dict(self.tol),
            points,
            query=query,
            tolerance=dict(self.tol),
            init_params=self.skill.init_params,
            free=self.skill.follows,
        )

    def _cell(self, values) -> tuple[int, ...]:
        width = np.array([THIN * self.tol[k] for k in self.params])
        return tuple(np.floor(np.array(values) / width).astype(int).tolist())

    def _covered_box(
        self,
        shares: Sequence[float] = COVERAGES,
        within: dict[str, tuple[float, float]] | None = None,
    ) -> dict[str, tuple[float, float]]:
        """The best box (:func:`_best_box`) in which the points cover the first share of
        ``shares`` that some box meets, of random requests (no trials) over the points' span,
        or ``within`` that box: a request is covered where its nearest point lies within the
        skill's tolerance in the initial conditions (a query runs from the point's own) and
        within ``BOX_TOLERANCE`` of the box's width in each task parameter, as the validation
        will judge it. The box spans the box's parameters (a free one is not asked)."""
        params = self.box_params
        columns = [self.params.index(k) for k in params]
        x = self.model._x[:, columns]
        span = {k: (float(x[:, i].min()), float(x[:, i].max())) for i, k in enumerate(params)}
        if within is not None:
            span = dict(within)
        rng = np.random.default_rng([*self.seed, 0])
        lo, hi = self._bounds(span)
        requests = rng.uniform(lo, hi, size=(COVER_SAMPLES, len(params)))
        scale = np.array([self.tol[k] for k in params])
        errors = self._nearest_errors(requests)
        init = np.array([k in self.skill.init_params for k in params])
        near_init = (errors[:, init] <= scale[init]).all(axis=1)
        covered = (errors <= scale).all(axis=1)  # within the skill's tolerance everywhere
        if not covered.any():
            return span
        # edges where the covered requests are: points dense in a small part of a wide span
        # would otherwise fall inside one cut of it
        cuts_from = requests[covered]
        errors[:, init] = 0.0
        for share in shares:
            box = _best_box(
                requests,
                near_init,
                params,
                self.skill.paper_range,
                share,
                cuts_from,
                errors=errors,
            )
            if box is not None:
                return box
        return span

    def _bounds(self, box: dict[str, tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
        """A box's low and high edges, in the order of the box's parameters."""
        return tuple(np.array([box[k][i] for k in self.box_params]) for i in (0, 1))

    def _nearest_values(self, requests: np.ndarray) -> np.ndarray:
        """Per request (rows of the box's parameters): its nearest point's values, every
        parameter's (the model's order), which is where the model's answer lands (a trial
        replays it)."""
        return np.array(
            [
                self.model.nearest(dict(zip(self.box_params, q, strict=True))).values
                for q in requests
            ],
            dtype=float,
        ).reshape(len(requests), len(self.params))

    def _nearest_errors(
        self, requests: np.ndarray, nearest: np.ndarray | None = None
    ) -> np.ndarray:
        """Per request (rows of the box's parameters) and parameter: how far its nearest point
        is (``nearest``: those points' values, where already found)."""
        nearest = self._nearest_values(requests) if nearest is None else nearest
        return np.abs(nearest[:, [self.params.index(k) for k in self.box_params]] - requests)

    @property
    def densifying(self) -> bool:
        return self.used < self.densify_n

    def ask(self, batch: int) -> list[Draft]:
        rng = self.rng(batch)
        self._asked_densify = self.densifying
        if self._asked_densify:
            drafts = self._densify(rng, min(ROUND, self.densify_n - self.used))
            if drafts:
                return drafts
            # the points cover the box already: validate in the box they cover now
            self.densify_n, self._asked_densify = self.used, False
            self.box = self._covered_box(within=self.box)
        lo, hi = self._bounds(self.box)
        n = min(ROUND, self.remaining)
        drafts = []
        for u in rng.uniform(lo, hi, size=(n, len(self.box_params))):
            values = {k: float(v) for k, v in zip(self.box_params, u, strict=True)}
            # asked: all the parameters; run: from the nearest point's initial conditions
            init = self.model.approach(values)
            drafts.append(Draft(self.model.answer(values), init=init, request=values))
        return drafts

    def _densify(self, rng: np.random.Generator, n: int) -> list[Draft]:
        """Variations of the points nearest requests in the box that no point covers within
        ``BOX_TOLERANCE`` of its width: a success lands near its point, where the
        validation's requests would find none."""
        space = self.skill.space
        lo, hi = self._bounds(self.box)
        task = [self.box_params.index(k) for k in self.box_task]
        columns = [self.params.index(k) for k in self.box_task]
        allowed = BOX_TOLERANCE * (hi - lo)[task]
        drafts = []
        for q in rng.uniform(lo, hi, size=(n * DENSIFY_DRAWS, len(self.box_params))):
            if len(drafts) == n:
                break
            request = {k: float(v) for k, v in zip(self.box_params, q, strict=True)}
            point = self.model.nearest(request)
            if (np.abs(np.array(point.values)[columns] - q[task]) <= allowed).all():
                continue  # covered already
            x = space.to_unit(point.action)
            x = np.clip(x + rng.normal(0.0, DENSIFY_SIGMA, size=x.shape), 0.0, 1.0)
            drafts.append(
                Draft(space.from_unit(x), init=self.model.approach(request), request=request)
            )
        return drafts

    def _tell(self, specs: Sequence[TrialSpec], outcomes: Sequence[TrialOutcome]) -> None:
        if self._asked_densify:
            for spec, out in zip(specs, outcomes, strict=True):
                if not out.success:
                    continue
                values = tuple(
                    spec.init[k] if k in self.skill.init_params else out.achieved[k]
                    for k in self.params
                )
                cell = self._cell(values)
                if cell not in self._cells:
                    self._cells.add(cell)
                    self.model.add(Point(values, spec.action, spec.trial_id))
                    self.added += 1
            if not self.densifying:
                # Asked again over the points it has now, inside the box densified: over the
                # whole span the box chosen could move to where no trial added a point, on
                # coverage judged from a few of its random requests.
                self.box = self._covered_box(within=self.box)
            return
        for spec, out in zip(specs, outcomes, strict=True):
            errors = tuple(
                abs(out.achieved.get(k, np.inf) - spec.request[k]) for k in self.box_task
            )
            self.results.append(
                (tuple(spec.request[k] for k in self.box_params), bool(out.success), errors)
            )
        if self.remaining <= 0:
            self._conclude()

    def _conclude(self) -> None:
        m = self.model
        params = self.box_params
        x = np.array([v for v, _, _ in self.results]).reshape(-1, len(params))
        success = np.array([s for _, s, _ in self.results], dtype=bool)
        errors = np.zeros_like(x)  # the init parameters' columns count as no error
        task = [params.index(k) for k in self.box_task]
        errors[:, task] = np.array([e for _, _, e in self.results]).reshape(len(x), len(task))
        # The same judgement of many more requests, from the points alone: a box of a few dozen
        # trials at 90 % may cover less.
        lo, hi = self._bounds(self.box)
        rng = np.random.default_rng([*self.seed, 1])
        predicted = rng.uniform(lo, hi, size=(COVER_SAMPLES, len(params)))
        nearest = self._nearest_values(predicted)
        predicted_errors = self._nearest_errors(predicted, nearest)
        init = [params.index(k) for k in self.skill.init_params]
        predicted_errors[:, init] = 0.0  # judged as the trials are, by the task parameters
        box = _best_box(
            x,
            success,
            params,
            self.skill.paper_range,
            RELIABILITY,
            errors=errors,
            min_inside=MIN_VERIFIED,
            also=(predicted, predicted_errors),
        )
        follows = {}
        if box is None:
            m.verified, m.reliability = None, 0.0
            inside = ok = np.zeros(len(x), dtype=bool)
            predicted_ok = None
        else:
            inside = _inside(x, box, params)
            ok = _judged(success, errors, box, params)
            m.verified = box
            m.reliability = float(ok[inside].mean())
            on_target = _judged(np.ones(len(predicted), dtype=bool), predicted_errors, box, params)
            in_box = _inside(predicted, box, params)
            predicted_ok = float(on_target[in_box].mean())
            # what a free parameter comes to over the box: its values at the points answering
            for k in m.free:
                got = nearest[in_box, self.params.index(k)]
                follows[k] = [float(got.min()), float(got.max())]
        m.validation = {
            "trials": len(self.results),
            "asked_in": {k: list(v) for k, v in self.box.items()},
            "in_range": int(inside.sum()),
            "successes": int(success.sum()),
            "within_tolerance": int(ok[inside].sum()),
            # what a verified request's length and height had to come within (m)
            "tolerance": {k: BOX_TOLERANCE * (box[k][1] - box[k][0]) for k in self.box_task}
            if box
            else {},
            # task parameters the box leaves out, and what they come to in it
            "follows": follows,
            "points": len(m.points),
            # share of COVER_SAMPLES random requests in the verified box whose nearest point
            # lies within a tenth of its width (the trials' bar, from the points alone)
            "predicted_within": predicted_ok,
            "densified_in": {k: list(v) for k, v in self.densified_in.items()}
            if self.densified_in
            else None,
            "densifying_trials": self.densify_n,
            "points_added": self.added,
        }


def _inside(x: np.ndarray, box: dict[str, tuple[float, float]], params) -> np.ndarray:
    return np.logical_and.reduce(
        [(x[:, i] >= box[k][0]) & (x[:, i] <= box[k][1]) for i, k in enumerate(params)]
    )


def _within(errors: np.ndarray, width: np.ndarray) -> np.ndarray:
    """Rows whose every error is within ``BOX_TOLERANCE`` of a box's ``width`` there."""
    return (errors <= BOX_TOLERANCE * width + 1e-12).all(axis=1)


def _judged(success: np.ndarray, errors: np.ndarray, box: dict, params) -> np.ndarray:
    """Successes whose every error is within ``BOX_TOLERANCE`` of the box's width there."""
    return success & _within(errors, np.array([box[k][1] - box[k][0] for k in params]))


def _best_box(
    x: np.ndarray,
    ok: np.ndarray,
    params,
    paper: dict,
    share: float,
    cuts_from: np.ndarray | None = None,
    errors: np.ndarray | None = None,
    min_inside: int = MIN_INSIDE,
    also: tuple[np.ndarray, np.ndarray] | None = None,
) -> dict[str, tuple[float, float]] | None:
    """The best box, edges at quantiles of ``cuts_from`` (default ``x``), in which at least
    ``share`` of the rows of ``x`` inside it are ``ok``, of boxes holding ``min_inside`` rows
    at least; None if there is none. Best is the most of the paper's box (the volume of the
    overlap, in units of the paper's ranges; a parameter the paper gives no range counts its
    width), then the widest (volume in those units). The paper's ranges are the bar a verified
    range is measured against (spec §9), and a box need not be widest to cover more of them.
    With ``errors`` (per row and parameter), a row counts as ok only where each error is within
    ``BOX_TOLERANCE`` of the candidate box's width. With ``also`` (rows, their errors), those
    rows inside a box must meet ``share`` too, and the box must hold one at least. Ties: the
    first in the order of ``itertools.product`` over each parameter's edge pairs."""
    if len(x) < min_inside:
        return None
    cuts_from = x if cuts_from is None else cuts_from
    pairs, inside, judged, widths, overlaps = [], [], [], [], []  # per parameter, per edge pair
    also_inside, also_judged = [], []
    for i, k in enumerate(params):
        cuts = np.unique(np.quantile(cuts_from[:, i], np.linspace(0, 1, CUTS)))
        ab = np.array(list(itertools.combinations(cuts, 2))).reshape(-1, 2)
        tol = BOX_TOLERANCE * (ab[:, 1:] - ab[:, :1]) + 1e-12
        rows_in = (x[:, i] >= ab[:, :1]) & (x[:, i] <= ab[:, 1:])  # (pairs, rows)
        pairs.append(ab)
        inside.append(rows_in)
        if errors is None:
            judged.append(rows_in)
        else:  # the row inside, and its error within a tenth of the pair's width
            judged.append(rows_in & (errors[:, i] <= tol))
        if also is not None:
            rows_in = (also[0][:, i] >= ab[:, :1]) & (also[0][:, i] <= ab[:, 1:])
            also_inside.append(rows_in)
            also_judged.append(rows_in & (also[1][:, i] <= tol))
        unit = np.ptp(paper[k]) if k in paper else 1.0
        widths.append((ab[:, 1] - ab[:, 0]) / unit)
        if k in paper:  # the part of the paper's range the edge pair spans
            lo, hi = paper[k]
            spanned = np.clip(np.minimum(ab[:, 1], hi) - np.maximum(ab[:, 0], lo), 0.0, None)
            overlaps.append(spanned / unit)
        else:
            overlaps.append(widths[-1])
    # Every combination of edge pairs, most of the paper's box first, then widest: the first
    # that qualifies is the answer (a stable sort keeps product order among equals)
    volume, overlap = widths[0], overlaps[0]
    for w, o in zip(widths[1:], overlaps[1:], strict=True):
        volume, overlap = np.multiply.outer(volume, w), np.multiply.outer(overlap, o)
    shape = volume.shape
    order = np.lexsort((-volume.ravel(), -overlap.ravel()))
    for block in range(0, len(order), BOXES_AT_ONCE):
        combos = np.unravel_index(order[block : block + BOXES_AT_ONCE], shape)
        mask = np.logical_and.reduce([inside[d][j] for d, j in enumerate(combos)])
        good = ok & np.logical_and.reduce([judged[d][j] for d, j in enumerate(combos)])
        n, n_good = mask.sum(axis=1), good.sum(axis=1)
        qualifies = (n >= min_inside) & (n_good >= share * n)
        if also is not None:
            also_in = np.logical_and.reduce([also_inside[d][j] for d, j in enumerate(combos)])
            also_good = np.logical_and.reduce([also_judged[d][j] for d, j in enumerate(combos)])
            n_also = also_in.sum(axis=1)
            qualifies &= (n_also >= 1) & (also_good.sum(axis=1) >= share * n_also)
        hits = np.flatnonzero(qualifies)
        if len(hits):
            j = [int(c[hits[0]]) for c in combos]
            return {k: tuple(float(v) for v in pairs[d][j[d]]) for d, k in enumerate(params)}
    return None
