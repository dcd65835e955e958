"""One traversal of a course (:func:`run`) and its log as a trial (:func:`log`).

A traversal starts from the cruise gait's landing at x = 0 and succeeds when the foot lands past
the finish line (m), every landing wholly on free ground, with no fall. Each is logged like a
trial of skill ``traverse``, so SQL can ask which features fail: its ``failure`` names the
feature ("landed in gap 2 at 9.10-10.30 m") or the stage ("fall:body in recovery hop 4 after
hop-flip #2").
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from acrocur.action import Action
from acrocur.experience_log import TRAVERSE, append_apart
from acrocur.replay import Motion
from acrocur.run_folder import RunError
from acrocur.simulator import Episode, Simulator
from acrocur.terrain import Terrain
from acrocur.traverse.planner import Planner
from acrocur.traverse.runways import Runway
from acrocur.trial import LandingRecord, TrialOutcome, TrialSpec

SKILL = TRAVERSE  # the skill name its trials are logged under
# Traversals are logged with trial ids and batch numbers from here, above any curriculum's, so
# that a run learned further after a traversal never meets them (batch files have six digits).
FIRST_ID = 1_000_000
FIRST_BATCH = 900_000


@dataclass
class Traversal:
    """One traversal's result: ``summary`` as ``--json`` prints it; the episode and the
    controller for the log and the pictures."""

    terrain: Terrain
    summary: dict[str, Any]
    episode: Episode
    spec: TrialSpec
    outcome: TrialOutcome
    motion: Any = None
    # (t0, t1) s around each jump, and what it was: the panels of a strobe picture
    windows: list[tuple[float, float]] = field(default_factory=list)
    captions: list[str] = field(default_factory=list)


def run(
    way: Runway, terrain: Terrain, *, record: bool = False, lookahead: bool = True
) -> Traversal:
    """Cross ``terrain`` with the run's jumps: from the cruise gait's landing at x = 0 until
    the foot lands past the finish, or the figure falls, or a landing is off free ground.
    ``lookahead``: the planner foresees each jump from its take-off (``Lookahead``); without,
    it trusts the rehearsals' nearest take-off alone. ``record``: keep the motion too."""
    if not way.jumps:
        raise RunError("none of the run's jumps succeeded in its rehearsal: nothing to jump with")
    sim = Simulator(way.morph, timestep=way.timestep, terrain=terrain)
    sim.reset(*way.gaits.landing_pose(sim, way.cruise))
    control = way.planner(terrain, sim.physics.state(), lookahead=lookahead)
    frames = Motion.recorder()
    if record:
        sim.observer = frames
    ep = sim.run(control, allow_body_contact=control.body_allowed, track_height=True)
    failure = control.failure
    if failure is None and not ep.completed:
        failure = f"{ep.reason} {_where(control)}"
    if failure is None and not control.finished:
        failure = "stopped before the finish"
    success = failure is None
    distance = max([L.state.foot_x for L in ep.landings], default=0.0)
    skills = []
    for f in control.fired:
        out: dict[str, Any] = {"take_off": round(f.at, 3)}
        if f.landing is not None:
            out["length"] = round(f.landing.state.foot_x - f.at, 3)
            out["height"] = round(f.landing.peak_height, 3)  # the flight's highest point
        skills.append(
            {
                "skill": f.skill,
                "trial_id": f.jump.trial_id if f.jump else None,
                "request": f.jump.request if f.jump else {},
                "outcome": out,
                "foreseen": f.foreseen,
            }
        )
    summary = {
        "success": success,
        "distance": round(distance, 3),
        "finish": terrain.length,
        "terrain": terrain.to_dict(),
        "cruise_speed": way.cruise,
        "skills": skills,
        "reason": failure or "crossed",
        "landings": len(ep.landings),
        "sim_time": round(ep.time, 3),
        # jumps and line-up hops the planner simulated ahead to choose its own
        "lookahead_runs": control.lookahead.runs if control.lookahead else 0,
        "line_up_hops": control.lined_up,  # hops off the cruise speed, to line a jump up
    }
    crossed = sum(1 for f in terrain.features if f.end < distance)
    spec = TrialSpec(
        -1,
        SKILL,
        SKILL,
        Action.from_list(skills and control.fired[0].action or way.jumps[0].action),
        init={"speed": way.cruise},
        context=way.context,
        chain=json.dumps({"terrain": terrain.to_dict(), "skills": skills}, sort_keys=True),
    )
    outcome = TrialOutcome(
        -1,
        success,
        failure,
        {
            "length": distance,
            "features": float(len(terrain.features)),
            "crossed": float(crossed),
            "jumps": float(len(control.fired)),
        },
        tuple(
            LandingRecord(L.index, L.state, L.takeoff_time, L.takeoff_foot_x, None)
            for L in ep.landings
        ),
        ep.time,
        ep.steps,
    )
    motion = Motion.of(frames) if record else None
    windows, captions = [], []
    for i, f in enumerate(control.fired, start=1):
        end = f.landing.state.time + 1.0 if f.landing is not None else ep.time
        windows.append((max(0.0, f.time - 0.8), min(ep.time, end)))
        crossed = terrain.feature_at(f.at + (f.jump.landing / 2 if f.jump else 1.0), margin=1.0)
        caption = f"{f.skill} #{i} from {f.at:.2f} m" + (f" over {crossed}" if crossed else "")
        captions.append(caption)
    return Traversal(terrain, summary, ep, spec, outcome, motion, windows, captions)


def _where(control: Planner) -> str:
    """Where a fall happened, as the report says it: in which jump or hop."""
    if control.mode == "jump":
        return f"in the {control.fired[-1].skill} #{len(control.fired)}"
    if control.mode == "recover":
        hop, n = control.recovery_hops, len(control.fired)
        return f"in recovery hop {hop} after {control.fired[-1].skill} #{n}"
    return "in a cruise hop"


def log(run_dir: Path, traversal: Traversal) -> int:
    """Append the traversal to the run's experiences as a trial of skill ``traverse``, in a
    batch of its own; returns its trial id (the n-th traversal, from 0, is trial
    ``FIRST_ID + n`` in batch ``FIRST_BATCH + n``)."""
    seed = traversal.terrain.seed
    return append_apart(
        run_dir,
        SKILL,
        traversal.spec,
        traversal.outcome,
        first_id=FIRST_ID,
        first_batch=FIRST_BATCH,
        seed=seed if seed is not None else -1,
    )
