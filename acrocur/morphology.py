"""Bodies: the acrobot's proportions, read from a TOML file and checked field by field.

A morphology file (``morphologies/c1.toml`` is the canonical one) has the sections of
:data:`SCHEMA`. Every field is required unless the schema gives it a default, unknown fields
are refused, and a bad value names the file and the field. The code names no body: C1–C5 are
just the files shipped in ``morphologies/``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from acrocur.documents import bounded, read_toml, shown

# s: the ground contacts' time constant (MuJoCo's solref) where a body file gives none. Firm, as
# the paper's ground: with MuJoCo's default of 0.02 s a fast landing sinks until the leg touches
# down (docs/morphologies.md, "The ground").
FIRM_GROUND = 0.002

# The largest value of each kind a body file may give: far beyond any real acrobot (C1: 0.6 m,
# 5 kg, 600 N·m), there so that a typo or an overflow (inf, 1e300, a 400-digit integer) is
# refused naming its field, before MuJoCo computes with it.
MAX_LENGTH = 100.0  # m: lengths, radii and the foot's offset
MAX_MASS = 1e4  # kg
MAX_TORQUE = 1e6  # N·m: the hip's torque limit, and the ankle's per rad and per rad/s
MAX_INERTIA = MAX_MASS * MAX_LENGTH**2  # kg·m²: the hip's armature
MAX_ANGLE = 2 * math.pi  # rad: either end of a joint's range, within a turn of upright
MAX_FRICTION = 100.0  # 1: real ground and feet lie below 2
MAX_TIMECONST = 1.0  # s: a contact softer than this is no ground to hop on


class MorphologyError(ValueError):
    """A body file or name that cannot be used; the message names the file and the field."""


@dataclass(frozen=True)
class Field:
    """One field of a body file: its unit, what it means, and the values it may take: of
    ``kind``, and at most ``most`` (in ``unit``) from zero."""

    unit: str
    doc: str
    most: float
    kind: str = "positive"  # positive | nonnegative | real | range
    default: float | None = None  # the value of a field left out; None: the field is required


# section -> field -> Field. Sections marked optional below may be left out whole.
SCHEMA: dict[str, dict[str, Field]] = {
    "leg": {
        "length": Field("m", "foot joint (ankle point) to hip", MAX_LENGTH),
        "mass": Field("kg", "mass of the leg link", MAX_MASS),
        "radius": Field("m", "capsule radius of the leg link", MAX_LENGTH),
    },
    "body": {
        "length": Field("m", "hip to the top of the body link", MAX_LENGTH),
        "mass": Field("kg", "mass of the body link", MAX_MASS),
        "radius": Field("m", "capsule radius of the body link", MAX_LENGTH),
    },
    "foot": {
        "length": Field("m", "heel to toe, the whole capsule", MAX_LENGTH),
        "mass": Field("kg", "mass of the foot", MAX_MASS),
        "radius": Field("m", "capsule radius of the foot", MAX_LENGTH),
        "offset": Field(
            "m", "forward shift of the foot's centre from the leg axis", MAX_LENGTH, "real"
        ),
    },
    "hip": {
        "range": Field(
            "rad",
            "hip angle limits [lo, hi]; positive leans the body forward",
            MAX_ANGLE,
            "range",
        ),
        "torque_limit": Field("N·m", "largest hip torque the motor can give", MAX_TORQUE),
        "armature": Field("kg·m²", "rotor inertia added to the hip", MAX_INERTIA, "nonnegative"),
    },
    "ankle": {
        "stiffness": Field("N·m/rad", "spring of the passive ankle", MAX_TORQUE),
        "damping": Field("N·m·s/rad", "damper of the passive ankle", MAX_TORQUE, "nonnegative"),
        "range": Field("rad", "ankle angle limits [lo, hi]", MAX_ANGLE, "range"),
    },
    "contact": {
        "friction": Field("1", "sliding friction coefficient with the ground", MAX_FRICTION),
        "timeconst": Field(
            "s",
            "time constant of the ground's contacts (MuJoCo solref); smaller is firmer",
            MAX_TIMECONST,
            default=FIRM_GROUND,
        ),
    },
}
OPTIONAL_SECTIONS = {"ankle"}
TOP_LEVEL = {"name": "short name of the body, e.g. C1", "description": "one line on the body"}


@dataclass(frozen=True)
class Link:
    length: float  # m
    mass: float  # kg
    radius: float  # m


@dataclass(frozen=True)
class Foot:
    length: float  # m, heel to toe
    mass: float  # kg
    radius: float  # m
    offset: float  # m, forward shift of the foot centre from the leg axis


@dataclass(frozen=True)
class Hip:
    range: tuple[float, float]  # rad
    torque_limit: float  # N·m
    armature: float  # kg·m²


@dataclass(frozen=True)
class Ankle:
    stiffness: float  # N·m/rad
    damping: float  # N·m·s/rad
    range: tuple[float, float]  # rad


@dataclass(frozen=True)
class Contact:
    friction: float
    timeconst: float = FIRM_GROUND  # s, the ground contacts' solref time constant


@dataclass(frozen=True)
class Morphology:
    """A body, as plain data. ``digest`` identifies its values, not its file's bytes."""

    name: str
    description: str
    leg: Link
    body: Link
    foot: Foot
    hip: Hip
    contact: Contact
    ankle: Ankle | None = None
    source: str = ""  # where it was read from; not part of the digest

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("source")
        if d["ankle"] is None:
            d.pop("ankle")
        return d

    @property
    def digest(self) -> str:
        canonical = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()[:16]

    @property
    def total_mass(self) -> float:
        """kg."""
        return self.leg.mass + self.body.mass + self.foot.mass


def shipped_dir() -> Path:
    """The folder of the shipped bodies: inside an installed wheel, or the repository's own."""
    packaged = Path(__file__).parent / "_morphologies"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parent.parent / "morphologies"


def search_dirs() -> list[Path]:
    """Folders searched for a body by name: ``$ACROCUR_MORPHOLOGIES`` (os.pathsep-separated),
    then the shipped ones."""
    extra = [Path(p) for p in os.environ.get("ACROCUR_MORPHOLOGIES", "").split(os.pathsep) if p]
    return [*extra, shipped_dir()]


def known_names() -> list[str]:
    """Names of the bodies found in :func:`search_dirs`, as written in their files."""
    names: dict[str, None] = {}
    for folder in search_dirs():
        for path in sorted(folder.glob("*.toml")):
            try:
                names[load_file(path).name] = None
            except MorphologyError:
                continue
    return list(names)


def resolve(name_or_path: str) -> Morphology:
    """A body by name (``C1``, case-insensitive) or by path to a TOML file."""
    candidate = Path(name_or_path)
    if candidate.suffix == ".toml" or os.sep in name_or_path or "/" in name_or_path:
        if not candidate.is_file():
            raise MorphologyError(f"body file {name_or_path} does not exist")
        return load_file(candidate)
    for folder in search_dirs():
        for path in sorted(folder.glob("*.toml")):
            if path.stem.lower() == name_or_path.lower():
                return load_file(path)
    known = ", ".join(known_names()) or "none"
    raise MorphologyError(
        f"unknown body {name_or_path!r}; known bodies: {known} (or give a .toml path)"
    )


def load_file(path: Path | str) -> Morphology:
    """Read and check one body file."""
    raw = read_toml(path, MorphologyError, "body file")
    return from_dict(raw, source=str(path))


def from_dict(raw: dict[str, Any], *, source: str = "<dict>") -> Morphology:
    """Check a parsed body file and build the :class:`Morphology`."""
    for key in raw:
        if key not in SCHEMA and key not in TOP_LEVEL:
            known = ", ".join([*TOP_LEVEL, *SCHEMA])
            raise MorphologyError(f"{source}: unknown field {key!r} (known: {known})")
    name = raw.get("name")
    if not isinstance(name, str) or not name.strip():
        raise MorphologyError(f"{source}: field 'name' is missing or not a string")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise MorphologyError(f"{source}: field 'description' must be a string")
    sections = {}
    for section, fields in SCHEMA.items():
        if section not in raw:
            if section in OPTIONAL_SECTIONS:
                continue
            raise MorphologyError(f"{source}: section [{section}] is missing")
        sections[section] = _check_section(raw[section], section, fields, source)
    _check_geometry(sections, source)
    return Morphology(
        name=name,
        description=description,
        leg=Link(**sections["leg"]),
        body=Link(**sections["body"]),
        foot=Foot(**sections["foot"]),
        hip=Hip(**sections["hip"]),
        contact=Contact(**sections["contact"]),
        ankle=Ankle(**sections["ankle"]) if "ankle" in sections else None,
        source=source,
    )


def _check_geometry(sections: dict[str, dict], source: str) -> None:
    """Values each fine alone but impossible together."""
    foot = sections["foot"]
    if foot["length"] <= 2 * foot["radius"]:
        raise MorphologyError(
            f"{source}: field foot.length ({foot['length']} m) must exceed "
            f"twice foot.radius ({foot['radius']} m)"
        )
    if abs(foot["offset"]) >= foot["length"] / 2:
        raise MorphologyError(
            f"{source}: field foot.offset ({foot['offset']} m) puts the leg "
            f"off the foot; keep it within ±foot.length/2"
        )
    lo, hi = sections["hip"]["range"]
    if not lo < 0 < hi:
        raise MorphologyError(f"{source}: field hip.range {[lo, hi]} must contain 0 (upright)")


def _check_section(values: Any, section: str, fields: dict[str, Field], source: str) -> dict:
    if not isinstance(values, dict):
        raise MorphologyError(f"{source}: [{section}] must be a table")
    for key in values:
        if key not in fields:
            known = ", ".join(fields)
            raise MorphologyError(f"{source}: unknown field {section}.{key} (known: {known})")
    checked = {}
    for key, spec in fields.items():
        where = f"{source}: field {section}.{key}"
        if key not in values:
            if spec.default is not None:
                checked[key] = spec.default
                continue
            raise MorphologyError(f"{where} is missing ({spec.unit}, {spec.doc})")
        checked[key] = _check_value(values[key], spec, where)
    return checked


def _check_value(value: Any, spec: Field, where: str) -> float | tuple[float, float]:
    if spec.kind == "range":
        ok = isinstance(value, list) and len(value) == 2 and all(_is_number(v) for v in value)
        if not ok:
            raise MorphologyError(f"{where} must be [lo, hi] in {spec.unit}, got {shown(value)}")
        lo, hi = (_within(v, spec, where) for v in value)
        if not lo < hi:
            raise MorphologyError(f"{where} must have lo < hi, got {value!r}")
        return (lo, hi)
    if not _is_number(value):
        unit = "" if spec.unit == "1" else f" in {spec.unit}"
        raise MorphologyError(f"{where} must be a number{unit}, got {shown(value)}")
    if spec.kind == "positive" and not value > 0:
        raise MorphologyError(f"{where} must be positive ({spec.unit}), got {shown(value)}")
    if spec.kind == "nonnegative" and value < 0:
        raise MorphologyError(f"{where} must not be negative ({spec.unit}), got {shown(value)}")
    return _within(value, spec, where)


def _within(value: int | float, spec: Field, where: str) -> float:
    """A number of the file as a float, refused beyond the field's bound (inf among them)."""
    checked = bounded(value, spec.most)
    if checked is None:
        within = "lie within ±" if spec.kind in ("real", "range") else "be at most "
        unit = "" if spec.unit == "1" else f" {spec.unit}"
        raise MorphologyError(
            f"{where} must {within}{spec.most:g}{unit}, beyond any real body; got {shown(value)}"
        )
    return checked


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and value == value
