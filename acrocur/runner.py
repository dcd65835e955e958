"""Runners evaluate batches of trial specs: the one seam between a phase and the simulation.

A phase asks for a batch of :class:`~acrocur.trial.TrialSpec`, a runner returns their
:class:`~acrocur.trial.TrialOutcome` in the same order, the phase is told. Because a spec is
plain data and a trial deterministic, where a runner evaluates a spec never changes its outcome.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Protocol

from acrocur.morphology import Morphology
from acrocur.simulator import Simulator
from acrocur.skills import Skill, make_skill
from acrocur.trial import TrialOutcome, TrialSpec


class Runner(Protocol):
    workers: int

    def run(self, specs: Sequence[TrialSpec]) -> list[TrialOutcome]: ...

    def close(self) -> None: ...


class TrialEvaluator:
    """One body's simulator and skills, evaluating specs one by one."""

    def __init__(self, morph: Morphology, timestep: float):
        self.morph = morph
        self.sim = Simulator(morph, timestep=timestep)
        self._skills: dict[str, Skill] = {}

    def skill(self, name: str) -> Skill:
        if name not in self._skills:
            self._skills[name] = make_skill(name, self.morph)
        return self._skills[name]

    def evaluate(self, spec: TrialSpec) -> TrialOutcome:
        t0 = time.perf_counter()
        out = self.skill(spec.skill).run_trial(self.sim, spec)
        return dataclasses.replace(out, wall_s=time.perf_counter() - t0)


class SerialRunner:
    """Evaluates in this process."""

    workers = 1

    def __init__(self, morph: Morphology, timestep: float):
        self.evaluator = TrialEvaluator(morph, timestep)

    def run(self, specs: Sequence[TrialSpec]) -> list[TrialOutcome]:
        return [self.evaluator.evaluate(s) for s in specs]

    def close(self) -> None:
        pass


_worker: TrialEvaluator | None = None


def _init_worker(morph: Morphology, timestep: float) -> None:
    global _worker
    _worker = TrialEvaluator(morph, timestep)


def _evaluate_chunk(specs: Sequence[TrialSpec]) -> list[TrialOutcome]:
    assert _worker is not None, "worker not initialised"
    return [_worker.evaluate(s) for s in specs]


class ProcessRunner:
    """Evaluates in a pool of processes started once, each with its own simulator."""

    def __init__(self, morph: Morphology, timestep: float, workers: int):
        self.workers = workers
        self._pool = ProcessPoolExecutor(
            max_workers=workers, initializer=_init_worker, initargs=(morph, timestep)
        )

    def run(self, specs: Sequence[TrialSpec]) -> list[TrialOutcome]:
        # Interleaved chunks: neighbouring specs cost alike, so each worker gets a fair share.
        chunks = [list(specs[i :: self.workers]) for i in range(self.workers)]
        results = list(self._pool.map(_evaluate_chunk, chunks))
        out: list[TrialOutcome | None] = [None] * len(specs)
        for i, chunk in enumerate(results):
            for j, outcome in enumerate(chunk):
                out[i + j * self.workers] = outcome
        return out  # type: ignore[return-value]

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def make_runner(morph: Morphology, timestep: float, workers: int | None = None) -> Runner:
    """``workers`` None: all cores of this machine."""
    n = workers if workers is not None else (os.cpu_count() or 1)
    if n <= 1:
        return SerialRunner(morph, timestep)
    return ProcessRunner(morph, timestep, n)
