"""The skills acrocur can learn, by name, and the trials it can run (those and performs)."""

from __future__ import annotations

from acrocur.morphology import Morphology
from acrocur.skills.acrobatics import Acrobatics
from acrocur.skills.base import Skill
from acrocur.skills.flip import Flip
from acrocur.skills.from_hop import FromHop
from acrocur.skills.hop import Hop
from acrocur.skills.hop_flip import HopFlip
from acrocur.skills.hop_roll import HopRoll
from acrocur.skills.perform import Perform

SKILLS: dict[str, type[Skill]] = {
    cls.name: cls for cls in (Hop, Flip, HopFlip, HopRoll, Acrobatics)
}
# What a trial row's skill may name: a learned skill's trial, or a perform (not learned).
TRIAL_KINDS: dict[str, type[Skill]] = {**SKILLS, Perform.name: Perform}


class UnknownSkill(ValueError):
    pass


def skill_class(name: str) -> type[Skill]:
    try:
        return SKILLS[name]
    except KeyError:
        raise UnknownSkill(f"unknown skill {name!r}; known skills: {', '.join(SKILLS)}") from None


def from_hop_class(name: str) -> type[FromHop]:
    """The class of skill ``name``, one done from a hop (hop-flip, hop-roll); else UnknownSkill."""
    cls = skill_class(name)
    if not issubclass(cls, FromHop):
        done_from_hop = ", ".join(n for n, c in SKILLS.items() if issubclass(c, FromHop))
        raise UnknownSkill(f"the skill must be one done from a hop ({done_from_hop}), not {name!r}")
    return cls


def make_skill(name: str, morph: Morphology) -> Skill:
    return skill_class(name)(morph)


def make_trial_kind(name: str, morph: Morphology) -> Skill:
    """What runs a trial of skill ``name``: the skill, or a perform."""
    if name not in TRIAL_KINDS:
        raise UnknownSkill(f"unknown trial kind {name!r}; known: {', '.join(TRIAL_KINDS)}")
    return TRIAL_KINDS[name](morph)
