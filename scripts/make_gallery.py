#!/usr/bin/env python3
"""Make docs/gallery.md: a strobe picture of every skill learned on C1, at a few requests across
each skill's verified range, from a run of the default curriculum (learned first if the run
folder holds no model yet). Rerun it after a change to see what the change did.

Example:
  .venv/bin/python scripts/make_gallery.py --run runs/gallery
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from acrocur import learning, render, report, skill_model
from acrocur.skills.base import UNITS, describe

REPO = Path(__file__).resolve().parent.parent
SHOTS = 3  # requests per skill, spread over the verified range


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--run", type=Path, default=REPO / "runs" / "gallery")
    p.add_argument("--morphology", default="C1")
    p.add_argument("--skills", nargs="*", default=["hop"])
    p.add_argument("--trials", type=int, default=2000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", type=Path, default=REPO / "docs")
    args = p.parse_args()

    if not all(_has_model(args.run, s) for s in args.skills):
        config, entries = learning.plan_run(
            args.run,
            morphology=args.morphology,
            trials=args.trials,
            skills=args.skills,
            seed=args.seed,
            timestep=None,
        )
        learning.learn(args.run, config, entries)
    doc = report.build(args.run)
    _, morph = learning.open_run(args.run)
    pictures = args.out / "gallery"
    pictures.mkdir(parents=True, exist_ok=True)
    lines = [
        "# Gallery",
        "",
        f"Strobe pictures of what acrocur learned on {doc['morphology']} ({doc['trials']} trials,"
        f" seed {doc['seed']}): each skill's model asked for a few requests across its verified"
        " range, the answer simulated from rest. Made by `scripts/make_gallery.py`; every picture"
        " is also `acrocur query RUN SKILL ... --simulate --strobe FILE`.",
        "",
    ]
    for skill in args.skills:
        for old in pictures.glob(f"{skill}-*.png"):  # pictures of an earlier run
            old.unlink()
        model = skill_model.load(args.run, skill)
        entry = doc["skills"][skill]
        lo, hi = model.verified
        phases = ", ".join(f"{k} {v}" for k, v in entry["trials"].items())
        lines += [
            f"## {skill}",
            "",
            f"Verified {model.param} range {lo:.2f}–{hi:.2f} {UNITS.get(model.param, '')}, "
            f"reliability {100 * model.reliability:.0f} % ({entry['total']} trials: {phases}).",
            "",
        ]
        for value in np.linspace(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo), SHOTS):
            request = {model.param: round(float(value), 2)}
            motion: list = []
            answer = learning.query(args.run, skill, request, simulate=True, motion=motion)
            o = answer["outcome"]
            status = "success" if o["success"] else f"failed ({o['failure']})"
            title = f"{skill}, asked {describe(request, request)}: {status}, achieved " + describe(
                o, request
            )
            name = f"{skill}-{model.param}-{request[model.param]:.2f}.png"
            render.strobe(pictures / name, morph, motion[0], title=title)
            command = (
                f"acrocur query RUN {skill} --{model.param} {request[model.param]:.2f} "
                f"--simulate --strobe {name}"
            )
            lines += [f"![{title}](gallery/{name})", "", f"`{command}`", ""]
            print(f"{name}: {status}")
    (args.out / "gallery.md").write_text("\n".join(lines))
    print(f"wrote {args.out / 'gallery.md'}")


def _has_model(run: Path, skill: str) -> bool:
    try:
        return skill_model.load(run, skill).verified is not None
    except (skill_model.ModelError, OSError, ValueError):
        return False


if __name__ == "__main__":
    main()
