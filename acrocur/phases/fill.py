"""Fill: explore's emitter for the holes between successes, for a skill of several parameters.

The frontier emitters push the reached range outward one parameter at a time and the ladder
climbs the hop speed; neither asks for, say, a hop-flip 2 m long and 1.6 m high from a 1.2 m/s
hop. The nearest model (``generalize_nearest.py``) verifies a box only where successes tile it.

A :class:`FillEmitter` works on a coarse grid over all of the skill's parameters, cells ``CELL``
tolerances wide. Its target is an empty cell next to filled ones (:func:`holes`: most filled
neighbours first, so holes inside the reached span close before its edge grows); it searches by
CMA-ES, from the success nearest that cell with its initial conditions moved to the cell's,
minimising the distance to the centre in tolerances. A cell found, or not found in ``PATIENCE``
generations, it moves to the next; a cell not found is not tried again.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from acrocur.phases import cmaes

CELL = 2.0  # a fill cell's width, in tolerances of each parameter
PATIENCE = 6  # generations of one search for a cell
POPSIZE = 12
# CMA-ES step in the genome's unit cube, wider than the frontier's (0.02 for hop-flip): a cell
# away in hop speed is another motion.
SIGMA = 0.1


def cell_of(values: Sequence[float], tol: np.ndarray) -> tuple[int, ...]:
    """The fill cell of parameter values (in the grid's order)."""
    return tuple(int(math.floor(v / (CELL * t))) for v, t in zip(values, tol, strict=True))


def centre(cell: tuple[int, ...], tol: np.ndarray) -> np.ndarray:
    """The parameter values at a cell's centre."""
    return (np.array(cell) + 0.5) * CELL * tol


def distance(values: Sequence[float], cell: tuple[int, ...], tol: np.ndarray) -> float:
    """How far parameter values are from a cell's centre: the largest over the parameters, in
    tolerances (within the cell: at most ``CELL / 2``)."""
    return float(np.max(np.abs(np.asarray(values) - centre(cell, tol)) / tol))


def holes(filled: set[tuple[int, ...]], skip: set[tuple[int, ...]], inside) -> list:
    """Empty cells next to filled ones (sharing a face), not in ``skip`` and ``inside(cell)``;
    the most filled neighbours first, then in cell order."""
    count: dict[tuple[int, ...], int] = {}
    for c in filled:
        for d in range(len(c)):
            for step in (-1, 1):
                n = c[:d] + (c[d] + step,) + c[d + 1 :]
                if n not in filled and n not in skip:
                    count[n] = count.get(n, 0) + 1
    return sorted((n for n in count if inside(n)), key=lambda n: (-count[n], n))


class FillEmitter:
    """CMA-ES looking for a success in one empty cell at a time."""

    def __init__(self, seed: tuple[int, ...], sigma: float = SIGMA):
        self.seed, self.sigma = seed, sigma
        self.target: tuple[int, ...] | None = None
        self.searches = 0
        self.es = None
        self.generations = 0
        self._asked: list[np.ndarray] = []

    @property
    def idle(self) -> bool:
        """True when it needs a new target: none yet, or its search ran out of patience."""
        return self.target is None or self.generations >= PATIENCE

    def aim(self, target: tuple[int, ...], start: np.ndarray) -> None:
        """Search for ``target`` from genome ``start``."""
        self.target = target
        self.es = cmaes.start(start, self.sigma, POPSIZE, (*self.seed, self.searches))
        self.searches += 1
        self.generations = 0

    def ask(self) -> list[np.ndarray]:
        self._asked = [np.asarray(x) for x in self.es.ask()]
        return self._asked

    def tell(self, distances: Iterable[float | None], landings: Iterable[float]) -> bool:
        """``distances``: each asked point's distance to the target's centre in tolerances
        (None for a failure, ranked by the landings it stood, ``Skill.stood``). True
        when the cell is found."""
        scores, found = [], False
        for d, n in zip(distances, landings, strict=True):
            if d is None:
                scores.append(100.0 - n)  # any success beats any failure
            else:
                scores.append(d)
                found |= d <= CELL / 2
        self.es.tell(self._asked, scores)
        self.generations += 1
        if found:
            self.target = None
        return found
