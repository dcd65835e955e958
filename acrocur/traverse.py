"""Terrain traversal (paper, section 4): "The planner monitors the ground ahead, and queries the
Hop-Flip or Hop-Roll skills for an action that can achieve the appropriate displacement."

The figure hops on the gait at a cruise speed (the run's gait library, each hop corrected by its
feedback, ``gaits.py``). At each landing the planner looks at the ground ahead and asks which of
its *jumps* — the hop-flip and hop-roll points of the run's models learned near that speed —
fired from here would land on free ground and clear what is in between, with ``MARGIN`` to
spare. Its **lookahead** (:class:`Lookahead`) then simulates them from this very landing, the
likeliest first, and the planner fires the first it sees succeed, recovery and all. Where none
does it hops on, and lines the next jump up: from ``LINE_HOPS`` hops before the feature's
take-offs it tries the next hop at other speeds (``LINE_UP``) and takes one from whose landing
a jump is foreseen to succeed, else one whose landings lead nearest to a take-off that clears
the feature (the cruise speed where that one does). The recovery that
skill was learned with then hops on, ramping back to the cruise speed. Where nothing is in the
way it hops on. (Without the lookahead, ``run(..., lookahead=False)``, it fires the jump that
succeeded most in its rehearsals of those likely to succeed from here, unless a hop on leaves
more room and the one after still some.)

A jump's motion and its chance are its **rehearsal** (:func:`rehearse`): the point's action
fired, on flat ground, from each of ``PHASES`` successive landings of the cruise gait (and as
many after recoveries), followed by its recovery back to that gait. The first success gives its
motion: from the take-off (the foot's centre at the landing the action starts from), the
figure's lowest point over each ``BIN`` of ground it passes (a contact where that is at the
ground), and where the recovery holds the gait again; each take-off, whether it succeeded
from there. A take-off's chance is its nearest rehearsed take-off's outcome
(:meth:`Jump.likely`): the lookahead's order. Rehearsals depend only on the run's models, so
they are made once (a few minutes) and kept in ``RUN/traverse/jumps.json`` with the models they
were made from.

A traversal succeeds when the foot lands past the finish line, every landing wholly on free
ground, with no fall. Each is logged like a trial, skill ``traverse`` (:func:`log`), so SQL can
ask which features fail: its ``failure`` names the feature ("landed in gap 2 at 9.10-10.30
m") or the stage ("fall:body in recovery hop 4 after hop-flip #2").
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from acrocur import mjcf as names
from acrocur.action import Action
from acrocur.atomic_file import write_text
from acrocur.experience_log import TRAVERSE, append_apart
from acrocur.gaits import STATE_SCALE, GaitLibrary, landing_vector
from acrocur.morphology import Morphology
from acrocur.recovery import RECOVERY_HOPS, RecoveryModel
from acrocur.replay import Motion
from acrocur.run_folder import RunError
from acrocur.run_models import trial_context
from acrocur.simulator import Episode, Landing, Simulator
from acrocur.skill_model import ModelError
from acrocur.skills import make_skill
from acrocur.skills.acrobatics import HOLD_HOPS, ROLLS
from acrocur.skills.from_hop import PRE_HOPS
from acrocur.skills.sequence import FULL_TURN_SLACK
from acrocur.terrain import Gap, Obstacle, Reach, Terrain
from acrocur.trial import LandingRecord, TrialOutcome, TrialSpec

SKILL = TRAVERSE  # the skill name its trials are logged under
JUMPING = ("hop-flip", "hop-roll")
HOLD = PRE_HOPS + HOLD_HOPS  # hops on the cruise gait before a jump, as a chain's later links
SPEED_BAND = 0.08  # m/s: points learned this near the cruise speed are rehearsed from it
BIN = 0.02  # m of ground per bin of a rehearsal's profile
CONTACT = 0.005  # m: a figure point this low is on the ground
MARGIN = 0.10  # m of free ground kept around every predicted contact
CLEARANCE = 0.10  # m kept between an obstacle's top and the figure's lowest point over it
# Take-off landings each jump is rehearsed from: those of one run on the cruise gait, from the
# HOLD-th on. On C1 (seed 1) a hop-flip fired from each of 50 successive landings of the cruise
# gait succeeded from 35, each failure a recovery fall after a landing pitched 0.03-0.07 rad
# off the successes' (-6.64 rad); the outcome from one take-off holds under noise of 1e-3 in
# its velocities, yet take-offs 0.01 LQR scales apart can differ (docs/decisions.md, "Terrain
# traversal").
PHASES = 40
AFTER_JUMPS = 4  # jumps whose recoveries give the later take-offs (``takeoffs_after``)
# The share of its rehearsals a jump must have succeeded in to be used at all. On C1 (seed 1),
# of the 87 hop-flip points rehearsed, 66 succeeded from fewer than 20 % of 40 take-offs and
# 17 from 40-80 %.
RELIABLE = 0.2
LIKELY = 1.0  # the chance a jump must have from a take-off to be fired there
NEAREST = 1  # rehearsals a jump's chance from a take-off is read from
RECOVERY_MOST = 60  # recovery hops a rehearsal waits for the cruise gait at most
SETTLE_HOPS = 3  # gait hops a rehearsal goes on for after its recovery holds the cruise gait
MAX_HOPS = 800  # landings a traversal may take
LOOKAHEAD_TRIES = 100  # jumps the lookahead simulates from one landing at most
# m/s off the cruise speed of the hops that line a jump up, tried in this order. On C1 one hop
# at cruise -0.5 / +0.5 m/s lands 0.12 m short / 0.08 m further than one at the cruise speed.
LINE_UP = (0.1, -0.1, 0.2, -0.2, 0.3, -0.3, 0.4, -0.4, 0.5, -0.5)
LINE_HOPS = 4  # hops before a feature's take-offs the planner starts lining a jump up
# m: the range of take-offs some jump must clear a feature from for it to be in reach: what
# the landings of one hop at the speeds of LINE_UP span (C1: -0.12 to +0.08 m), so that the
# planner has as many take-offs to try there. (On C1 a window of 0.10 m reaches gaps of
# 1.45 m and obstacles of 0.34 m, and 85 of 100 medium courses were crossed; 0.20 m reaches
# 1.35 m and 0.30 m, and 97 were.)
LINE_WINDOW = 0.20
REHEARSALS = 5  # version of the rehearsal: a kept file of another is made again
TRAVERSE_DIR = "traverse"
# Traversals are logged with trial ids and batch numbers from here, above any curriculum's, so
# that a run learned further after a traversal never meets them (batch files have six digits).
FIRST_ID = 1_000_000
FIRST_BATCH = 900_000


@dataclass(frozen=True)
class Jump:
    """One rehearsed point: skill, the trial it was learned in, its action; ``landing``, the
    foot's centre where it lands and ``settled``, where its recovery holds the cruise gait
    again (m from the take-off); ``low``, the figure's lowest point (m) over each ``BIN`` from
    ``start`` m on, until ``settled`` (inf where it passed nowhere near)."""

    skill: str
    trial_id: int
    request: dict[str, float]
    action: list
    start: float
    low: list[float]
    landing: float
    settled: float
    # the take-off landings it was rehearsed from (landing vectors off the cruise gait, in LQR
    # scales) and whether it succeeded from each
    takeoffs: list[list[float]] = field(default_factory=list)
    works: list[bool] = field(default_factory=list)

    @property
    def share(self) -> float:
        """The share of its rehearsals that succeeded."""
        return float(np.mean(self.works)) if self.works else 0.0

    def likely(self, e: np.ndarray) -> float:
        """The share of the ``NEAREST`` rehearsals whose take-off lay nearest ``e`` (a landing
        vector off the cruise gait, LQR scales) that succeeded: the jump's predicted chance
        from there."""
        if not self.takeoffs:
            return 1.0
        d = ((np.asarray(self.takeoffs) - e) ** 2).sum(axis=1)
        nearest = np.argsort(d, kind="stable")[:NEAREST]
        return float(np.mean(np.asarray(self.works)[nearest]))

    def lowest(self, x0: float, x1: float) -> float:
        """The figure's lowest point (m) over ground from x0 to x1 (m from the take-off)."""
        i = max(0, int(math.floor((x0 - self.start) / BIN)))
        j = min(len(self.low), int(math.ceil((x1 - self.start) / BIN)))
        return min(self.low[i:j], default=math.inf)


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
        spacing = max((j.settled for j in self.jumps), default=0.0) + run_up
        return Reach(round(gap, 2), round(obstacle, 2), width, spacing=round(spacing, 1))

    def planner(self, terrain: Terrain, start=None, *, lookahead: bool = False) -> _Controller:
        """The controller of a traversal of ``terrain`` from landing state ``start``; with
        ``lookahead``, one that foresees its jumps (:class:`Lookahead`)."""
        return _Controller(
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
        return len(control._take_offs(terrain.features[0], spares=False)) * BIN >= LINE_WINDOW


def _widest(make, way: Runway, step: float) -> float:
    """The largest size ``make(size)`` (a terrain of one feature) that ``way`` clears, in
    ``step``s; 0 where none."""
    size = 0.0
    while size < 5.0 and way.jumps and way.clears(make(size + step)):
        size += step
    return size


# --- the run's jumps ---------------------------------------------------------------------
def runway(run_dir: Path, *, progress=None) -> Runway:
    """The run's jumps rehearsed from its cruise gait: read from ``RUN/traverse/jumps.json``
    where the models are those it was made with, else made and kept there."""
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
        # from the cruise hops at the start, then from those after the recoveries of the
        # jumps that rehearsed best: a traversal's later jumps take off from those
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
            from_later = rehearse(sim, gaits, cruise, _link(jump), r, later)
            jumps[k] = dataclasses.replace(
                jump,
                takeoffs=jump.takeoffs + [[round(float(v), 4) for v in e] for _, _, e in later],
                works=jump.works + (from_later.works if from_later else [False] * len(later)),
            )
        stride = _stride(sim, gaits, cruise)
        kept = {"digest": digest, "stride": stride, "jumps": [asdict(j) for j in jumps]}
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


def _read_kept(path: Path, digest: str) -> dict | None:
    try:
        kept = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    # anything else (a list, another run's): rehearsed again
    return kept if isinstance(kept, dict) and kept.get("digest") == digest else None


def _cruising(sim: Simulator, gaits: GaitLibrary, cruise: float, hops: int) -> list[Landing]:
    """The landings of ``hops`` hops on the cruise gait, from that gait's fixed landing."""
    sim.reset(*gaits.landing_pose(sim, cruise))
    start = sim.physics.state()

    def hop(landing: Landing | None, k: int) -> Action | None:
        return gaits.hop_at(cruise, landing.state if landing else start) if k < hops else None

    return sim.run(hop).landings


def _stride(sim: Simulator, gaits: GaitLibrary, cruise: float, hops: int = 12) -> float:
    """m: the foot's mean travel per hop on the cruise gait, over ``hops`` from its landing."""
    xs = [L.state.foot_x for L in _cruising(sim, gaits, cruise, hops)]
    return float(np.mean(np.diff(xs[2:]))) if len(xs) > 4 else 0.0


class _Lowest:
    """An observer keeping, for every step, the x and lowest z of the figure's capsules at a
    few points along each (its lowest point is at one of its ends; the points between give the
    ground it passes over)."""

    ALONG = np.linspace(0.0, 1.0, 5)

    def __init__(self, m: mujoco.MjModel):
        ids = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s)
            for s in (
                names.SITE_HEEL,
                names.SITE_TOE,
                names.SITE_ANKLE,
                names.SITE_HIP,
                names.SITE_BODY_TOP,
            )
        ]
        self.ids = np.array(ids)
        self.radius = m.site_size[self.ids, 0]
        self.frames: list[np.ndarray] = []

    def __call__(self, d: mujoco.MjData) -> None:
        self.frames.append(d.site_xpos[self.ids][:, [0, 2]].copy())

    def points(self, first: int, last: int) -> tuple[np.ndarray, np.ndarray]:
        """(x, lowest z) of the sampled points of the capsules, steps first..last."""
        f = np.array(self.frames[first : last + 1])  # steps × 5 sites × (x, z)
        r = self.radius
        xs, zs = [], []
        # heel–toe (foot), ankle–hip (leg), hip–top (body)
        for a, b, rad in ((0, 1, r[0]), (2, 3, r[2]), (3, 4, r[3])):
            p = f[:, a, None, :] + self.ALONG[None, :, None] * (f[:, b, None, :] - f[:, a, None, :])
            xs.append(p[..., 0].ravel())
            zs.append(p[..., 1].ravel() - rad)
        return np.concatenate(xs), np.concatenate(zs)


def takeoffs(sim: Simulator, gaits: GaitLibrary, cruise: float) -> list[tuple]:
    """(qpos, qvel, landing vector off the gait in LQR scales) of ``PHASES`` successive
    landings on the cruise gait, from the ``HOLD``-th: where rehearsals fire from."""
    out = []
    for landing in _cruising(sim, gaits, cruise, HOLD + PHASES - 1)[HOLD - 1 :]:
        st = landing.state
        out.append((np.array(st.qpos), np.array(st.qvel), _off(gaits, cruise, st)))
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
        link = {**_link(jump), "cruise_hops": HOLD + PHASES // AFTER_JUMPS}
        control = _Controller(
            sim.physics.state(),
            gaits,
            cruise,
            {jump.skill: recoveries.get(jump.skill, fallback)},
            rehearsal=link,
        )
        ep = sim.run(control, allow_body_contact=control.body_allowed)
        if not ep.completed or control.failure is not None:
            continue
        held = ep.landings[-(PHASES // AFTER_JUMPS) :]
        out += [
            (np.array(L.state.qpos), np.array(L.state.qvel), _off(gaits, cruise, L.state))
            for L in held
        ]
    return out


def _link(jump: Jump) -> dict:
    """A jump as the chain link it was rehearsed from."""
    return {
        "skill": jump.skill,
        "action": jump.action,
        "request": jump.request,
        "trial_id": jump.trial_id,
    }


def _off(gaits: GaitLibrary, cruise: float, state) -> np.ndarray:
    """A landing's state vector off the cruise gait's fixed landing, in LQR scales."""
    return (landing_vector(state) - gaits.at(cruise)[0]) / STATE_SCALE


def rehearse(
    sim: Simulator,
    gaits: GaitLibrary,
    cruise: float,
    link: dict,
    recovery: RecoveryModel,
    starts: list[tuple],
) -> Jump | None:
    """``link``'s action fired on flat ground from each landing of ``starts``
    (:func:`takeoffs`), each time followed by its recovery back to the cruise gait; its motion
    from the first that succeeds. None where none does (a fall, no full turn)."""
    works, motion = [], None
    for qpos, qvel, _ in starts:
        sim.reset(qpos, qvel)
        observer = _Lowest(sim.model) if motion is None else None
        control = _Controller(
            sim.physics.state(), gaits, cruise, {link["skill"]: recovery}, rehearsal=link
        )
        sim.observer = observer
        try:
            ep = sim.run(control, allow_body_contact=control.body_allowed)
        finally:
            sim.observer = None
        fired = control.fired[0] if control.fired else None
        ok = control.failure is None and ep.completed and fired and fired.landing is not None
        works.append(bool(ok))
        if ok and motion is None:
            motion = (observer, fired, ep.landings[-1])
    if motion is None:
        return None
    observer, fired, last = motion
    x, z = observer.points(0, last.step)
    x = x - fired.at
    start = math.floor(x.min() / BIN) * BIN
    bins = np.floor((x - start) / BIN).astype(int)
    low = np.full(bins.max() + 1, np.inf)
    np.minimum.at(low, bins, z)
    return Jump(
        link["skill"],
        int(link.get("trial_id", -1)),
        {k: float(v) for k, v in link["request"].items()},
        link["action"],
        round(float(start), 4),
        [round(float(v), 4) if math.isfinite(v) else math.inf for v in low],
        round(fired.landing.state.foot_x - fired.at, 4),
        round(last.state.foot_x - fired.at, 4),
        [[round(float(v), 4) for v in e] for _, _, e in starts],
        works,
    )


# --- the traversal ---------------------------------------------------------------------------
@dataclass
class _Fired:
    skill: str
    action: list
    at: float  # m, the take-off's foot centre
    pitch: float  # rad at the take-off
    jump: Jump | None = None  # None in a rehearsal
    landing: Landing | None = None
    time: float = 0.0  # s at the take-off
    # whether the planner's forward model (:class:`Lookahead`) saw it succeed from here; None
    # where it was not asked
    foreseen: bool | None = None


class _Controller:
    """The traversal's controller (``Simulator.run``): a gait hop, a jump or a recovery hop
    at each landing, as the planner (:meth:`_choose`) says. With ``rehearsal`` (a link), it
    fires that link at once, from the landing the episode starts in, and stops
    ``SETTLE_HOPS`` cruise hops (the link's ``cruise_hops``) after its recovery holds the cruise
    gait again."""

    def __init__(
        self,
        start,
        gaits: GaitLibrary,
        cruise: float,
        recoveries: dict[str, RecoveryModel],
        *,
        terrain: Terrain | None = None,
        jumps: list[Jump] = (),
        stride: float = 0.0,
        foot: float = 0.0,
        rehearsal: dict | None = None,
        lookahead: Lookahead | None = None,
        spares: list[Jump] = (),
    ):
        self.start, self.gaits, self.cruise, self.recoveries = start, gaits, cruise, recoveries
        self.terrain, self.jumps, self.stride, self.foot = terrain, list(jumps), stride, foot
        self.rehearsal, self.lookahead, self.spares = rehearsal, lookahead, list(spares)
        self.foreseen: bool | None = None  # what the lookahead said of the jump just chosen
        self.line_up: float | None = None  # m/s of the next hop where it lines a jump up
        self.lined_up = 0  # hops off the cruise speed so far
        self._windows: dict[tuple, np.ndarray] = {}  # take-offs clearing a feature (_take_offs)
        # ((qpos, qvel), jump): the landing the next hop makes, as the lookahead saw it, and the
        # jump it foresaw succeed from there; fired there without simulating it again
        self._planned: tuple[tuple, Jump] | None = None
        self.mode = "cruise"  # cruise | jump | recover
        self.held = 0  # hops on the cruise gait since it was last caught
        self.recovering = None
        self.recovery_hops = 0
        self.fired: list[_Fired] = []
        self.rolls: set[int] = set()  # actions (0-based) that are rolls
        self.failure: str | None = None
        self.finished = False  # past the finish line

    def body_allowed(self, k: int) -> bool:
        return k in self.rolls

    def __call__(self, landing: Landing | None, k: int) -> Action | None:
        if landing is None:
            if self.rehearsal is not None:  # it starts from the take-off landing
                return self._fire_at(
                    self.start, 0, self.rehearsal["skill"], self.rehearsal["action"]
                )
            return self._cruise_hop(self.start)
        state = landing.state
        if self.terrain is not None:
            where = self._off_ground(state.foot_x)
            if where is not None:
                self.failure = f"landed {where}"
                return None
        if self.mode == "jump":
            fired = self.fired[-1]
            fired.landing = landing
            if abs(abs(state.pitch - fired.pitch) - 2 * math.pi) > FULL_TURN_SLACK:
                self.failure = f"no full turn in the {fired.skill} #{len(self.fired)}"
                return None
            self.recovering = self.recoveries[fired.skill].start(state, settling=True)
            self.mode, self.recovery_hops, self.held = "recover", 0, 0
        if self.mode == "recover":
            if self.recovery_hops >= RECOVERY_HOPS and self.recovering.holds(self.cruise):
                self.mode = "cruise"
            elif self.rehearsal is not None and self.recovery_hops >= RECOVERY_MOST:
                self.failure = f"no cruise gait in {RECOVERY_MOST} recovery hops"
                return None
            else:
                self.recovery_hops += 1
                return self.recovering.next(state, toward=self.cruise)
        if self.rehearsal is not None:
            hops = self.rehearsal.get("cruise_hops", SETTLE_HOPS)
            return None if self.held >= hops else self._cruise_hop(state)
        if state.foot_x >= self.terrain.length:
            self.finished = True
            return None
        if landing.index > MAX_HOPS:
            self.failure = f"no finish in {MAX_HOPS} landings"
            return None
        if self.held >= HOLD:
            jump = self._choose(state)
            if jump is not None:
                action = self._fire(landing, k, jump.skill, jump.action, jump)
                self.fired[-1].foreseen = self.foreseen
                return action
            if self.line_up is not None:
                self.lined_up += 1
                return self._cruise_hop(state, self.line_up)
        return self._cruise_hop(state)

    def _cruise_hop(self, state, speed: float | None = None) -> Action:
        """A hop on the gait: at the cruise speed, or at ``speed`` m/s to line a jump up."""
        self.held += 1
        return self.gaits.hop_at(self.cruise if speed is None else speed, state)

    def _fire(self, landing: Landing, k: int, skill: str, action: list, jump=None) -> Action:
        return self._fire_at(landing.state, k, skill, action, jump)

    def _fire_at(self, state, k: int, skill: str, action: list, jump=None) -> Action:
        fired = _Fired(skill, action, state.foot_x, state.pitch, jump, time=state.time)
        self.fired.append(fired)
        if skill in ROLLS:
            self.rolls.add(k)
        self.mode = "jump"
        return Action.from_list(action)

    def _off_ground(self, x: float) -> str | None:
        """Where a landing with the foot's centre at x (m) is not all on free ground, heel to
        toe ("in gap 1 at …", "on obstacle 2 at …"); None where it is. (A gap is drawn, not
        carved: ``mjcf._add_terrain``. A foot any of whose sole is over one falls in.)"""
        if _foot_free(self.terrain, x, self.foot):
            return None
        where = self.terrain.feature_at(x, margin=self.foot / 2)
        return ("in " if where.startswith("gap") else "on ") + where

    # --- the planner -------------------------------------------------------------------------
    def _room(self, jump: Jump, x: float) -> float:
        """m: the least room the jump fired at x (m) leaves over every feature it passes: from
        the feature to the nearest ground the figure comes down to (beyond ``MARGIN``), and over
        an obstacle the height above it (beyond ``CLEARANCE``); negative where it would land in
        a gap or hit an obstacle."""
        room = math.inf
        for f in self.terrain.features:
            a, b = f.start - x, f.end - x  # in the jump's coordinates
            if b < jump.start - MARGIN or a > jump.settled + MARGIN:
                continue
            height = getattr(f, "height", 0.0)
            need = height + CLEARANCE if height else CONTACT
            lowest = jump.lowest(a - MARGIN, b + MARGIN)
            if lowest < need:
                return -1.0
            room = min(room, _side_room(jump, a, b, need))
            if height:
                room = min(room, lowest - need)
        return room

    def _best(self, x: float, crossing, e: np.ndarray | None = None) -> tuple[float, Jump | None]:
        """(room, jump) of the jump to fire at x (m) that lands beyond the feature
        ``crossing`` with room to spare: with ``e`` (the take-off landing off the cruise gait),
        of those ``LIKELY`` to succeed from there the one that succeeded most in its
        rehearsals; without, the one leaving the most room."""
        best: tuple[tuple, float, Jump | None] = ((-math.inf,), -math.inf, None)
        for room, j in self._clearing(x, crossing):
            if e is not None and j.likely(e) < LIKELY:
                continue
            rank = (j.share, room) if e is not None else (room,)
            if rank > best[0]:
                best = (rank, room, j)
        return best[1], best[2]

    def _clearing(self, x: float, crossing, spares: bool = False):
        """(room, jump) of every jump (with ``spares``, and every spare) that, fired at x (m),
        lands beyond the feature ``crossing`` and leaves room (:meth:`_room`) over everything
        it passes."""
        for j in self.jumps + self.spares if spares else self.jumps:
            if x + j.landing - self.foot / 2 - MARGIN < crossing.end:
                continue
            room = self._room(j, x)
            if room >= 0:
                yield room, j

    def _choose(self, state) -> Jump | None:
        """The jump to fire from landing ``state``, or None to hop on. Where the next feature
        is in reach: of the jumps that clear it from here and are likely to succeed from this
        take-off, the one that succeeded most in its rehearsals, unless a hop on would leave
        more room and the hop after still some (and the hop itself keeps clear of the
        feature); where none is likely, a hop on, unless no jump would clear the feature from
        the next landing: then the one that leaves the most room now. With a lookahead, the
        jump it foresees succeed instead (:meth:`_choose_foreseen`)."""
        x = state.foot_x
        self.foreseen = self.line_up = None
        ahead = [f for f in self.terrain.features if f.end > x]
        if self.lookahead is not None:
            longest = max(j.landing for j in self.jumps + self.spares)
            if not ahead or ahead[0].start - x > longest + LINE_HOPS * self.stride:
                return None
            return self._choose_foreseen(state, ahead[0])
        if not ahead or ahead[0].start - x > max(j.landing for j in self.jumps):
            return None
        hop_clear = self.terrain.free(x, x + self.stride + self.foot / 2 + MARGIN)
        room, jump = self._best(x, ahead[0], _off(self.gaits, self.cruise, state))
        if jump is None:
            # none likely from here: wait a hop, unless no jump would clear it from there (or
            # the hop itself lands in it), and fire the best chance left
            if hop_clear and self._best(x + self.stride, ahead[0])[1] is not None:
                return None
            return self._best(x, ahead[0])[1]
        # wait a hop only for more room, and only while the hop after still leaves some
        later, _ = self._best(x + self.stride, ahead[0])
        closing, _ = self._best(x + 2 * self.stride, ahead[0])
        if hop_clear and later > room and closing >= 0:
            return None
        return jump

    def _choose_foreseen(self, state, feature) -> Jump | None:
        """:meth:`_choose` with a forward model, from ``LINE_HOPS`` hops before the first
        take-off that clears ``feature``: the jump the lookahead sees succeed from here
        (:meth:`_foresee`); else a hop on, at the cruise speed or another (``LINE_UP``), where
        one is foreseen from the landing that hop makes; else the hop whose landings (it and
        the cruise hops after it, simulated) come nearest short of a take-off that clears the
        feature, at the cruise speed unless another comes nearer by a ``BIN``; else, past them
        all, the jump that leaves the most room now, unforeseen. A hop at another speed is
        said in ``self.line_up``."""
        planned, self._planned = self._planned, None
        if planned is not None and planned[0] == (state.qpos, state.qvel):
            jump = planned[1]  # deterministic: what it foresaw from here a landing ago
        else:
            jump = self._foresee(state, feature)
        if jump is not None:
            self.foreseen = True
            return jump
        aim = {}
        for dv in (0.0, *LINE_UP):
            landings, fell = self.lookahead.hop(state, self.cruise + dv, then=LINE_HOPS + 1)
            if not landings:
                continue
            if fell and landings[-1].foot_x < feature.start - 2 * self.stride:
                continue  # it throws the gait off, well before the feature
            ahead = self._foresee(landings[0], feature)
            if ahead is not None:
                self._planned = ((landings[0].qpos, landings[0].qvel), ahead)
                self.line_up = self.cruise + dv if dv else None
                return None
            aim[dv] = self._aim(landings[1:], feature)
        if aim and min(aim.values()) < math.inf:
            best = min(aim, key=lambda v: (aim[v], abs(v)))
            # off the cruise speed only where that leads nearer by a bin at least
            if aim[best] < aim.get(0.0, math.inf) - BIN:
                self.line_up = self.cruise + best
            return None
        gamble = self._best(state.foot_x, feature)[1]
        self.foreseen = False if gamble is not None else None
        return gamble

    def _take_offs(self, feature, spares: bool = True) -> np.ndarray:
        """x (m, every ``BIN``) of the take-offs from which some jump (with ``spares``, spares
        too) clears ``feature``."""
        key = (feature.start, feature.end, spares)
        if key not in self._windows:
            pool = self.jumps + self.spares if spares else self.jumps
            longest = max(j.landing for j in pool)
            xs = feature.start - longest - MARGIN + BIN * np.arange(int(longest / BIN) + 1)
            clear = [x for x in xs if next(self._clearing(x, feature, spares), None)]
            self._windows[key] = np.array(clear)
        return self._windows[key]

    def _aim(self, landings: list, feature) -> float:
        """m from the nearest of ``landings`` (states) short of a take-off that clears
        ``feature`` to the first such take-off ahead of it; 0 where one is such a take-off,
        inf where all are past them."""
        good = self._take_offs(feature)
        best = math.inf
        for L in landings:
            ahead = good[good >= L.foot_x - BIN / 2]
            if ahead.size:
                best = min(best, max(0.0, float(ahead[0] - L.foot_x) - BIN / 2))
        return best

    def _foresee(self, state, feature) -> Jump | None:
        """Of the jumps (spares too) that clear ``feature`` from landing ``state``, most likely
        first (by the nearest rehearsed take-off, then by all its rehearsals), the first the
        lookahead sees succeed; None where none does."""
        x, e = state.foot_x, _off(self.gaits, self.cruise, state)
        ranked = sorted(
            self._clearing(x, feature, spares=True),
            key=lambda rj: (-rj[1].likely(e), -rj[1].share, -rj[0], rj[1].trial_id),
        )
        for _, jump in ranked[:LOOKAHEAD_TRIES]:
            if self.lookahead.succeeds(state, jump):
                return jump
        return None


class Lookahead:
    """The planner's forward model: a jump fired from a landing of the traversal, simulated on
    its terrain from that landing's very state, through the jump, its recovery and
    ``SETTLE_HOPS`` hops on the cruise gait after, every landing checked for free ground.

    The figure's world is deterministic and a landing's (qpos, qvel) is its whole state (no
    warm start, ``simulator.Loop``), so what it foresees is what then happens, bit for bit
    (``tests/test_traverse.py``). It is what a rehearsal is, made at the take-off itself: from
    the traversal's take-offs the rehearsals' nearest one often tells wrongly (C1: a median 7 %
    of a point's cruise take-offs succeed, and take-offs 0.01 LQR scales apart can differ)."""

    def __init__(self, way: Runway, terrain: Terrain):
        self.way, self.terrain = way, terrain
        self.sim = Simulator(way.morph, timestep=way.timestep, terrain=terrain)
        self.runs = 0  # jumps and hops simulated so far
        self.episode: Episode | None = None  # the last one simulated

    def succeeds(self, state, jump: Jump) -> bool:
        """Whether ``jump`` fired from landing ``state`` lands on free ground, turns in full
        and its recovery holds the cruise gait again without a fall."""
        self.runs += 1
        way, sim = self.way, self.sim
        sim.reset(np.asarray(state.qpos), np.asarray(state.qvel))
        control = _Controller(
            sim.physics.state(),
            way.gaits,
            way.cruise,
            way.recoveries,
            terrain=self.terrain,
            foot=way.morph.foot.length,
            rehearsal=_link(jump),
        )
        ep = self.episode = sim.run(control, allow_body_contact=control.body_allowed)
        fired = control.fired[0] if control.fired else None
        return bool(control.failure is None and ep.completed and fired and fired.landing)

    def hop(self, state, speed: float, then: int = 0) -> tuple[list, bool]:
        """(landings, whether they ended in a fall): the landings (their states) of one gait
        hop at ``speed`` m/s from landing ``state`` and ``then`` cruise hops after it, up to
        the first that falls or lands off free ground (and without that one)."""
        self.runs += 1
        sim, gaits, foot = self.sim, self.way.gaits, self.way.morph.foot.length
        sim.reset(np.asarray(state.qpos), np.asarray(state.qvel))

        def free(landing) -> bool:
            return _foot_free(self.terrain, landing.state.foot_x, foot)

        def hops(landing, k):
            if landing is None:
                return gaits.hop_at(speed, state)
            if k > then or not free(landing):
                return None
            return gaits.hop_at(self.way.cruise, landing.state)

        ep = sim.run(hops)
        landings = ep.landings
        if landings and not free(landings[-1]):  # only the last: the hops stop there
            landings = landings[:-1]
        return [L.state for L in landings], not ep.completed


def _foot_free(terrain: Terrain, x: float, foot: float) -> bool:
    """Whether a foot ``foot`` m long, its centre at x (m), lies wholly on free ground."""
    return terrain.free(x - foot / 2, x + foot / 2)


def _side_room(jump: Jump, a: float, b: float, need: float) -> float:
    """m between [a, b] (the jump's coordinates) and the nearest ground either side where the
    figure comes below ``need``, less ``MARGIN``."""
    low = np.asarray(jump.low)
    xs = jump.start + (np.arange(len(low)) + 0.5) * BIN
    near = xs[low < need]
    before, after = near[near < a], near[near > b]
    sides = [a - before.max() if len(before) else math.inf]
    sides.append(after.min() - b if len(after) else math.inf)
    return min(sides) - MARGIN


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
    ``lookahead``: the planner foresees each jump from its take-off (:class:`Lookahead`);
    without, it trusts the rehearsals' nearest take-off alone."""
    if not way.jumps:
        raise RunError("none of the run's jumps succeeded in its rehearsal: nothing to jump with")
    sim = Simulator(way.morph, timestep=way.timestep, terrain=terrain)
    sim.reset(*way.gaits.landing_pose(sim, way.cruise))
    control = way.planner(terrain, sim.physics.state(), lookahead=lookahead)
    times: list[float] = []
    qpos: list[np.ndarray] = []
    if record:

        def observe(d: mujoco.MjData) -> None:
            times.append(d.time)
            qpos.append(d.qpos.copy())

        sim.observer = observe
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
    motion = Motion(np.array(times), np.array(qpos)) if record else None
    windows, captions = [], []
    for i, f in enumerate(control.fired, start=1):
        end = f.landing.state.time + 1.0 if f.landing is not None else ep.time
        windows.append((max(0.0, f.time - 0.8), min(ep.time, end)))
        crossed = terrain.feature_at(f.at + (f.jump.landing / 2 if f.jump else 1.0), margin=1.0)
        caption = f"{f.skill} #{i} from {f.at:.2f} m" + (f" over {crossed}" if crossed else "")
        captions.append(caption)
    return Traversal(terrain, summary, ep, spec, outcome, motion, windows, captions)


def _where(control: _Controller) -> str:
    """Where a fall happened, as the report says it: in which jump or hop."""
    if control.mode == "jump":
        return f"in the {control.fired[-1].skill} #{len(control.fired)}"
    if control.mode == "recover":
        hop, n = control.recovery_hops, len(control.fired)
        return f"in recovery hop {hop} after {control.fired[-1].skill} #{n}"
    return "in a cruise hop"


# --- the log ---------------------------------------------------------------------------------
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
