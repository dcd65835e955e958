"""The curriculum's upper level: which skills a run learns, in which order, and each one's share
of the trial budget, read from a ``[[skill]]``-table TOML file (``curriculum.toml`` by default)
and checked, every error naming the file and the entry."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from acrocur.documents import bounded, read_toml, shown
from acrocur.skills import SKILLS

DEFAULT_PLAN = Path(__file__).with_name("curriculum.toml")
# Shares are relative (renormalised over the skills a run learns); bounded so that their sum
# and each skill's trials stay finite numbers.
MAX_SHARE = 1e6
ENTRY_FIELDS = ("name", "uses", "share")  # of a [[skill]] table


class CurriculumError(ValueError):
    pass


@dataclass(frozen=True)
class SkillEntry:
    name: str
    uses: tuple[str, ...]
    share: float


def load_plan(path: Path = DEFAULT_PLAN) -> list[SkillEntry]:
    doc = read_toml(path, CurriculumError, "curriculum file")
    for key in doc:
        if key != "skill":
            raise CurriculumError(
                f"{path}: unknown field {key!r}; a curriculum holds [[skill]] tables only"
            )
    return parse_plan(doc.get("skill", []), path)


def plan_as_dicts(entries: Sequence[SkillEntry]) -> list[dict]:
    """The plan as ``[[skill]]`` tables, as a curriculum file and ``run.toml`` hold it."""
    return [{"name": e.name, "uses": list(e.uses), "share": e.share} for e in entries]


def parse_plan(tables: Any, path: Path | str) -> list[SkillEntry]:
    """The ``[[skill]]`` tables of a curriculum (``path``: where they came from, for errors)."""
    if not isinstance(tables, list):
        raise CurriculumError(
            f"{path}: skill must be [[skill]] tables (name, uses, share), got {shown(tables)}"
        )
    entries: list[SkillEntry] = []
    for i, raw in enumerate(tables):
        entries.append(_entry(raw, f"{path}: skill[{i}]", entries))
    if not entries:
        raise CurriculumError(f"{path}: no [[skill]] entries")
    return entries


def _entry(raw: Any, where: str, earlier: list[SkillEntry]) -> SkillEntry:
    """One [[skill]] table, after the ``earlier`` ones."""
    if not isinstance(raw, dict):
        raise CurriculumError(f"{where} must be a [[skill]] table (name, uses, share)")
    for key in raw:
        if key not in ENTRY_FIELDS:
            raise CurriculumError(f"{where}: unknown field {key!r} (known: name, uses, share)")
    name = raw.get("name")
    if not isinstance(name, str) or name not in SKILLS:
        raise CurriculumError(
            f"{where} names unknown skill {shown(name)}; known skills: {', '.join(SKILLS)}"
        )
    if name in {e.name for e in earlier}:
        raise CurriculumError(f"{where}: {name} is in the curriculum twice; keep one of them")
    share = bounded(raw.get("share"), MAX_SHARE)
    if share is None or share <= 0:
        raise CurriculumError(
            f"{where}.share must be a positive number (its part of the budget) of at most "
            f"{MAX_SHARE:g}, got {shown(raw.get('share'))}"
        )
    uses = raw.get("uses", [])
    if not isinstance(uses, list) or not all(isinstance(u, str) for u in uses):
        raise CurriculumError(f"{where}.uses must be a list of skill names, got {shown(uses)}")
    for used in uses:
        if used not in {e.name for e in earlier}:
            raise CurriculumError(f"{where} {name} uses {used!r}, which is not learned before it")
    missing = [n for n in SKILLS[name].needs if n not in uses]
    if missing:
        raise CurriculumError(
            f"{where} {name} needs {', '.join(missing)} (its trials call on them): add them "
            f"to its uses"
        )
    return SkillEntry(name, tuple(uses), share)


def select(plan: Sequence[SkillEntry], skills: Sequence[str] | None) -> list[SkillEntry]:
    """The plan's entries for the skills asked (all when None), in the plan's order."""
    if skills is None:
        return list(plan)
    known = {e.name for e in plan}
    for s in skills:
        if s not in known:
            raise CurriculumError(f"unknown skill {s!r}; known skills: {', '.join(known)}")
    chosen = [e for e in plan if e.name in skills]
    names = {e.name for e in chosen}
    for e in chosen:
        missing = [n for n in SKILLS[e.name].needs if n not in names]
        if missing:
            raise CurriculumError(
                f"{e.name} needs {', '.join(missing)} learned in the same run: "
                f"--skills {','.join([*missing, *[c.name for c in chosen]])}"
            )
    return chosen


def split_budget(entries: Sequence[SkillEntry], total: int) -> dict[str, int]:
    """Trials per skill: shares renormalised, rounded down, the remainder to the last skill."""
    weight = sum(e.share for e in entries)
    # (the epsilon: 20,000 × 0.1 / 1.0 is 1999.9999999999998 in floating point)
    out = {e.name: int(total * e.share / weight + 1e-9) for e in entries}
    out[entries[-1].name] += total - sum(out.values())
    return out
