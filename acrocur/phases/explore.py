"""Explore: vary successful actions to collect successes over a wide range of outcomes.

A MAP-Elites search (quality-diversity): the skill's task-parameter space is cut into cells
(``Skill.explore_grid``); each cell keeps the best success found in it (``Skill.quality``). A
batch mutates elites drawn from the archive: half from any cell, half from the cells at the edges
of what has been reached, since the range grows only there. Mutations are Gaussian in the unit
cube with a step drawn per child from ``SIGMAS``, small steps refining, large ones jumping.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from acrocur.phases.base import Draft, Phase
from acrocur.skills.base import Skill
from acrocur.trial import TrialOutcome, TrialSpec

BATCH = 32
SIGMAS = (0.02, 0.05, 0.1)  # mutation steps, unit-cube coordinates
EDGE_SHARE = 0.5  # share of parents taken from the archive's edge cells
PUSH_SHARE = 0.5  # share of children stepped outward along a local fit of the outcome map
PUSH_NEIGHBOURS = 24  # successes the local linear fit uses
PUSH_CELLS = 2.0  # how far outward a push aims, in cells
PUSH_MAX_STEP = 0.12  # longest push, unit-cube coordinates
PUSH_NOISE = 0.015


@dataclass(frozen=True)
class Elite:
    x: np.ndarray  # (dim,) unit-cube coordinates
    quality: float
    trial_id: int


class Explore(Phase):
    name = "explore"

    def __init__(self, skill: Skill, *, seed: int, budget: int,
                 starts: Sequence[tuple[TrialSpec, TrialOutcome]] = ()):
        super().__init__(seed=seed, budget=budget)
        self.skill = skill
        self.archive: dict[tuple[int, ...], Elite] = {}
        self.points: list[tuple[np.ndarray, tuple[float, ...]]] = []  # every success (x, descriptor)
        for spec, out in starts:
            self._offer(spec, out)

    def cell(self, descriptor: tuple[float, ...]) -> tuple[int, ...]:
        return tuple(
            int(math.floor((v - lo) / width))
            for v, (lo, _, width) in zip(descriptor, self.skill.explore_grid.values(), strict=True)
        )

    def ask(self, batch: int) -> list[Draft]:
        if not self.archive:
            return []  # nothing to vary: achieve found no success
        rng = self.rng(batch)
        cells = sorted(self.archive)
        edges = self._edge_cells(cells)
        drafts = []
        for _ in range(min(BATCH, self.remaining)):
            pool = edges if rng.random() < EDGE_SHARE else cells
            key = pool[rng.integers(len(pool))]
            parent = self.archive[key]
            child = None
            if rng.random() < PUSH_SHARE:
                child = self._push(key, parent, rng)
            if child is None:
                sigma = SIGMAS[rng.integers(len(SIGMAS))]
                child = parent.x + rng.normal(0.0, sigma, parent.x.shape)
            drafts.append(Draft(self.skill.space.from_unit(np.clip(child, 0.0, 1.0))))
        return drafts

    def _push(self, key, parent: Elite, rng: np.random.Generator) -> np.ndarray | None:
        """A step from ``parent`` that a linear fit of nearby successes predicts moves its
        outcome ``PUSH_CELLS`` cells outward along one dimension of the grid."""
        if len(self.points) < PUSH_NEIGHBOURS:
            return None
        xs = np.array([p[0] for p in self.points])
        ys = np.array([p[1] for p in self.points])
        near = np.argsort(((xs - parent.x) ** 2).sum(axis=1))[:PUSH_NEIGHBOURS]
        dx = xs[near] - parent.x
        dy = ys[near] - ys[near[0]]
        # ridge least squares for J in dy ≈ dx @ J, J (dim, n_params)
        jac = np.linalg.solve(dx.T @ dx + 1e-4 * np.eye(dx.shape[1]), dx.T @ dy)
        d = int(rng.integers(len(key)))
        widths = [w for (_, _, w) in self.skill.explore_grid.values()]
        target = np.zeros(len(key))
        target[d] = PUSH_CELLS * widths[d] * (1 if rng.random() < 0.5 else -1)
        step = np.linalg.pinv(jac.T) @ target  # least-norm step with the predicted effect
        norm = float(np.linalg.norm(step))
        if not np.isfinite(norm) or norm == 0:
            return None
        if norm > PUSH_MAX_STEP:
            step *= PUSH_MAX_STEP / norm
        return parent.x + step + rng.normal(0.0, PUSH_NOISE, parent.x.shape)

    @property
    def done(self) -> bool:
        return super().done or not self.archive

    def _edge_cells(self, cells: list[tuple[int, ...]]) -> list[tuple[int, ...]]:
        """Cells at the low or high end of the reached range, along each dimension."""
        edges = set()
        for d in range(len(cells[0])):
            lo = min(c[d] for c in cells)
            hi = max(c[d] for c in cells)
            edges.update(c for c in cells if c[d] in (lo, hi))
        return sorted(edges)

    def _tell(self, specs: Sequence[TrialSpec], outcomes: Sequence[TrialOutcome]) -> None:
        for spec, out in zip(specs, outcomes, strict=True):
            if out.success:
                self._offer(spec, out)

    def _offer(self, spec: TrialSpec, out: TrialOutcome) -> None:
        descriptor = self.skill.descriptor(out)
        if descriptor is None:
            return
        key = self.cell(descriptor)
        x = self.skill.space.to_unit(spec.action)
        self.points.append((x, descriptor))
        quality = self.skill.quality(out)
        held = self.archive.get(key)
        if held is None or quality > held.quality:
            self.archive[key] = Elite(x, quality, spec.trial_id)
