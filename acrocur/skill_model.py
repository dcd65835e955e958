"""Skill models: the compact I × T → A mapping a skill's generalize phase fits.

Two kinds: a :class:`ChainModel` (:mod:`acrocur.chain_model`), a chain of anchors along one task
parameter (hop, flip), and a :class:`NearestModel`, the stored success nearest the request over
several parameters, initial conditions included (hop-flip: speed, length, height). Both answer
``answer(request)`` with an action and say with ``covers(request)`` whether the request lies in
their verified range.

A model is written as JSON in ``RUN/models/SKILL.json`` with its provenance: the ids of the
anchor trials, the query that chose the candidates, and the verified range with the validation
trials behind it.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from acrocur.action import Action
from acrocur.atomic_file import write_text
from acrocur.chain_model import Anchor, ChainModel, ModelError, NoModel  # noqa: F401 (re-exported)
from acrocur.documents import bounded, read_json, shown
from acrocur.gaits import GaitLibrary
from acrocur.recovery import RecoveryModel

MODELS = "models"


# What each real start a point fell or went off target from (``point_qualification.py``) adds
# to its squared distance from a request, in scales squared: one fall weighs as much as one
# scale away
FELL_COST = 1.0


@dataclass(frozen=True)
class Point:
    values: tuple[float, ...]  # the parameters its trial had, in the model's ``params`` order
    action: Action
    trial_id: int
    fell: int = 0  # real starts it fell or went off target from (point_qualification.py)


@dataclass
class NearestModel:
    """The stored success nearest a request, in units of each parameter's ``scale``.

    A request gets exactly the action of one experience: with the archive dense enough that a
    request's nearest success lies within tolerance, it is right there by construction, and
    no blend can leave the manifold of successes (where a hop-flip's success is a thin sheet
    in a 15-dimensional action space, blending two of them mostly falls).

    It answers the initial conditions too (:meth:`approach`): the point's own, not the
    request's. A hop-roll's outcome changes so sharply with the hop speed before it that only a
    learned approach reproduces the learned motion; the speed then differs from the one asked by
    at most the distance to the nearest point (docs/decisions.md)."""

    skill: str
    params: tuple[str, ...]  # initial-condition parameters first, then the task parameters
    scales: dict[str, float]  # distance unit of each parameter, in its unit
    points: list[Point]
    verified: dict[str, tuple[float, float]] | None = None  # the box the validation supports
    reliability: float | None = None
    validation: dict[str, Any] = field(default_factory=dict)
    query: str = ""
    tolerance: dict[str, float] = field(default_factory=dict)
    init_params: tuple[str, ...] = ()  # those of ``params`` that are initial conditions
    # task parameters the model does not answer for: they follow from the others (a C1
    # hop-flip's or hop-roll's height from its length), so its verified box leaves them out
    free: tuple[str, ...] = ()
    robust: dict[str, Any] = field(default_factory=dict)  # robust.measure's, once measured
    # How its points were judged from real starts (``point_qualification.py``; each point's
    # falls in ``Point.fell``); empty before they are.
    qualified: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.params = tuple(self.params)
        self.init_params = tuple(self.init_params)
        self.free = tuple(self.free)
        self.points = sorted(self.points, key=lambda p: p.trial_id)
        self._x = np.array([p.values for p in self.points], dtype=float).reshape(
            len(self.points), len(self.params)
        )
        self._scale = np.array([self.scales[k] for k in self.params], dtype=float)
        self._fell = np.array([p.fell for p in self.points], dtype=float)

    @property
    def range(self) -> dict[str, list[float]] | None:
        return {k: list(v) for k, v in self.verified.items()} if self.verified else None

    @property
    def answers(self) -> tuple[str, ...]:
        """The parameters a request must give: all but the free ones."""
        return tuple(k for k in self.params if k not in self.free)

    def nearest(self, request: dict[str, float]) -> Point:
        """The point nearest in the task parameters among those whose initial conditions lie
        within one scale of the request's (the approach is the point's own, so only the task
        parameters' error is the outcome's); all points where none does. Parameters the
        request leaves out (a free one) count for nothing; each real start a point fell from
        counts as ``FELL_COST`` more (``point_qualification.py``)."""
        asked = [i for i, k in enumerate(self.params) if k in request]
        q = np.array([request[self.params[i]] for i in asked], dtype=float)
        d = (self._x[:, asked] - q) / self._scale[asked]
        is_init = np.array([self.params[i] in self.init_params for i in asked])
        d2 = (d[:, ~is_init] ** 2).sum(axis=1)
        near = (np.abs(d[:, is_init]) <= 1.0).all(axis=1)
        if not near.any():
            d2, near = (d**2).sum(axis=1), np.ones(len(d2), dtype=bool)
        d2 = d2 + FELL_COST * self._fell
        return self.points[int(np.where(near, d2, np.inf).argmin())]  # ties: the earliest trial

    def answer(self, request: dict[str, float]) -> Action:
        return self.nearest(request).action

    def judged(self, fell: dict[int, int], qualified: dict[str, Any]) -> NearestModel:
        """This model with its points judged from real starts: ``fell``, the starts each point
        (by trial id) fell from; ``qualified``, how they were judged. Its robust reliability
        is unmeasured."""
        points = [dataclasses.replace(p, fell=fell[p.trial_id]) for p in self.points]
        return dataclasses.replace(self, points=points, qualified=qualified, robust={})

    def unqualified(self) -> NearestModel:
        """This model as its generalize phase made it: every point's falls forgotten."""
        points = [dataclasses.replace(p, fell=0) for p in self.points]
        return dataclasses.replace(self, points=points, qualified={})

    def add(self, point: Point) -> None:
        """Take one more success (a later trial than every point's), before any is judged."""
        self.points.append(point)
        self.__post_init__()

    def approach(self, request: dict[str, float]) -> dict[str, float]:
        """The initial conditions to run the answer from: the nearest point's."""
        point = self.nearest(request)
        return {k: point.values[self.params.index(k)] for k in self.init_params}

    def answering(self, requests: int) -> set[int]:
        """Trial ids of the points that answer ``requests`` random requests in the verified box
        (drawn with a generator of seed 0): a box may be answered by points outside it."""
        rng = np.random.default_rng(0)
        return {
            self.nearest({k: rng.uniform(*self.verified[k]) for k in self.answers}).trial_id
            for _ in range(requests)
        }

    def covers(self, request: dict[str, float]) -> bool:
        return self.verified is not None and all(
            lo <= request[k] <= hi for k, (lo, hi) in self.verified.items()
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "nearest",
            "skill": self.skill,
            "params": list(self.params),
            "init_params": list(self.init_params),
            "free": list(self.free),
            "scales": self.scales,
            "range": self.range or {},
            "reliability": self.reliability,
            "tolerance": self.tolerance,
            "validation": self.validation,
            "robust": self.robust,
            "query": self.query,
            "trial_ids": [p.trial_id for p in self.points],
            "points": [
                {
                    "values": list(p.values),
                    "trial_id": p.trial_id,
                    "action": p.action.to_list(),
                    **({"fell": p.fell} if self.qualified else {}),
                }
                for p in self.points
            ],
            **({"qualified": self.qualified} if self.qualified else {}),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> NearestModel:
        rng = d.get("range") or None
        return cls(
            skill=d["skill"],
            params=tuple(d["params"]),
            scales=d["scales"],
            points=[
                Point(
                    tuple(p["values"]),
                    Action.from_list(p["action"]),
                    p["trial_id"],
                    int(p.get("fell", 0)),
                )
                for p in d["points"]
            ],
            verified={k: tuple(v) for k, v in rng.items()} if rng else None,
            reliability=d.get("reliability"),
            validation=d.get("validation", {}),
            query=d.get("query", ""),
            tolerance=d.get("tolerance", {}),
            init_params=tuple(d.get("init_params", ())),
            free=tuple(d.get("free", ())),
            robust=d.get("robust", {}),
            qualified=d.get("qualified", {}),
        )


@dataclass
class ChainReliability:
    """What the acrobatics skill learns: how reliably random chains of the skills succeed.

    It answers no request of its own (a chain is drawn from the chained skills' models); its
    "range" is empty and its reliability is the share of chains that succeeded, of those drawn
    after the phase dropped the points that made chains fail. ``qualified``: per chained skill,
    the trial ids of its points that qualified and were not dropped, the only ones its chains
    draw (None, or none of a hop-flip or hop-roll: they draw every point). ``avoid``: pairs of
    trial ids, a point and the one after it, that its chains do not draw one after the other."""

    skill: str
    skills: list[str]  # the skills its chains were drawn from
    reliability: float | None
    validation: dict[str, Any] = field(default_factory=dict)
    trial_ids: list[int] = field(default_factory=list)
    qualified: dict[str, list[int]] | None = None
    avoid: list[tuple[int, int]] = field(default_factory=list)
    params: tuple[str, ...] = ()
    range: dict[str, list[float]] = field(default_factory=dict)
    robust: dict[str, Any] = field(default_factory=dict)  # robust.measure's, once measured

    @property
    def verified(self) -> dict | None:
        return {} if self.reliability is not None else None

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "acrobatics",
            "skill": self.skill,
            "skills": self.skills,
            "range": {},
            "reliability": self.reliability,
            "validation": self.validation,
            "trial_ids": self.trial_ids,
            "qualified": self.qualified,
            "avoid": [list(pair) for pair in self.avoid],
            "robust": self.robust,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ChainReliability:
        return cls(
            d["skill"],
            d["skills"],
            d.get("reliability"),
            d.get("validation", {}),
            d["trial_ids"],
            d.get("qualified"),
            [tuple(pair) for pair in d.get("avoid", [])],
            robust=d.get("robust", {}),
        )


Model = ChainModel | NearestModel | ChainReliability


def model_from_dict(d: dict[str, Any]) -> Model:
    kinds = {
        "chain": ChainModel,
        "nearest": NearestModel,
        "acrobatics": ChainReliability,
        "recovery": RecoveryModel,
        "gaits": GaitLibrary,
    }
    kind = d.get("kind", "chain")
    if kind not in kinds:
        raise ModelError(f"unknown model kind {kind!r}")
    return kinds[kind].from_dict(d)


def model_path(run_dir: Path, skill: str) -> Path:
    return Path(run_dir) / MODELS / f"{skill}.json"


def save(run_dir: Path, model: Model, name: str | None = None) -> Path:
    """Write ``model`` whole as RUN/models/NAME.json (NAME: its skill by default)."""
    path = model_path(run_dir, name or model.skill)
    write_text(path, json.dumps(model.to_dict(), indent=1) + "\n")
    return path


def load(run_dir: Path, skill: str) -> Model:
    path = model_path(run_dir, skill)
    if not path.is_file():
        raise NoModel(
            f"no {skill} model in {run_dir} (learn the skill first: "
            f"acrocur learn {run_dir} --skills {skill})"
        )
    return read(path)


def read(path: Path, kind: str | None = None) -> Model:
    """The model in file ``path`` (of ``kind`` where given: "recovery"), checked; a
    :class:`ModelError` naming the file, and the fix, where it holds none."""
    return _parsed(path, kind)[1]


def read_document(path: Path, kind: str | None = None) -> dict[str, Any]:
    """A model file's JSON as written (what a trial's context carries), checked as :func:`read`
    checks it."""
    return _parsed(path, kind)[0]


def _parsed(path: Path, kind: str | None) -> tuple[dict[str, Any], Model]:
    fix = (
        f"restore it, or move it away and run acrocur learn {Path(path).parent.parent} "
        f"to fit it again from the log"
    )
    try:
        d = read_json(path, ModelError, "model file")
    except ModelError as e:
        raise ModelError(f"{e}; {fix}") from None
    try:
        if kind is not None and d.get("kind", "chain") != kind:
            raise ValueError(f"it holds a {d.get('kind', 'chain')!r} model, not a {kind!r} one")
        model = model_from_dict(d)
        _check(model)
    except KeyError as e:
        problem = f"field {e.args[0]!r} is missing"
    # (what a value of a wrong type raises as it is built: a file edited or damaged by hand)
    except (TypeError, ValueError, AttributeError, IndexError, OverflowError) as e:
        problem = (str(e).splitlines() or [type(e).__name__])[0]
    else:
        return d, model
    raise ModelError(f"{path}: not a model acrocur wrote ({problem}); {fix}")


def _check(model: Model) -> None:
    """Raise ValueError where a skill model's values are of types no fit writes, which a query
    or a report would trip on later. (A recovery and a gait library are checked as they are
    built.)"""
    if not isinstance(model, ChainModel | NearestModel | ChainReliability):
        return
    if not isinstance(model.skill, str):
        raise ValueError(f"skill must be a string, got {shown(model.skill)}")
    r = model.reliability
    if r is not None and not (_finite(r) and 0 <= r <= 1):
        raise ValueError(f"reliability must be null or a share in [0, 1], got {shown(r)}")
    for name in ("validation", "robust"):
        if not isinstance(getattr(model, name), dict):
            raise ValueError(f"{name} must be an object")
    ranges: dict = {}
    if isinstance(model, ChainModel):
        if not model.anchors or not all(_finite(a.s) for a in model.anchors):
            raise ValueError("anchors must be a list of anchors with finite numbers s")
        ranges = {model.param: model.verified} if model.verified is not None else {}
    elif isinstance(model, NearestModel):
        if not model.points:
            raise ValueError("points must hold at least one point")
        ranges = model.verified or {}
    for param, pair in ranges.items():
        ok = len(pair) == 2 and all(_finite(v) for v in pair) and pair[0] <= pair[1]
        if not ok:
            raise ValueError(f"range.{param} must be [lo, hi], finite numbers, got {list(pair)}")


def _finite(v: Any) -> bool:
    return bounded(v) is not None
