"""Terrain traversal (paper, section 4): "The planner monitors the ground ahead, and queries the
Hop-Flip or Hop-Roll skills for an action that can achieve the appropriate displacement."

The figure hops on the gait at a cruise speed (m/s) and at each landing the planner asks which
of its jumps, the run's hop-flip and hop-roll points rehearsed from that gait, fired from here
would land on free ground past the feature ahead and clear it; with its lookahead it fires the
first it sees succeed from this very landing, else it hops on, lining the next jump up. A
traversal is logged as a trial of skill ``traverse``.

The pieces, each a module: ``jumps`` (a rehearsed jump and its profile), ``control`` (the hops,
jumps and recoveries of an episode), ``rehearsal`` and ``takeoffs`` (a jump fired from the
cruise gait's landings), ``lookahead`` (a jump or hop simulated ahead on the terrain),
``planner`` (which jump to fire where), ``runways`` (the run's jumps, made once and kept) and
``traversal`` (one course crossed, and its log).
"""

from __future__ import annotations

from acrocur.traverse.control import Control, Fired
from acrocur.traverse.jumps import BIN, HOLD, NEAREST, Jump
from acrocur.traverse.lookahead import Lookahead
from acrocur.traverse.planner import (
    CLEARANCE,
    CONTACT,
    LIKELY,
    LINE_HOPS,
    LINE_UP,
    LOOKAHEAD_TRIES,
    MARGIN,
    MAX_HOPS,
    Planner,
)
from acrocur.traverse.rehearsal import RECOVERY_MOST, SETTLE_HOPS, RehearsalControl, rehearse
from acrocur.traverse.runways import (
    JUMPING,
    LINE_WINDOW,
    REHEARSALS,
    RELIABLE,
    SPEED_BAND,
    TRAVERSE_DIR,
    Runway,
    runway,
)
from acrocur.traverse.takeoffs import AFTER_JUMPS, PHASES, takeoffs, takeoffs_after
from acrocur.traverse.traversal import FIRST_BATCH, FIRST_ID, SKILL, Traversal, log, run

__all__ = [
    "AFTER_JUMPS",
    "BIN",
    "CLEARANCE",
    "CONTACT",
    "FIRST_BATCH",
    "FIRST_ID",
    "HOLD",
    "JUMPING",
    "LIKELY",
    "LINE_HOPS",
    "LINE_UP",
    "LINE_WINDOW",
    "LOOKAHEAD_TRIES",
    "MARGIN",
    "MAX_HOPS",
    "NEAREST",
    "PHASES",
    "RECOVERY_MOST",
    "REHEARSALS",
    "RELIABLE",
    "SETTLE_HOPS",
    "SKILL",
    "SPEED_BAND",
    "TRAVERSE_DIR",
    "Control",
    "Fired",
    "Jump",
    "Lookahead",
    "Planner",
    "RehearsalControl",
    "Runway",
    "Traversal",
    "log",
    "rehearse",
    "run",
    "runway",
    "takeoffs",
    "takeoffs_after",
]
