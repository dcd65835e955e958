#!/usr/bin/env python3
"""Random in-range queries of a learned skill, simulated: the reliability a user will see.

Draws N requests uniformly inside the model's verified range (every parameter it takes), runs
each with `acrocur query … --simulate` semantics, and prints the share that succeeded with every
achieved task parameter within tolerance, and the error quantiles. The tolerance of a parameter
is 10 % of the width of its verified range (spec §9, as ../shared/acceptance/curriculum checks),
or with --model-tolerance the model's own (10 % of the paper's range width). A hop-flip's or
hop-roll's hop speed is an initial condition run from the model's nearest learned approach, and
is not judged. For acrobatics, N random chains (`query acrobatics --seed`).

Example:
  .venv/bin/python scripts/query_reliability.py runs/c1 hop --n 50 --seed 1234
  .venv/bin/python scripts/query_reliability.py runs/c1 hop-roll --n 40
  .venv/bin/python scripts/query_reliability.py runs/c1 acrobatics --n 20
"""

from __future__ import annotations

import argparse
import json
import random
import sys
from collections import Counter
from pathlib import Path

from acrocur import learning, skill_model
from acrocur.skills import skill_class


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("run", type=Path)
    p.add_argument("skill")
    p.add_argument("--n", type=int, default=50)
    p.add_argument("--seed", type=int, default=1234)
    p.add_argument(
        "--model-tolerance",
        action="store_true",
        help="judge by the model's tolerance instead of 10 %% of the verified range",
    )
    args = p.parse_args(argv)
    if args.skill == "acrobatics":
        return _chains(args)
    model = skill_model.load(args.run, args.skill)
    if not model.range:
        print(json.dumps({"skill": args.skill, "range": None, "reliability": None}))
        return 1
    judged = skill_class(args.skill).task_params
    if args.model_tolerance:
        tol = {
            k: (model.tolerance if isinstance(model.tolerance, float) else model.tolerance[k])
            for k in judged
        }
    else:
        tol = {k: 0.1 * (model.range[k][1] - model.range[k][0]) for k in judged}
    rng = random.Random(args.seed)
    ok, errors, failures = 0, {k: [] for k in judged}, Counter()
    for _ in range(args.n):
        request = {k: round(rng.uniform(lo, hi), 3) for k, (lo, hi) in model.range.items()}
        out = learning.query(args.run, args.skill, request, simulate=True)["outcome"]
        if not out["success"]:
            failures[(out["failure"] or "?").split(" at ")[0]] += 1
            continue
        err = {k: abs(out[k] - request[k]) for k in judged}
        for k, e in err.items():
            errors[k].append(e)
        if all(err[k] <= tol[k] for k in judged):
            ok += 1
        else:
            failures["off target"] += 1
    print(
        json.dumps(
            {
                "skill": args.skill,
                "range": model.range,
                "queries": args.n,
                "ok": ok,
                "reliability": ok / args.n,
                "tolerance": tol,
                "median_error": {k: _quantile(v, 0.5) for k, v in errors.items()},
                "p90_error": {k: _quantile(v, 0.9) for k, v in errors.items()},
                "failures": dict(failures),
            }
        )
    )
    return 0


def _chains(args) -> int:
    ok, failures = 0, Counter()
    for i in range(args.n):
        out = learning.query_chain(args.run, args.seed + i, simulate=True)["outcome"]
        ok += out["success"]
        if not out["success"]:
            failures[out["failure"].split(" in ")[-1].split("#")[-1].join(("skill #", ""))] += 1
    print(
        json.dumps(
            {
                "skill": "acrobatics",
                "chains": args.n,
                "ok": ok,
                "reliability": ok / args.n,
                "failed_at": dict(failures),
            }
        )
    )
    return 0


def _quantile(values: list[float], f: float) -> float | None:
    values = sorted(values)
    return values[min(len(values) - 1, int(f * len(values)))] if values else None


if __name__ == "__main__":
    sys.exit(main())
