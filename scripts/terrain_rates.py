#!/usr/bin/env python3
"""How often a run's planner crosses random terrains: the rate per difficulty, and why the rest
failed (the feature or stage each failure names, counted).

Draws terrains with seeds 1..N at each difficulty (`acrocur traverse RUN --seed S
--difficulty D` draws the same ones), sized to what the run's jumps reach, and crosses each.
Nothing is logged unless --log is given (each traversal is then a trial of skill 'traverse',
as `acrocur traverse` logs it).

Example:
  .venv/bin/python scripts/terrain_rates.py runs/c1 --n 100
  .venv/bin/python scripts/terrain_rates.py runs/c1 --n 20 --difficulty medium --json
  .venv/bin/python scripts/terrain_rates.py runs/c1 --n 100 --no-lookahead   # rehearsals alone
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections import Counter
from pathlib import Path

from acrocur import terrain, traverse


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("run", type=Path)
    p.add_argument("--n", type=int, default=100, help="terrains per difficulty (seeds 1..N)")
    p.add_argument("--difficulty", choices=terrain.DIFFICULTIES, action="append")
    p.add_argument("--log", action="store_true", help="log each traversal in the run")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.add_argument(
        "--no-lookahead",
        dest="lookahead",
        action="store_false",
        help="trust the rehearsals alone: no jump simulated from its take-off",
    )
    args = p.parse_args(argv)
    way = traverse.runway(args.run)
    reach = way.reach()
    doc: dict = {
        "run": str(args.run),
        "cruise_speed": way.cruise,
        "jumps": len(way.jumps),
        "spares": len(way.spares),
        "lookahead": args.lookahead,
        "reach": {"gap": reach.gap, "obstacle": reach.obstacle, "spacing": reach.spacing},
        "difficulties": {},
    }
    for difficulty in args.difficulty or terrain.DIFFICULTIES:
        crossed, why = 0, Counter()
        for seed in range(1, args.n + 1):
            course = terrain.generate(seed, difficulty, reach)
            result = traverse.run(way, course, lookahead=args.lookahead)
            if args.log:
                traverse.log(args.run, result)
            if result.summary["success"]:
                crossed += 1
            else:
                # "landed in gap 2 at 9.10-10.30 m" -> "landed in gap"; a stage keeps its kind
                reason = re.sub(r" \d+( at [\d.-]+ m)?", "", result.summary["reason"])
                why[re.sub(r" #\d+", "", reason)] += 1
        doc["difficulties"][difficulty] = {
            "terrains": args.n,
            "crossed": crossed,
            "rate": crossed / args.n,
            "failures": dict(why.most_common()),
        }
    if args.json:
        print(json.dumps(doc, indent=1))
        return 0
    r = doc["reach"]
    print(
        f"{args.run}: cruise {way.cruise:.2f} m/s, {len(way.jumps)} jumps "
        f"(+{len(way.spares)} spares{'' if args.lookahead else ', unused: no lookahead'}); "
        f"they reach gaps of {r['gap']:.2f} m and obstacles of {r['obstacle']:.2f} m"
    )
    for difficulty, d in doc["difficulties"].items():
        print(f"  {difficulty:<7} {d['crossed']:>3}/{d['terrains']} crossed ({d['rate']:.0%})")
        for reason, n in d["failures"].items():
            print(f"           {n:>3}  {reason}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
