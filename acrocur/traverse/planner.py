"""The traversal's planner: the control (``control.py``) that hops on the cruise gait across a
terrain and at each landing chooses whether to fire a jump, and which.

A jump clears a feature from a take-off where its rehearsed profile lands on free ground past
it and comes no lower than ``CLEARANCE`` m over an obstacle, ``MARGIN`` m of ground to spare
around every contact. With a lookahead (``lookahead.py``) the planner fires the first of those
it sees succeed from this very landing, the likeliest first; where none does, it lines one up
with hops at other speeds (``LINE_UP``, m/s off the cruise speed) from ``LINE_HOPS`` hops before
the feature's take-offs. Without, it trusts the rehearsals' nearest take-off.
"""

from __future__ import annotations

import math

import numpy as np

from acrocur.action import Action
from acrocur.gaits import GaitLibrary
from acrocur.recovery import RecoveryModel
from acrocur.simulator import Landing
from acrocur.terrain import Terrain
from acrocur.traverse.control import Control
from acrocur.traverse.jumps import BIN, HOLD, Jump, off_cruise
from acrocur.traverse.lookahead import Lookahead

CONTACT = 0.005  # m: a figure point this low is on the ground
MARGIN = 0.10  # m of free ground kept around every predicted contact
CLEARANCE = 0.10  # m kept between an obstacle's top and the figure's lowest point over it
LIKELY = 1.0  # the chance a jump must have from a take-off to be fired there
MAX_HOPS = 800  # landings a traversal may take
LOOKAHEAD_TRIES = 100  # jumps the lookahead simulates from one landing at most
# m/s off the cruise speed of the hops that line a jump up, tried in this order: the nearest
# first, each a little shorter or longer than a cruise hop
LINE_UP = (0.1, -0.1, 0.2, -0.2, 0.3, -0.3, 0.4, -0.4, 0.5, -0.5)
LINE_HOPS = 4  # hops before a feature's take-offs the planner starts lining a jump up


class Planner(Control):
    """The control of a traversal of ``terrain`` from landing state ``start``: a gait hop, a
    jump (of ``jumps``, m from take-off to landing; with a ``lookahead``, of ``spares`` too) or
    a recovery hop at each landing, as :meth:`choose` says, until the foot lands past the
    finish. ``stride``: m per cruise hop; ``foot``: m, the foot's length."""

    def __init__(
        self,
        start,
        gaits: GaitLibrary,
        cruise: float,
        recoveries: dict[str, RecoveryModel],
        *,
        terrain: Terrain,
        jumps: list[Jump],
        stride: float,
        foot: float,
        lookahead: Lookahead | None = None,
        spares: list[Jump] = (),
    ):
        super().__init__(start, gaits, cruise, recoveries, terrain=terrain, foot=foot)
        self.jumps, self.stride = list(jumps), stride
        self.lookahead, self.spares = lookahead, list(spares)
        self.foreseen: bool | None = None  # what the lookahead said of the jump just chosen
        self.line_up: float | None = None  # m/s of the next hop where it lines a jump up
        self.lined_up = 0  # hops off the cruise speed so far
        self._windows: dict[tuple, np.ndarray] = {}  # take-offs clearing a feature (take_offs)
        # ((qpos, qvel), jump): the landing the next hop makes, as the lookahead saw it, and the
        # jump it foresaw succeed from there; fired there without simulating it again
        self._planned: tuple[tuple, Jump] | None = None
        self.finished = False  # past the finish line

    def on_gait(self, landing: Landing, k: int) -> Action | None:
        state = landing.state
        if state.foot_x >= self.terrain.length:
            self.finished = True
            return None
        if landing.index > MAX_HOPS:
            self.failure = f"no finish in {MAX_HOPS} landings"
            return None
        if self.held >= HOLD:
            jump = self.choose(state)
            if jump is not None:
                action = self.fire(state, k, jump.skill, jump.action, jump)
                self.fired[-1].foreseen = self.foreseen
                return action
            if self.line_up is not None:
                self.lined_up += 1
                return self.cruise_hop(state, self.line_up)
        return self.cruise_hop(state)

    def room(self, jump: Jump, x: float) -> float:
        """m: the least room the jump fired at x (m) leaves over every feature it passes: from
        the feature to the nearest ground the figure comes down to (beyond ``MARGIN``), and over
        an obstacle the height above it (beyond ``CLEARANCE``); negative where it would land in
        a gap or hit an obstacle."""
        room = math.inf
        for f in self.terrain.features:
            a, b = f.start - x, f.end - x  # in the jump's coordinates
            if b < jump.start - MARGIN or a > jump.end + MARGIN:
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

    def best(self, x: float, crossing, e: np.ndarray | None = None) -> tuple[float, Jump | None]:
        """(room, jump) of the jump to fire at x (m) that lands beyond the feature
        ``crossing`` with room to spare: with ``e`` (the take-off landing off the cruise gait),
        of those ``LIKELY`` to succeed from there the one that succeeded most in its
        rehearsals; without, the one leaving the most room."""
        best: tuple[tuple, float, Jump | None] = ((-math.inf,), -math.inf, None)
        for room, j in self.clearing(x, crossing):
            if e is not None and j.likely(e) < LIKELY:
                continue
            rank = (j.share, room) if e is not None else (room,)
            if rank > best[0]:
                best = (rank, room, j)
        return best[1], best[2]

    def clearing(self, x: float, crossing, spares: bool = False):
        """(room, jump) of every jump (with ``spares``, and every spare) that, fired at x (m),
        lands beyond the feature ``crossing`` and leaves room (:meth:`room`) over everything
        it passes."""
        for j in self.jumps + self.spares if spares else self.jumps:
            if x + j.landing - self.foot / 2 - MARGIN < crossing.end:
                continue
            room = self.room(j, x)
            if room >= 0:
                yield room, j

    def take_offs(self, feature, spares: bool = True) -> np.ndarray:
        """x (m, every ``BIN``) of the take-offs from which some jump (with ``spares``, spares
        too) clears ``feature``."""
        key = (feature.start, feature.end, spares)
        if key not in self._windows:
            pool = self.jumps + self.spares if spares else self.jumps
            longest = max(j.landing for j in pool)
            xs = feature.start - longest - MARGIN + BIN * np.arange(int(longest / BIN) + 1)
            clear = [x for x in xs if next(self.clearing(x, feature, spares), None)]
            self._windows[key] = np.array(clear)
        return self._windows[key]

    def aim(self, landings: list, feature) -> float:
        """m from the nearest of ``landings`` (states) short of a take-off that clears
        ``feature`` to the first such take-off ahead of it; 0 where one is such a take-off,
        inf where all are past them."""
        good = self.take_offs(feature)
        best = math.inf
        for L in landings:
            ahead = good[good >= L.foot_x - BIN / 2]
            if ahead.size:
                best = min(best, max(0.0, float(ahead[0] - L.foot_x) - BIN / 2))
        return best

    def choose(self, state) -> Jump | None:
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
        room, jump = self.best(x, ahead[0], off_cruise(self.gaits, self.cruise, state))
        if jump is None:
            # none likely from here: wait a hop, unless no jump would clear it from there (or
            # the hop itself lands in it), and fire the best chance left
            if hop_clear and self.best(x + self.stride, ahead[0])[1] is not None:
                return None
            return self.best(x, ahead[0])[1]
        # wait a hop only for more room, and only while the hop after still leaves some
        later, _ = self.best(x + self.stride, ahead[0])
        closing, _ = self.best(x + 2 * self.stride, ahead[0])
        if hop_clear and later > room and closing >= 0:
            return None
        return jump

    def _choose_foreseen(self, state, feature) -> Jump | None:
        """:meth:`choose` with a forward model, from ``LINE_HOPS`` hops before the first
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
            aim[dv] = self.aim(landings[1:], feature)
        if aim and min(aim.values()) < math.inf:
            best = min(aim, key=lambda v: (aim[v], abs(v)))
            # off the cruise speed only where that leads nearer by a bin at least
            if aim[best] < aim.get(0.0, math.inf) - BIN:
                self.line_up = self.cruise + best
            return None
        gamble = self.best(state.foot_x, feature)[1]
        self.foreseen = False if gamble is not None else None
        return gamble

    def _foresee(self, state, feature) -> Jump | None:
        """Of the jumps (spares too) that clear ``feature`` from landing ``state``, most likely
        first (by the nearest rehearsed take-off, then by all its rehearsals), the first the
        lookahead sees succeed; None where none does."""
        x, e = state.foot_x, off_cruise(self.gaits, self.cruise, state)
        ranked = sorted(
            self.clearing(x, feature, spares=True),
            key=lambda rj: (-rj[1].likely(e), -rj[1].share, -rj[0], rj[1].trial_id),
        )
        for _, jump in ranked[:LOOKAHEAD_TRIES]:
            if self.lookahead.succeeds(state, jump):
                return jump
        return None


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
