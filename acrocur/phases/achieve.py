"""Achieve: from the hand-made seed action, search for a first successful trial.

The seed is tried first, alone (a skill that starts from what an earlier one learned tries all
its candidates, a hop-flip every anchor of the flip). If it fails, CMA-ES (the ``cma`` package)
searches the skill's genome (the action's unit cube, then any initial-condition parameters)
around the best of them, minimising the skill's achieve score (for hop: fewer landings before the
fall is worse), restarting wider around the seed when it converges, and around the best trial so
far when ``STALL`` generations have not bettered it (see below). The phase ends at the first
success inside explore's grid (a hop backwards is no start for hops forward), or when its
budget is spent.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from acrocur.phases import cmaes
from acrocur.phases.base import Draft, Phase
from acrocur.skills.base import Skill
from acrocur.trial import TrialOutcome, TrialSpec

SIGMA0 = 0.08  # initial step size, in unit-cube coordinates
POPSIZE = 16
# Generations without a better score than the phase's best, after which CMA-ES restarts at that
# best trial with the first step size. A search can settle on a plateau that many samples reach
# while its best trial, in a narrow region, lies behind it, and cma's own stop tests (its
# stagnation test: hundreds of generations) would leave it there (docs/decisions.md).
STALL = 20


class Achieve(Phase):
    name = "achieve"

    def __init__(self, skill: Skill, *, seed: tuple[int, ...], budget: int):
        super().__init__(seed=seed, budget=budget)
        self.skill = skill
        self.candidates = skill.seed_candidates()  # (action, init) pairs, tried first
        self.start = skill.to_genome(*self.candidates[0])  # where CMA-ES starts
        self.successes: list[tuple[TrialSpec, TrialOutcome]] = []
        self._es = None
        self._restarts = 0
        self._asked: list[np.ndarray] = []
        self._best = (np.inf, self.start)  # (score, genome): the best trial so far
        self._stalled = 0  # generations of the running search since it last bettered it

    @property
    def done(self) -> bool:
        return bool(self.successes) or super().done

    def ask(self, batch: int) -> list[Draft]:
        if self.used == 0:
            return [Draft(a, init=dict(i)) for a, i in self.candidates[: self.remaining]]
        if self._es is not None and self._stalled >= STALL:
            # stalled on a plateau: search again, locally, around the best trial so far
            self._es = cmaes.start(self._best[1], SIGMA0, POPSIZE, (*self.seed, self._restarts))
            self._restarts += 1
            self._stalled = 0
        elif self._es is None or self._es.stop():
            # (re)start; each restart searches wider around the seed (IPOP-like)
            sigma = SIGMA0 * 2**self._restarts
            self._es = cmaes.start(
                self.start, min(sigma, 0.3), POPSIZE, (*self.seed, self._restarts)
            )
            self._restarts += 1
            self._stalled = 0
        n = min(POPSIZE, self.remaining)
        self._asked = list(self._es.ask())
        drafts = []
        for x in self._asked[:n]:
            action, init = self.skill.from_genome(x)
            drafts.append(Draft(action, init=init))
        return drafts

    def _tell(self, specs: Sequence[TrialSpec], outcomes: Sequence[TrialOutcome]) -> None:
        for spec, out in zip(specs, outcomes, strict=True):
            # a first success explore can start from: one inside its grid
            if out.success and self.skill.descriptor(out) is not None:
                self.successes.append((spec, out))
        scores = [self.skill.achieve_score(o) for o in outcomes]
        best = min(range(len(scores)), key=lambda i: (scores[i], i))
        bettered = scores[best] < self._best[0]
        if bettered:
            self._best = (scores[best], self.skill.to_genome(specs[best].action, specs[best].init))
        if self._es is None:
            # the candidates: CMA-ES starts from the best of them
            self.start = self._best[1]
        elif len(outcomes) == len(self._asked):
            self._es.tell(self._asked, scores)
            self._stalled = 0 if bettered else self._stalled + 1
