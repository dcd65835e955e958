"""Throughput on this machine: acrocur's trials against MuJoCo's own stepping of the same physics.

1. A fixed set of real trials per skill (the skill's seed action and mutations of it: hops,
   stumbles and falls, as the explore phase sees them) is run through the runner, on one
   worker and on all: physics steps per second inside real trials, trials per second, and the
   real-time factor (simulated seconds per wall second, summed over workers).
2. The very same physics, raw: each trial's recorded control changes replayed as bare
   ``mj_step(m, d, nstep=k)`` calls from the same start, nothing else (no events, no logging),
   one process per worker, and in one process.
3. Their ratio: how close acrocur comes to what MuJoCo allows on these cores; and how much
   all workers gain over one, for the trials and for the raw stepping.

All of it is measured in turns of ``BLOCK`` trials, so that every rate compared sees the same
moments of a shared, noisy machine, in ``ROUNDS`` rounds for medians.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import mujoco
import numpy as np

from acrocur.morphology import Morphology
from acrocur.runner import make_runner
from acrocur.simulator import Simulator
from acrocur.skills import make_skill
from acrocur.trial import TrialSpec

BENCH_SKILLS = ("hop",)
MUTATION = 0.05  # unit-cube step of the benchmark's mutations of the seed action
ROUNDS = 3  # measurements of the pair, for medians
BLOCK = 16  # trials per block: trials and raw stepping alternate block by block


@dataclass(frozen=True)
class Recording:
    """One trial's physics: where it started and the hip controls from each step on."""

    qpos: tuple[float, ...]
    qvel: tuple[float, ...]
    controls: tuple[tuple[int, float, float, float], ...]  # (step, kp, theta, kd)
    steps: int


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
    return [
        Recording(tuple(qpos), tuple(qvel), tuple(ep.controls), ep.steps)
        for (qpos, qvel), ep in sim.recorder
    ]


_raw_sim: Simulator | None = None


def _init_raw(morph: Morphology, timestep: float) -> None:
    global _raw_sim
    _raw_sim = Simulator(morph, timestep=timestep)


def _replay_raw(recordings: list[Recording]) -> tuple[int, float]:
    """(steps, seconds) of bare stepping through the recordings."""
    sim = _raw_sim
    m, d, ph = sim.model, sim.physics.data, sim.physics
    steps, t0 = 0, time.perf_counter()
    for rec in recordings:
        mujoco.mj_resetData(m, d)
        d.qpos[:] = rec.qpos
        d.qvel[:] = rec.qvel
        mujoco.mj_forward(m, d)
        marks = [c[0] for c in rec.controls[1:]] + [rec.steps]
        for (start, kp, theta, kd), end in zip(rec.controls, marks, strict=True):
            ph.set_pd(kp, theta, kd)
            if end > start:
                mujoco.mj_step(m, d, nstep=end - start)
        steps += rec.steps
    return steps, time.perf_counter() - t0


def paired_rates(
    morph: Morphology,
    timestep: float,
    specs: list[TrialSpec],
    recordings: list[Recording],
    workers: int,
) -> dict[str, float]:
    """Real trials with all workers, the same trials on one worker, and the raw stepping of the
    same physics, measured in turns of ``BLOCK`` trials so that all three see the same moments
    of a noisy machine. Pools hand out small tasks, so the trials and the raw stepping balance
    their load alike."""
    serial = make_runner(morph, timestep, 1)
    runner = make_runner(morph, timestep, workers)
    pool = ProcessPoolExecutor(workers, initializer=_init_raw, initargs=(morph, timestep))
    walls = {"serial": 0.0, "trials": 0.0, "raw": 0.0, "raw_serial": 0.0}
    _init_raw(morph, timestep)
    steps = sim_time = raw_steps = 0
    try:
        serial.run(specs[:1])  # warm up: start the workers, settle rest states
        runner.run(specs[: max(1, workers)])
        list(pool.map(_replay_raw, [[r] for r in recordings[:workers]]))
        for i in range(0, len(specs), BLOCK):
            block = specs[i : i + BLOCK]
            t0 = time.perf_counter()
            serial.run(block)
            t1 = time.perf_counter()
            outcomes = runner.run(block)
            t2 = time.perf_counter()
            done = list(pool.map(_replay_raw, [[r] for r in recordings[i : i + BLOCK]]))
            t3 = time.perf_counter()
            _replay_raw(recordings[i : i + BLOCK])
            t4 = time.perf_counter()
            walls["serial"] += t1 - t0
            walls["trials"] += t2 - t1
            walls["raw"] += t3 - t2
            walls["raw_serial"] += t4 - t3
            steps += sum(o.steps for o in outcomes)
            sim_time += sum(o.sim_time for o in outcomes)
            raw_steps += sum(n for n, _ in done)
    finally:
        serial.close()
        runner.close()
        pool.shutdown()
    return {
        "trial_steps_per_s": steps / walls["trials"],
        "trial_steps_per_s_serial": steps / walls["serial"],
        "raw_steps_per_s": raw_steps / walls["raw"],
        "raw_steps_per_s_serial": raw_steps / walls["raw_serial"],
        "trials_per_s": len(specs) / walls["trials"],
        "trials_per_s_serial": len(specs) / walls["serial"],
        "realtime_factor": sim_time / walls["trials"],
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
    total_trial_steps = total_raw = 0.0
    for skill in BENCH_SKILLS:
        specs = bench_specs(morph, skill, trials)
        recordings = record(morph, timestep, specs)
        rounds = [paired_rates(morph, timestep, specs, recordings, workers) for _ in range(ROUNDS)]
        med = {key: float(np.median([r[key] for r in rounds])) for key in rounds[0]}
        ratios = [r["trial_steps_per_s"] / r["raw_steps_per_s"] for r in rounds]
        speedups = [r["trial_steps_per_s"] / r["trial_steps_per_s_serial"] for r in rounds]
        raw_speedups = [r["raw_steps_per_s"] / r["raw_steps_per_s_serial"] for r in rounds]
        steps, raw = med["trial_steps_per_s"], med["raw_steps_per_s"]
        out["trials_per_s"][skill] = med["trials_per_s"]
        out["skills"][skill] = {
            "trial_steps_per_s_serial": med["trial_steps_per_s_serial"],
            "trial_steps_per_s": steps,
            "raw_steps_per_s": raw,
            "ratio": float(np.median(ratios)),
            "ratios": ratios,
            "speedup": float(np.median(speedups)),
            "speedups": speedups,
            "raw_speedup": float(np.median(raw_speedups)),
            "trials_per_s_serial": med["trials_per_s_serial"],
            "trials_per_s": med["trials_per_s"],
            "realtime_factor": med["realtime_factor"],
            "steps_per_trial": sum(r.steps for r in recordings) / trials,
        }
        total_trial_steps += steps
        total_raw += raw
    first = out["skills"][BENCH_SKILLS[0]]
    out.update(
        raw_steps_per_s=total_raw / len(BENCH_SKILLS),
        trial_steps_per_s=total_trial_steps / len(BENCH_SKILLS),
        ratio=float(np.median([s["ratio"] for s in out["skills"].values()])),
        speedup=first["speedup"],
        realtime_factor=first["realtime_factor"],
    )
    return out
