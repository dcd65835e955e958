#!/usr/bin/env python3
"""Write docs/results.md from learned runs: each run's verified ranges, reliability and robust
reliability beside the paper's, the time each took, and how often C1 crosses terrain.

Each RUN is a run folder learned with the default command (`acrocur learn RUN --morphology B
--seed S`); its row is named by its body and seed. Terrain rates come from JSON files written
by `scripts/terrain_rates.py RUN --n 100 --json` (with and without --no-lookahead).

Example:
  .venv/bin/python scripts/make_results.py runs/c1-1 runs/c1-2 runs/c2-1 \\
      --terrain runs/c1-1/terrain.json --terrain runs/c1-1/terrain-no-lookahead.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from acrocur import report, robust, run_folder
from acrocur.skills import SKILLS

OUT = Path(__file__).resolve().parent.parent / "docs" / "results.md"
SKILL_ORDER = ("hop", "flip", "hop-flip", "hop-roll")
INTRO = """
# Results

Made by `scripts/make_results.py` from runs learned with the default command (`acrocur learn
RUN --morphology B --seed S`: 20,000 trials, the paper's split) on the firm ground
(docs/morphologies.md, "The ground"). A range is the verified one: requests in it come within
a tenth of its width. Hop's is the one performs verify, on the gait library's feedback where
faster than its actions hop steady from rest (those actions' range in brackets). Beside each
skill:

- **reliability**: the share of its validation requests that succeeded, each performed from the
  start the skill was learned in (rest, or the gait landing of its hop speed);
- **robust**: the share of {requests} random requests in range that succeeded on target when
  performed as a user meets the skill, after hopping from rest at a random speed of hop's range
  for 5-9 hops (a flip: after standing 0.3-1.0 s); acrobatics: random 5-link performs, every
  link on target (`acrocur perform`).

A hop-flip's and hop-roll's height follows from its length at a hop speed; the heights their
verified boxes came to are given in brackets.
"""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("runs", type=Path, nargs="+", help="learned run folders")
    p.add_argument("--terrain", type=Path, action="append", default=[], help="terrain_rates JSON")
    p.add_argument("--out", type=Path, default=OUT, help=f"[default: {OUT}]")
    args = p.parse_args(argv)
    docs = [report.build(run) for run in args.runs]
    terrains = [json.loads(path.read_text()) for path in args.terrain]
    args.out.write_text(page(docs, terrains))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


def page(docs: list[dict], terrains: list[dict]) -> str:
    """The results page, as markdown."""
    lines = [
        INTRO.format(requests=robust.REQUESTS).strip(),
        "",
        "## Against the paper",
        "",
        "| run | hop speed, m/s | flip length, m | hop-flip: speed × length, m/s × m | hop-roll: "
        "speed × length, m/s × m | acrobatics |",
        "|---|---|---|---|---|---|",
    ]
    for d in docs:
        cells = [skill_cell(d["skills"].get(s)) for s in SKILL_ORDER]
        cells.append(shares(d["skills"].get("acrobatics")))
        lines.append(f"| {label(d)} | " + " | ".join(cells) + " |")
    paper = [paper_cell(s) for s in SKILL_ORDER] + ['"high probability"']
    lines.append("| paper, C1 | " + " | ".join(paper) + " |")
    lines += [
        "",
        "Each cell: verified range (reliability / robust). A skill with no range says why.",
        "",
        "## Time",
        "",
        "| run | trials | wall time, s | trials/s | simulated, s |",
        "|---|---|---|---|---|",
    ]
    for d in docs:
        rate = f"{d['trials_per_s']:.1f}" if d["trials_per_s"] else "-"
        lines.append(
            f"| {label(d)} | {d['trials']:,} | {d['wall_s']:.0f} | {rate} | {d['sim_time']:.0f} |"
        )
    lines += [
        "",
        "Wall time includes the recovery fits and the robust reliability's performs; the trials",
        "are the curriculum's 20,000 (the performs are not counted among them). The runs shared",
        "one 2-core machine with other work, often another run: their times are not a benchmark",
        "(`acrocur bench` is).",
    ]
    if terrains:
        lines += ["", "## Terrain", "", *terrain_table(terrains)]
    lines += ["", *versions(docs), ""]
    return "\n".join(lines)


def label(d: dict) -> str:
    return f"{d['morphology']}, seed {d['seed']}"


def skill_cell(s: dict | None) -> str:
    if s is None:
        return "not learned"
    if not s.get("range"):
        return s.get("status") or "none"
    text = " × ".join(f"{lo:.2f}–{hi:.2f}" for lo, hi in s["range"].values())
    if "range" in (s.get("performed") or {}):  # hop: its actions' own range beside
        lo, hi = s["verified"]["speed"]
        text += f" (actions {lo:.2f}–{hi:.2f})"
    follows = s.get("follows") or {}
    if follows.get("height"):
        lo, hi = follows["height"]
        text += f" (height {lo:.2f}–{hi:.2f})"
    return f"{text} ({shares(s)})"


def shares(s: dict | None) -> str:
    if s is None:
        return "not learned"
    if s.get("reliability") is None:
        return s.get("status") or "-"
    return (
        f"{report.share_text(s['reliability'])} / {report.share_text(s.get('robust_reliability'))}"
    )


def paper_cell(name: str) -> str:
    r = SKILLS[name].paper_range
    asked = [k for k in ("speed", "length") if k in r]
    text = " × ".join(f"{r[k][0]:g}–{r[k][1]:g}" for k in asked)
    if "height" in r:
        text += f" (height {r['height'][0]:g}–{r['height'][1]:g})"
    return text


def terrain_table(terrains: list[dict]) -> list[str]:
    out = [
        '`scripts/terrain_rates.py RUN --n N` (seeds 1..N per difficulty); planner "lookahead"',
        'foresees each jump, "rehearsals alone" is `--no-lookahead`:',
        "",
        "| run | planner | reach: gap, obstacle, m | easy | medium | hard |",
        "|---|---|---|---|---|---|",
    ]
    for t in terrains:
        r = t.get("reach")
        reach = f"{r['gap']:.2f}, {r['obstacle']:.2f}" if r else "-"
        rates = [
            f"{d['crossed']}/{d['terrains']}" if d else "-"
            for d in (t["difficulties"].get(k) for k in ("easy", "medium", "hard"))
        ]
        planner = "lookahead" if t["lookahead"] else "rehearsals alone"
        doc = run_folder.read(Path(t["run"]))
        name = f"{doc['morphology']['name']}, seed {doc['seed']}"
        out.append(f"| {name} | {planner} | {reach} | " + " | ".join(rates) + " |")
    return out


def versions(docs: list[dict]) -> list[str]:
    v = docs[0].get("versions") or {}
    shown = ", ".join(
        f"{k} {v[k]}" for k in ("acrocur", "mujoco", "numpy", "scipy", "cma") if k in v
    )
    return [f"Versions: {shown}."] if shown else []


if __name__ == "__main__":
    sys.exit(main())
