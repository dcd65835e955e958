"""What a run folder's ``models/`` holds beside the skill models: the gait library, the fitted
recoveries, and the frozen context of models a trial carries.

    RUN/models/gaits.json                 the hop model's gaits with their feedback (gaits.py)
    RUN/models/recovery-SKILL.json        the R a skill's trials started with
    RUN/models/recovery-SKILL-own.json    the R fitted on its own landings mid-explore
    RUN/models/recovery-SKILL-met.json    that R with its cases, once the skill is learned
                                          (recovery_cases.py): what performs recover with
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from acrocur import gait_search, gaits
from acrocur.atomic_file import write_text
from acrocur.experience_log import model_text
from acrocur.morphology import Morphology
from acrocur.simulator import Simulator
from acrocur.skill_model import (
    ChainModel,
    ModelError,
    NoModel,
    load,
    model_path,
    read,
    read_document,
)
from acrocur.skills.base import Skill

GAITS = "gaits"  # RUN/models/gaits.json: the hop model's gait library (gaits.py)


def context_text(model) -> str:
    """A model as a trial's context carries it: what its answers depend on, not its robust
    reliability or hop's performed range, measured after it is fitted, which change no trial."""
    measured = ("robust", "performed")
    return model_text({k: v for k, v in model.to_dict().items() if k not in measured})


def gait_library(
    run_dir: Path, morph: Morphology, timestep: float, hop: ChainModel
) -> gaits.GaitLibrary:
    """The gaits of the run's ``hop`` model with their feedback gains, built on first use and
    kept in RUN/models/gaits.json."""
    path = model_path(run_dir, GAITS)
    if path.is_file():
        return read(path, kind="gaits")
    library = gait_search.build(Simulator(morph, timestep=timestep), hop)
    write_text(path, json.dumps(library.to_dict(), indent=1) + "\n")
    return library


def trial_context(
    run_dir: Path, skill: Skill, names: Sequence[str] | None = None, *, own_recovery: bool = True
) -> tuple[tuple[str, str], ...]:
    """The frozen models of the skills ``skill`` needs (or of ``names`` among them), read from
    the run's models, and the R fitted for each of its ``recovery_skills``: the latest, but for
    ``skill``'s own where not ``own_recovery`` (the one it had before its own, if any)."""
    context = []
    for name in skill.needs if names is None else names:
        try:
            model = load(run_dir, name)
        except NoModel:
            if name in skill.needs_any or name in skill.optional:
                continue
            raise ModelError(
                f"{skill.name} needs a learned {name} model in {run_dir}: learn {name} first "
                f"(acrocur learn {run_dir} --skills {name},{skill.name})"
            ) from None
        if model.verified is None:
            if name in skill.needs_any or name in skill.optional:
                continue  # one of them is enough (or none: optional); a chain draw
                # refuses where no hop-flip or hop-roll has one
            raise ModelError(f"{skill.name} needs {name}, whose model has no verified range")
        context.append((name, context_text(model)))
    for name in skill.recovery_skills:
        if name == skill.name and not own_recovery:
            path = recovery_path(run_dir, name)
            path = path if path.is_file() else None
        elif name == skill.name:
            # its own trials, a later round's too, recover as its search did, without cases
            path = trained_recovery_path(run_dir, name)
        else:
            path = fitted_recovery_path(run_dir, name)
        if path is not None:
            context.append((f"recovery-{name}", model_text(read_document(path, "recovery"))))
    return tuple(context)


def recovery_path(run_dir: Path, skill: str, *, own: bool = False, met: bool = False) -> Path:
    """RUN/models/recovery-SKILL.json: the R fitted for a skill's trials before it was learned;
    with ``own``, RUN/models/recovery-SKILL-own.json: the one fitted from its own landings, part
    way into its explore (flip, hop-roll), for the rest of its trials; with ``met``,
    RUN/models/recovery-SKILL-met.json: the latest of those with the learned skill's cases."""
    suffix = "-own" if own else "-met" if met else ""
    return model_path(run_dir, f"recovery-{skill}{suffix}")


def trained_recovery_path(run_dir: Path, skill: str) -> Path | None:
    """The latest R a skill's own trials recovered with: its own where it has one; None if
    none is."""
    for path in (recovery_path(run_dir, skill, own=True), recovery_path(run_dir, skill)):
        if path.is_file():
            return path
    return None


def fitted_recovery_path(run_dir: Path, skill: str) -> Path | None:
    """The R a sequence recovers from a skill with: the one with its cases where the skill is
    learned, else the latest its trials recovered with; None if none is fitted."""
    met = recovery_path(run_dir, skill, met=True)
    return met if met.is_file() else trained_recovery_path(run_dir, skill)
