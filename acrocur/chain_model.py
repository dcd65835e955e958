"""The one-parameter skill model: a chain of anchors along one task parameter (hop: speed; flip:
length), and the errors every skill model raises.

A :class:`ChainModel` is a chain of *anchors*, stored experiences ordered by the task parameter
they achieved (for hop: the steady speed). Between two neighbouring anchors a segment either
*blends* — the request gets the action interpolated between theirs (linearly in durations and
angles, geometrically in stiffness), weighted by where the request lies between the anchors'
parameters — or, where validation showed the blend leaves the manifold of successes, returns
the *nearest* anchor's action. At an anchor the model returns that trial's action exactly, so it
is right there by construction; the generalize phase picks anchors whose blends succeed.
"""

from __future__ import annotations

import bisect
import dataclasses
from dataclasses import dataclass, field
from typing import Any

from acrocur.action import Action, interpolate


class ModelError(ValueError):
    """A model that is not there, or a file that holds none; the message names it."""


class NoModel(ModelError):
    """No model file: the skill is not learned (yet). A file that holds no model is not this."""


@dataclass(frozen=True)
class Anchor:
    s: float  # the task parameter this anchor's trial achieved
    action: Action
    trial_id: int
    blend: bool = True  # whether the segment from this anchor to the next one blends


@dataclass
class ChainModel:
    skill: str
    param: str  # the task parameter the chain runs along, e.g. "speed"
    anchors: list[Anchor]
    verified: tuple[float, float] | None = None  # range the validation trials support
    reliability: float | None = None  # share of validation requests in range that succeeded
    validation: dict[str, Any] = field(default_factory=dict)
    query: str = ""  # the SQL that selected the candidate experiences
    tolerance: float = 0.0  # how close an achieved parameter had to come to count as success
    robust: dict[str, Any] = field(default_factory=dict)  # robust.measure's, once measured
    # hop's: the speeds performs reach and hop on from, as performed_range.verify found them
    performed: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.anchors = sorted(self.anchors, key=lambda a: a.s)
        self._s = [a.s for a in self.anchors]

    @property
    def params(self) -> tuple[str, ...]:
        return (self.param,)

    answers = params  # a request gives its one parameter
    free = ()  # and none follows from it (a class attribute: not a field of the model)

    @property
    def range(self) -> dict[str, list[float]] | None:
        """The range a perform may ask in: ``verified``, or hop's ``performed`` one where it
        was measured (``performed_range.py``: the speeds performs reach and hop on from, on
        the gaits' feedback faster than the model's own actions)."""
        if not self.verified:
            return None
        if "range" in self.performed:
            return {self.param: list(self.performed["range"])}
        return self.verified_range

    @property
    def verified_range(self) -> dict[str, list[float]] | None:
        """``verified`` as a range ({param: [lo, hi]}), the one the model's answers hold."""
        return {self.param: list(self.verified)} if self.verified else None

    def answer(self, request: dict[str, float]) -> Action:
        return self.action_for(request[self.param])

    def approach(self, request: dict[str, float]) -> dict[str, float]:
        """Initial conditions to run the answer from: none, a chain's skills start at rest."""
        return {}

    def covers(self, request: dict[str, float]) -> bool:
        return self.in_range(request[self.param])

    @property
    def span(self) -> tuple[float, float]:
        return (self._s[0], self._s[-1])

    def in_range(self, value: float) -> bool:
        return self.verified is not None and self.verified[0] <= value <= self.verified[1]

    def performs(self, value: float) -> bool:
        """Whether ``value`` lies in :attr:`range`, where a perform may ask for it."""
        if self.range is None:
            return False
        lo, hi = self.range[self.param]
        return lo <= value <= hi

    def action_for(self, value: float) -> Action:
        """The action for a requested parameter; outside the anchors' span, the nearest end's."""
        s = self._s
        if value <= s[0]:
            return self.anchors[0].action
        if value >= s[-1]:
            return self.anchors[-1].action
        i = bisect.bisect_right(s, value) - 1
        a, b = self.anchors[i], self.anchors[i + 1]
        w = (value - a.s) / (b.s - a.s)
        if not a.blend:
            return a.action if w < 0.5 else b.action
        return interpolate(a.action, b.action, w)

    def segment(self, value: float) -> int:
        """Index i of the anchors [i, i+1] around a value, clamped to the chain."""
        i = bisect.bisect_right(self._s, value) - 1
        return min(max(i, 0), len(self.anchors) - 2)

    def insert(self, anchor: Anchor) -> None:
        """Add an anchor; it splits a segment, and both halves keep that segment's mode."""
        i = bisect.bisect_left(self._s, anchor.s)
        if 0 < i <= len(self.anchors):
            anchor = dataclasses.replace(anchor, blend=self.anchors[i - 1].blend)
        self.anchors.insert(i, anchor)
        self._s.insert(i, anchor.s)

    def stop_blending(self, i: int) -> None:
        """Segment i returns its nearest anchor from now on."""
        self.anchors[i] = dataclasses.replace(self.anchors[i], blend=False)

    @property
    def blend_share(self) -> float:
        """Share of the chain's span whose segments blend."""
        a = self.anchors
        total = a[-1].s - a[0].s
        if total <= 0:
            return 0.0
        return sum(b.s - x.s for x, b in zip(a, a[1:], strict=False) if x.blend) / total

    # --- files ---------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "chain",
            "skill": self.skill,
            "param": self.param,
            "range": self.verified_range or {},
            **({"performed": self.performed} if self.performed else {}),
            "reliability": self.reliability,
            "tolerance": self.tolerance,
            "validation": self.validation,
            "query": self.query,
            "trial_ids": [a.trial_id for a in self.anchors],
            "blend_share": self.blend_share,
            "robust": self.robust,
            "anchors": [
                {"s": a.s, "trial_id": a.trial_id, "blend": a.blend, "action": a.action.to_list()}
                for a in self.anchors
            ],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ChainModel:
        rng = d.get("range", {}).get(d["param"])
        return cls(
            skill=d["skill"],
            param=d["param"],
            anchors=[
                Anchor(a["s"], Action.from_list(a["action"]), a["trial_id"], a.get("blend", True))
                for a in d["anchors"]
            ],
            verified=tuple(rng) if rng else None,
            reliability=d.get("reliability"),
            validation=d.get("validation", {}),
            query=d.get("query", ""),
            tolerance=d.get("tolerance", 0.0),
            robust=d.get("robust", {}),
            performed=d.get("performed", {}),
        )
