#!/usr/bin/env python3
"""Why acrobatics chains fall: how exactly a chain can repeat the approach a skill was learned on.

A chain's hop-flip or hop-roll is its model point's action, done again after the skill before
it has recovered and the hops have come back to the point's speed αv. The action lands where
it was learned only if it starts where it was learned, and a skill's landing moves far for a
small change of its start (docs/decisions.md, "Acrobatics"). This measures the three parts:

- **gaits**: each gait of the run's library held on its feedback for ``--hold`` hops from its
  landing pose, and the largest change from one landing to the next over the last 10, in LQR
  scales (``gaits.STATE_SCALE``). A gait whose landings stop changing (below 1e-6) settles: a
  chain that holds it comes back to one state. One that keeps changing does not, and a skill
  from it starts a little elsewhere every time;
- **points**: up to ``--points`` of the skill's model points (those that answer requests in its
  verified box where it has one, else all), evenly by trial id. Each is replayed with
  ``--hops`` recovery hops instead of 5, from the approach it was learned on (5 hops on the
  gait) and from ``--later`` later ones (the gait held 1, 2, … hops more before the skill: a
  start as near the learned one as that gait comes back to). The share of points that hop on
  for all ``--hops`` from each approach, and how many do from every one, bound what a chain
  of such points can do;
- **jitter**: each of those points' trials again, its skill started from its learned start
  moved by each distance of ``--jitter`` (LQR scales) in ``--directions`` random directions:
  the share that succeed again (skill and 5 recovery hops) says how far from its own start a
  point still works. A chain's later skill starts 0.01-0.1 scales off.

Example:
  .venv/bin/python scripts/probes/chain_probe.py runs/c1 --skill hop-flip --points 40 --later 4
  .venv/bin/python scripts/probes/chain_probe.py runs/c1 --skill hop-roll --jitter 0.01,0.1 --json
  .venv/bin/python scripts/probes/chain_probe.py runs/c1 --gaits-only --json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from acrocur import experience_log, run_folder, skill_model
from acrocur.gaits import STATE_SCALE, GaitLibrary, landing_vector, posed, sole_ids
from acrocur.recovery import RECOVERY_HOPS
from acrocur.runner import make_runner
from acrocur.skills import UnknownSkill, from_hop_class, make_skill
from acrocur.skills.from_hop import PRE_HOPS
from acrocur.skills.sequence import Sequence

SETTLED = 1e-6  # LQR scales: a gait whose landings change less than this has settled
LAST = 10  # landings over which a held gait's change is read
BOX_REQUESTS = 4000  # random requests in a verified box whose answering points are probed
JITTER = (0.001, 0.01, 0.1)  # LQR scales a point's start is moved by (``--jitter``)
DIRECTIONS = 4  # random directions per distance


def gait_change(sim, item) -> float:
    """The largest landing-to-landing change (LQR scales) over the last ``LAST`` of ``hold``
    hops on gait ``index`` from its landing pose; inf where it falls."""
    library, index, hold = item
    library = GaitLibrary.from_dict(library)
    sim.reset(*library.landing_pose(sim, library.speeds[index]))
    start = sim.physics.state()
    ep = sim.run(lambda L, k: library.hop(index, L.state if L else start) if k < hold else None)
    if not ep.completed:
        return float("inf")
    e = np.array([landing_vector(L.state) for L in ep.landings[-LAST - 1 :]]) / STATE_SCALE
    return float(np.abs(np.diff(e, axis=0)).max())


def learned_trial(sim, run, trial_id: int):
    """(skill bound to its models, spec) of trial ``trial_id`` of ``run``."""
    spec, _, _ = experience_log.read_trial(Path(run), trial_id)
    skill = make_skill(spec.skill, sim.morph)
    skill.bind(spec.context)
    return skill, spec


def replay(sim, skill, spec, **lengths):
    """(sequence, episode) of the trial done again from its gait's landing pose, with
    ``lengths`` (``pre_hops``, ``recovery_hops``) as :meth:`FromHop.sequence` takes them."""
    seq = skill.sequence(spec, **lengths)
    if seq.gaits is None:
        raise ValueError(
            f"trial {spec.trial_id} has no fitted recovery: its hops are not on a gait"
        )
    sim.reset(*seq.gaits.landing_pose(sim, spec.init["speed"]))
    return seq, seq.run(sim)


def hops_stood(sim, item) -> list[int]:
    """Recovery hops that land (of ``hops``) after the skill of trial ``trial_id`` of ``run``,
    done again with 0, 1, … ``later`` more hops on the gait before it (the trial read once)."""
    run, trial_id, later, hops = item
    skill, spec = learned_trial(sim, run, trial_id)
    stood = []
    for extra in range(later + 1):
        _, ep = replay(sim, skill, spec, pre_hops=PRE_HOPS + extra, recovery_hops=hops)
        # the landings: one per hop before the skill, the skill's, then the recovery hops'
        stood.append(max(0, len(ep.landings) - (PRE_HOPS + extra + 1)))
    return stood


def jittered(sim, item) -> list[float]:
    """For each distance r of ``radii`` (LQR scales), the share of ``directions`` random
    starts, the learned start of trial ``trial_id``'s skill moved by r, from which the skill
    and its recovery hops succeed again (the trial's own stages from there on)."""
    run, trial_id, radii, directions = item
    seq, ep = replay(sim, *learned_trial(sim, run, trial_id))
    start = ep.landings[PRE_HOPS - 1].state  # the landing the skill's action starts at
    e0, soles = landing_vector(start), sole_ids(sim)
    rng = np.random.default_rng(trial_id)
    shares = []
    for r in radii:
        ok = 0
        for _ in range(directions):
            d = rng.normal(size=e0.size)
            rest = Sequence(seq.stages[PRE_HOPS:], seq.hop, gaits=seq.gaits)
            moved = e0 + STATE_SCALE * d * (r / np.linalg.norm(d))
            sim.reset(*posed(sim, soles, start.qpos, start.qvel, moved))
            ep = rest.run(sim)
            ok += ep.completed and rest.failure(ep) is None
        shares.append(ok / directions)
    return shares


def probe_jitter(runner, run: Path, ids: list[int], radii, directions: int) -> dict:
    items = [(str(run), t, tuple(radii), directions) for t in ids]
    shares = np.array(runner.map(jittered, items), dtype=float).reshape(len(ids), len(radii))
    return {
        "radii": list(radii),
        "directions": directions,
        "success_by_radius": [float(x) for x in shares.mean(axis=0)] if ids else [],
        "points_from_every_direction": [int(x) for x in (shares == 1.0).sum(axis=0)],
    }


def probe_gaits(runner, library: GaitLibrary, hold: int) -> list[dict]:
    items = [(library.to_dict(), i, hold) for i in range(len(library.speeds))]
    changes = runner.map(gait_change, items)
    # a gait that falls has no change to read: null in the JSON, which has no infinity
    return [
        {
            "speed": v,
            "change": c if np.isfinite(c) else None,
            "falls": not np.isfinite(c),
            "settles": bool(c < SETTLED),
        }
        for v, c in zip(library.speeds, changes, strict=True)
    ]


def model_points(run: Path, skill: str, n: int) -> tuple[list[int], bool]:
    """Up to ``n`` trial ids of the skill's model points (see :func:`answering_points`), and
    whether they answer requests in a verified box."""
    model = skill_model.load(run, skill)
    return answering_points(model, n), bool(model.verified)


def answering_points(model, n: int, requests: int = BOX_REQUESTS) -> list[int]:
    """Up to ``n`` trial ids, evenly by id, of the points that answer ``requests`` random
    requests in ``model``'s verified box; every point where it has none.

    Not the points inside the box: a request is answered by the nearest point among those
    within one scale of its hop speed, so a box of 0.28-0.34 m/s hops can be answered wholly by
    points learned at 0.20 m/s (C1, seed 1: 93 points answer its requests, none lies inside)."""
    if model.verified:
        ids = sorted(model.answering(requests))
    else:
        ids = [p.trial_id for p in model.points]
    if len(ids) > n:
        ids = [ids[i] for i in np.linspace(0, len(ids) - 1, n).astype(int)]
    return ids


def probe_points(runner, run: Path, ids: list[int], later: int, hops: int) -> dict:
    items = [(str(run), t, later, hops) for t in ids]
    stood = np.array(runner.map(hops_stood, items), dtype=int).reshape(len(ids), later + 1)
    whole = stood >= hops
    return {
        "points": len(ids),
        "hops": hops,
        "standing_by_approach": [float(x) for x in whole.mean(axis=0)] if ids else [],
        "standing_from_every_approach": int(whole.all(axis=1).sum()),
        "hops_stood": {str(t): row.tolist() for t, row in zip(ids, stood, strict=True)},
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("run", type=Path)
    p.add_argument("--skill", default="hop-flip", help="a skill done from a hop (default hop-flip)")
    p.add_argument("--points", type=int, default=40, help="model points probed at most")
    p.add_argument("--later", type=int, default=4, help="later approaches per point")
    p.add_argument("--hops", type=int, default=25, help="recovery hops asked (the trial's: 5)")
    p.add_argument("--hold", type=int, default=60, help="hops each gait is held")
    p.add_argument(
        "--jitter",
        default=",".join(str(r) for r in JITTER),
        help="distances (LQR scales) each point's start is moved by, comma-separated; "
        "'' for none (default %(default)s)",
    )
    p.add_argument("--directions", type=int, default=DIRECTIONS, help="random ones per distance")
    p.add_argument("--gaits-only", action="store_true", help="probe the gaits, not the points")
    p.add_argument("--workers", type=int, default=None, help="default: every core")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    for name, value, least in (
        ("--points", args.points, 1),
        ("--later", args.later, 0),
        ("--hops", args.hops, RECOVERY_HOPS),
        ("--hold", args.hold, LAST + 1),
        ("--directions", args.directions, 1),
    ):
        if value < least:
            p.error(f"{name} must be at least {least}, got {value}")
    try:
        radii = [float(r) for r in args.jitter.split(",") if r.strip()]
    except ValueError:
        p.error(f"--jitter must be distances separated by commas, got {args.jitter!r}")
    if any(not np.isfinite(r) or r < 0 for r in radii):
        p.error(f"--jitter distances must be finite and not negative, got {args.jitter!r}")
    try:
        doc = run_folder.read(args.run)
    except run_folder.RunError as e:
        p.error(str(e))
    if not args.gaits_only:
        try:
            from_hop_class(args.skill)
        except UnknownSkill as e:
            p.error(f"--skill: {e}")
    library_file = args.run / "models" / "gaits.json"
    if not library_file.is_file():
        p.error(f"{args.run} has no gait library (models/gaits.json): learn hop-flip first")
    library = GaitLibrary.from_dict(json.loads(library_file.read_text()))
    morph = run_folder.stored_morphology(doc)
    runner = make_runner(morph, doc["timestep"], args.workers)
    try:
        out: dict = {"run": str(args.run), "gaits": probe_gaits(runner, library, args.hold)}
        if not args.gaits_only:
            ids, boxed = model_points(args.run, args.skill, args.points)
            out["skill"] = args.skill
            out["verified_box"] = boxed
            out.update(probe_points(runner, args.run, ids, args.later, args.hops))
            if radii:
                out["jitter"] = probe_jitter(runner, args.run, ids, radii, args.directions)
    finally:
        runner.close()
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    settled = [g["speed"] for g in out["gaits"] if g["settles"]]
    print(f"gaits held {args.hold} hops: {len(settled)} of {len(out['gaits'])} settle: {settled}")
    for g in out["gaits"]:
        if g["falls"]:
            print(f"  {g['speed']:5.2f} m/s  falls within the {args.hold} hops")
        else:
            print(f"  {g['speed']:5.2f} m/s  landings still change by {g['change']:.1e} LQR scales")
    if args.gaits_only:
        return 0
    where = "answering its verified box" if out["verified_box"] else "(no verified box)"
    print(f"{args.skill}: {out['points']} model points {where}, {args.hops} recovery hops asked")
    for extra, share in enumerate(out["standing_by_approach"]):
        when = "the learned approach" if extra == 0 else f"{extra} hop(s) later"
        print(f"  from {when}: {share:.0%} hop on")
    print(f"  from every approach: {out['standing_from_every_approach']} of {out['points']}")
    if "jitter" in out:
        j = out["jitter"]
        print(
            f"  the trial again (5 recovery hops), its start moved in {j['directions']} directions:"
        )
        for r, share, every in zip(
            j["radii"], j["success_by_radius"], j["points_from_every_direction"], strict=True
        ):
            print(f"    by {r:g} LQR scales: {share:.0%} succeed; {every} points from all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
