#!/usr/bin/env python3
"""Whether a skill's length and height can be set apart: the spread of small changes' outcomes.

A hop-flip or hop-roll request gives a length and a height. The model can answer both only if
the skill's successes reach every pair in a box, so the action must move the two apart. This
takes up to ``--points`` explore successes of the skill (from hops of ``--speed`` LO–HI m/s,
evenly by trial id), moves each action ``--changes`` times by a Gaussian step of ``--sigma``
in the action's unit cube, and runs each change again as its trial was run (the same hop speed
and logged models). For each success, the successful changes' (length, height) offsets, in
units of the skill's tolerances: the two singular values of their spread and the correlation.
A second singular value a tenth of the first says the changes move the outcome along a line:
one parameter follows from the other (on C1 a hop-roll's height from its length; a hop-flip's
spread is wider, docs/decisions.md, "A hop-roll's height follows its length").

Example:
  .venv/bin/python scripts/probes/outcome_spread.py runs/c1 hop-roll --speed 1.3 1.6
  .venv/bin/python scripts/probes/outcome_spread.py runs/c1 hop-flip --speed 0.8 1.0 --json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from acrocur import experience_log, run_folder
from acrocur.runner import make_runner
from acrocur.skills import UnknownSkill, from_hop_class, make_skill

TASK = ("length", "height")
MIN_SPREAD = 3  # successful changes a success needs for its spread to be read


def spread(offsets: np.ndarray) -> dict:
    """Singular values (tolerances) and correlation of outcome offsets, rows of (length,
    height); None where fewer than ``MIN_SPREAD`` rows."""
    if len(offsets) < MIN_SPREAD:
        return {"singular": None, "ratio": None, "correlation": None}
    sv = np.linalg.svd(offsets, compute_uv=False)
    # none where one parameter did not move at all (JSON has no NaN)
    corr = float(np.corrcoef(offsets.T)[0, 1]) if offsets.std(axis=0).min() > 0 else None
    return {
        "singular": [float(v) for v in sv],
        "ratio": float(sv[1] / sv[0]) if sv[0] > 0 else None,
        "correlation": corr,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("run", type=Path)
    p.add_argument("skill", help="a skill done from a hop: hop-flip or hop-roll")
    p.add_argument("--speed", nargs=2, type=float, metavar=("LO", "HI"), default=(0.0, 10.0))
    p.add_argument("--points", type=int, default=8, help="successes probed (default 8)")
    p.add_argument("--changes", type=int, default=24, help="changes per success (default 24)")
    p.add_argument("--sigma", type=float, default=0.01, help="step, unit cube (default 0.01)")
    p.add_argument("--seed", type=int, default=0, help="of the changes (default 0)")
    p.add_argument("--workers", type=int, default=None, help="default: every core")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    try:
        from_hop_class(args.skill)
    except UnknownSkill as e:
        p.error(str(e))
    for name, value in (("--points", args.points), ("--changes", args.changes)):
        if value < 1:
            p.error(f"{name} must be at least 1, got {value}")
    if not (np.isfinite(args.sigma) and args.sigma > 0):
        p.error(f"--sigma must be a positive number, got {args.sigma}")
    try:
        doc = run_folder.read(args.run)
    except run_folder.RunError as e:
        p.error(str(e))
    lo, hi = args.speed
    found = [
        (s, o)
        for specs, outs in experience_log.read_batches(args.run, with_landings=False).values()
        for s, o in zip(specs, outs, strict=True)
        if s.skill == args.skill
        and s.phase == "explore"
        and o.success
        and lo <= s.init["speed"] <= hi
    ]
    if not found:
        p.error(f"{args.run}: no {args.skill} explore successes from hops of {lo}-{hi} m/s")
    found.sort(key=lambda so: so[0].trial_id)
    picked = [
        found[i] for i in np.linspace(0, len(found) - 1, min(args.points, len(found))).astype(int)
    ]
    morph = run_folder.stored_morphology(doc)
    skill = make_skill(args.skill, morph)
    tol = np.array([skill.tolerance[k] for k in TASK])
    rng = np.random.default_rng(args.seed)
    changed = []
    for spec, _ in picked:
        x = skill.space.to_unit(spec.action)
        for _ in range(args.changes):
            y = np.clip(x + rng.normal(0.0, args.sigma, x.shape), 0.0, 1.0)
            changed.append(
                dataclasses.replace(
                    spec, trial_id=-1 - len(changed), action=skill.space.from_unit(y)
                )
            )
    runner = make_runner(morph, doc["timestep"], args.workers)
    try:
        outcomes = runner.run(changed)
    finally:
        runner.close()
    rows = []
    for i, (spec, out) in enumerate(picked):
        mine = outcomes[i * args.changes : (i + 1) * args.changes]
        base = np.array([out.achieved[k] for k in TASK])
        reached = np.array([[o.achieved[k] for k in TASK] for o in mine if o.success], dtype=float)
        offsets = reached.reshape(-1, len(TASK)) - base  # (0, 2) where no change succeeded
        rows.append(
            {
                "trial_id": spec.trial_id,
                "speed": spec.init["speed"],
                **{k: float(v) for k, v in zip(TASK, base, strict=True)},
                "succeeded": int(sum(o.success for o in mine)),
                **spread(offsets / tol),
            }
        )
    ratios = [r["ratio"] for r in rows if r["ratio"] is not None]
    corrs = [abs(r["correlation"]) for r in rows if r["correlation"] is not None]
    summary = {
        "skill": args.skill,
        "sigma": args.sigma,
        "changes": args.changes,
        "tolerance": dict(zip(TASK, tol.tolist(), strict=True)),
        "median_ratio": float(np.median(ratios)) if ratios else None,
        "median_abs_correlation": float(np.median(corrs)) if corrs else None,
        "successes": rows,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(f"{args.skill}: {len(rows)} successes, {args.changes} changes each of σ {args.sigma}")
    for r in rows:
        head = (
            f"  trial {r['trial_id']}: {r['speed']:.2f} m/s, {r['length']:.2f} m,"
            f" {r['height']:.2f} m:"
        )
        if r["ratio"] is None:
            print(f"{head} {r['succeeded']} of {args.changes} succeed")
            continue
        a, b = r["singular"]
        corr = "none" if r["correlation"] is None else f"{r['correlation']:+.2f}"
        print(
            f"{head} {r['succeeded']} of {args.changes} succeed; spread {a:.2f} and {b:.2f}"
            f" tolerances, correlation {corr}"
        )
    if ratios:
        corr = summary["median_abs_correlation"]
        print(
            f"median second/first spread {summary['median_ratio']:.2f}, median |correlation| "
            + ("none" if corr is None else f"{corr:.2f}")
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
