#!/usr/bin/env python3
"""Which of a skill's model points hold from real starts: each performed again and again.

A hop-flip or hop-roll point succeeded from the start it was learned in (the gait's landing
at its αv, then 5 hops on the gait). ``robust_reliability`` asks it from where a sequence
leaves the figure. This takes up to ``--points`` of the skill's model points (evenly by trial
id; those inside the verified box's hop speeds where there are enough, else any) and performs
each ``--starts`` times, after a start drawn as robust reliability draws one (hops from rest at
a speed uniform in hop's verified range, 5-9 of them), with the point's own action and αv. It
prints how many points succeed from how many starts, and where the failures fell: a skill whose
points all fail from most starts is not helped by choosing among them.

Example:
  .venv/bin/python scripts/probes/point_robustness.py runs/c1 hop-flip --points 40 --starts 6
  .venv/bin/python scripts/probes/point_robustness.py runs/c1 hop-roll --json
"""

from __future__ import annotations

import argparse
import collections
import json
import re
import sys
from pathlib import Path

import numpy as np

from acrocur import perform, point_qualification, run_folder, skill_model
from acrocur.runner import make_runner
from acrocur.skills import UnknownSkill, from_hop_class

BINS = (0.0, 0.01, 0.34, 0.67, 0.99, 1.01)  # shares of the starts a point held from
LABELS = ("none", "up to 1/3", "up to 2/3", "most", "all")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("run", type=Path)
    p.add_argument("skill", help="a skill done from a hop: hop-flip or hop-roll")
    p.add_argument("--points", type=int, default=40, help="model points probed (default 40)")
    p.add_argument("--starts", type=int, default=6, help="starts per point (default 6)")
    p.add_argument("--seed", type=int, default=5, help="of the starts (default 5)")
    p.add_argument("--workers", type=int, default=None, help="default: every core")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    try:
        from_hop_class(args.skill)
    except UnknownSkill as e:
        p.error(str(e))
    for name, value in (("--points", args.points), ("--starts", args.starts)):
        if value < 1:
            p.error(f"{name} must be at least 1, got {value}")
    try:
        doc = run_folder.read(args.run)
        skills = perform.run_skills(args.run, {args.skill})
    except (run_folder.RunError, perform.LinkError, skill_model.ModelError) as e:
        p.error(str(e))
    model = skills.models[args.skill]
    if not model.range or not skills.models["hop"].range:
        p.error(f"{args.run}: the run's {args.skill} or hop has no verified range")
    lo, hi = model.range["speed"]
    inside = [q for q in model.points if lo <= q.values[0] <= hi]
    pool = inside if len(inside) >= args.points else list(model.points)
    pool.sort(key=lambda q: q.trial_id)
    picked = [
        pool[i] for i in np.linspace(0, len(pool) - 1, min(args.points, len(pool))).astype(int)
    ]
    rng = np.random.default_rng(args.seed)
    specs = point_qualification.point_specs(
        args.skill, picked, skills, starts=args.starts, rng=rng, phase="probe"
    )
    morph = run_folder.stored_morphology(doc)
    runner = make_runner(morph, doc["timestep"], args.workers)
    try:
        outcomes = runner.run(specs)
    finally:
        runner.close()
    rows, failures = [], collections.Counter()
    for i, point in enumerate(picked):
        mine = outcomes[i * args.starts : (i + 1) * args.starts]
        failures.update(re.sub(r" after .*| #\d+", "", o.failure) for o in mine if o.failure)
        rows.append(
            {
                "trial_id": point.trial_id,
                "speed": point.values[0],
                "succeeded": int(sum(o.success for o in mine)),
            }
        )
    shares = np.array([r["succeeded"] / args.starts for r in rows])
    summary = {
        "skill": args.skill,
        "points": len(rows),
        "starts": args.starts,
        "from_verified_speeds": pool is inside,
        "mean": float(shares.mean()),
        "histogram": dict(zip(LABELS, np.histogram(shares, BINS)[0].tolist(), strict=True)),
        "failures": dict(failures.most_common()),
        "per_point": rows,
    }
    if args.json:
        json.dump(summary, sys.stdout, indent=2)
        print()
        return 0
    where = "inside the verified hop speeds" if pool is inside else "of any hop speed"
    print(
        f"{args.skill}: {len(rows)} points ({where}), {args.starts} real starts each: "
        f"{summary['mean']:.0%} succeed"
    )
    print("points by the share of starts they hold from: " + json.dumps(summary["histogram"]))
    for failure, n in failures.most_common(6):
        print(f"  {n:4d}  {failure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
