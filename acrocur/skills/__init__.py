"""The skills acrocur can learn, by name."""

from __future__ import annotations

from acrocur.morphology import Morphology
from acrocur.skills.acrobatics import Acrobatics
from acrocur.skills.base import Skill
from acrocur.skills.flip import Flip
from acrocur.skills.hop import Hop
from acrocur.skills.hop_flip import HopFlip
from acrocur.skills.hop_roll import HopRoll

SKILLS: dict[str, type[Skill]] = {
    cls.name: cls for cls in (Hop, Flip, HopFlip, HopRoll, Acrobatics)
}


class UnknownSkill(ValueError):
    pass


def skill_class(name: str) -> type[Skill]:
    try:
        return SKILLS[name]
    except KeyError:
        raise UnknownSkill(f"unknown skill {name!r}; known skills: {', '.join(SKILLS)}") from None


def make_skill(name: str, morph: Morphology) -> Skill:
    return skill_class(name)(morph)
