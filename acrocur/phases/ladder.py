"""The speed ladder: explore's emitter for an initial-condition parameter (a hop-flip's αv).

Paper, §3: the hop-flip starts from the flip "followed by learning the task for progressively
higher velocities". A :class:`Ladder` holds a target one ``STEP`` beyond the reached range of
its parameter (in its direction) and searches, with CMA-ES over the action alone, for a success
from exactly that initial condition, starting at the action of the success furthest along and
minimising the skill's achieve score. Once the archive reaches the target the next rung is set
from there. A rung it cannot climb in ``TRIES`` searches of ``PATIENCE`` generations is leapt
over: the next target is a step further, from the same reached edge; the ladder is done when
the edge of the range has been reached or tried.

The search is wide (``SIGMA``): a hop-flip from a faster hop is a different motion, not a
nudge of the slower one. Measured on C1 (600 N·m hip): from the fastest hop-flips of a run
(0.26–0.30 m/s), CMA-ES at 0.8 m/s with σ 0.3 found a success in 3 of 4 starts, within 6–12
generations of 12; at 1.4 m/s in 3 of 4, within 3–8. A local search (σ 0.012) climbed from 0.05
to only 0.3 m/s over a whole explore phase. Some speeds are harder than faster ones (a whole
run's ladder spent 2,500 trials at 0.225 m/s and found none), hence the leap rather than a
smaller rung.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from acrocur.phases import cmaes

# a rung, in the parameter's unit (m/s): within two of the nearest model's speed tolerance
# (0.14 m/s for hop-flip), so every speed between rungs has a success near enough to run
STEP = 0.2
# A rung not climbed in one search of 8 generations is leapt over. With 2 searches of 15 (as
# first built), C1's seed-1 hop-flip spent 1,049 explore trials on rungs of 0.75 and 0.95 m/s
# and found nothing there, and 2 hop-flips from hops over 0.6 m/s in the whole explore; leaping
# sooner, with the explore's draws by rank and one frontier emitter a batch, 449 from hops of
# 0.8 m/s and up (seed 2: 137, from none; docs/decisions.md, "Fast hop-flips"). A rung leapt
# over is filled in from both sides later, by mutations and fill emitters.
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
