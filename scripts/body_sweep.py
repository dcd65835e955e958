#!/usr/bin/env python3
"""Learn the whole curriculum for several bodies and print one table: body × skill → verified
range and reliability, with the paper's C1 ranges beside them.

Each body is learned into OUT/<name> with `acrocur learn` (the default budget and curriculum,
one body after another, each with every core), its output kept in OUT/<name>.log. A run folder
that exists is resumed where it stopped, and a finished one only read, so a sweep stopped with
Ctrl-C or killed goes on from where it was when started again. A body given as a file is named
by its `name` field.

Example:
  .venv/bin/python scripts/body_sweep.py runs/sweep                       # C1-C5, seed 1
  .venv/bin/python scripts/body_sweep.py runs/sweep --bodies C3,my-body.toml --seed 5 --json
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

from acrocur import morphology, report
from acrocur.skills import SKILLS

BODIES = ("C1", "C2", "C3", "C4", "C5")
# the acrocur beside this Python (a venv's), else the one on PATH
_BESIDE = Path(sys.executable).with_name("acrocur")
ACROCUR = str(_BESIDE) if _BESIDE.is_file() else (shutil.which("acrocur") or "acrocur")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("out", type=Path, help="folder of the runs, one per body")
    p.add_argument("--bodies", default=",".join(BODIES), help="names or TOML files, by commas")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--trials", type=int, help="budget per body [default: acrocur learn's]")
    p.add_argument("--workers", type=int, help="workers per run [default: every core]")
    p.add_argument("--json", action="store_true", help="print one JSON document, not the table")
    args = p.parse_args(argv)
    bodies = [b.strip() for b in args.bodies.split(",") if b.strip()]
    try:  # every body checked before anything is learned: a bad file costs no run
        names = [morphology.resolve(b).name for b in bodies]
    except morphology.MorphologyError as e:
        p.error(str(e))
    for body, name in zip(bodies, names, strict=True):
        if not _plain(name):
            p.error(
                f"{body}: its name {name!r} would name the run folder OUT/<name>: give the "
                f"body a plain name (no '/', '\\' or leading '.')"
            )
    if len(set(names)) < len(names):
        p.error(f"two bodies share a name ({', '.join(names)}): their runs would be one folder")
    args.out.mkdir(parents=True, exist_ok=True)
    docs = {}
    for body, name in zip(bodies, names, strict=True):
        run = args.out / name
        cmd = [ACROCUR, "learn", str(run)]
        cmd += ["--morphology", body, "--seed", str(args.seed)]
        cmd += ["--trials", str(args.trials)] if args.trials else []
        cmd += ["--workers", str(args.workers)] if args.workers else []
        print(f"{name}: acrocur learn {run} (output in {run}.log)", file=sys.stderr, flush=True)
        t0 = time.monotonic()
        with open(f"{run}.log", "a") as log:
            try:
                done = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT)
            except KeyboardInterrupt:  # acrocur learn got it too, and stops after its batch
                print(f"{name}: stopped; the same command resumes the sweep", file=sys.stderr)
                return 130
        took = time.monotonic() - t0
        if done.returncode:
            print(
                f"{name}: acrocur learn failed (exit {done.returncode}), see {run}.log",
                file=sys.stderr,
            )
            return 1
        docs[name] = report.build(run)
        print(f"{name}: done in {took:.0f} s", file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps({"seed": args.seed, "bodies": docs}, indent=2, default=str))
    else:
        print(table(docs))
    return 0


def _plain(name: str) -> bool:
    """Whether a body's name is one folder inside OUT: not absolute, no path separator, no
    '..' (``OUT/../../elsewhere`` would learn elsewhere), not hidden, no NUL."""
    return (
        name.strip() == name
        and bool(name)
        and not name.startswith(".")
        and not any(c in name for c in "/\\\0")
    )


def table(docs: dict[str, dict]) -> str:
    """One row per body and skill: the verified range (or why there is none), the reliability,
    the trials and successes; the paper's range on C1's rows."""
    rows = [("body", "skill", "verified range", "reliability", "trials", "ok", "paper (C1)")]
    for name, doc in docs.items():
        for skill in SKILLS:
            s = doc["skills"].get(skill)
            if s is None:
                continue
            verified = (
                report.range_text(s["range"]) + report.follows_text(s.get("follows"))
                if s.get("range") or s.get("reliability") is not None
                else s.get("status", "none")
            )
            rel = report.reliability_text(s)
            paper = report.range_text(s.get("paper")) if name == "C1" and s.get("paper") else ""
            rows.append((name, skill, verified, rel, str(s["total"]), str(s["successes"]), paper))
    return "\n".join(report.aligned(rows, right={3, 4, 5}))


if __name__ == "__main__":
    sys.exit(main())
