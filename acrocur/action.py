"""Motor actions: piecewise-constant hip schedules, as plain data.

An action is N pieces (spec §4), each held for ``duration`` seconds: the PD drives the hip to
``theta`` with stiffness ``kp``. The last piece holds until the next landing, so its duration is
not used by the simulator; it is kept (as 0.0 by convention) so every piece has the same fields.
An action round-trips exactly through JSON and Parquet: Python's float repr is exact.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any


class ActionError(ValueError):
    """An action that cannot be used; the message names the piece and field."""


@dataclass(frozen=True)
class Piece:
    duration: float  # s
    theta: float  # rad, target hip angle (positive leans the body forward)
    kp: float  # N·m/rad, PD stiffness

    def to_dict(self) -> dict[str, float]:
        return {"duration": self.duration, "theta": self.theta, "kp": self.kp}


@dataclass(frozen=True)
class Action:
    pieces: tuple[Piece, ...]

    def __post_init__(self) -> None:
        if not self.pieces:
            raise ActionError("an action needs at least one piece")
        for i, p in enumerate(self.pieces):
            for name in ("duration", "theta", "kp"):
                v = getattr(p, name)
                if not isinstance(v, float) or not math.isfinite(v):
                    raise ActionError(f"piece {i}: {name} must be a finite float, got {v!r}")
            if p.duration < 0:
                raise ActionError(f"piece {i}: duration must not be negative, got {p.duration}")
            if p.kp < 0:
                raise ActionError(f"piece {i}: kp must not be negative, got {p.kp}")

    def to_list(self) -> list[dict[str, float]]:
        return [p.to_dict() for p in self.pieces]

    def to_json(self) -> str:
        return json.dumps(self.to_list())

    @classmethod
    def from_list(cls, pieces: Sequence[dict[str, Any]]) -> Action:
        out = []
        for i, p in enumerate(pieces):
            try:
                out.append(Piece(float(p["duration"]), float(p["theta"]), float(p["kp"])))
            except (KeyError, TypeError, ValueError) as e:
                raise ActionError(f"piece {i}: needs duration, theta, kp numbers ({e})") from None
        return cls(tuple(out))

    @classmethod
    def from_json(cls, text: str) -> Action:
        try:
            return cls.from_list(json.loads(text))
        except json.JSONDecodeError as e:
            raise ActionError(f"action is not valid JSON: {e}") from None

    @property
    def n(self) -> int:
        return len(self.pieces)


def interpolate(a: Action, b: Action, w: float) -> Action:
    """(1 − w)·a + w·b piece by piece; kp geometrically (a stiffness is a scale) where both
    are positive."""
    if a.n != b.n:
        raise ActionError(f"cannot interpolate actions of {a.n} and {b.n} pieces")
    if w == 0.0:
        return a
    if w == 1.0:
        return b
    return Action(
        tuple(
            Piece(
                duration=(1 - w) * p.duration + w * q.duration,
                theta=(1 - w) * p.theta + w * q.theta,
                kp=_mix_kp(p.kp, q.kp, w),
            )
            for p, q in zip(a.pieces, b.pieces, strict=True)
        )
    )


def _mix_kp(p: float, q: float, w: float) -> float:
    if p > 0 and q > 0:
        return math.exp((1 - w) * math.log(p) + w * math.log(q))
    return (1 - w) * p + w * q
