"""Hop gaits as fixed points of the one-hop map, each with a feedback gain (LQR).

A hop gait at speed v repeats one landing state e* with one action p*. Near it the one-hop map
(landing state to next landing state) is linear, e' − e* ≈ A (e − e*) + B (p − p*), with e the
landing state (leg pitch folded to ±π, hip angle, forward and vertical speed, pitch and hip
rates; rad, m/s, rad/s) and p the hop action's 8 parameters (s, rad, log N·m/rad). The discrete
LQR gain K of (A, B) gives the hop that pulls a landing back: p = p* − K (e − e*).

The library has one gait every ``GRID`` m/s: the hop model's own over its verified range
(settled from rest, or solved near where they got to), gaps continued from a neighbour, and
faster ones by continuation up to ``FAST_TOP``, since a flip lands faster (2.5–3 m/s) than any
hop the hop skill learns. Every gait holds itself and lands on its neighbours' landings, as a
ramp needs (docs/decisions.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import scipy.linalg as sla

from acrocur.action import Action, Piece
from acrocur.mjcf import SITE_HEEL, SITE_TOE
from acrocur.physics import FigureState
from acrocur.simulator import Simulator

SOLE_SITES = (SITE_HEEL, SITE_TOE)
GRID = 0.1  # m/s between the library's gaits
MIN_STEP = GRID / 4  # m/s: the continuation's smallest step before it gives up
FAST_TOP = 3.0  # m/s: the continuation stops here
SETTLE_HOPS = 30  # hops from rest after which a learned gait's landing is its fixed point
# Finite-difference steps, chosen when a landing fell on a whole physics step and the map jumped
# (about 0.01 m/s, 0.01-0.1 rad/s) when it moved by one; kept, since the gaits they give hold.
STATE_STEP = np.array([0.01, 0.01, 0.02, 0.02, 0.06, 0.06])  # rad, rad, m/s, m/s, rad/s, rad/s
PARAM_STEP = np.array([0.002, 0.01, 0.02, 0.002, 0.01, 0.02, 0.01, 0.02])  # s, rad, log N·m/rad
STATE_SCALE = np.array([0.05, 0.05, 0.1, 0.1, 0.5, 0.5])  # LQR: the deviations weighed alike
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


def landing_vector(state: FigureState) -> np.ndarray:
    """e: (pitch folded to ±π, hip angle, forward and vertical speed, pitch and hip rates)."""
    return np.array([state.folded_pitch, state.qpos[3], *state.qvel[:4]])


def params(a: Action) -> np.ndarray:
    """p of a 3-piece hop action."""
    p = []
    for i, piece in enumerate(a.pieces):
        if i < 2:
            p.append(piece.duration)
        p += [piece.theta, math.log(piece.kp)]
    return np.array(p)


def action(p: np.ndarray) -> Action:
    """The 3-piece hop action of parameters p (durations clipped at 0)."""
    d1, t1, k1, d2, t2, k2, t3, k3 = (float(x) for x in p)
    return Action(
        (
            Piece(max(0.0, d1), t1, math.exp(k1)),
            Piece(max(0.0, d2), t2, math.exp(k2)),
            Piece(0.0, t3, math.exp(k3)),
        )
    )


def sole_ids(sim: Simulator) -> list[int]:
    """The MuJoCo ids of the sole's sites (heel and toe)."""
    return [mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, n) for n in SOLE_SITES]


def feedback(gait: tuple, state: FigureState) -> Action:
    """The hop that pulls landing ``state`` toward ``gait`` (e*, p*, K): p* − K (e − e*)."""
    e, p, K = gait
    return action(p - K @ (landing_vector(state) - e))


def distance(e: np.ndarray, state: FigureState) -> float:
    """|e − e*| of landing ``state`` from a gait's landing ``e`` (e*), in LQR scales."""
    return float(np.linalg.norm((landing_vector(state) - e) / STATE_SCALE))


def nearest(es: np.ndarray, state: FigureState) -> int:
    """The row of landing vectors ``es`` (n × 6) nearest landing ``state``, in LQR scales."""
    return int((((es - landing_vector(state)) / STATE_SCALE) ** 2).sum(axis=1).argmin())


def posed(
    sim: Simulator, soles: list[int], qpos, qvel, e: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(qpos, qvel): the state given with its pitch, hip and rates set to landing vector ``e``,
    raised or lowered so the sole's lowest point (sites ``soles``) stays where it was. The
    simulator is left in some state of its own; reset it to the one returned."""
    q, v = np.array(qpos, float), np.array(qvel, float)
    sim.reset(q.copy(), v.copy())
    z0 = sim.physics.data.site_xpos[soles, 2].min()
    q[2:4], v[:4] = e[:2], e[2:]
    sim.reset(q, v)
    q[1] -= sim.physics.data.site_xpos[soles, 2].min() - z0
    return q, v


@dataclass
class GaitLibrary:
    """Gaits by speed: fixed landing state ``e[i]``, action ``p[i]``, LQR gain ``K[i]`` (8×6)."""

    speeds: list[float]  # m/s, ascending
    e: list[list[float]]
    p: list[list[float]]
    K: list[list[list[float]]]
    learned_top: float  # m/s: the fastest gait taken from the hop model; faster ones solved

    def __post_init__(self) -> None:
        self._e = np.array(self.e, dtype=float).reshape(len(self.speeds), 6)
        self._p = np.array(self.p, dtype=float).reshape(len(self.speeds), 8)
        self._K = np.array(self.K, dtype=float).reshape(len(self.speeds), 8, 6)

    def index(self, speed: float) -> int:
        """The gait nearest ``speed`` (m/s)."""
        return int(np.abs(np.array(self.speeds) - speed).argmin())

    def nearest_state(self, state: FigureState) -> int:
        """The gait whose fixed landing state is nearest ``state`` (in LQR scales)."""
        return nearest(self._e, state)

    def step_toward(self, i: int, speed: float, step: float) -> int:
        """The gait at most ``step`` m/s from gait ``i`` toward ``speed``, or the next one that
        way where the library has a gap wider than ``step``; ``i`` once it is the gait nearest
        ``speed``. (Nearest to ``v ± step`` alone, a ramp would stay at the near side of a
        gap.)"""
        goal = self.index(speed)
        if goal == i:
            return i
        v = self.speeds[i]
        j = self.index(v + max(-step, min(step, speed - v)))
        return j if j != i else i + (1 if goal > i else -1)

    def hop(self, i: int, state: FigureState) -> Action:
        """The hop that pulls landing ``state`` toward gait ``i``: p* − K (e − e*)."""
        return feedback((self._e[i], self._p[i], self._K[i]), state)

    def at(self, speed: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(e*, p*, K) of a gait at ``speed`` m/s: linear between the two gaits around it,
        the library's slowest or fastest beyond them."""
        s = np.array(self.speeds)
        v = min(max(speed, s[0]), s[-1])
        j = int(np.searchsorted(s, v))
        if j == 0:
            return self._e[0], self._p[0], self._K[0]
        w = (v - s[j - 1]) / (s[j] - s[j - 1])
        return tuple((1 - w) * x[j - 1] + w * x[j] for x in (self._e, self._p, self._K))

    def off(self, speed: float, state: FigureState) -> float:
        """|e − e*| of landing ``state`` from the gait at ``speed`` m/s (:meth:`at`), in LQR
        scales."""
        return distance(self.at(speed)[0], state)

    def hop_at(self, speed: float, state: FigureState) -> Action:
        """The hop that holds landing ``state`` on the gait at ``speed`` m/s (:meth:`at`)."""
        return feedback(self.at(speed), state)

    def landing_pose(self, sim: Simulator, speed: float) -> tuple[np.ndarray, np.ndarray]:
        """(qpos, qvel) of the landing of the gait at ``speed`` m/s: its pitch, hip and rates
        on the figure at rest, lowered or raised so the sole's lowest point is where it is at
        rest. A skill from a hop starts here, as if it had been hopping at that speed (hops from
        rest at a fast gait's action do not reach it)."""
        return posed(sim, sole_ids(sim), *sim.rest_state(), self.at(speed)[0])

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "gaits",
            "skill": "gaits",
            "speeds": self.speeds,
            "e": self.e,
            "p": self.p,
            "K": self.K,
            "learned_top": self.learned_top,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> GaitLibrary:
        return cls(d["speeds"], d["e"], d["p"], d["K"], d["learned_top"])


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
        """(A, B, K) of the one-hop map at (e0, p0), by central differences."""

        def column(de: np.ndarray, dp: np.ndarray, h: float) -> np.ndarray:
            plus = self.one_hop(base, e0 + de, p0 + dp)[0]
            minus = self.one_hop(base, e0 - de, p0 - dp)[0]
            return (plus - minus) / (2 * h)

        zero_e, zero_p = np.zeros(6), np.zeros(8)
        A = np.column_stack([column(d, zero_p, d.max()) for d in np.diag(STATE_STEP)])
        B = np.column_stack([column(zero_e, d, d.max()) for d in np.diag(PARAM_STEP)])
        Q, R = np.diag(STATE_SCALE**-2.0), np.diag(PARAM_SCALE**-2.0)
        X = sla.solve_discrete_are(A, B, Q, R)
        K = np.linalg.solve(R + B.T @ X @ B, B.T @ X @ A)
        return A, B, K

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
        self, base: FigureState, start: tuple[np.ndarray, np.ndarray], gait: tuple
    ) -> bool:
        """Whether ``LINK_HOPS`` hops on ``gait`` (e, p, K), from the fixed landing of gait
        ``start`` (e, p) placed on ``base``, land on it: none falls, and the last lands within
        ``LINK_TOLERANCE`` of its e (LQR scales)."""
        first = action(start[1])
        self.place(base, start[0])

        def control(landing, k: int) -> Action | None:
            if landing is None:
                return first
            return feedback(gait, landing.state) if k <= LINK_HOPS else None

        ep = self.sim.run(control)
        return ep.completed and distance(gait[0], ep.landings[-1].state) < LINK_TOLERANCE

    def linked(self, base: FigureState, a: tuple, b: tuple) -> bool:
        """Whether gaits ``a`` and ``b`` (e, p, K) each land on the other, from ``base``."""
        return self.lands_on(base, a[:2], b) and self.lands_on(base, b[:2], a)


class NoGait(ValueError):
    """A hop model none of whose gaits settles, or solves to a fixed point, in its range."""


def build(sim: Simulator, hop, *, top: float = FAST_TOP) -> GaitLibrary:
    """The gait library of a run's hop model (a ChainModel of speed), up to ``top`` m/s.

    Every ``GRID`` m/s of the hop model's verified range: its own gait where it settles to a
    fixed point in ``SETTLE_HOPS`` hops, else the fixed point solved near where it got to; a
    speed between two found whose gait falls or solves to none, continued from the nearer of
    them; neighbours that do not land on each other mended (:func:`_link`). Faster ones by
    continuation from the fastest of those, each step to a gait linked to the one before."""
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
    learned_top = max(bases)
    last = (bases[learned_top], *found[learned_top][:2], learned_top)
    base, e, p, v = last
    previous: tuple[np.ndarray, float] | None = None  # the gait before (x, the step to here)
    step = GRID
    while v + step <= top + 1e-9:
        target = round(v + step, 4)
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
    speeds = sorted(found)
    return GaitLibrary(
        speeds,
        [found[s][0].tolist() for s in speeds],
        [found[s][1].tolist() for s in speeds],
        [found[s][2].tolist() for s in speeds],
        learned_top,
    )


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
