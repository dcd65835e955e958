"""Throughput on this machine: acrocur's trials against MuJoCo's own stepping of the same physics.

1. A fixed set of real trials per skill (the skill's seed action and mutations of it: hops,
   stumbles and falls, as the explore phase sees them) is run through the runner, serially and
   with all workers: physics steps per second inside real trials, trials per second, and the
   real-time factor (simulated seconds per wall second, summed over workers).
2. The very same physics, raw: each trial's recorded control changes replayed as bare
   ``mj_step(m, d, nstep=k)`` calls from the same start, nothing else (no events, no logging),
   one process per worker. Trials and raw stepping alternate in blocks of ``BLOCK`` trials, so
   both are measured in the same moments of a shared, noisy machine.
3. Their ratio: how close acrocur comes to what MuJoCo allows on these cores.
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
    """Real trials and the raw stepping of the same physics, measured in alternating blocks of
    ``BLOCK`` trials so that both see the same moments of a noisy machine. Both hand out small
    tasks to ``workers`` processes, so both balance their load alike."""
    runner = make_runner(morph, timestep, workers)
    pool = ProcessPoolExecutor(workers, initializer=_init_raw, initargs=(morph, timestep))
    try:
        runner.run(specs[: max(1, workers)])  # warm up: start the workers, settle rest states
        list(pool.map(_replay_raw, [[r] for r in recordings[:workers]]))
        trial_wall = raw_wall = 0.0
        steps = sim_time = raw_steps = 0
        for i in range(0, len(specs), BLOCK):
            t0 = time.perf_counter()
            outcomes = runner.run(specs[i : i + BLOCK])
            trial_wall += time.perf_counter() - t0
            steps += sum(o.steps for o in outcomes)
            sim_time += sum(o.sim_time for o in outcomes)
            t0 = time.perf_counter()
            done = list(pool.map(_replay_raw, [[r] for r in recordings[i : i + BLOCK]]))
            raw_wall += time.perf_counter() - t0
            raw_steps += sum(n for n, _ in done)
    finally:
        runner.close()
        pool.shutdown()
    return {
        "trial_steps_per_s": steps / trial_wall,
        "raw_steps_per_s": raw_steps / raw_wall,
        "trials_per_s": len(specs) / trial_wall,
        "realtime_factor": sim_time / trial_wall,
    }


def trial_rate(morph: Morphology, timestep: float, specs: list[TrialSpec]) -> tuple[float, float]:
    """(steps/s, trials/s) of real trials in this process."""
    runner = make_runner(morph, timestep, 1)
    runner.run(specs[:1])
    t0 = time.perf_counter()
    outcomes = runner.run(specs)
    wall = time.perf_counter() - t0
    return sum(o.steps for o in outcomes) / wall, len(specs) / wall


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
        serial_steps, serial_trials = trial_rate(morph, timestep, specs)
        rounds = [paired_rates(morph, timestep, specs, recordings, workers) for _ in range(ROUNDS)]
        med = {key: float(np.median([r[key] for r in rounds])) for key in rounds[0]}
        ratios = [r["trial_steps_per_s"] / r["raw_steps_per_s"] for r in rounds]
        steps, raw = med["trial_steps_per_s"], med["raw_steps_per_s"]
        trials_per_s, realtime = med["trials_per_s"], med["realtime_factor"]
        ratio = float(np.median(ratios))
        out["trials_per_s"][skill] = trials_per_s
        out["skills"][skill] = {
            "trial_steps_per_s_serial": serial_steps,
            "trial_steps_per_s": steps,
            "raw_steps_per_s": raw,
            "ratio": ratio,
            "ratios": ratios,
            "speedup": steps / serial_steps,
            "trials_per_s_serial": serial_trials,
            "trials_per_s": trials_per_s,
            "realtime_factor": realtime,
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
