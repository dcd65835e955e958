"""What a traversal runs on (:class:`Runway`): the run's body and cruise gait, its jumps as
rehearsed from that gait (``rehearsal.py``) and their recoveries, and what terrain they reach.

The jumps are the hop-flip and hop-roll points of the run's models learned within
``SPEED_BAND`` m/s of the cruise speed. Rehearsals depend only on the run's models, so they are
made once (a few minutes) and kept in ``RUN/traverse/jumps.json`` with the models they were made
from (:func:`runway`).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from acrocur.atomic_file import write_text
from acrocur.chain_model import ModelError
from acrocur.gaits import GaitLibrary
from acrocur.morphology import Morphology
from acrocur.recovery import RecoveryModel
from acrocur.run_folder import RunError
from acrocur.run_models import trial_context
from acrocur.simulator import Simulator
from acrocur.skills import make_skill
from acrocur.terrain import Gap, Obstacle, Reach, Terrain
from acrocur.traverse.jumps import BIN, HOLD, Jump
from acrocur.traverse.lookahead import Lookahead
from acrocur.traverse.planner import LINE_HOPS, Planner
from acrocur.traverse.rehearsal import rehearse
from acrocur.traverse.takeoffs import cruise_stride, takeoffs, takeoffs_after

JUMPING = ("hop-flip", "hop-roll")
SPEED_BAND = 0.08  # m/s: points learned this near the cruise speed are rehearsed from it
# The share of its rehearsals a jump must have succeeded in to be used at all (and counted in
# the reach); those below it are spares, fired only where the lookahead foresees them succeed.
RELIABLE = 0.2
# m: the range of take-offs some jump must clear a feature from for it to be in reach: about
# what the landings of one hop at the speeds of ``planner.LINE_UP`` span, so that the planner
# has as many take-offs to try there.
LINE_WINDOW = 0.20
REHEARSALS = 5  # version of the rehearsal: a kept file of another is made again
TRAVERSE_DIR = "traverse"


@dataclass
class Runway:
    """What a traversal runs on: the body, the cruise gait, the jumps and their recoveries."""

    morph: Morphology
    timestep: float
    gaits: GaitLibrary
    cruise: float  # m/s
    stride: float  # m: the foot's travel per hop on the cruise gait
    jumps: list[Jump]
    recoveries: dict[str, RecoveryModel]
    context: tuple[tuple[str, str], ...]
    # the jumps that succeeded in some rehearsals but fewer than RELIABLE: fired only where the
    # lookahead foresees them succeed, and not counted in the reach
    spares: list[Jump] = field(default_factory=list)

    def reach(self) -> Reach:
        """The widest gap and the highest obstacle (``Reach.obstacle_width`` wide) that some
        jump clears, with its margins, from wherever the cruise hops put the landing before
        it, once lined up: the jumps clear it from ``LINE_WINDOW`` of take-offs at least.
        (Hops at other speeds put a landing anywhere in a stride's range; the window leaves a
        few landings of them to try the jumps from.)"""
        gap = _widest(lambda w: Terrain("reach", 100.0, gaps=(Gap(50.0, w),)), self, 0.05)
        width = Reach.obstacle_width
        obstacle = _widest(
            lambda h: Terrain("reach", 100.0, obstacles=(Obstacle(50.0, width, h),)), self, 0.02
        )
        run_up = (HOLD + LINE_HOPS) * self.stride + 1.0
        spacing = max((j.end for j in self.jumps), default=0.0) + run_up
        return Reach(round(gap, 2), round(obstacle, 2), width, spacing=round(spacing, 1))

    def planner(self, terrain: Terrain, start=None, *, lookahead: bool = False) -> Planner:
        """The controller of a traversal of ``terrain`` from landing state ``start``; with
        ``lookahead``, one that foresees its jumps (:class:`Lookahead`)."""
        return Planner(
            start,
            self.gaits,
            self.cruise,
            self.recoveries,
            terrain=terrain,
            jumps=self.jumps,
            stride=self.stride,
            foot=self.morph.foot.length,
            lookahead=Lookahead(self, terrain) if lookahead else None,
            spares=self.spares if lookahead else (),
        )

    def clears(self, terrain: Terrain) -> bool:
        """Whether the jumps clear ``terrain``'s one feature from ``LINE_WINDOW`` of take-offs
        (see :meth:`reach`)."""
        control = self.planner(terrain)
        return len(control.take_offs(terrain.features[0], spares=False)) * BIN >= LINE_WINDOW


def _widest(make, way: Runway, step: float) -> float:
    """The largest size ``make(size)`` (a terrain of one feature) that ``way`` clears, in
    ``step``s; 0 where none."""
    size = 0.0
    while size < 5.0 and way.jumps and way.clears(make(size + step)):
        size += step
    return size


def runway(run_dir: Path, *, progress=None) -> Runway:
    """The run's jumps rehearsed from its cruise gait: read from ``RUN/traverse/jumps.json``
    where the models are those it was made with, else made and kept there. ``progress(done,
    total)`` is called as the rehearsals go."""
    from acrocur.learning import open_run  # learning imports the CLI's helpers

    doc, morph = open_run(run_dir)
    acro = make_skill("acrobatics", morph)
    try:
        context = trial_context(run_dir, acro)
    except ModelError as e:  # a run without the hop its jumps need
        raise RunError(f"{run_dir}: a traversal needs the run's skills: {e}") from None
    acro.bind(context)
    chainable = [n for n in JUMPING if n in acro.chainable()]
    if not chainable:
        raise RunError(f"{run_dir}: no hop-flip or hop-roll with a verified range to jump with")
    recoveries = {}
    for name in chainable:
        text = dict(context).get(f"recovery-{name}")
        if text is not None:
            recoveries[name] = RecoveryModel.from_dict(json.loads(text))
    if not recoveries:
        raise RunError(f"{run_dir}: its jumps have no fitted recovery to hop on after them")
    gaits = next(iter(recoveries.values())).gaits
    speeds = [
        link["init"]["speed"] for n in chainable if n == "hop-flip" for link in acro.candidates(n)
    ]
    if not speeds:
        speeds = [link["init"]["speed"] for n in chainable for link in acro.candidates(n)]
    cruise = round(float(np.median(speeds)), 3)
    digest = json.dumps([REHEARSALS, cruise, [t for _, t in context]], sort_keys=True)
    path = run_dir / TRAVERSE_DIR / "jumps.json"
    kept = _read_kept(path, digest)
    sim = Simulator(morph, timestep=doc["timestep"])
    if kept is None:
        links = [
            link
            for n in chainable
            for link in acro.candidates(n)
            if abs(link["init"]["speed"] - cruise) <= SPEED_BAND
        ]
        kept = {"digest": digest, **_rehearsed(sim, gaits, cruise, links, recoveries, progress)}
        write_text(path, json.dumps(kept))
    rehearsed = [Jump(**d) for d in kept["jumps"]]
    return Runway(
        morph,
        doc["timestep"],
        gaits,
        cruise,
        kept["stride"],
        [j for j in rehearsed if j.share >= RELIABLE],
        recoveries,
        context,
        spares=[j for j in rehearsed if j.share < RELIABLE],
    )


def _rehearsed(sim, gaits, cruise: float, links, recoveries, progress) -> dict:
    """The kept file's stride and jumps: each of ``links`` rehearsed from the cruise hops at
    the start, and those that rehearsed ``RELIABLE`` again from the cruise hops after the
    recoveries of the jumps that rehearsed best, where a traversal's later jumps take off."""
    fallback = next(iter(recoveries.values()))
    starts = takeoffs(sim, gaits, cruise)
    jumps = []
    for i, link in enumerate(links):
        if progress is not None:
            progress(i, 2 * len(links))  # the second pass is as long at most
        r = recoveries.get(link["skill"], fallback)
        if (jump := rehearse(sim, gaits, cruise, link, r, starts)) is not None:
            jumps.append(jump)
    later = takeoffs_after(sim, gaits, cruise, jumps, recoveries, fallback, starts)
    again = [k for k, j in enumerate(jumps) if j.share >= RELIABLE]
    for i, k in enumerate(again):
        if progress is not None:
            progress(len(links) + i, len(links) + len(again))
        jump = jumps[k]
        r = recoveries.get(jump.skill, fallback)
        from_later = rehearse(sim, gaits, cruise, jump.as_link(), r, later)
        jumps[k] = dataclasses.replace(
            jump,
            takeoffs=jump.takeoffs + [[round(float(v), 4) for v in e] for _, _, e in later],
            works=jump.works + (from_later.works if from_later else [False] * len(later)),
        )
    stride = cruise_stride(sim, gaits, cruise)
    return {"stride": stride, "jumps": [asdict(j) for j in jumps]}


def _read_kept(path: Path, digest: str) -> dict | None:
    """The kept rehearsals at ``path`` where they were made from the models ``digest`` says;
    None where there are none, or of other models (or not a kept file at all)."""
    try:
        kept = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return kept if isinstance(kept, dict) and kept.get("digest") == digest else None
