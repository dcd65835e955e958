#!/usr/bin/env python3
"""Random in-range queries of a learned skill, simulated: the reliability a user will see.

Draws N requests uniformly inside the model's verified range (every parameter it takes), runs
each with `acrocur query … --simulate` semantics, and prints the share that succeeded with every
achieved task parameter within tolerance, and the error quantiles. The tolerance of a parameter
is 10 % of the width of its verified range (spec §9, as ../shared/acceptance/curriculum checks),
or with --model-tolerance the model's own (10 % of the paper's range width). A hop-flip's or
hop-roll's hop speed is an initial condition run from the model's nearest learned approach, and
is not judged. For acrobatics, N random chains (`query acrobatics --seed`).

With --paper the requests are drawn inside the paper's ranges instead, judged within 10 % of
their widths, a hop-flip's or hop-roll's hop speed too (the speed it was run from), whatever
box the model verified: how much of what the paper's skill did this one does, and for a skill
from a hop, at which hop speeds (`by_speed`, bands of 0.2 m/s). Each request and its verdict
is listed under `results`.

Example:
  .venv/bin/python scripts/probes/query_reliability.py runs/c1 hop --n 50 --seed 1234
  .venv/bin/python scripts/probes/query_reliability.py runs/c1 hop-roll --n 40
  .venv/bin/python scripts/probes/query_reliability.py runs/c1 hop-flip --n 100 --paper
  .venv/bin/python scripts/probes/query_reliability.py runs/c1 acrobatics --n 20
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
from collections import Counter
from pathlib import Path

from acrocur import learning, report, skill_model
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
    p.add_argument(
        "--paper",
        action="store_true",
        help="draw the requests in the paper's ranges and judge them within 10 %% of those",
    )
    args = p.parse_args(argv)
    if args.paper and args.model_tolerance:
        p.error("--paper judges within 10 % of the paper's ranges: leave out --model-tolerance")
    if args.skill == "acrobatics":
        return _chains(args)
    skill = skill_class(args.skill)
    model = skill_model.load(args.run, args.skill)
    box = report.paper_range(args.skill) if args.paper else model.range
    if not box:
        print(json.dumps({"skill": args.skill, "range": None, "reliability": None}))
        return 1
    # In the paper's ranges a hop-flip's hop speed is judged too: a request at 1.5 m/s answered
    # by a point learned from a 0.2 m/s hop (the nearest where no faster one is) is run from
    # 0.2 m/s, which is not the skill the paper's range asks for.
    # Otherwise the task parameters the model verified: a free one (a hop-flip's or
    # hop-roll's height follows its length) is not asked.
    judged = (
        (*skill.init_params, *skill.task_params)
        if args.paper
        else tuple(k for k in skill.task_params if k in box)
    )
    if args.model_tolerance:
        tol = {
            k: (model.tolerance if isinstance(model.tolerance, float) else model.tolerance[k])
            for k in judged
        }
    else:
        tol = {k: 0.1 * (box[k][1] - box[k][0]) for k in judged}
    rng = random.Random(args.seed)
    ok, errors, failures, results = 0, {k: [] for k in judged}, Counter(), []
    for _ in range(args.n):
        request = {k: round(rng.uniform(lo, hi), 3) for k, (lo, hi) in box.items()}
        out = learning.query(args.run, args.skill, request, simulate=True)["outcome"]
        on_target = False
        if not out["success"]:
            failures[(out["failure"] or "?").split(" at ")[0]] += 1
        else:
            err = {k: abs(out[k] - request[k]) for k in judged}
            for k, e in err.items():
                errors[k].append(e)
            on_target = all(err[k] <= tol[k] for k in judged)
            if not on_target:
                failures["off target"] += 1
        ok += on_target
        results.append({"request": request, "success": out["success"], "on_target": on_target})
    doc = {
        "skill": args.skill,
        "range": box,
        "queries": args.n,
        "ok": ok,
        "reliability": ok / args.n,
        "tolerance": tol,
        "median_error": {k: _quantile(v, 0.5) for k, v in errors.items()},
        "p90_error": {k: _quantile(v, 0.9) for k, v in errors.items()},
        "failures": dict(failures),
    }
    if args.paper:
        if skill.init_params:
            doc["by_speed"] = _by_speed(results, box["speed"][0])
        doc["results"] = results
    print(json.dumps(doc))
    return 0


def _by_speed(results: list[dict], start: float, band: float = 0.2) -> dict[str, str]:
    """ "on target / asked" per band of the requests' hop speed (m/s) from ``start``, slowest
    first."""
    counts: dict[float, list[int]] = {}
    for r in results:
        lo = round(start + band * math.floor((r["request"]["speed"] - start) / band + 1e-9), 2)
        n = counts.setdefault(lo, [0, 0])
        n[0] += r["on_target"]
        n[1] += 1
    return {f"{lo:.1f}-{lo + band:.1f}": f"{a}/{n}" for lo, (a, n) in sorted(counts.items())}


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
