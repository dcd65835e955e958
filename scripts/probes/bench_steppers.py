#!/usr/bin/env python3
"""The reference one-step loop, the chunked stepper and bare mj_step, on the same hop trials,
in one process, interleaved: where the time of a trial goes.

Prints µs per physics step for each, the Python share of the chunked stepper and how many
steps it stepped in vain (past an event, then taken back). Ratios within one run are what to
compare: the machine is noisy.

Example:
  .venv/bin/python scripts/probes/bench_steppers.py --trials 64 --rounds 3
"""

from __future__ import annotations

import argparse
import time

import mujoco

from acrocur import bench, morphology
from acrocur import simulator as simulator_mod
from acrocur.mjcf import DEFAULT_TIMESTEP
from acrocur.simulator import Simulator
from acrocur.skills import make_skill


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--morphology", default="C1")
    p.add_argument("--trials", type=int, default=64)
    p.add_argument("--rounds", type=int, default=3)
    args = p.parse_args()
    morph = morphology.resolve(args.morphology)
    specs = bench.bench_specs(morph, "hop", args.trials)
    recordings = bench.record(morph, DEFAULT_TIMESTEP, specs)
    raw_sim = Simulator(morph, timestep=DEFAULT_TIMESTEP)
    sim = Simulator(morph, timestep=DEFAULT_TIMESTEP)
    hops = make_skill("hop", morph)
    stepped = [0.0, 0]
    real_step = mujoco.mj_step

    def counting_step(m, d, nstep=1):
        t0 = time.perf_counter()
        real_step(m, d, nstep=nstep)
        stepped[0] += time.perf_counter() - t0
        stepped[1] += nstep

    for r in range(args.rounds):
        line = {}
        for stepper in ("reference", "chunked"):
            stepped[:] = [0.0, 0]
            simulator_mod.mujoco.mj_step = counting_step
            t0, steps = time.perf_counter(), 0
            for spec in specs:
                sim.stepper = stepper
                steps += hops.run_trial(sim, spec).steps
            wall = time.perf_counter() - t0
            simulator_mod.mujoco.mj_step = real_step
            line[stepper] = (
                wall / steps * 1e6,
                (wall - stepped[0]) / steps * 1e6,
                stepped[1] / steps,
            )
        t0 = time.perf_counter()
        for rec in recordings:
            bench._replay_raw(raw_sim, rec)
        raw = (time.perf_counter() - t0) / sum(r.steps for r in recordings) * 1e6
        ref, chunked = line["reference"], line["chunked"]
        print(
            f"round {r + 1}: raw {raw:.2f} µs/step | reference {ref[0]:.2f} "
            f"(python {ref[1]:.2f}) ratio {raw / ref[0]:.2f} | chunked {chunked[0]:.2f} "
            f"(python {chunked[1]:.2f}, stepped {chunked[2]:.3f}×) ratio {raw / chunked[0]:.2f}"
        )


if __name__ == "__main__":
    main()
