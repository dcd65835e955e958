"""The shape every phase has: ask for a batch of trials, be told their outcomes (pyribs-style).

A phase's state is a function of its seed and the outcomes it was told, in order. That is what
makes a run resumable: replaying the logged batches through ``ask``/``tell`` rebuilds the phase
exactly, with no simulation.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from acrocur.action import Action
from acrocur.trial import TrialOutcome, TrialSpec


@dataclass(frozen=True)
class Draft:
    """A trial a phase wants run; the curriculum gives it its id and batch."""

    action: Action
    init: dict[str, float] = field(default_factory=dict)
    request: dict[str, float] = field(default_factory=dict)
    chain: str = ""  # an acrobatics trial's chain (JSON)


class Phase(ABC):
    name: str

    def __init__(self, *, seed: tuple[int, ...], budget: int):
        self.seed = seed
        self.budget = budget  # trials this phase may use at most
        self.used = 0

    @property
    def remaining(self) -> int:
        return self.budget - self.used

    @property
    def done(self) -> bool:
        return self.remaining <= 0

    def rng(self, batch: int) -> np.random.Generator:
        """A generator fixed by the phase's seed and the batch number."""
        return np.random.default_rng([*self.seed, batch])

    @abstractmethod
    def ask(self, batch: int) -> list[Draft]: ...

    def tell(self, specs: Sequence[TrialSpec], outcomes: Sequence[TrialOutcome]) -> None:
        self.used += len(outcomes)
        self._tell(specs, outcomes)

    @abstractmethod
    def _tell(self, specs: Sequence[TrialSpec], outcomes: Sequence[TrialOutcome]) -> None: ...
