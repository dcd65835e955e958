"""The two-level curriculum's driver: the skills of the plan (``curriculum_plan``) in order,
and achieve → explore → generalize inside each.

The driver asks the current phase for a batch, gives each trial its id, has the runner evaluate
the batch (or, resuming, takes the batch's outcomes from the log), writes it to the log, and
tells the phase. Trial ids and batch numbers count up through the run, so a seed fixes them.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from acrocur import (
    performed_range,
    point_qualification,
    recovery_cases,
    recovery_fitting,
    robust,
    skill_model,
)
from acrocur.candidates import generalize_phase
from acrocur.curriculum_plan import CurriculumError, SkillEntry, split_budget
from acrocur.documents import read_json
from acrocur.experience_log import ExperienceLog, read_batches
from acrocur.morphology import Morphology
from acrocur.phases.achieve import Achieve
from acrocur.phases.base import Phase
from acrocur.phases.chains import Chains
from acrocur.phases.explore import Explore
from acrocur.run_models import recovery_path, trained_recovery_path, trial_context
from acrocur.runner import Runner
from acrocur.skill_model import NearestModel
from acrocur.skills import make_skill
from acrocur.skills.base import Skill
from acrocur.stop_signals import StopOnSignals
from acrocur.trial import TrialOutcome, TrialSpec

ROBUST_SEED = 8  # the seed's last part for the robust reliability's requests
CASES_SEED = 6  # the seed's last part for the recovery cases' requests and searches
QUALIFY_SEED = 7  # the seed's last part for the starts the points are qualified from
PERFORMED_SEED = 9  # the seed's last part for the speeds hop's performed range is verified at


ProgressFn = Callable[[str, str, int, int], None]  # skill, phase, trials done, successes


class Curriculum:
    """Runs (or resumes) the curriculum of one run folder."""

    def __init__(
        self,
        run_dir: Path,
        morph: Morphology,
        log: ExperienceLog,
        runner: Runner,
        *,
        seed: int,
        progress: ProgressFn | None = None,
        replay: bool = True,
        stop: StopOnSignals | None = None,
        robust_requests: int = robust.REQUESTS,
    ):
        """``robust_requests``: the random requests each skill's robust reliability is measured
        over once it is learned (``robust.py``); 0: none measured."""
        self.run_dir = Path(run_dir)
        self.robust_requests = robust_requests
        self.morph = morph
        self.log = log
        self.runner = runner
        self.seed = seed
        self.progress = progress or (lambda *a: None)
        # Batches already in the log, replayed through the phases instead of simulated.
        self.logged = read_batches(self.run_dir, with_landings=False) if replay else {}
        self.next_trial = 0
        self.next_batch = 0
        self.successes = 0
        # every success so far, per skill, in trial order: a later round explores from them
        self.found: dict[str, list[tuple[TrialSpec, TrialOutcome]]] = {}
        self.stop = stop or StopOnSignals()
        self.plan: list[str] = []  # the skills of the plan being learned, in order

    def learn(
        self, entries: Sequence[SkillEntry], rounds: Sequence[int]
    ) -> dict[str, skill_model.Model | None]:
        """Learn the skills in order, once per round; ``rounds``: the run's budget, cumulative
        (``[20000]``; ``[20000, 30000]`` after a resume raised it to 30,000). Each round splits
        its own trials over the skills by their shares. A later round goes on from what the
        log holds: explore starts from every success of the skill so far, and the model is
        generalized again over all of them."""
        models: dict[str, skill_model.Model | None] = {}
        self.plan = [entry.name for entry in entries]
        for r, (start, end) in enumerate(zip((0, *rounds), rounds, strict=False)):
            budgets = split_budget(entries, end - start)
            for index, entry in enumerate(entries):
                skill = make_skill(entry.name, self.morph)
                lacking = skill.lacking(
                    lambda n: getattr(models.get(n), "verified", None) is not None
                )
                if lacking:
                    # Its trials cannot run without those models: the skill is not attempted
                    # this round (its trials stay unspent), and the report says why.
                    models.setdefault(entry.name, None)
                    continue
                learned = self.learn_skill(skill, index, budgets[entry.name], round_=r)
                if learned is not None or entry.name not in models:
                    models[entry.name] = learned
        return models

    def learn_skill(
        self, skill: Skill, index: int, budget: int, *, round_: int = 0
    ) -> skill_model.Model | None:
        def seed(phase: int) -> tuple[int, ...]:
            # round 0 keeps the seeds a run had before rounds existed, so its rows stay
            return (self.seed, index, phase) if round_ == 0 else (self.seed, index, phase, round_)

        if skill.fits_recovery:
            self.fit_recovery(skill, index)
        skill.bind(trial_context(self.run_dir, skill))
        if skill.model_kind == "chains":
            chains = Chains(skill, seed=seed(0), budget=budget)
            self.drive(skill, chains)
            if chains.model is not None:
                self.conclude(skill, chains.model, seed(ROBUST_SEED))
            return chains.model
        generalize_budget = int(round(budget * skill.validation_share))
        search_budget = budget - generalize_budget
        found = self.found.setdefault(skill.name, [])
        achieve_used = 0
        # A skill that fits its own R mid-explore runs with the R it had before (none: the
        # rule) until then, on a resume too, where its own R is on disk already.
        refits = skill.refits_recovery_at is not None and round_ == 0
        own = not refits
        if round_ == 0 or not found:
            # Achieve may use the whole search budget: without a first success there is
            # nothing to explore. It stops at that success, mostly within a few dozen trials.
            achieve = Achieve(skill, seed=seed(0), budget=search_budget)
            if refits:
                # One still searching at that share of its budget fits its own R there, where
                # enough of its trials turned fully, for the rest: the R it has was fitted on
                # other skills' landings, and may let every one of its turns fall.
                until = int(search_budget * skill.refits_recovery_at)
                self.drive(skill, achieve, until=until, own_recovery=False)
                own = not achieve.done and self.fit_own_recovery(skill, index)
            self.drive(skill, achieve, own_recovery=own)
            achieve_used, starts = achieve.used, list(achieve.successes)
            if not starts:  # no success inside explore's grid: none to explore or generalize
                if refits and not own:
                    # Its own R is fitted all the same, where its trials turned and landed: the
                    # next skill that fits one starts from it.
                    self.fit_own_recovery(skill, index)
                return None
        else:
            starts = list(found)
        explore = Explore(skill, seed=seed(1), budget=search_budget - achieve_used, starts=starts)
        if refits and not own:
            # the first part with the R it had, then one fitted on its own landings for the rest
            until = int(explore.budget * skill.refits_recovery_at)
            self.drive(skill, explore, until=until, own_recovery=False)
            self.fit_own_recovery(skill, index)
        self.drive(skill, explore)
        generalize = generalize_phase(
            skill, self.run_dir, seed=seed(2), budget=budget - achieve_used - explore.used
        )
        self.drive(skill, generalize)
        if generalize.model is None:
            return None
        cases = (seed(CASES_SEED), recovery_cases.landings_for(budget))
        self.conclude(skill, generalize.model, seed(ROBUST_SEED), cases=cases)
        return generalize.model

    def conclude(
        self,
        skill: Skill,
        model: skill_model.Model,
        seed: tuple[int, ...],
        cases: tuple[tuple[int, ...], int] | None = None,
    ) -> None:
        """Save a skill's model, fit its recovery cases where it has a verified range and an R
        of its own (``fit_cases``; ``cases``: its seed and landings), qualify its points where
        it is a nearest model (``point_qualification.py``), verify the speeds performs hold
        where it is hop's (``performed_range.py``), then measure its robust
        reliability (``robust.py``) and keep it in the model. A resume finds them kept with
        the same model and does none of them again."""
        made = model
        held = _kept_model(skill_model.model_path(self.run_dir, skill.name))
        learned = cases is not None and made.verified is not None  # a skill's, with a range
        due = learned and self.cases_due(skill, made)
        if held is not None and _as_made(held) == _as_made(made) and not due:
            model = held  # qualified and measured as it was
            if model.robust.get("requests") != self.robust_requests:
                model.robust = {}
        else:
            # the points as generalize chose them: the recovery cases are fitted on them
            model.robust = {}
            skill_model.save(self.run_dir, model)
        if due:
            self.fit_cases(skill, model, *cases)
        if learned and _to_qualify(model):
            self.progress(skill.name, "qualify", self.next_trial, self.successes)
            qualified = point_qualification.qualify(
                self.run_dir, skill.name, self.runner, seed=(*seed[:-1], QUALIFY_SEED)
            )
            if qualified is not None:
                model = qualified
                skill_model.save(self.run_dir, model)
        if self.performed_due(skill, model):
            # the speeds performs hold, before the robust requests drawn in them
            self.progress(skill.name, "performed", self.next_trial, self.successes)
            at = (*seed[:-1], PERFORMED_SEED)
            model.performed = performed_range.verify(self.run_dir, self.runner, seed=at)
            model.robust = {}
            skill_model.save(self.run_dir, model)
        if model.robust or model.verified is None or not self.robust_requests:
            return
        self.progress(skill.name, "robust", self.next_trial, self.successes)
        measured = robust.measure(
            self.run_dir, skill.name, self.runner, seed=seed, n=self.robust_requests
        )
        if measured is not None:
            model.robust = measured
            skill_model.save(self.run_dir, model)

    def performed_due(self, skill: Skill, model: skill_model.Model) -> bool:
        """Whether ``model`` is hop's, with a verified range, and its performed range is still
        to verify where something draws in it: a later skill's starts, or a robust reliability.
        (It builds the gait library, which a run of hop alone measured by no one never needs.)"""
        if skill.name != "hop" or model.verified is None or model.performed:
            return False
        return bool(self.robust_requests) or any(name != "hop" for name in self.plan)

    def cases_due(self, skill: Skill, model: skill_model.Model) -> bool:
        """Whether a learned skill whose trials recover with an R fitted for it has no
        recovery cases fitted for ``model`` yet (RUN/models/recovery-SKILL-met.json names the
        model it was fitted for)."""
        path = recovery_path(self.run_dir, skill.name, met=True)
        if (
            skill.name not in skill.recovery_skills
            or trained_recovery_path(self.run_dir, skill.name) is None
        ):
            return False
        digest = recovery_cases.model_digest(model)
        return not (
            path.is_file()
            and skill_model.read(path, kind="recovery").cases_check.get("model") == digest
        )

    def fit_cases(
        self, skill: Skill, model: skill_model.Model, seed: tuple[int, ...], landings: int
    ) -> None:
        """Fit the recovery cases of a learned skill (``cases_due``) from ``landings`` requests
        of ``model``, the one on disk (``recovery_cases.py``)."""
        path = recovery_path(self.run_dir, skill.name, met=True)
        trained = trained_recovery_path(self.run_dir, skill.name)
        digest = recovery_cases.model_digest(model)
        self.progress(skill.name, "cases", self.next_trial, self.successes)
        met = recovery_cases.met_landings(
            self.run_dir, skill.name, self.runner, seed=seed, n=landings
        )
        fitted = recovery_cases.fit(
            self.runner,
            skill_model.read(trained, kind="recovery"),
            make_skill("hop", self.morph).space,
            met,
            seed=seed,
            progress=lambda done, total: self.progress(
                skill.name, f"cases {done}/{total}", self.next_trial, self.successes
            ),
        )
        fitted.cases_check["model"] = digest
        skill_model.save(self.run_dir, fitted, name=path.stem)

    def fit_recovery(self, skill: Skill, index: int) -> bool:
        """Fit the recovery for ``skill``'s trials (``recovery_fitting.fit``), once."""
        return self._fit(recovery_fitting.fit, skill, index)

    def fit_own_recovery(self, skill: Skill, index: int) -> bool:
        """Fit ``skill``'s own R from its landings so far, where there are enough
        (``recovery_fitting.fit_own``): whether its trials from here on recover with it."""
        return self._fit(recovery_fitting.fit_own, skill, index)

    def _fit(self, fit: Callable[..., bool], skill: Skill, index: int) -> bool:
        return fit(
            self.run_dir,
            self.morph,
            self.log.timestep,
            self.runner,
            skill,
            earlier_skills=self.plan[:index],
            seed=(self.seed, index),
            first_trial=self.next_trial,
            progress=lambda stage: self.progress(
                skill.name, stage, self.next_trial, self.successes
            ),
        )

    def drive(
        self, skill: Skill, phase: Phase, until: int | None = None, own_recovery: bool = True
    ) -> None:
        """Run ``phase`` to its end, or until it has used ``until`` trials (at a batch's end);
        its trials carry the skill's context, with the R fitted for it before its own one where
        not ``own_recovery``. The skill is bound to that context."""
        context = trial_context(self.run_dir, skill, skill.carried, own_recovery=own_recovery)
        skill.bind(context)
        while not phase.done and (until is None or phase.used < until):
            drafts = phase.ask(self.next_batch)
            if not drafts:
                break
            specs = [
                TrialSpec(
                    self.next_trial + i,
                    skill.name,
                    phase.name,
                    d.action,
                    batch=self.next_batch,
                    init=d.init,
                    request=d.request,
                    chain=d.chain,
                    context=context,
                )
                for i, d in enumerate(drafts)
            ]
            outcomes = self._evaluate(skill.name, specs)
            phase.tell(specs, outcomes)
            self.next_trial += len(specs)
            self.next_batch += 1
            self.successes += sum(o.success for o in outcomes)
            # (without their landings: explore reads what a trial achieved, and a long run's
            # landing states would fill the memory)
            found = self.found.setdefault(skill.name, [])
            found += [
                (s, dataclasses.replace(o, landings=(), landing_count=o.n_landings))
                for s, o in zip(specs, outcomes, strict=True)
                if o.success
            ]
            self.progress(skill.name, phase.name, self.next_trial, self.successes)
            self.stop.check(self.next_trial)  # a stop asked for ends the run here, whole

    def _evaluate(self, skill: str, specs: list[TrialSpec]) -> list[TrialOutcome]:
        logged = self.logged.pop(self.next_batch, None)
        if logged is not None:
            logged_specs, outcomes = logged
            if logged_specs != specs:
                raise CurriculumError(
                    f"batch {self.next_batch} in the log differs from what this run asks; "
                    f"the run was made by other code or settings"
                )
            return outcomes
        outcomes = self.runner.run(specs)
        self.log.append(self.next_batch, skill, specs, outcomes)
        return outcomes


def _kept_model(path: Path) -> skill_model.Model | None:
    """The model a skill's model is about to replace, as written; None where there is none,
    or one that holds no model: it is fitted again (and its robust reliability measured)."""
    try:
        return skill_model.model_from_dict(read_json(path, skill_model.ModelError, "model file"))
    except (skill_model.ModelError, KeyError, TypeError, ValueError):
        return None


def _as_made(model: skill_model.Model) -> dict[str, Any]:
    """A model as its phase made it, as on disk: without its robust reliability, its points'
    falls from real starts (``point_qualification.py``) or hop's performed range
    (``performed_range.py``)."""
    if isinstance(model, NearestModel):
        model = model.unqualified()
    made = {**model.to_dict(), "robust": {}}
    made.pop("performed", None)
    return json.loads(json.dumps(made))


def _to_qualify(model: skill_model.Model) -> bool:
    """Whether a model's points are still to be qualified: a nearest model's, once."""
    return isinstance(model, NearestModel) and not model.qualified
