#!/usr/bin/env python3
"""How one hop-flip or hop-roll success fares from other hop speeds: is a speed wall the skill's
or its recovery's?

Takes a logged success of the skill (``--trial``; by default the one from the fastest hop) and
runs its trial again with the same action and logged models, from hops at each speed of
``--speeds`` LO HI STEP (m/s) instead of its own. Per speed: success, the turn (in turns),
the length (m) and the failure. A turn near one with falls in the recovery hops says the skill
still turns there and the recovery is what fails; a turn near zero says the action no longer
throws the figure at all (on C1 seed 41 both come within 0.2 m/s of the fastest success).

Example:
  .venv/bin/python scripts/probes/takeoff_speeds.py runs/c1 hop-flip --speeds 0.9 1.4 0.05
  .venv/bin/python scripts/probes/takeoff_speeds.py runs/c1 hop-roll --trial 13398 --json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

from acrocur import experience_log, run_folder
from acrocur.runner import make_runner
from acrocur.skills import UnknownSkill, from_hop_class


def fastest_success(run: Path, skill: str) -> int | None:
    """The id of the skill's search success from the fastest hop, None where it has none."""
    # the name is one from_hop_class knows (main checks it), so it is safe in the query
    rows = experience_log.fetch(
        run,
        f"SELECT trial_id FROM experiences WHERE skill = '{skill}' AND success "
        "AND phase IN ('achieve', 'explore') ORDER BY init_speed DESC, trial_id LIMIT 1",
    )
    return rows[0][0] if rows else None


def rows_of(outcomes, speeds) -> list[dict]:
    """One dict per speed: success, turn (turns), length (m), failure."""
    rows = []
    for v, out in zip(speeds, outcomes, strict=True):
        a = out.achieved
        rows.append(
            {
                "speed": round(float(v), 4),
                "success": out.success,
                "turn": round(a["turn"] / (2 * math.pi), 3) if "turn" in a else None,
                "length": round(a["length"], 3) if "length" in a else None,
                "failure": out.failure,
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("run", type=Path)
    p.add_argument("skill", help="a skill done from a hop: hop-flip or hop-roll")
    p.add_argument("--trial", type=int, help="the success (default: the fastest hop's)")
    p.add_argument(
        "--speeds",
        type=float,
        nargs=3,
        metavar=("LO", "HI", "STEP"),
        help="m/s (default: the trial's own speed −0.1 to +0.4 in steps of 0.02)",
    )
    p.add_argument("--workers", type=int, default=None, help="default: every core")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    try:
        from_hop_class(args.skill)
    except UnknownSkill as e:
        p.error(str(e))
    try:
        doc = run_folder.read(args.run)
    except run_folder.RunError as e:
        p.error(str(e))
    trial = args.trial if args.trial is not None else fastest_success(args.run, args.skill)
    if trial is None:
        p.error(f"{args.run} has no successful {args.skill} trial")
    try:
        spec, stored, row = experience_log.read_trial(args.run, trial)
    except KeyError:
        p.error(f"{args.run} has no trial {trial}")
    if spec.skill != args.skill:
        p.error(f"trial {trial} is a {spec.skill} trial, not a {args.skill} one")
    own = spec.init["speed"]
    lo, hi, step = args.speeds if args.speeds else (own - 0.1, own + 0.4, 0.02)
    if step <= 0 or hi < lo:
        p.error(f"--speeds wants LO <= HI and STEP > 0, got {lo} {hi} {step}")
    speeds = [own, *np.arange(lo, hi + 1e-9, step)]
    specs = [
        dataclasses.replace(spec, trial_id=k, init={"speed": float(v)}, phase="probe")
        for k, v in enumerate(speeds)
    ]
    runner = make_runner(run_folder.stored_morphology(doc), row["timestep"], args.workers)
    try:
        outcomes = runner.run(specs)
    finally:
        runner.close()
    rows = rows_of(outcomes, speeds)
    result = {"trial": trial, "own_speed": own, "own": rows[0], "speeds": rows[1:]}
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    again = "success" if rows[0]["success"] else rows[0]["failure"]
    logged = "success" if stored.success else stored.failure
    print(
        f"{args.skill} trial {trial} from {own:.3f} m/s (logged: {logged}; run again: {again}), "
        "thrown from other hops:"
    )
    for r in rows[1:]:
        turn = "—" if r["turn"] is None else f"{r['turn']:+.2f}"
        length = "—" if r["length"] is None else f"{r['length']:.2f} m"
        verdict = "success" if r["success"] else r["failure"]
        print(f"  {r['speed']:.3f} m/s  turn {turn:>5}  length {length:>7}  {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
