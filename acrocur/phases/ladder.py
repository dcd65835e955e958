"""The speed ladder: explore's emitter for an initial-condition parameter (a hop-flip's αv).

Paper, §3: the hop-flip starts from the flip "followed by learning the task for progressively
higher velocities". A :class:`Ladder` holds a target one ``STEP`` beyond the reached range of
its parameter and searches, with CMA-ES over the action alone, for a success from exactly that
initial condition, from the action of the success furthest along, minimising the skill's achieve
score. Once the archive reaches the target the next rung is set from there. A rung not climbed
in ``TRIES`` searches of ``PATIENCE`` generations is leapt over (some speeds are harder than
faster ones); the ladder is done when the range's edge has been reached or tried.

The search is wide (``SIGMA``): a hop-flip from a faster hop is a different motion, not a nudge
of the slower one (docs/decisions.md).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from acrocur.phases import cmaes

# a rung, in the parameter's unit (m/s): within two of the nearest model's speed tolerance
# (0.14 m/s for hop-flip), so every speed between rungs has a success near enough to run
STEP = 0.2
# A rung not climbed in one search is leapt over, soon: searching on leaves no trials for the
# rungs beyond (docs/decisions.md). A rung leapt over is filled in from both sides later, by
# mutations and fill emitters.
PATIENCE = 8  # generations of one search on a rung
TRIES = 1  # searches on a rung, from the same start with other samples, before it is leapt over
POPSIZE = 12
SIGMA = 0.3  # CMA-ES step in the action's unit cube


class Ladder:
    """Climbs init parameter ``name`` (index ``d`` of the genome's init part) in ``direction``."""

    def __init__(self, name: str, direction: int, seed: tuple[int, ...], sigma: float = SIGMA):
        self.name, self.direction, self.seed, self.sigma = name, direction, seed, sigma
        self.target: float | None = None
        self.leaps = 0  # rungs leapt over since the reached edge last moved
        self.es = None
        self.restarts = 0
        self.generations = 0
        self.tries = 0  # searches started on the present rung
        self.finished = False
        self._at_edge = False  # the present target is the range's edge
        self._asked: list[np.ndarray] = []

    def aim(self, reached: float, bounds: tuple[float, float]) -> float | None:
        """The rung to search for, given the reached value; None once the ladder is done."""
        if self.finished:
            return None
        if self.target is not None and self.direction * (reached - self.target) >= -1e-9:
            self.target, self.es = None, None  # the rung is reached: on to the next
            self.leaps, self.tries = 0, 0
        if self.target is None:
            lo, hi = bounds
            edge = hi if self.direction > 0 else lo
            if self.direction * (edge - reached) <= 1e-9:
                self.finished = True
                return None
            self.target = min(hi, max(lo, reached + self.direction * STEP * (1 + self.leaps)))
            self._at_edge = abs(self.target - edge) <= 1e-9
        return self.target

    def ask(self, start: np.ndarray) -> list[np.ndarray]:
        """Actions (unit cube) to try at the target, CMA-ES restarted at ``start`` per search."""
        if self.es is None:
            self.es = cmaes.start(start, self.sigma, POPSIZE, (*self.seed, self.restarts))
            self.restarts += 1
            self.tries += 1
            self.generations = 0
        self._asked = [np.asarray(x) for x in self.es.ask()]
        return self._asked

    def tell(self, scores: Sequence[float], reached: float) -> None:
        """Achieve scores of the asked actions (lower is better), in order."""
        self.es.tell(self._asked, list(scores))
        self.generations += 1
        if self.generations >= PATIENCE and self.direction * (reached - self.target) < 0:
            self.es = None
            if self.tries >= TRIES:  # a rung too hard: the next one over, from the same edge
                self.finished = self._at_edge
                self.target, self.tries = None, 0
                self.leaps += 1
