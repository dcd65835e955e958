"""The speed ladder: explore's emitter for an initial-condition parameter (a hop-flip's αv).

Paper, §3: the hop-flip starts from the flip "followed by learning the task for progressively
higher velocities". A :class:`Ladder` holds a target one ``STEP`` beyond the reached range of
its parameter (in its direction) and searches, with CMA-ES over the action alone, for a success
from exactly that initial condition, starting at the action of the success nearest it and
minimising the skill's achieve score. Once the archive reaches the target the next rung is set
from there. A rung it cannot climb in ``PATIENCE`` generations is halved (down to
``MIN_STEP``); below that the ladder has reached as far as it can.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from acrocur.phases import cmaes

STEP = 0.1  # a rung, in the parameter's unit (m/s)
MIN_STEP = 0.025
PATIENCE = 25  # generations on one rung before it is halved
POPSIZE = 12
SIGMA = 0.03  # CMA-ES step in the action's unit cube, before the skill's explore scale


class Ladder:
    """Climbs init parameter ``name`` (index ``d`` of the genome's init part) in ``direction``."""

    def __init__(self, name: str, direction: int, seed: tuple[int, ...], sigma: float = SIGMA):
        self.name, self.direction, self.seed, self.sigma = name, direction, seed, sigma
        self.step = STEP
        self.target: float | None = None
        self.es = None
        self.restarts = 0
        self.generations = 0
        self.finished = False
        self._asked: list[np.ndarray] = []

    def aim(self, reached: float, bounds: tuple[float, float]) -> float | None:
        """The rung to search for, given the reached value; None once the ladder is done."""
        if self.finished:
            return None
        if self.target is not None and self.direction * (reached - self.target) >= -1e-9:
            self.target, self.es = None, None  # the rung is reached: on to the next
            self.step = STEP
        if self.target is None:
            lo, hi = bounds
            edge = hi if self.direction > 0 else lo
            if self.direction * (edge - reached) <= 1e-9:
                self.finished = True
                return None
            self.target = min(hi, max(lo, reached + self.direction * self.step))
        return self.target

    def ask(self, start: np.ndarray) -> list[np.ndarray]:
        """Actions (unit cube) to try at the target, CMA-ES restarted at ``start`` per rung."""
        if self.es is None:
            self.es = cmaes.start(start, self.sigma, POPSIZE, (*self.seed, self.restarts))
            self.restarts += 1
            self.generations = 0
        self._asked = [np.asarray(x) for x in self.es.ask()]
        return self._asked

    def tell(self, scores: Sequence[float], reached: float) -> None:
        """Achieve scores of the asked actions (lower is better), in order."""
        self.es.tell(self._asked, list(scores))
        self.generations += 1
        if self.generations >= PATIENCE and self.direction * (reached - self.target) < 0:
            # a rung too far: a smaller one, from the same edge
            self.step /= 2
            self.target, self.es = None, None
            if self.step < MIN_STEP:
                self.finished = True
