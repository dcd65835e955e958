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

from acrocur import learning, render, report, skill_model, terrain, traverse
from acrocur import replay as replay_mod
from acrocur.experience_log import connect, read_trial
from acrocur.skills import make_skill
from acrocur.skills.base import UNITS, describe

REPO = Path(__file__).resolve().parent.parent
SHOTS = 3  # requests per skill, spread over the verified range
CHAIN_SEEDS = range(1, 11)  # the acrobatics chains tried: the first that lands is shown
TERRAIN_SEEDS = range(1, 31)  # the medium terrains tried: the first crossed is shown


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--run", type=Path, default=REPO / "runs" / "gallery")
    p.add_argument("--morphology", default="C1")
    p.add_argument(
        "--skills", nargs="*", default=["hop", "flip", "hop-flip", "hop-roll", "acrobatics"]
    )
    p.add_argument("--trials", type=int, default=20_000)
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
        " range, the answer simulated from rest, and one random acrobatics chain. Made by"
        " `scripts/make_gallery.py`; every picture"
        " is also `acrocur query RUN SKILL ... --simulate --strobe FILE`.",
        "",
    ]
    for skill in args.skills:
        for old in pictures.glob(f"{skill}-*.png"):  # pictures of an earlier run
            old.unlink()
        entry = doc["skills"].get(skill, {})
        phases = ", ".join(f"{k} {v}" for k, v in entry.get("trials", {}).items())
        lines += [f"## {skill}", ""]
        if skill == "acrobatics":
            lines += _chain(args.run, morph, pictures, entry, phases)
            continue
        model = skill_model.load(args.run, skill)
        if not model.range:
            lines += [f"No verified range yet ({entry.get('total', 0)} trials: {phases}).", ""]
            lines += _nearest_the_paper(args.run, morph, pictures, skill)
            continue
        ranges = ", ".join(
            f"{k} {lo:.2f}–{hi:.2f} {UNITS.get(k, '')}".rstrip()
            for k, (lo, hi) in model.range.items()
        )
        lines += [
            f"Verified {ranges}; reliability {100 * model.reliability:.0f} % "
            f"({entry['total']} trials: {phases}).",
            "",
        ]
        # requests across the range: all parameters from near the low end to near the high end
        for share in np.linspace(0.1, 0.9, SHOTS):
            request = {k: round(lo + share * (hi - lo), 2) for k, (lo, hi) in model.range.items()}
            motion: list = []
            answer = learning.query(args.run, skill, request, simulate=True, motion=motion)
            o = answer["outcome"]
            status = "success" if o["success"] else f"failed ({o['failure']})"
            shown = learning.shown_params(request, answer)
            title = f"{skill}, asked {describe(request, request)}: {status}, achieved " + describe(
                o, shown
            )
            name = f"{skill}-" + "-".join(f"{k}-{v:.2f}" for k, v in request.items()) + ".png"
            render.strobe(pictures / name, morph, motion[0], title=title)
            flags = " ".join(f"--{k} {v:.2f}" for k, v in request.items())
            command = f"acrocur query RUN {skill} {flags} --simulate --strobe {name}"
            lines += [f"![{title}](gallery/{name})", "", f"`{command}`", ""]
            print(f"{name}: {status}")
        if skill == "hop-flip":
            lines += _fastest(args.run, morph, pictures, skill)
    if "hop-flip" in args.skills:
        lines += _traversal(args.run, morph, pictures)
    (args.out / "gallery.md").write_text("\n".join(lines))
    print(f"wrote {args.out / 'gallery.md'}")


def _traversal(run: Path, morph, pictures: Path) -> list[str]:
    """The first terrain of ``TERRAIN_SEEDS`` (medium) crossed with two jumps or more, drawn a
    panel a jump (``acrocur traverse RUN --seed S --strobe FILE``)."""
    for old in pictures.glob("traverse-*.png"):
        old.unlink()
    way = traverse.runway(run)
    reach = way.reach()
    for seed in TERRAIN_SEEDS:
        course = terrain.generate(seed, "medium", reach)
        result = traverse.run(way, course, record=True)
        if result.summary["success"] and len(result.summary["skills"]) >= 2:
            break
    else:
        return ["## traverse", "", f"No medium terrain of seeds {TERRAIN_SEEDS} was crossed.", ""]
    name = f"traverse-medium-{seed}.png"
    title = f"{course.name}: crossed, {result.summary['distance']:.1f} m"
    render.strobe(
        pictures / name,
        morph,
        result.motion,
        title=title,
        terrain=course,
        windows=result.windows,
        captions=result.captions,
    )
    print(f"{name}: crossed")
    return [
        "## traverse",
        "",
        f"A random medium terrain ({course.counted()}"
        f" over {course.length:.0f} m) crossed by the planner at {way.cruise:.2f} m/s, one panel"
        f" a jump. Its jumps reach gaps of {reach.gap:.2f} m and obstacles of {reach.obstacle:.2f}"
        " m; how often it crosses: docs/terrain.md.",
        "",
        f"![{title}](gallery/{name})",
        "",
        f"`acrocur traverse RUN --seed {seed} --difficulty medium --strobe {name}`",
        "",
    ]


def _fastest(run: Path, morph, pictures: Path, skill: str) -> list[str]:
    """The logged success from the fastest hop, replayed: what explore reached beyond the box."""
    return _replayed(
        run,
        morph,
        pictures,
        skill,
        "init_speed DESC",
        "fastest",
        "The success from the fastest hop in the log (explore's ladder; outside the verified box):",
    )


def _nearest_the_paper(run: Path, morph, pictures: Path, skill: str) -> list[str]:
    """For a hop-flip or hop-roll with no verified box: the logged success nearest the middle
    of the paper's ranges (in units of their widths), replayed, so the gallery shows the skill
    as it was learned all the same."""
    paper = make_skill(skill, morph).paper_range
    if set(paper) != {"speed", "length", "height"}:
        return []
    column = {"speed": "init_speed", "length": "length", "height": "height"}
    distance = " + ".join(
        f"power(({column[k]} - {(lo + hi) / 2!r}) / {hi - lo!r}, 2)"
        for k, (lo, hi) in paper.items()
    )
    return _replayed(
        run,
        morph,
        pictures,
        skill,
        distance,
        "nearest-the-paper",
        "The success in the log nearest the middle of the paper's ranges (no model answers it):",
    )


def _replayed(
    run: Path, morph, pictures: Path, skill: str, order: str, label: str, caption: str
) -> list[str]:
    """The first of ``skill``'s logged successes by the SQL ``order``, replayed from its row."""
    con = connect(run)
    try:
        row = con.execute(
            "SELECT trial_id FROM experiences WHERE skill = ? AND success "
            f"ORDER BY {order}, trial_id LIMIT 1",
            [skill],
        ).fetchone()
    finally:
        con.close()
    if row is None:
        return []
    spec, _, meta = read_trial(run, row[0])
    out, motion = replay_mod.simulate(morph, meta["timestep"], spec, record=True)
    a = out.achieved
    title = (
        f"{skill}, trial {row[0]}, from a {spec.init['speed']:.2f} m/s hop: "
        f"length {a['length']:.2f} m, height {a['height']:.2f} m"
    )
    name = f"{skill}-{label}-trial-{row[0]}.png"
    render.strobe(pictures / name, morph, motion, title=title)
    print(f"{name}: replayed")
    return [
        caption,
        "",
        f"![{title}](gallery/{name})",
        "",
        f"`acrocur replay RUN {row[0]} --strobe {name}`",
        "",
    ]


def _chain(run: Path, morph, pictures: Path, entry: dict, phases: str) -> list[str]:
    """The first random chain of ``CHAIN_SEEDS`` that lands, as a strobe picture (the last
    tried where none does), with those before it and where they fell; or why there is none."""
    fell = []
    for seed in CHAIN_SEEDS:
        try:
            motion: list = []
            answer = learning.query_chain(run, seed, simulate=True, motion=motion)
        except (learning.RunError, ValueError) as e:
            return [f"No chain to show: {e}.", ""]
        o = answer["outcome"]
        if o["success"]:
            break
        fell.append(f"seed {seed}: {o['failure']}")
    skills = ", ".join(c["skill"] for c in answer["chain"])
    status = "success" if o["success"] else f"failed ({o['failure']})"
    title = f"acrobatics, seed {seed} ({skills}): {status}"
    name = f"acrobatics-seed-{seed}.png"
    render.strobe(pictures / name, morph, motion[0], title=title)
    rel = entry.get("reliability")
    rel_text = "no chains run" if rel is None else f"{100 * rel:.0f} % of chains succeed"
    print(f"{name}: {status}")
    tried = []
    if fell:
        first, where = CHAIN_SEEDS[0], "; ".join(fell)
        tried = [
            f"The first chain of seeds {first}–{seed} that lands; before it, {where}."
            if o["success"]
            else f"None of the chains of seeds {first}–{seed} lands ({where}); the last:",
            "",
        ]
    return [
        f"{rel_text} ({entry.get('total', 0)} trials: {phases}).",
        "",
        *tried,
        f"![{title}](gallery/{name})",
        "",
        f"`acrocur query RUN acrobatics --seed {seed} --simulate --strobe {name}`",
        "",
    ]


def _has_model(run: Path, skill: str) -> bool:
    try:
        skill_model.load(run, skill)
        return True
    except (skill_model.ModelError, OSError, ValueError):
        return False


if __name__ == "__main__":
    main()
