#!/usr/bin/env python3
"""Which speed changes a run's hops hold: `acrocur perform RUN hop:speed=A,hops=H hop:speed=B`
for A and B on N speeds across hop's verified range, as a grid (# held, o held but off the
target speed, . fell), and the falls counted.

A hop link after another ramps the gait library from one speed to the other (the ramp a
sequence and robust_reliability's starts make), so a row or column of dots points at gaits
the ramp cannot hold (docs/decisions.md, "Gaits that hold as a ramp holds them"). Nothing is
logged.

Example:
  .venv/bin/python scripts/probes/speed_changes.py runs/c1 --n 10
"""

from __future__ import annotations

import argparse
import collections
import re
import sys
from pathlib import Path

import numpy as np

from acrocur import perform, run_folder
from acrocur.runner import make_runner


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("run", type=Path)
    p.add_argument("--n", type=int, default=10, help="speeds across hop's range [10]")
    p.add_argument("--hops", type=int, default=7, help="hops at the first speed [7]")
    p.add_argument("--workers", type=int, default=2, help="[2]")
    args = p.parse_args(argv)
    doc = run_folder.read(args.run)
    skills = perform.run_skills(args.run, {"hop"})
    lo, hi = skills.models["hop"].range["speed"]
    speeds = [float(v) for v in np.linspace(lo, hi, args.n)]
    pairs = [(a, b) for a in speeds for b in speeds]
    specs = []
    for k, (a, b) in enumerate(pairs):
        links = perform.parse([f"hop:speed={a!r},hops={args.hops}", f"hop:speed={b!r}"])
        chain = perform.resolve(links, skills.models)
        specs.append(perform.spec_of(chain, skills, trial_id=k, phase="probe"))
    runner = make_runner(run_folder.stored_morphology(doc), doc["timestep"], args.workers)
    try:
        outcomes = runner.run(specs)
    finally:
        runner.close()
    held = [o.success for o in outcomes]
    marks = [
        "." if not o.success else "#" if o.achieved.get("on_target_2") else "o" for o in outcomes
    ]
    print("from \\ to " + " ".join(f"{v:4.2f}" for v in speeds))
    for i, a in enumerate(speeds):
        print(f"{a:9.2f} " + " ".join(f"{m:>4}" for m in marks[i * args.n : (i + 1) * args.n]))
    print(f"{sum(held)} of {len(pairs)} speed changes held, {marks.count('o')} of them off target")
    failures = collections.Counter(re.sub(r"\d+", "N", o.failure) for o in outcomes if o.failure)
    for failure, count in failures.most_common():
        print(f"  {count:4d}  {failure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
