"""Hop gaits as fixed points of the one-hop map, each with a feedback gain (LQR).

A hop gait at speed v repeats one landing state e* with one action p*. Near it the one-hop map
(landing state to next landing state) is linear, e' − e* ≈ A (e − e*) + B (p − p*), with e the
landing state (leg pitch folded to ±π, hip angle, forward and vertical speed, pitch and hip
rates; rad, m/s, rad/s) and p the hop action's 8 parameters (s, rad, log N·m/rad). The discrete
LQR gain K of (A, B) gives the hop that pulls a landing back: p = p* − K (e − e*).

A run's :class:`GaitLibrary` holds gaits by speed, between which a gait at any speed is the
linear mix of the two around it; ``gait_search.build`` finds them and checks that they hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from acrocur.action import Action, Piece
from acrocur.mjcf import SITE_HEEL, SITE_TOE
from acrocur.physics import FigureState
from acrocur.simulator import Simulator

SOLE_SITES = (SITE_HEEL, SITE_TOE)
STATE_SCALE = np.array([0.05, 0.05, 0.1, 0.1, 0.5, 0.5])  # LQR: the deviations weighed alike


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


class NoGait(ValueError):
    """A hop model none of whose gaits settles, or solves to a fixed point, in its range."""
