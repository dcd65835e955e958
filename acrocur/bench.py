"""Throughput on this machine: acrocur's trials against MuJoCo's own stepping of the same physics.

1. A fixed set of real trials per skill (the skill's seed action and mutations of it: hops,
   stumbles and falls, as the explore phase sees them) is run through the runner, serially and
   with all workers: physics steps per second inside real trials, trials per second, and the
   real-time factor (simulated seconds per wall second, summed over workers).
2. The very same physics, raw: each trial's recorded control changes replayed as bare
   ``mj_step(m, d, nstep=k)`` calls from the same start, nothing else (no events, no logging),
   one process per worker.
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
ROUNDS = 5  # interleaved measurements of trials and of raw stepping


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


def raw_rate(
    morph: Morphology, timestep: float, recordings: list[Recording], workers: int
) -> float:
    """Steps per second of bare ``mj_step`` over the recordings, on ``workers`` processes."""
    shares = [recordings[i::workers] for i in range(workers)]
    with ProcessPoolExecutor(workers, initializer=_init_raw, initargs=(morph, timestep)) as pool:
        list(pool.map(_replay_raw, [[r] for r in recordings[:workers]]))  # warm up
        t0 = time.perf_counter()
        results = list(pool.map(_replay_raw, shares))
        wall = time.perf_counter() - t0
    return sum(s for s, _ in results) / wall


def trial_rate(
    morph: Morphology, timestep: float, specs: list[TrialSpec], workers: int
) -> tuple[float, float, float]:
    """(steps/s, trials/s, simulated s per wall s) of real trials through the runner."""
    runner = make_runner(morph, timestep, workers)
    try:
        runner.run(specs[: max(1, workers)])  # warm up: start the workers, settle rest states
        t0 = time.perf_counter()
        outcomes = runner.run(specs)
        wall = time.perf_counter() - t0
    finally:
        runner.close()
    steps = sum(o.steps for o in outcomes)
    sim_time = sum(o.sim_time for o in outcomes)
    return steps / wall, len(specs) / wall, sim_time / wall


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
        serial_steps, serial_trials, _ = trial_rate(morph, timestep, specs, 1)
        # The machine is shared and noisy: interleave the two measurements, take medians.
        rounds = [
            (
                trial_rate(morph, timestep, specs, workers),
                raw_rate(morph, timestep, recordings, workers),
            )
            for _ in range(ROUNDS)
        ]
        steps = float(np.median([t[0] for t, _ in rounds]))
        trials_per_s = float(np.median([t[1] for t, _ in rounds]))
        realtime = float(np.median([t[2] for t, _ in rounds]))
        raw = float(np.median([r for _, r in rounds]))
        ratio = float(np.median([t[0] / r for t, r in rounds]))
        out["trials_per_s"][skill] = trials_per_s
        out["skills"][skill] = {
            "trial_steps_per_s_serial": serial_steps,
            "trial_steps_per_s": steps,
            "raw_steps_per_s": raw,
            "ratio": ratio,
            "ratios": [t[0] / r for t, r in rounds],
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
