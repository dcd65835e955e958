#!/usr/bin/env python3
"""Random in-range queries of a learned skill, simulated: the reliability a user will see.

Draws N requests uniformly inside the model's verified range, runs each with
`acrocur query … --simulate` semantics (the same trial from rest), and prints the share that
succeeded with the achieved parameter within the tolerance (default: the model's own, 10 % of
the paper's range width), and the error quantiles.

Example:
  .venv/bin/python scripts/query_reliability.py runs/c1 hop --n 50 --seed 1234
"""

from __future__ import annotations

import argparse
import json
import random
import sys
from pathlib import Path

from acrocur import learning, skill_model


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("run", type=Path)
    p.add_argument("skill")
    p.add_argument("--n", type=int, default=50)
    p.add_argument("--seed", type=int, default=1234)
    p.add_argument("--tolerance", type=float, help="override the model's tolerance")
    p.add_argument(
        "--within",
        nargs=2,
        type=float,
        metavar=("LO", "HI"),
        help="draw only inside [LO, HI] ∩ the verified range",
    )
    args = p.parse_args(argv)
    model = skill_model.load(args.run, args.skill)
    if model.verified is None:
        print(json.dumps({"skill": args.skill, "range": None, "reliability": None}))
        return 1
    lo, hi = model.verified
    if args.within:
        lo, hi = max(lo, args.within[0]), min(hi, args.within[1])
    tol = args.tolerance if args.tolerance is not None else model.tolerance
    rng = random.Random(args.seed)
    ok, errors, failures = 0, [], {}
    for _ in range(args.n):
        value = round(rng.uniform(lo, hi), 3)
        out = learning.query(args.run, args.skill, {model.param: value}, simulate=True)["outcome"]
        if out["success"]:
            err = abs(out[model.param] - value)
            errors.append(err)
            ok += err <= tol
        else:
            reason = (out["failure"] or "?").split(" at ")[0]
            failures[reason] = failures.get(reason, 0) + 1
    errors.sort()
    q = lambda f: errors[min(len(errors) - 1, int(f * len(errors)))] if errors else None  # noqa: E731
    print(
        json.dumps(
            {
                "skill": args.skill,
                "range": [lo, hi],
                "queries": args.n,
                "ok": ok,
                "reliability": ok / args.n,
                "tolerance": tol,
                "median_error": q(0.5),
                "p90_error": q(0.9),
                "failures": failures,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
