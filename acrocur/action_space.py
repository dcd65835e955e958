"""The search space of a skill's actions: bounds per field, and a unit-cube coordinate system.

Searches (CMA-ES, mutation) work in ``[0, 1]^d``: each free number of an action mapped through
its bounds, kp on a log scale since a stiffness matters by ratio. The last piece's duration is
not free (it holds until the next landing), so an N-piece action has ``3N − 1`` coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acrocur.action import Action, Piece


@dataclass(frozen=True)
class ActionSpace:
    n_pieces: int
    duration: tuple[float, float]  # s
    theta: tuple[float, float]  # rad
    kp: tuple[float, float]  # N·m/rad

    @property
    def dim(self) -> int:
        return 3 * self.n_pieces - 1

    def to_unit(self, action: Action) -> np.ndarray:
        """``(dim,)`` coordinates of an action, clipped into the cube."""
        if action.n != self.n_pieces:
            raise ValueError(f"action has {action.n} pieces, the space {self.n_pieces}")
        x = []
        for i, p in enumerate(action.pieces):
            if i < self.n_pieces - 1:
                x.append(_to01(p.duration, self.duration))
            x.append(_to01(p.theta, self.theta))
            x.append(_to01(math.log(max(p.kp, 1e-12)), _log(self.kp)))
        return np.clip(np.array(x), 0.0, 1.0)

    def from_unit(self, x: np.ndarray) -> Action:
        """The action at cube coordinates ``x`` ``(dim,)``, clipped into the cube first."""
        x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
        pieces, j = [], 0
        for i in range(self.n_pieces):
            if i < self.n_pieces - 1:
                duration = _from01(x[j], self.duration)
                j += 1
            else:
                duration = 0.0
            theta = _from01(x[j], self.theta)
            kp = math.exp(_from01(x[j + 1], _log(self.kp)))
            j += 2
            pieces.append(Piece(float(duration), float(theta), float(kp)))
        return Action(tuple(pieces))


def _log(bounds: tuple[float, float]) -> tuple[float, float]:
    return (math.log(bounds[0]), math.log(bounds[1]))


def _to01(v: float, bounds: tuple[float, float]) -> float:
    lo, hi = bounds
    return (v - lo) / (hi - lo)


def _from01(u: float, bounds: tuple[float, float]) -> float:
    lo, hi = bounds
    return lo + float(u) * (hi - lo)
