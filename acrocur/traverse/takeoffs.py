"""The take-off landings rehearsals fire from: successive landings of the cruise gait, from its
fixed landing and after a jump's recovery, each as (qpos, qvel, landing vector off the gait in
LQR scales).

A jump's outcome differs between take-offs of one run on the gait (docs/decisions.md, "Terrain
traversal"), so each is rehearsed from ``PHASES`` of them; a traversal's later jumps take off
after a recovery, so from as many landings after recoveries too (:func:`takeoffs_after`).
"""

from __future__ import annotations

import numpy as np

from acrocur.action import Action
from acrocur.gaits import GaitLibrary
from acrocur.simulator import Landing, Simulator
from acrocur.traverse.jumps import HOLD, off_cruise
from acrocur.traverse.rehearsal import RehearsalControl

PHASES = 40  # take-off landings of one run on the cruise gait each jump is rehearsed from
AFTER_JUMPS = 4  # jumps whose recoveries give the later take-offs (``takeoffs_after``)


def cruising(sim: Simulator, gaits: GaitLibrary, cruise: float, hops: int) -> list[Landing]:
    """The landings of ``hops`` hops on the cruise gait, from that gait's fixed landing."""
    sim.reset(*gaits.landing_pose(sim, cruise))
    start = sim.physics.state()

    def hop(landing: Landing | None, k: int) -> Action | None:
        return gaits.hop_at(cruise, landing.state if landing else start) if k < hops else None

    return sim.run(hop).landings


def cruise_stride(sim: Simulator, gaits: GaitLibrary, cruise: float, hops: int = 12) -> float:
    """m: the foot's mean travel per hop on the cruise gait, over ``hops`` from its landing."""
    xs = [L.state.foot_x for L in cruising(sim, gaits, cruise, hops)]
    return float(np.mean(np.diff(xs[2:]))) if len(xs) > 4 else 0.0


def takeoffs(sim: Simulator, gaits: GaitLibrary, cruise: float) -> list[tuple]:
    """(qpos, qvel, landing vector off the gait in LQR scales) of ``PHASES`` successive
    landings on the cruise gait, from the ``HOLD``-th: where rehearsals fire from."""
    out = []
    for landing in cruising(sim, gaits, cruise, HOLD + PHASES - 1)[HOLD - 1 :]:
        st = landing.state
        out.append((np.array(st.qpos), np.array(st.qvel), off_cruise(gaits, cruise, st)))
    return out


def takeoffs_after(sim, gaits, cruise, jumps, recoveries, fallback, starts) -> list[tuple]:
    """Take-off landings on the cruise gait after a jump's recovery, as :func:`takeoffs`:
    ``PHASES // AFTER_JUMPS`` successive ones from the ``HOLD``-th after the recovery holds the
    gait, after each of the ``AFTER_JUMPS`` jumps that rehearsed best, each fired from the first
    of ``starts`` it succeeded from."""
    out: list[tuple] = []
    best = sorted(jumps, key=lambda j: (-j.share, j.trial_id))[:AFTER_JUMPS]
    for jump in best:
        qpos, qvel, _ = starts[jump.works.index(True)]
        sim.reset(qpos, qvel)
        link = {**jump.as_link(), "cruise_hops": HOLD + PHASES // AFTER_JUMPS}
        control = RehearsalControl(
            sim.physics.state(),
            gaits,
            cruise,
            {jump.skill: recoveries.get(jump.skill, fallback)},
            link,
        )
        ep = sim.run(control, allow_body_contact=control.body_allowed)
        if not ep.completed or control.failure is not None:
            continue
        held = ep.landings[-(PHASES // AFTER_JUMPS) :]
        out += [
            (np.array(L.state.qpos), np.array(L.state.qvel), off_cruise(gaits, cruise, L.state))
            for L in held
        ]
    return out
