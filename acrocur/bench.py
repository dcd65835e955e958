"""Throughput on this machine: acrocur's trials against MuJoCo's own stepping of the same physics.

A fixed set of real trials per skill (the seed action and mutations of it: hops, stumbles and
falls, as the explore phase sees them) is measured three ways, each the median of ``ROUNDS``:

1. **Trials against raw stepping**: every worker (one per core) runs a trial, then replays its
   recorded control changes as bare ``mj_step`` calls from the same start; pairing the two in one
   process keeps the shared machine's noise out of their ratio of physics steps per second.
2. **One worker against all**, in turns of ``BLOCK`` trials: the runner's speed-up, beside raw
   stepping's own speed-up on these cores.
3. **Trials per second and the real-time factor** (simulated s per wall s), all workers.
"""

from __future__ import annotations

import itertools
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import mujoco
import numpy as np

from acrocur.morphology import Morphology
from acrocur.runner import TrialEvaluator, make_runner
from acrocur.simulator import Simulator
from acrocur.skills import make_skill
from acrocur.trial import TrialSpec

BENCH_SKILLS = ("hop",)
MUTATION = 0.05  # unit-cube step of the benchmark's mutations of the seed action
ROUNDS = 3  # rounds of each measurement, for medians
BLOCK = 16  # trials per turn of one worker against all


@dataclass(frozen=True)
class Recording:
    """One trial's physics: where it started, the hip controls from each step on, and the
    landings' shorter steps."""

    qpos: tuple[float, ...]
    qvel: tuple[float, ...]
    controls: tuple[tuple[int, float, float, float], ...]  # (step, kp, theta, kd)
    touchdowns: tuple[tuple[int, float], ...]  # (step, s): the step-th step lasted s
    steps: int

    @classmethod
    def of(cls, start: tuple, ep) -> Recording:
        """From one entry of ``Simulator.recorder``: ((qpos, qvel) at the start, episode)."""
        qpos, qvel = start
        return cls(tuple(qpos), tuple(qvel), tuple(ep.controls), tuple(ep.touchdowns), ep.steps)


def bench_specs(morph: Morphology, skill_name: str, n: int, seed: int = 0) -> list[TrialSpec]:
    skill = make_skill(skill_name, morph)
    x0 = skill.space.to_unit(skill.seed_action())
    rng = np.random.default_rng(seed)
    return [
        TrialSpec(
            i,
            skill_name,
            "bench",
            skill.space.from_unit(np.clip(x0 + rng.normal(0, MUTATION, x0.shape), 0, 1)),
        )
        for i in range(n)
    ]


def record(morph: Morphology, timestep: float, specs: list[TrialSpec]) -> list[Recording]:
    """Run the trials once more, untimed, keeping each episode's control changes."""
    sim = Simulator(morph, timestep=timestep)
    sim.recorder = []
    for spec in specs:
        make_skill(spec.skill, morph).run_trial(sim, spec)
    return [Recording.of(start, ep) for start, ep in sim.recorder]


def _replay_raw(sim: Simulator, rec: Recording) -> None:
    """Bare stepping through one recording: reset to its start, then ``mj_step`` in C from one
    control change or landing to the next, each landing's step over its own length."""
    m, d, ph = sim.model, sim.physics.data, sim.physics
    mujoco.mj_resetData(m, d)
    d.qpos[:] = rec.qpos
    d.qvel[:] = rec.qvel
    mujoco.mj_forward(m, d)
    strikes = dict(rec.touchdowns)
    marks = sorted({c[0] for c in rec.controls} | {s - 1 for s in strikes} | {rec.steps})
    controls = {c[0]: c[1:] for c in rec.controls}
    for start, end in itertools.pairwise(marks):
        if start in controls:
            ph.set_pd(*controls[start])
        if start + 1 in strikes:  # this step ends at a landing's touchdown
            ph.step_over(strikes[start + 1])
            start += 1
        if end > start:
            mujoco.mj_step(m, d, nstep=end - start)


# Each worker process of the bench: an evaluator recording its trials, a simulator for the raw.
_evaluator: TrialEvaluator | None = None
_raw_sim: Simulator | None = None


def _init_worker(morph: Morphology, timestep: float) -> None:
    global _evaluator, _raw_sim
    _evaluator = TrialEvaluator(morph, timestep)
    _evaluator.sim.recorder = []
    _raw_sim = Simulator(morph, timestep=timestep)


def _paired(spec: TrialSpec) -> tuple[int, float, float, int]:
    """One real trial, then its physics raw: (steps, trial s, raw s, this process's pid)."""
    t0 = time.perf_counter()
    outcome = _evaluator.evaluate(spec)
    t1 = time.perf_counter()
    rec = Recording.of(*_evaluator.sim.recorder.pop())
    t2 = time.perf_counter()
    _replay_raw(_raw_sim, rec)
    t3 = time.perf_counter()
    return outcome.steps, t1 - t0, t3 - t2, os.getpid()


def _raw_block(recordings: list[Recording]) -> int:
    for rec in recordings:
        _replay_raw(_raw_sim, rec)
    return sum(r.steps for r in recordings)


def paired_ratio(pool: ProcessPoolExecutor, specs: list[TrialSpec]) -> dict[str, float]:
    """Steps/s inside real trials and of their raw replays, each summed over the workers."""
    per_worker: dict[int, list[float]] = {}
    for steps, trial_s, raw_s, pid in pool.map(_paired, specs):
        acc = per_worker.setdefault(pid, [0, 0.0, 0.0])
        acc[0] += steps
        acc[1] += trial_s
        acc[2] += raw_s
    trial = sum(n / t for n, t, _ in per_worker.values())
    raw = sum(n / r for n, _, r in per_worker.values())
    return {"trial_steps_per_s": trial, "raw_steps_per_s": raw, "ratio": trial / raw}


def runner_rates(
    morph: Morphology,
    timestep: float,
    specs: list[TrialSpec],
    recordings: list[Recording],
    pool: ProcessPoolExecutor,
    workers: int,
) -> dict[str, float]:
    """The runner on one worker and on all, and the raw stepping in one process and in the
    pool, in turns of ``BLOCK`` trials."""
    serial = make_runner(morph, timestep, 1)
    runner = make_runner(morph, timestep, workers)
    walls = {"serial": 0.0, "all": 0.0, "raw_serial": 0.0, "raw_all": 0.0}
    steps = sim_time = 0
    try:
        serial.run(specs[:1])  # warm up: start the workers, settle rest states
        runner.run(specs[: max(1, workers)])
        for i in range(0, len(specs), BLOCK):
            block, recs = specs[i : i + BLOCK], recordings[i : i + BLOCK]
            t0 = time.perf_counter()
            serial.run(block)
            t1 = time.perf_counter()
            outcomes = runner.run(block)
            t2 = time.perf_counter()
            _raw_block(recs)
            t3 = time.perf_counter()
            list(pool.map(_raw_block, [[r] for r in recs]))
            t4 = time.perf_counter()
            for key, wall in zip(walls, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
                walls[key] += wall
            steps += sum(o.steps for o in outcomes)
            sim_time += sum(o.sim_time for o in outcomes)
    finally:
        serial.close()
        runner.close()
    return {
        "speedup": walls["serial"] / walls["all"],
        "raw_speedup": walls["raw_serial"] / walls["raw_all"],
        "trials_per_s": len(specs) / walls["all"],
        "trials_per_s_serial": len(specs) / walls["serial"],
        "trial_steps_per_s_serial": steps / walls["serial"],
        "realtime_factor": sim_time / walls["all"],
    }


def run(
    morph: Morphology, timestep: float, *, workers: int | None = None, trials: int = 96
) -> dict:
    workers = workers or os.cpu_count() or 1
    out: dict = {
        "morphology": morph.name,
        "workers": workers,
        "trials": trials,
        "timestep": timestep,
        "trials_per_s": {},
        "skills": {},
    }
    pool = ProcessPoolExecutor(workers, initializer=_init_worker, initargs=(morph, timestep))
    _init_worker(morph, timestep)  # this process's raw stepping, for the serial turns
    try:
        for skill in BENCH_SKILLS:
            specs = bench_specs(morph, skill, trials)
            recordings = record(morph, timestep, specs)
            list(pool.map(_paired, specs[: 2 * workers]))  # warm up
            rounds = []
            for _ in range(ROUNDS):
                rounds.append(
                    {
                        **paired_ratio(pool, specs),
                        **runner_rates(morph, timestep, specs, recordings, pool, workers),
                    }
                )
            med = {key: float(np.median([r[key] for r in rounds])) for key in rounds[0]}
            out["trials_per_s"][skill] = med["trials_per_s"]
            out["skills"][skill] = {
                **med,
                "ratios": [r["ratio"] for r in rounds],
                "speedups": [r["speedup"] for r in rounds],
                "steps_per_trial": sum(r.steps for r in recordings) / trials,
            }
    finally:
        pool.shutdown()
    skills = out["skills"].values()
    first = out["skills"][BENCH_SKILLS[0]]
    out.update(
        raw_steps_per_s=float(np.mean([s["raw_steps_per_s"] for s in skills])),
        trial_steps_per_s=float(np.mean([s["trial_steps_per_s"] for s in skills])),
        ratio=float(np.median([s["ratio"] for s in skills])),
        speedup=first["speedup"],
        realtime_factor=first["realtime_factor"],
    )
    return out
