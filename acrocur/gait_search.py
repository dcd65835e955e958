"""Finding a run's gaits: fixed points of the one-hop map, their gains, and the checks that a
ramp can step from each to the next (``gaits.py`` holds the library they make).

Every ``GRID`` m/s of the hop model's verified range: its own gait (settled from rest, or solved
near where it got to), gaps continued from a neighbour, and faster ones by continuation up to
``FAST_TOP``, since a flip lands faster (2.5–3 m/s) than any hop the hop skill learns, and
slower ones down to the range's bottom, where the learned ones start above it. Then the
library is made to hold as a ramp uses it (:func:`_held`): each gait from its neighbours'
landings over ``HOLD_HOPS`` hops, and the mix of two neighbours halfway between them
(docs/decisions.md, "The gait library").
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from acrocur.action import Action
from acrocur.gaits import (
    STATE_SCALE,
    GaitLibrary,
    NoGait,
    action,
    distance,
    feedback,
    landing_vector,
    params,
    posed,
    sole_ids,
)
from acrocur.physics import FigureState
from acrocur.simulator import Simulator

GRID = 0.1  # m/s between the library's gaits
MIN_STEP = GRID / 4  # m/s: the continuation's smallest step before it gives up
FAST_TOP = 3.0  # m/s: the continuation stops here
MIN_SPEED = 0.05  # m/s: the slowest gait the continuation down from the learned ones seeks
SETTLE_HOPS = 30  # hops from rest after which a learned gait's landing is its fixed point
# Finite-difference steps, chosen when a landing fell on a whole physics step and the map jumped
# (about 0.01 m/s, 0.01-0.1 rad/s) when it moved by one; kept, since the gaits they give hold.
STATE_STEP = np.array([0.01, 0.01, 0.02, 0.02, 0.06, 0.06])  # rad, rad, m/s, m/s, rad/s, rad/s
PARAM_STEP = np.array([0.002, 0.01, 0.02, 0.002, 0.01, 0.02, 0.01, 0.02])  # s, rad, log N·m/rad
PARAM_SCALE = np.array([0.01, 0.1, 0.3, 0.01, 0.1, 0.3, 0.1, 0.3])
# The continuation's Gauss-Newton
SPEED_SCALE = 0.02  # m/s: what a speed error weighs against a landing-state error of one scale
PARAM_PULL = 0.03  # weight of staying near the previous gait's action (the action is free: 8
# parameters for 6 state equations and one of speed)
SOLVE_ITERATIONS = 25
FIXED_POINT_TOLERANCE = 0.02  # largest |e' − e| (state units) a solved gait may keep
SPEED_TOLERANCE = 0.02  # m/s: largest error of a solved gait's speed
# A gait is kept where its feedback holds it, and a neighbour where hops on it from the other's
# landing reach it: a ramp steps from gait to gait, and a fixed point whose gain fails in the
# real map (found on seed 1: two of 24) or a neighbour on another branch of fixed points (the
# learned gaits are solved each on its own) dropped most speed changes across it.
LINK_HOPS = 6  # hops on the gait from the other's landing
LINK_TOLERANCE = 1.0  # LQR scales (norm) the last of them may land from the gait's landing
# A ramp holds each gait until the figure is on it, and the mix of two neighbours on its way
# between them: both must hold over many hops, not only reach (six hops passed gaits whose gain
# let the landing drift away over twenty, and the mix of two gaits on different branches).
HOLD_HOPS = 20  # hops on a gait from a neighbour's landing
HOLD_TOLERANCE = 0.5  # LQR scales (norm) the last of them may land from the gait's landing
# The gains a gait that does not hold tries in turn: the one-hop map is not smooth (a landing
# moves by whole physics steps), so its linearisation, and the gain, depend on the step.
GAIN_TRIES = ((1.0, 0.3), (1.0, 3.0), (3.0, 1.0), (3.0, 0.3), (3.0, 3.0))  # (step, action weight)


def lqr(A: np.ndarray, B: np.ndarray, weight: float = 1.0) -> np.ndarray:
    """The discrete LQR gain of (A, B), the state weighed by ``STATE_SCALE``⁻² and the action
    by ``weight`` × ``PARAM_SCALE``⁻²."""
    Q, R = np.diag(STATE_SCALE**-2.0), weight * np.diag(PARAM_SCALE**-2.0)
    X = sla.solve_discrete_are(A, B, Q, R)
    return np.linalg.solve(R + B.T @ X @ B, B.T @ X @ A)


class GaitFinder:
    """Finds gaits and their gains with one simulator, from a run's hop model."""

    def __init__(self, sim: Simulator, hop):
        self.sim, self.hop = sim, hop
        self._soles = sole_ids(sim)

    def steady(self, v: float) -> FigureState | None:
        """The landing after ``SETTLE_HOPS`` hops from rest with the hop model's action for v."""
        a = self.hop.action_for(v)
        self.sim.reset(*self.sim.rest_state())
        ep = self.sim.run(lambda landing, k: a if k < SETTLE_HOPS else None)
        return ep.landings[-1].state if ep.completed else None

    def learned(self, v: float) -> tuple[FigureState, np.ndarray, np.ndarray, float] | None:
        """The hop model's gait at ``v`` m/s: (its steady landing, e there, p, the largest
        |e' − e| one more hop leaves); None where it does not hop ``SETTLE_HOPS`` hops."""
        base = self.steady(v)
        if base is None:
            return None
        e0, p0 = landing_vector(base), params(self.hop.action_for(v))
        return base, e0, p0, float(np.abs(self.one_hop(base, e0, p0)[0] - e0).max())

    def place(self, base: FigureState, e: np.ndarray) -> None:
        """Set the simulator to landing state ``base`` with its pitch, hip and rates set to
        ``e``, raised or lowered so the sole's lowest point stays where it was."""
        self.sim.reset(*posed(self.sim, self._soles, base.qpos, base.qvel, e))

    def one_hop(self, base: FigureState, e: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float]:
        """(next landing's e, mean COM speed of the hop, m/s) from ``e`` with action ``p``."""
        self.place(base, e)
        start = self.sim.physics.state()
        a = action(p)
        ep = self.sim.run(lambda landing, k: a if k < 1 else None)
        if not ep.landings:
            raise ArithmeticError("fell within the hop")
        s = ep.landings[0].state
        return landing_vector(s), (s.com_x - start.com_x) / (s.time - start.time)

    def linearise(self, base: FigureState, e0: np.ndarray, p0: np.ndarray):
        """(A, B, K) of the one-hop map at (e0, p0): :meth:`jacobians`, and K the LQR gain
        (:func:`lqr`)."""
        A, B = self.jacobians(base, e0, p0)
        return A, B, lqr(A, B)

    def jacobians(
        self, base: FigureState, e0: np.ndarray, p0: np.ndarray, *, step: float = 1.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of the one-hop map at (e0, p0), by central differences of ``step`` times the
        usual steps (``STATE_STEP``, ``PARAM_STEP``)."""

        def column(de: np.ndarray, dp: np.ndarray, h: float) -> np.ndarray:
            plus = self.one_hop(base, e0 + de, p0 + dp)[0]
            minus = self.one_hop(base, e0 - de, p0 - dp)[0]
            return (plus - minus) / (2 * h)

        zero_e, zero_p = np.zeros(6), np.zeros(8)
        A = np.column_stack([column(d, zero_p, d.max()) for d in np.diag(step * STATE_STEP)])
        B = np.column_stack([column(zero_e, d, d.max()) for d in np.diag(step * PARAM_STEP)])
        return A, B

    def solve(
        self, base: FigureState, e: np.ndarray, p: np.ndarray, v: float
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """A fixed point (e, p) at speed ``v`` near the guess (e, p): damped Gauss-Newton on
        e' − e = 0 and speed − v = 0, the unknowns in their LQR scales. None: none found."""
        scale = np.concatenate([STATE_SCALE, PARAM_SCALE])
        step = np.concatenate([STATE_STEP, PARAM_STEP])
        p_ref = p.copy()

        def residual(x: np.ndarray) -> np.ndarray | None:
            try:
                e1, speed = self.one_hop(base, x[:6], x[6:])
            except ArithmeticError:
                return None
            return np.concatenate(
                [(e1 - x[:6]) / STATE_SCALE, [(speed - v) / SPEED_SCALE],
                 PARAM_PULL * (x[6:] - p_ref) / PARAM_SCALE]
            )  # fmt: skip

        x = np.concatenate([e, p])
        r = residual(x)
        if r is None:
            return None
        for _ in range(SOLVE_ITERATIONS):
            columns = []
            for i in range(len(x)):
                d = np.zeros_like(x)
                d[i] = step[i]
                rp, rm = residual(x + d), residual(x - d)
                if rp is None or rm is None:
                    return None
                columns.append((rp - rm) / (2 * step[i]) * scale[i])
            J = np.column_stack(columns)
            best = None
            for mu in (0.0, 0.03, 0.1, 0.3, 1.0, 3.0):  # Levenberg-Marquardt dampings tried
                n = J.shape[1]
                Ja = np.vstack([J, math.sqrt(mu) * np.eye(n)])
                ra = np.concatenate([r, np.zeros(n)])
                dz = -np.linalg.lstsq(Ja, ra, rcond=1e-6)[0]
                dz *= min(1.0, 2.0 / np.abs(dz).max())  # at most two scales a step
                xn = x + dz * scale
                rn = residual(xn)
                if rn is not None and (best is None or rn @ rn < best[1] @ best[1]):
                    best = (xn, rn)
            if best is None or best[1] @ best[1] >= r @ r:
                break
            x, r = best
            if np.abs(r[:6] * STATE_SCALE).max() < 1e-3 and abs(r[6] * SPEED_SCALE) < 5e-3:
                break
        if np.abs(r[:6] * STATE_SCALE).max() > FIXED_POINT_TOLERANCE:
            return None
        if abs(r[6] * SPEED_SCALE) > SPEED_TOLERANCE:
            return None  # a fixed point, but not at v: the guess unmoved
        return x[:6], x[6:]

    def lands_on(
        self,
        base: FigureState,
        start: tuple[np.ndarray, np.ndarray],
        gait: tuple,
        *,
        hops: int = LINK_HOPS,
        tolerance: float = LINK_TOLERANCE,
    ) -> bool:
        """Whether ``hops`` hops on ``gait`` (e, p, K), from the fixed landing of gait ``start``
        (e, p) placed on ``base``, land on it: none falls, and the last lands within
        ``tolerance`` of its e (LQR scales)."""
        first = action(start[1])
        self.place(base, start[0])

        def control(landing, k: int) -> Action | None:
            if landing is None:
                return first
            return feedback(gait, landing.state) if k <= hops else None

        ep = self.sim.run(control)
        return ep.completed and distance(gait[0], ep.landings[-1].state) < tolerance

    def linked(self, base: FigureState, a: tuple, b: tuple) -> bool:
        """Whether gaits ``a`` and ``b`` (e, p, K) each land on the other, from ``base``."""
        return self.lands_on(base, a[:2], b) and self.lands_on(base, b[:2], a)


def build(sim: Simulator, hop, *, top: float = FAST_TOP) -> GaitLibrary:
    """The gait library of a run's hop model (a ChainModel of speed), up to ``top`` m/s.

    Every ``GRID`` m/s of the hop model's verified range: its own gait where it settles to a
    fixed point in ``SETTLE_HOPS`` hops, else the fixed point solved near where it got to; a
    speed between two found whose gait falls or solves to none, continued from the nearer of
    them; neighbours that do not land on each other mended (:func:`_link`). Faster ones by
    continuation from the fastest of those, each step to a gait linked to the one before, and
    slower ones from the slowest down to the range's bottom (``MIN_SPEED`` at least). Then
    each gait, and the mix halfway between two, made to hold as a ramp holds it (:func:`_held`);
    ``learned_top`` is the fastest learned gait kept."""
    finder = GaitFinder(sim, hop)
    lo, hi = hop.verified
    grid = [float(v) for v in np.round(np.arange(math.ceil(lo / GRID) * GRID, hi + 1e-9, GRID), 2)]
    found: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    bases: dict[float, FigureState] = {}
    for v in grid:
        try:
            got = finder.learned(v)
        except ArithmeticError:
            continue  # fell in the hop after it settled
        if got is None:
            continue
        base, e0, p0, residual = got
        if residual > FIXED_POINT_TOLERANCE:  # not settled: its fixed point near there
            solved = finder.solve(base, e0, p0, v)
            if solved is None:
                continue
            e0, p0 = solved
        K = _gain(finder, base, e0, p0)
        if K is not None and finder.lands_on(base, (e0, p0), (e0, p0, K)):
            found[v], bases[v] = (e0, p0, K), base
    if not found:
        raise NoGait("the hop model has no gait that settles within its verified range")
    for v in grid:
        if v in found or not min(found) < v < max(found):
            continue
        for near in sorted(bases, key=lambda u: (abs(u - v), u)):
            if (got := _continued(finder, bases[near], found[near], v)) is not None:
                found[v], bases[v] = got, bases[near]
                break
    _link(finder, found, bases)
    learned_top, slowest = max(bases), min(bases)
    # the limits on the lattice the steps keep to (GRID halved down to MIN_STEP)
    faster, slower = _on_steps(top, math.floor), _on_steps(max(lo, MIN_SPEED), math.ceil)
    if faster > learned_top:
        _continue(finder, found, bases[learned_top], learned_top, faster)
    if slower < slowest:
        _continue(finder, found, bases[slowest], slowest, slower)
    _held(finder, found, bases)
    speeds = sorted(found)
    return GaitLibrary(
        speeds,
        [found[s][0].tolist() for s in speeds],
        [found[s][1].tolist() for s in speeds],
        [found[s][2].tolist() for s in speeds],
        max((v for v in bases if v in found), default=speeds[0]),
    )


def _on_steps(v: float, rounding) -> float:
    """``v`` (m/s) rounded by ``rounding`` (math.floor or math.ceil) to a whole number of
    ``MIN_STEP``."""
    return round(rounding(round(v / MIN_STEP, 6)) * MIN_STEP, 4)


def _continue(finder: GaitFinder, found: dict, base: FigureState, v: float, limit: float) -> None:
    """Gaits by continuation from gait ``v`` (m/s) to ``limit`` (m/s, a whole number of
    ``MIN_STEP``) in steps of ``GRID``, the last one shorter, each linked to the one before,
    halved where a step finds none (down to ``MIN_STEP``); ``found`` is changed in place, every
    gait placed on ``base``."""
    e, p = found[v][:2]
    sign = 1.0 if limit > v else -1.0
    previous: tuple[np.ndarray, float] | None = None  # the gait before (x, the step to here)
    step = GRID
    while sign * (limit - v) > 1e-9:
        target = round(v + sign * min(step, sign * (limit - v)), 4)
        if target == v:
            break  # a limit off the steps' lattice: as near as they come
        # a secant guess from the last two gaits where they were a step like this apart
        x = np.concatenate([e, p])
        guess = 2 * x - previous[0] if previous is not None and previous[1] == step else x
        got = finder.solve(base, guess[:6], guess[6:], target)
        if got is None and guess is not x:
            got = finder.solve(base, e, p, target)
        K = None if got is None else _gain(finder, base, *got)
        if K is not None and not finder.linked(base, found[v], (*got, K)):
            K = None  # no gait the ramp can step to
        if K is None:
            # a step too far: a smaller one
            step /= 2
            if step < MIN_STEP - 1e-12:
                break
            continue
        previous = (x, step)
        e, p = got
        v = target
        found[v] = (e, p, K)
        step = min(GRID, 2 * step)


def _continued(finder: GaitFinder, base: FigureState, near: tuple, v: float) -> tuple | None:
    """(e, p, K) of the gait at ``v`` m/s continued from gait ``near`` (e, p, K) on ``base``,
    where it is found and each of the two lands on the other; else None."""
    solved = finder.solve(base, near[0], near[1], v)
    if solved is None or (K := _gain(finder, base, *solved)) is None:
        return None
    gait = (*solved, K)
    return gait if finder.linked(base, near, gait) else None


def _link(finder: GaitFinder, found: dict, bases: dict) -> None:
    """Make neighbouring gaits land on each other, slowest first: where two do not, the faster
    is continued from the slower, or else the slower from the faster (where it still lands on
    the gait before it), and where neither works one is dropped (the ramp then steps over
    it). ``found`` and ``bases`` (by speed) are changed in place."""
    speeds = sorted(found)
    before: float | None = None  # the gait before a
    a = speeds[0]
    for b in speeds[1:]:
        if finder.linked(bases[a], found[a], found[b]):
            before, a = a, b
            continue
        if (got := _continued(finder, bases[a], found[a], b)) is not None:
            found[b], bases[b] = got, bases[a]
            before, a = a, b
            continue
        got = _continued(finder, bases[b], found[b], a)
        if got is not None and (before is None or finder.linked(bases[b], found[before], got)):
            found[a], bases[a] = got, bases[b]
            before, a = a, b
            continue
        # the one that does not catch the other goes, the slower where the one before it and
        # the faster land on each other
        slower_fails = not finder.lands_on(bases[a], found[b][:2], found[a])
        if slower_fails and before is not None and finder.linked(bases[b], found[before], found[b]):
            del found[a], bases[a]
            a = b
            continue
        del found[b], bases[b]


def _gain(finder: GaitFinder, base: FigureState, e: np.ndarray, p: np.ndarray) -> np.ndarray | None:
    """The LQR gain of the gait (e, p) placed on ``base``; None where the one-hop map cannot
    be linearised (a hop that falls) or no gain stabilises it."""
    try:
        return finder.linearise(base, e, p)[2]
    except (ArithmeticError, ValueError, np.linalg.LinAlgError):
        return None


def _held(finder: GaitFinder, found: dict, bases: dict) -> None:
    """Make the library hold as a ramp uses it, outward from the learned gait in the middle:
    each gait from its neighbours' landings (with another gain where its own does not,
    :func:`_held_gait`), else the outer of the two dropped; and the mix of two neighbours
    halfway, else a gait solved there (:func:`_halfway`). ``found`` is changed in place;
    ``bases`` (by speed, the learned gaits') place the others on the nearest's."""

    def base_of(v: float) -> FigureState:
        return bases[min(bases, key=lambda u: (abs(u - v), u))]

    speeds = sorted(found)
    learned = sorted(bases)
    # from the middle: a gait no gain holds drops the gaits beyond it on its side (each is held
    # from the last one kept), so the walk starts where the learned gaits are
    middle = speeds.index(learned[len(learned) // 2])
    up = _held_side(finder, found, base_of, speeds[middle:], [])
    _held_side(finder, found, base_of, speeds[middle::-1], up[1:2])


def _held_side(finder: GaitFinder, found: dict, base_of, side: list[float], other: list) -> list:
    """:func:`_held` along ``side`` (speeds outward from the first); ``other``: the first
    gait kept on the other side of it, if any. The speeds kept, in order."""
    kept = [side[0]]
    for b in side[1:]:
        a = kept[-1]
        before = [found[v] for v in (kept[-2:-1] if len(kept) > 1 else other)]
        gb = _held_gait(finder, base_of(b), found[b], [found[a]])
        ga = None if gb is None else _held_gait(finder, base_of(a), found[a], [*before, gb])
        if ga is None:
            del found[b]
            continue
        found[a], found[b] = ga, gb
        _halfway(finder, found, base_of, min(a, b), max(a, b))
        kept.append(b)
    return kept


def _holds(finder: GaitFinder, base: FigureState, starts: list[tuple], gait: tuple) -> bool:
    """Whether ``HOLD_HOPS`` hops on ``gait`` from each of the gaits ``starts`` land on it."""
    return all(
        finder.lands_on(base, s[:2], gait, hops=HOLD_HOPS, tolerance=HOLD_TOLERANCE) for s in starts
    )


def _held_gait(
    finder: GaitFinder, base: FigureState, gait: tuple, starts: list[tuple]
) -> tuple | None:
    """``gait`` (e, p, K) with the first gain that holds it from each of ``starts``: its own,
    then each of ``GAIN_TRIES``; None where none does."""
    if _holds(finder, base, starts, gait):
        return gait
    e, p = gait[:2]
    maps: dict[float, tuple | None] = {}  # (A, B) by finite-difference step; None: no map
    for step, weight in GAIN_TRIES:
        if step not in maps:
            try:
                maps[step] = finder.jacobians(base, e, p, step=step)
            except ArithmeticError:  # a hop of the differences fell
                maps[step] = None
        if maps[step] is None:
            continue
        try:
            tried = (e, p, lqr(*maps[step], weight))
        except (ValueError, np.linalg.LinAlgError):
            continue  # no gain of this weight stabilises it
        if _holds(finder, base, starts, tried):
            return tried
    return None


def _halfway(finder: GaitFinder, found: dict, base_of, a: float, b: float) -> None:
    """Where the mix of gaits ``a`` and ``b`` (m/s) halfway between them does not hold from
    either's landing, the gait solved there from it (held, :func:`_held_gait`), and so on
    between it and each; nothing where the two are less than ``2 * MIN_STEP`` apart or none is
    found (a ramp then crosses the mix as it may). The gait added is held from ``a``'s and
    ``b``'s landings; theirs from its are not checked again. ``found`` is changed in place."""
    if b - a < 2 * MIN_STEP - 1e-9:
        return
    v = round((a + b) / 2, 4)
    mix = tuple((x + y) / 2 for x, y in zip(found[a], found[b], strict=True))
    base = base_of(v)
    if _holds(finder, base, [found[a], found[b]], mix):
        return
    solved = finder.solve(base, mix[0], mix[1], v)
    if solved is None or (K := _gain(finder, base, *solved)) is None:
        return
    gait = _held_gait(finder, base, (*solved, K), [found[a], found[b]])
    if gait is None:
        return
    found[v] = gait
    _halfway(finder, found, base_of, a, v)
    _halfway(finder, found, base_of, v, b)
