"""Runners evaluate batches of trial specs: the one seam between a phase and the simulation.

A phase asks for a batch of :class:`~acrocur.trial.TrialSpec`, a runner returns their
:class:`~acrocur.trial.TrialOutcome` in the same order, the phase is told. Because a spec is
plain data and a trial deterministic, where a runner evaluates a spec never changes its outcome.
"""

from __future__ import annotations

import ctypes
import dataclasses
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Protocol

from acrocur import cpu_kernels
from acrocur.morphology import Morphology
from acrocur.simulator import Simulator
from acrocur.skills import Skill, make_trial_kind
from acrocur.trial import TrialOutcome, TrialSpec


class Runner(Protocol):
    workers: int

    def run(self, specs: Sequence[TrialSpec]) -> list[TrialOutcome]: ...

    def map(self, fn: Callable[[Simulator, Any], Any], items: Sequence[Any]) -> list[Any]:
        """``fn(simulator, item)`` for each item, in order: simulation that is not a trial
        (fitting the hop recovery). ``fn`` must be a module-level function."""
        ...

    def close(self) -> None: ...


class TrialEvaluator:
    """One body's simulator and skills, evaluating specs one by one."""

    def __init__(self, morph: Morphology, timestep: float):
        self.morph = morph
        self.sim = Simulator(morph, timestep=timestep)
        self._skills: dict[str, Skill] = {}

    def skill(self, name: str) -> Skill:
        if name not in self._skills:
            self._skills[name] = make_trial_kind(name, self.morph)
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

    def map(self, fn, items):
        return [fn(self.evaluator.sim, item) for item in items]

    def close(self) -> None:
        pass


TASKS_PER_WORKER = 16  # tasks a batch is cut into, per worker

_worker: TrialEvaluator | None = None


def _init_worker(morph: Morphology, timestep: float, parent: int) -> None:
    global _worker
    _stay_with_parent(parent)
    _worker = TrialEvaluator(morph, timestep)


PR_SET_PDEATHSIG = 1  # prctl option, <linux/prctl.h>


def _stay_with_parent(parent: int) -> None:
    """A worker leaves stopping to the main process, and dies with it.

    Ctrl-C and SIGTERM reach the whole process group; the main process finishes the batch in
    flight and then closes the pool, so a worker ignores both. If the main process is killed
    outright (SIGKILL), its workers would wait on their task queue forever: on Linux the
    kernel kills them with it (``PR_SET_PDEATHSIG``). ``parent``: the main process's pid."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        if os.getppid() != parent:  # the parent died before the call
            os._exit(1)


def _evaluate_chunk(specs: Sequence[TrialSpec]) -> list[TrialOutcome]:
    assert _worker is not None, "worker not initialised"
    return [_worker.evaluate(s) for s in specs]


def _call(fn, item):
    assert _worker is not None, "worker not initialised"
    return fn(_worker.sim, item)


class ProcessRunner:
    """Evaluates in a pool of processes started once, each with its own simulator."""

    def __init__(self, morph: Morphology, timestep: float, workers: int):
        self.workers = workers
        self._pool = ProcessPoolExecutor(
            max_workers=workers, initializer=_init_worker, initargs=(morph, timestep, os.getpid())
        )

    def run(self, specs: Sequence[TrialSpec]) -> list[TrialOutcome]:
        # Small tasks, handed out as workers free up: trials differ in length tenfold (a fall
        # ends early), so equal shares would leave a worker idle at every batch's end.
        size = max(1, len(specs) // (self.workers * TASKS_PER_WORKER))
        chunks = [list(specs[i : i + size]) for i in range(0, len(specs), size)]
        return [out for chunk in self._pool.map(_evaluate_chunk, chunks) for out in chunk]

    def map(self, fn, items):
        return list(self._pool.map(_call, [fn] * len(items), items))

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class RayRunner:
    """Evaluates on a Ray cluster: an existing one at ``address``, or a local one.

    A batch becomes small tasks (as in :class:`ProcessRunner`); each Ray worker process keeps
    one evaluator per body. A worker that dies takes only its task's trials with it: Ray runs
    that task again elsewhere (``max_retries``), and since a trial is deterministic the rows
    are the same."""

    def __init__(
        self,
        morph: Morphology,
        timestep: float,
        *,
        address: str | None = None,
        workers: int | None = None,
    ):
        try:
            import ray
        except ImportError:
            raise RunnerError("--backend ray needs Ray: pip install 'acrocur[ray]'") from None
        self._ray = ray
        if not ray.is_initialized():
            # Ray's workers are fresh processes that load numpy before acrocur: they get the
            # kernels pinned here from their start (cpu_kernels.py)
            pinned = {k: os.environ[k] for k in cpu_kernels.VARIABLES if k in os.environ}
            env = {"env_vars": pinned} if pinned else None
            if address:
                ray.init(address=address, log_to_driver=False, runtime_env=env)
            else:
                ray.init(
                    num_cpus=workers or os.cpu_count() or 1,
                    include_dashboard=False,
                    _node_ip_address="127.0.0.1",
                    log_to_driver=False,
                    runtime_env=env,
                )
        self.workers = int(ray.cluster_resources().get("CPU", 1))
        self._morph = ray.put(morph)
        self._timestep = timestep
        self._task = ray.remote(num_cpus=1, max_retries=RAY_RETRIES)(_ray_evaluate)

    def run(self, specs: Sequence[TrialSpec]) -> list[TrialOutcome]:
        size = max(1, len(specs) // (self.workers * TASKS_PER_WORKER))
        refs = [
            self._task.remote(self._morph, self._timestep, list(specs[i : i + size]))
            for i in range(0, len(specs), size)
        ]
        return [out for chunk in self._ray.get(refs) for out in chunk]

    def map(self, fn, items):
        call = self._ray.remote(num_cpus=1, max_retries=RAY_RETRIES)(_ray_call)
        return self._ray.get([call.remote(self._morph, self._timestep, fn, i) for i in items])

    def close(self) -> None:
        pass  # the cluster outlives the run; a local Ray ends with the process


RAY_RETRIES = 3  # times Ray reruns a task whose worker died
_ray_evaluators: dict[tuple[str, float], TrialEvaluator] = {}


def _ray_evaluate(morph: Morphology, timestep: float, specs: list[TrialSpec]):
    evaluator = _ray_evaluator(morph, timestep)
    crash = os.environ.get("ACROCUR_TEST_CRASH_ONCE")  # fault injection for the tests
    if crash:
        trial_id, marker = crash.split(":", 1)
        if any(s.trial_id == int(trial_id) for s in specs) and not os.path.exists(marker):
            open(marker, "w").close()
            os._exit(1)  # the worker dies in the middle of its batch
    return [evaluator.evaluate(s) for s in specs]


def _ray_evaluator(morph: Morphology, timestep: float) -> TrialEvaluator:
    key = (morph.digest, timestep)
    if key not in _ray_evaluators:
        _ray_evaluators[key] = TrialEvaluator(morph, timestep)
    return _ray_evaluators[key]


def _ray_call(morph: Morphology, timestep: float, fn, item):
    return fn(_ray_evaluator(morph, timestep).sim, item)


class RunnerError(RuntimeError):
    pass


def make_runner(
    morph: Morphology,
    timestep: float,
    workers: int | None = None,
    *,
    backend: str = "local",
    address: str | None = None,
) -> Runner:
    """``workers`` None: all cores of this machine (local) or of the cluster (ray)."""
    if backend == "ray":
        return RayRunner(morph, timestep, address=address, workers=workers)
    if backend != "local":
        raise RunnerError(f"unknown backend {backend!r}; use local or ray")
    n = workers if workers is not None else (os.cpu_count() or 1)
    if n <= 1:
        return SerialRunner(morph, timestep)
    return ProcessRunner(morph, timestep, n)
