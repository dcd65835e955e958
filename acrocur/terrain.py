"""Terrain: flat ground with gaps (holes the figure must not land in) and obstacles (blocks it
must clear), as data.

A terrain file is TOML (``docs/terrain.md``): the finish line's x (``length``, m; the figure
starts hopping at x = 0), then ``[[gap]]`` tables (``start``, ``width``, m) and ``[[obstacle]]``
tables (``start``, ``width``, ``height``, m). Unknown fields are refused, and a bad value names
the file and the field. Features lie between ``CLEAR_START`` and the finish, and do not overlap.
:func:`generate` draws a random terrain from a seed and a difficulty, sized to what a run's
jumps reach (``Reach``). The scene is built by ``mjcf.build_spec``: each obstacle a block on
the ground, each gap drawn as a pit ``PIT_DEPTH`` deep in the plane the skills were learned on.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from acrocur.documents import INT64_MAX, bounded, read_toml, shown, whole

CLEAR_START = 2.0  # m of flat ground after the start before any feature
PIT_DEPTH = 0.5  # m: how deep a gap's pit is drawn, below the ground
# m: the bound of a terrain file's numbers, beyond any course (a traversal ends after
# traverse.MAX_HOPS landings, some 300 m); there to refuse inf, 1e300 or a 400-digit integer
MAX_DISTANCE = 10_000.0


class TerrainError(ValueError):
    """A terrain file or request that cannot be used; the message names the bad thing."""


@dataclass(frozen=True)
class Gap:
    start: float  # m, near edge
    width: float  # m

    @property
    def end(self) -> float:
        return self.start + self.width


@dataclass(frozen=True)
class Obstacle:
    start: float  # m, near face
    width: float  # m
    height: float  # m above the ground

    @property
    def end(self) -> float:
        return self.start + self.width


@dataclass(frozen=True)
class Terrain:
    name: str
    length: float  # m: the finish line
    gaps: tuple[Gap, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()
    # how a generated terrain was drawn (None for a file's)
    seed: int | None = None
    difficulty: str | None = None

    @property
    def features(self) -> list[Gap | Obstacle]:
        """Gaps and obstacles by their near edge."""
        return sorted([*self.gaps, *self.obstacles], key=lambda f: f.start)

    def free(self, x0: float, x1: float) -> bool:
        """Whether the ground from x0 to x1 (m) is solid and flat: no gap, no obstacle."""
        return not any(f.start < x1 and x0 < f.end for f in self.features)

    def feature_at(self, x: float, margin: float = 0.0) -> str | None:
        """The feature at x (m), within ``margin``, named as a report says it ("gap 2 at
        7.00-8.20 m"); None on free ground."""
        for f in self.features:
            if f.start - margin <= x <= f.end + margin:
                return self.label(f)
        return None

    def label(self, f: Gap | Obstacle) -> str:
        """A feature named by its kind, its number among those (from 1) and where it lies."""
        kind, items = ("gap", self.gaps) if isinstance(f, Gap) else ("obstacle", self.obstacles)
        return f"{kind} {items.index(f) + 1} at {f.start:.2f}-{f.end:.2f} m"

    def counted(self) -> str:
        """Its features counted, as a sentence says them: "1 gap, 2 obstacles"."""
        g, o = len(self.gaps), len(self.obstacles)
        return f"{g} gap{'' if g == 1 else 's'}, {o} obstacle{'' if o == 1 else 's'}"

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"name": self.name, "length": self.length}
        if self.seed is not None:
            d["seed"], d["difficulty"] = self.seed, self.difficulty
        d["gap"] = [{"start": g.start, "width": g.width} for g in self.gaps]
        d["obstacle"] = [
            {"start": o.start, "width": o.width, "height": o.height} for o in self.obstacles
        ]
        return d

    def to_toml(self) -> str:
        lines = [f"name = {_quoted(self.name)}", f"length = {self.length!r}  # m"]
        if self.seed is not None:
            lines += [f"seed = {self.seed}", f"difficulty = {_quoted(self.difficulty or '')}"]
        for g in self.gaps:
            lines += ["", "[[gap]]", f"start = {g.start!r}", f"width = {g.width!r}"]
        for o in self.obstacles:
            lines += [
                "",
                "[[obstacle]]",
                f"start = {o.start!r}",
                f"width = {o.width!r}",
                f"height = {o.height!r}",
            ]
        return "\n".join(lines) + "\n"


def _quoted(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


# --- reading ---------------------------------------------------------------------------------
_TOP = {"name", "length", "seed", "difficulty", "gap", "obstacle"}
_FIELDS = {"gap": ("start", "width"), "obstacle": ("start", "width", "height")}


def load(path: Path | str) -> Terrain:
    """The terrain of a TOML file, checked field by field."""
    doc = read_toml(path, TerrainError, "terrain file")
    return from_dict(doc, where=str(path))


def from_dict(doc: dict[str, Any], *, where: str = "terrain") -> Terrain:
    unknown = sorted(set(doc) - _TOP)
    if unknown:
        raise TerrainError(f"{where}: unknown field {unknown[0]!r} (fields: {sorted(_TOP)})")
    name = doc.get("name", Path(where).stem)
    if not isinstance(name, str):
        raise TerrainError(f"{where}: name must be a string")
    if "length" not in doc:
        raise TerrainError(f"{where}: length (m, the finish line's x) is missing")
    length = _number(doc["length"], f"{where}: length")
    if length <= CLEAR_START:
        raise TerrainError(f"{where}: length must be more than {CLEAR_START} m, got {length}")
    items: dict[str, list] = {}
    for kind, names in _FIELDS.items():
        entries = doc.get(kind, [])
        if not isinstance(entries, list):
            raise TerrainError(f"{where}: {kind} must be a list of [[{kind}]] tables")
        items[kind] = []
        for i, entry in enumerate(entries, start=1):
            label = f"{where}: {kind} {i}"
            if not isinstance(entry, dict):
                raise TerrainError(f"{label}: must be a table with {', '.join(names)}")
            extra = sorted(set(entry) - set(names))
            if extra:
                raise TerrainError(f"{label}: unknown field {extra[0]!r} (fields: {list(names)})")
            values = {}
            for n in names:
                if n not in entry:
                    raise TerrainError(f"{label}: {n} (m) is missing")
                values[n] = _number(entry[n], f"{label}: {n}")
                if n != "start" and values[n] <= 0:
                    raise TerrainError(f"{label}: {n} must be positive, got {values[n]}")
            items[kind].append(values)
    seed, difficulty = _drawn(doc, where)
    gaps = tuple(Gap(**v) for v in items["gap"])
    obstacles = tuple(Obstacle(**v) for v in items["obstacle"])
    terrain = Terrain(
        name,
        length,
        gaps,
        obstacles,
        seed=seed,
        difficulty=difficulty,
    )
    _check_layout(terrain, where)
    return terrain


def _drawn(doc: dict[str, Any], where: str) -> tuple[int | None, str | None]:
    """The seed and difficulty a drawn terrain's file keeps (None in a hand-made one's). The
    seed goes into the traversal's row, an int64."""
    seed, difficulty = doc.get("seed"), doc.get("difficulty")
    if seed is not None and not (whole(seed) and 0 <= seed <= INT64_MAX):
        raise TerrainError(f"{where}: seed must be a whole number in [0, 2^63), got {shown(seed)}")
    if difficulty is not None and not isinstance(difficulty, str):
        raise TerrainError(f"{where}: difficulty must be a string, got {shown(difficulty)}")
    return seed, difficulty


def _number(v: Any, label: str) -> float:
    number = bounded(v, MAX_DISTANCE)
    if number is None:
        raise TerrainError(
            f"{label} must be a finite number (m) within ±{MAX_DISTANCE:g}, got {shown(v)}"
        )
    return number


def _check_layout(t: Terrain, where: str) -> None:
    before = None
    for f in t.features:
        name = t.label(f)
        if f.start < CLEAR_START or f.end > t.length:
            raise TerrainError(
                f"{where}: {name} must lie between {CLEAR_START} m and the finish ({t.length} m)"
            )
        if before is not None and f.start < before.end:
            raise TerrainError(f"{where}: {name} overlaps the feature before it")
        before = f


# --- generating ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Reach:
    """What a run's jumps can cross, from their measured motions (``traverse.runways``): the
    widest gap (m) and the highest obstacle (m, over ``obstacle_width``) any one clears."""

    gap: float
    obstacle: float
    obstacle_width: float = 0.2
    # m of ground a jump needs before the next feature: its run-up and its recovery hops
    spacing: float = 8.0


@dataclass(frozen=True)
class Difficulty:
    """How a difficulty draws a terrain: how many features, each a gap with probability
    ``gaps``, sized up to these shares of the run's ``Reach``, the free ground between them
    at least ``spacing`` shares of the reach's spacing."""

    features: tuple[int, int]  # fewest, most
    gap_share: tuple[float, float]  # of Reach.gap
    obstacle_share: tuple[float, float]  # of Reach.obstacle
    spacing: float  # of Reach.spacing, at least
    gaps: float = 0.5
    extra: tuple[float, float] = (0.0, 6.0)  # m of free ground added at random to each spacing


DIFFICULTY: dict[str, Difficulty] = {
    "easy": Difficulty((1, 2), (0.2, 0.5), (0.2, 0.5), 1.5),
    "medium": Difficulty((2, 3), (0.3, 1.0), (0.3, 1.0), 1.2),
    "hard": Difficulty((4, 5), (0.6, 1.0), (0.6, 1.0), 1.0, extra=(0.0, 2.0)),
}
DIFFICULTIES = tuple(DIFFICULTY)  # easiest first; a seed draws each its own terrain


def generate(seed: int, difficulty: str, reach: Reach) -> Terrain:
    """A random terrain: features drawn by ``difficulty`` (``DIFFICULTY``) from ``seed``."""
    if difficulty not in DIFFICULTY:
        raise TerrainError(
            f"difficulty must be one of {', '.join(DIFFICULTIES)}, got {difficulty!r}"
        )
    if reach.gap <= 0 and reach.obstacle <= 0:
        raise TerrainError(
            "the run's jumps clear neither a gap nor an obstacle: no terrain to draw"
        )
    spec = DIFFICULTY[difficulty]
    rng = np.random.default_rng([seed, DIFFICULTIES.index(difficulty)])
    n = int(rng.integers(spec.features[0], spec.features[1] + 1))
    x = CLEAR_START + reach.spacing * spec.spacing / 2  # the first run-up
    gaps: list[Gap] = []
    obstacles: list[Obstacle] = []
    for _ in range(n):
        x += float(rng.uniform(*spec.extra))
        is_gap = reach.obstacle <= 0 or (reach.gap > 0 and rng.random() < spec.gaps)
        if is_gap:
            width = round(reach.gap * float(rng.uniform(*spec.gap_share)), 2)
            gaps.append(Gap(round(x, 2), width))
        else:
            height = round(reach.obstacle * float(rng.uniform(*spec.obstacle_share)), 2)
            width = reach.obstacle_width
            obstacles.append(Obstacle(round(x, 2), width, max(0.01, height)))
        x += width + reach.spacing * spec.spacing
    return Terrain(
        f"{difficulty}-{seed}",
        round(x + 2.0, 2),
        tuple(gaps),
        tuple(obstacles),
        seed=seed,
        difficulty=difficulty,
    )
