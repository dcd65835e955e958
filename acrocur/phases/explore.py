"""Explore: vary successful actions to collect successes over a wide range of outcomes.

A quality-diversity search in the style of CMA-ME. The skill's task-parameter space is cut into
cells (``Skill.explore_grid``); each cell keeps its best success (``Skill.quality``). Each batch:

- **frontier emitters**, per dimension and direction with grid left: CMA-ES from the elite on
  that frontier, maximising progress along it, restarted there after ``PATIENCE`` stalled
  generations; beside ladders only ``EMITTERS_BESIDE_LADDERS`` a batch (docs/decisions.md);
- **ladders**, per initial-condition parameter and direction (``phases/ladder.py``);
- **fill emitters**, for a skill of several parameters (``phases/fill.py``);
- **mutations** of elites, half from near the reached range's edges, Gaussian steps ``SIGMAS``
  in the unit cube; a parent's initial-condition cell is drawn first, by rank (:func:`by_rank`),
  so the fast hops the ladder reached last are not swamped by the slow ones.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from acrocur.phases import cmaes, fill
from acrocur.phases.base import Draft, Phase
from acrocur.phases.fill import FillEmitter
from acrocur.phases.ladder import POPSIZE as LADDER_POPSIZE
from acrocur.phases.ladder import SIGMA as LADDER_SIGMA
from acrocur.phases.ladder import Ladder
from acrocur.skills.base import Skill
from acrocur.trial import TrialOutcome, TrialSpec

BATCH = 32
EMITTER_POPSIZE = 12
EMITTER_SIGMA = 0.05  # unit-cube step of a (re)started emitter
PATIENCE = 5  # generations without frontier progress before an emitter restarts
QUALITY_WEIGHT = 2.0  # what a unit of quality is worth against a unit of progress
EMITTERS_PER_DIRECTION = 1  # CMA-ES emitters per dimension and direction
EMITTERS_BESIDE_LADDERS = 1  # frontier emitters a batch where the skill has ladders (above)
SIGMAS = (0.02, 0.05)  # mutation steps, unit-cube coordinates
EDGE_SHARE = 0.5  # share of mutation parents drawn from near the edges of the reached range
EDGE_CELLS = 3  # cells from each edge, along each dimension, that count as near it
FILL_EMITTERS = 2  # fill emitters of a skill of several parameters


@dataclass(frozen=True)
class Elite:
    x: np.ndarray  # (dim,) genome: the action's unit-cube coordinates, then the init ones
    quality: float
    trial_id: int
    descriptor: tuple[float, ...]


def by_rank(n: int, rng: np.random.Generator) -> int:
    """One of ``n`` ranked items, the k-th (from 0) with weight k + 1: for initial-condition
    cells in ascending order, the fastest hops the ladder reached are drawn most."""
    weights = np.arange(1, n + 1, dtype=float)
    return int(rng.choice(n, p=weights / weights.sum()))


class FrontierEmitter:
    """CMA-ES pushing one grid dimension ``d`` in ``direction`` (+1 up, −1 down)."""

    def __init__(self, d: int, direction: int, seed: tuple[int, ...], sigma: float = EMITTER_SIGMA):
        self.d, self.direction, self.seed, self.sigma = d, direction, seed, sigma
        self.restarts = 0
        self.es = None
        self.best = -math.inf  # frontier value (times direction) when the emitter last moved it
        self.stale = 0
        self._asked: list[np.ndarray] = []

    def ask(self, start: np.ndarray, frontier: float) -> list[np.ndarray]:
        if self.es is None or self.stale >= PATIENCE:
            self.es = cmaes.start(start, self.sigma, EMITTER_POPSIZE, (*self.seed, self.restarts))
            self.restarts += 1
            self.best = self.direction * frontier
            self.stale = 0
        self._asked = [np.asarray(x) for x in self.es.ask()]
        return self._asked

    def tell(self, outcomes: Sequence[tuple[bool, float, float, float]]) -> None:
        """``(success, value along d, quality, landings stood)`` for each asked point, in order
        (``Skill.stood``)."""
        scores, moved = [], False
        for ok, value, quality, landings in outcomes:
            if ok:
                progress = self.direction * value
                # steadier successes are better parents for the next step out
                scores.append(-progress - QUALITY_WEIGHT * quality)
                if progress > self.best + 1e-9:
                    self.best, moved = progress, True
            else:
                scores.append(100.0 - landings)  # any success beats any failure
        self.es.tell(self._asked, scores)
        self.stale = 0 if moved else self.stale + 1


class Explore(Phase):
    name = "explore"

    def __init__(
        self,
        skill: Skill,
        *,
        seed: tuple[int, ...],
        budget: int,
        starts: Sequence[tuple[TrialSpec, TrialOutcome]] = (),
    ):
        super().__init__(seed=seed, budget=budget)
        self.skill = skill
        self.archive: dict[tuple[int, ...], Elite] = {}
        names = list(skill.explore_grid)
        self.init_space = skill.init_space()
        # an init parameter's range is climbed by a ladder, the others' by frontier emitters
        self.emitters = [
            FrontierEmitter(
                d, direction, (*seed, d, direction + 1, k), EMITTER_SIGMA * skill.explore_scale
            )
            for d in range(len(names))
            if names[d] not in self.init_space
            for direction in (+1, -1)
            for k in range(EMITTERS_PER_DIRECTION)
        ]
        self.ladders = [
            # the ladder's search is wide whatever the skill's explore scale (phases/ladder.py)
            Ladder(name, direction, (*seed, 100 + i, direction + 1), LADDER_SIGMA)
            for i, name in enumerate(self.init_space)
            for direction in (+1, -1)
        ]
        # the fill grid: cells of fill.CELL tolerances over every parameter of the grid
        self.fill_tol = np.array([skill.tolerance[k] for k in names], dtype=float)
        self.fillers = [
            FillEmitter((*seed, 200 + k)) for k in range(FILL_EMITTERS if len(names) > 1 else 0)
        ]
        self.filled: set[tuple[int, ...]] = set()
        self.unfound: set[tuple[int, ...]] = set()  # cells a fill search gave up on
        self.batch_size = (
            BATCH + LADDER_POPSIZE * len(self.ladders) + fill.POPSIZE * len(self.fillers)
        )
        self._plan: list[tuple[FrontierEmitter | Ladder | FillEmitter | None, int]] = []
        for spec, out in starts:
            self._offer(spec, out)

    @property
    def done(self) -> bool:
        return super().done or not self.archive

    def cell(self, descriptor: tuple[float, ...]) -> tuple[int, ...]:
        return tuple(
            int(math.floor((v - lo) / width))
            for v, (lo, _, width) in zip(descriptor, self.skill.explore_grid.values(), strict=True)
        )

    def ask(self, batch: int) -> list[Draft]:
        rng = self.rng(batch)
        n = min(self.batch_size, self.remaining)
        xs: list[np.ndarray] = []
        self._plan = []
        for ladder in self.ladders:
            if len(xs) + LADDER_POPSIZE > n:
                break
            d = list(self.skill.explore_grid).index(ladder.name)
            target = ladder.aim(self._reached(d, ladder.direction), self.init_space[ladder.name])
            if target is None:
                continue
            elite = self._frontier_along(d, ladder.direction).x
            n_action = self.skill.space.dim
            # the init part: the elite's, with the ladder's parameter at its target
            init = elite[n_action:].copy()
            lo, hi = self.init_space[ladder.name]
            init[list(self.init_space).index(ladder.name)] = (target - lo) / (hi - lo)
            asked = [np.concatenate([a, init]) for a in ladder.ask(elite[:n_action])]
            self._plan.append((ladder, len(asked)))
            xs.extend(asked)
        emitters = self._open_emitters()
        most = EMITTERS_BESIDE_LADDERS if self.ladders else len(emitters)
        if len(emitters) > most or len(emitters) * EMITTER_POPSIZE > n:
            # more than a batch holds or the ladders leave room for: they take turns
            turn = batch % len(emitters)
            emitters = (emitters[turn:] + emitters[:turn])[:most]
        for emitter in emitters:
            if len(xs) + EMITTER_POPSIZE > n:
                break
            elite = self._frontier(emitter)
            asked = emitter.ask(elite.x, elite.descriptor[emitter.d])
            self._plan.append((emitter, len(asked)))
            xs.extend(asked)
        for filler in self.fillers:
            if len(xs) + fill.POPSIZE > n or not self._aim(filler, rng):
                break
            asked = filler.ask()
            self._plan.append((filler, len(asked)))
            xs.extend(asked)
        cells = sorted(self.archive)
        edges = self._edge_cells(cells)
        mutations = n - len(xs)
        for _ in range(mutations):
            pool = edges if rng.random() < EDGE_SHARE else cells
            parent = self.archive[self._draw(pool, rng)]
            sigma = SIGMAS[rng.integers(len(SIGMAS))] * self.skill.explore_scale
            xs.append(parent.x + rng.normal(0.0, sigma, parent.x.shape))
        if mutations:
            self._plan.append((None, mutations))
        drafts = []
        for x in xs:
            action, init = self.skill.from_genome(np.clip(x, 0.0, 1.0))
            drafts.append(Draft(action, init=init))
        return drafts

    def _draw(self, pool: list[tuple[int, ...]], rng: np.random.Generator) -> tuple[int, ...]:
        """A cell of ``pool``: uniform, or where the skill has initial conditions, their cell
        first, by rank (:func:`by_rank`), then uniform among its cells."""
        init = [d for d, name in enumerate(self.skill.explore_grid) if name in self.init_space]
        if not init:
            return pool[rng.integers(len(pool))]
        groups: dict[tuple[int, ...], list[tuple[int, ...]]] = {}
        for c in pool:
            groups.setdefault(tuple(c[d] for d in init), []).append(c)
        keys = sorted(groups)
        group = groups[keys[by_rank(len(keys), rng)]]
        return group[rng.integers(len(group))]

    def _aim(self, filler: FillEmitter, rng: np.random.Generator) -> bool:
        """Keep ``filler`` on its target, or give it the next hole (the hop speed's drawn by
        ``rng``); False when none is left."""
        if filler.target in self.filled:  # another search's success landed in it
            filler.target = None
        if not filler.idle:
            return True
        if filler.target is not None:  # ran out of patience
            self.unfound.add(filler.target)
            filler.target = None
        busy = {f.target for f in self.fillers if f.target is not None}
        grid = list(self.skill.explore_grid.items())

        def inside(cell: tuple[int, ...]) -> bool:
            c = fill.centre(cell, self.fill_tol)
            for v, (name, (lo, hi, _)) in zip(c, grid, strict=True):
                lo, hi = self.init_space.get(name, (lo, hi))
                if not lo <= v <= hi:
                    return False
            return True

        targets = fill.holes(self.filled, self.unfound | busy, inside)
        if not targets:
            return False
        # the hop speed's band first, by rank as for mutation parents: the slow hops, with
        # most cells filled, have the holes with most filled neighbours
        init = [d for d, (name, _) in enumerate(grid) if name in self.init_space]
        bands = sorted({tuple(t[d] for d in init) for t in targets})
        band = bands[by_rank(len(bands), rng)]
        target = next(t for t in targets if tuple(t[d] for d in init) == band)
        c = fill.centre(target, self.fill_tol)
        nearest = min(
            self.archive.values(),
            key=lambda e: (fill.distance(e.descriptor, target, self.fill_tol), e.trial_id),
        )
        start = nearest.x.copy()
        n_action = self.skill.space.dim
        for j, (name, (lo, hi)) in enumerate(self.init_space.items()):  # at the cell's own
            v = c[[k for k, _ in grid].index(name)]
            start[n_action + j] = min(1.0, max(0.0, (v - lo) / (hi - lo)))
        filler.aim(target, start)
        return True

    def _edge_cells(self, cells: list[tuple[int, ...]]) -> list[tuple[int, ...]]:
        """Cells among the ``EDGE_CELLS`` outermost filled ones along some dimension."""
        edges = set()
        for d in range(len(cells[0])):
            ranked = sorted({c[d] for c in cells})
            near = set(ranked[:EDGE_CELLS]) | set(ranked[-EDGE_CELLS:])
            edges.update(c for c in cells if c[d] in near)
        return sorted(edges)

    def _open_emitters(self) -> list[FrontierEmitter]:
        """Emitters whose direction still has grid left to reach."""
        grid = list(self.skill.explore_grid.values())
        out = []
        for e in self.emitters:
            lo, hi, width = grid[e.d]
            edge = e.direction * max(e.direction * x.descriptor[e.d] for x in self.archive.values())
            if (e.direction > 0 and edge < hi - width) or (e.direction < 0 and edge >= lo + width):
                out.append(e)
        return out

    def _frontier(self, emitter: FrontierEmitter) -> Elite:
        """The elite furthest along the emitter's direction, steadiness counting too."""
        return max(
            self.archive.values(),
            key=lambda e: (
                emitter.direction * e.descriptor[emitter.d] + QUALITY_WEIGHT * e.quality,
                e.trial_id,
            ),
        )

    def _reached(self, d: int, direction: int) -> float:
        """The furthest value along grid dimension ``d`` in ``direction`` the archive holds."""
        return direction * max(direction * e.descriptor[d] for e in self.archive.values())

    def _frontier_along(self, d: int, direction: int) -> Elite:
        """Among the elites furthest along ``d`` (in that cell's width), the steadiest."""
        width = list(self.skill.explore_grid.values())[d][2]
        edge = self._reached(d, direction)
        near = [e for e in self.archive.values() if abs(e.descriptor[d] - edge) < width]
        return max(near, key=lambda e: (e.quality, e.trial_id))

    def _tell(self, specs: Sequence[TrialSpec], outcomes: Sequence[TrialOutcome]) -> None:
        for spec, out in zip(specs, outcomes, strict=True):
            if out.success:
                self._offer(spec, out)
        i = 0
        for emitter, count in self._plan:
            told = outcomes[i : i + count]
            if isinstance(emitter, Ladder):
                d = list(self.skill.explore_grid).index(emitter.name)
                emitter.tell(
                    [self.skill.achieve_score(o) for o in told], self._reached(d, emitter.direction)
                )
            elif isinstance(emitter, FillEmitter):
                found = [self.skill.descriptor(o) if o.success else None for o in told]
                emitter.tell(
                    [
                        None if d is None else fill.distance(d, emitter.target, self.fill_tol)
                        for d in found
                    ],
                    [self.skill.stood(o) for o in told],
                )
            elif emitter is not None:
                emitter.tell([self._summary(o, emitter.d) for o in told])
            i += count

    def _summary(self, out: TrialOutcome, d: int) -> tuple[bool, float, float, float]:
        descriptor = self.skill.descriptor(out) if out.success else None
        if descriptor is None:
            return (False, 0.0, 0.0, self.skill.stood(out))
        return (True, descriptor[d], self.skill.quality(out), self.skill.stood(out))

    def _offer(self, spec: TrialSpec, out: TrialOutcome) -> None:
        descriptor = self.skill.descriptor(out)
        if descriptor is None:
            return
        self.filled.add(fill.cell_of(descriptor, self.fill_tol))
        key = self.cell(descriptor)
        quality = self.skill.quality(out)
        held = self.archive.get(key)
        if held is None or quality > held.quality:
            self.archive[key] = Elite(
                self.skill.to_genome(spec.action, spec.init), quality, spec.trial_id, descriptor
            )
