"""The two-level curriculum: skills in order (a data file), and achieve → explore → generalize
inside each.

The driver asks the current phase for a batch, gives each trial its id, has the runner evaluate
the batch (or, resuming, takes the batch's outcomes from the log), writes it to the log, and
tells the phase. Trial ids and batch numbers count up through the run, so a seed fixes them.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from acrocur import gaits, recovery, robust, skill_model
from acrocur.action import Action
from acrocur.documents import bounded, read_json, read_toml, shown
from acrocur.experience_log import (
    ExperienceLog,
    as_dicts,
    connect,
    fetch,
    landing_state,
    read_batches,
)
from acrocur.morphology import Morphology
from acrocur.phases.achieve import Achieve
from acrocur.phases.base import Phase
from acrocur.phases.chains import Chains
from acrocur.phases.explore import Explore
from acrocur.phases.generalize import Candidate, Generalize
from acrocur.phases.generalize_nearest import Candidate as NearestCandidate
from acrocur.phases.generalize_nearest import GeneralizeNearest
from acrocur.physics import FigureState
from acrocur.run_models import fitted_recovery_path, gait_library, recovery_path, trial_context
from acrocur.runner import Runner
from acrocur.skills import SKILLS, make_skill
from acrocur.skills.base import Skill
from acrocur.skills.from_hop import PRE_HOPS
from acrocur.skills.sequence import FULL_TURN_SLACK
from acrocur.stop_signals import StopOnSignals
from acrocur.trial import TrialOutcome, TrialSpec

DEFAULT_PLAN = Path(__file__).with_name("curriculum.toml")
RECOVERY_FIT_SEED = 9  # the seed's last part for a recovery fit (phases use 0, 1, 2)
ROBUST_SEED = 8  # the seed's last part for the robust reliability's requests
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
                # other skills' landings. On C5 (seed 5) 1,652 of the hop-roll's 5,100 achieve
                # trials turned and landed and fell in their recovery hops; fitted so, its
                # first success came after 2,561 trials.
                until = int(search_budget * skill.refits_recovery_at)
                self.drive(skill, achieve, until=until, own_recovery=False)
                own = not achieve.done and self.fit_own_recovery(skill, index)
            self.drive(skill, achieve, own_recovery=own)
            achieve_used, starts = achieve.used, list(achieve.successes)
            if not starts:  # no success inside explore's grid: none to explore or generalize
                if refits and not own:
                    # Its own R is fitted all the same, where its trials turned and landed: the
                    # next skill that fits one starts from it (measured before the mid-achieve
                    # fit above: C5's flip found none, and its hop-roll found 1,026 successes
                    # with the R of those flips, 1 without).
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
        self.conclude(skill, generalize.model, seed(ROBUST_SEED))
        return generalize.model

    def conclude(self, skill: Skill, model: skill_model.Model, seed: tuple[int, ...]) -> None:
        """Save a skill's model, then measure its robust reliability (``robust.py``) where it
        has a verified range and keep it in the model. A resume finds it kept with the same
        model and measures nothing again."""
        path = skill_model.model_path(self.run_dir, skill.name)
        before = _kept_model(path)
        fitted = json.loads(json.dumps({**model.to_dict(), "robust": {}}))  # as on disk
        kept = before.get("robust") or {}
        if kept.get("requests") == self.robust_requests and {**before, "robust": {}} == fitted:
            model.robust = kept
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

    def fit_recovery(
        self,
        skill: Skill,
        index: int,
        landings: Sequence[tuple[int, FigureState]] | None = None,
        hops: int = recovery.FIT_HOPS,
        own: bool = False,
    ) -> bool:
        """Fit the recovery for ``skill``'s trials from ``landings`` (default: the landing
        states of the log's successes), to stand ``hops`` hops, once: a resumed run finds it in
        models/. ``own``: the one fitted mid-explore from the skill's own landings, which
        supersedes the one before it; that one, for a skill that fits its own, is the latest R
        fitted before it, taken as it is, where there is one. On the gait library of the run's
        hop model (built once, models/gaits.json). Simulation outside the trials, on the
        runner's workers. Whether there is one now (none: no gait to recover onto)."""
        path = recovery_path(self.run_dir, skill.name, own=own)
        if path.is_file():
            return True
        # The Rs fitted before this one: taken over, or where the search may start
        # (recovery.fit scores them)
        earlier = [
            p
            for n in self.plan[:index]
            for p in (recovery_path(self.run_dir, n), recovery_path(self.run_dir, n, own=True))
        ]
        if own:
            earlier.append(recovery_path(self.run_dir, skill.name))
        fitted = [skill_model.read(p, kind="recovery") for p in earlier if p.is_file()]
        if not own and skill.refits_recovery_at is not None and fitted:
            # A skill that fits its own R a quarter in takes the latest R fitted before it for
            # the trials until then: fitted now, its R would learn other skills' landings, as
            # that one did, and cost a minute (docs/decisions.md, "Hop-roll fits its own R").
            model = dataclasses.replace(fitted[-1], first_trial=self.next_trial)
            skill_model.save(self.run_dir, model, name=path.stem)
            return True
        hop = skill_model.load(self.run_dir, "hop")
        lo, hi = hop.verified
        try:
            library = gait_library(self.run_dir, self.morph, self.log.timestep, hop)
        except gaits.NoGait:
            # No gait to recover onto (C5, seed 1: hops verified to 0.49 m/s, none settles):
            # the skill's trials recover by the rule, as before any R is fitted.
            return False
        model = recovery.fit(
            self.runner,
            library,
            make_skill("hop", self.morph).space,
            (lo + hi) / 2,
            recovery_landings(self.run_dir) if landings is None else landings,
            seed=(self.seed, index, RECOVERY_FIT_SEED),
            starts=[m.transitions for m in fitted],
            hops=hops,
            progress=lambda g, n, s: self.progress(
                skill.name, f"recovery {g}/{n}", self.next_trial, self.successes
            ),
        )
        model.first_trial = self.next_trial
        skill_model.save(self.run_dir, model, name=path.stem)
        return True

    def fit_own_recovery(self, skill: Skill, index: int) -> bool:
        """Fit ``skill``'s own R from its full-turn landings so far, where there are
        ``recovery.MIN_FIT_LANDINGS`` of them, failed recoveries too, to stand the trial's own
        recovery hops: it is to recover what the R before let fall (docs/decisions.md: "Flip",
        and "Hop-roll fits its own R"). Only the trials before this point count, so a resumed
        run decides as the run it resumes did. Whether there were enough: whether its trials
        from here on recover with their own R (fitted now, or found on disk by a resume)."""
        landings = recovery_landings(self.run_dir, turned=skill.name, before=self.next_trial)
        if len(landings) < recovery.MIN_FIT_LANDINGS:
            return False
        return self.fit_recovery(skill, index, landings, hops=recovery.RECOVERY_HOPS, own=True)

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


def _kept_model(path: Path) -> dict[str, Any]:
    """The model file a skill's model is about to replace, as written; empty where there is
    none, or one that holds no model: it is fitted again (and its robust reliability measured)."""
    try:
        return read_json(path, skill_model.ModelError, "model file")
    except skill_model.ModelError:
        return {}


# The landing that ends a skill's own stage, per skill whose trials recover after it.
SKILL_LANDING = {"flip": 1, "hop-flip": PRE_HOPS + 1, "hop-roll": PRE_HOPS + 1}


def recovery_landings(
    run_dir: Path, turned: str | None = None, before: int | None = None
) -> list[tuple[int, FigureState]]:
    """Landing states the recovery is fitted from: where a successful flip, hop-flip or hop-roll
    of the search phases landed, ``recovery.STATES`` of them evenly over the log (by trial id):
    the landings the recovery before held for five hops, which this one is to hold for longer.
    Measured on C1 (seed 1, the whole curriculum): fitted on every landing after a full turn
    instead, failed recoveries too, the run found 2,796 hop-flip and 1,436 hop-roll successes
    against 2,075 and 2,535, and verified boxes that cover less of the paper's (hop-flip
    2.20-3.13 m long, hop-roll -0.10-0.52 m, against 1.63-2.27 and 0.83-1.50).

    With ``turned`` (a skill's name), that skill's landings after a full turn instead, the
    failed recoveries too: a skill's own R (flip, hop-roll), fitted to recover what the R
    before it did not. With ``before``, only the trials with a smaller id."""
    which = " OR ".join(
        f"(e.skill = '{name}' AND l.landing = {k})" for name, k in SKILL_LANDING.items()
    )
    if turned is None:
        kept = "e.success"
    else:
        kept = (
            f"e.skill = '{turned}' AND abs(abs(e.measures['turn']) - 2 * pi()) <= {FULL_TURN_SLACK}"
        )
    query = (
        "SELECT e.trial_id, l.* FROM experiences e JOIN landings l USING (trial_id) "
        f"WHERE e.phase IN ('achieve', 'explore') AND {kept} AND ({which}) "
        + ("" if before is None else f"AND e.trial_id < {int(before)} ")
        + "ORDER BY e.trial_id"
    )
    con = connect(run_dir)
    try:
        rows = as_dicts(con.execute(query))
    finally:
        con.close()
    if len(rows) > recovery.STATES:
        rows = [rows[i] for i in np.linspace(0, len(rows) - 1, recovery.STATES).astype(int)]
    return [(r["trial_id"], landing_state(r)) for r in rows]


def generalize_phase(skill: Skill, run_dir: Path, *, seed: tuple[int, ...], budget: int) -> Phase:
    """The generalize phase of the skill's model kind, with the log's candidates: those that
    recovered with the R its validation trials recover with, where it has one of its own."""
    query = candidate_query(skill, since=own_recovery_start(run_dir, skill))
    if skill.model_kind == "nearest":
        rows = fetch(run_dir, query)
        n = len(skill.init_params) + len(skill.task_params)
        candidates = [
            NearestCandidate(r[0], Action.from_list(r[1]), tuple(r[2 : 2 + n]), r[2 + n])
            for r in rows
        ]
        return GeneralizeNearest(
            skill, seed=seed, budget=budget, candidates=candidates, query=query
        )
    return Generalize(
        skill, seed=seed, budget=budget, candidates=load_candidates(run_dir, query), query=query
    )


def load_candidates(run_dir: Path, query: str) -> list[Candidate]:
    """The experiences a :func:`candidate_query` selects from the run's log."""
    rows = fetch(run_dir, query)
    return [
        Candidate(tid, Action.from_list(action), value, spread)
        for tid, action, value, spread in rows
    ]


def own_recovery_start(run_dir: Path, skill: Skill) -> int:
    """The first trial id that recovered with the latest R fitted for ``skill`` itself; 0 where
    it has none (its trials recover by the rule, or with another skill's R)."""
    path = fitted_recovery_path(run_dir, skill.name)
    if skill.name not in skill.recovery_skills or path is None:
        return 0
    return skill_model.read(path, kind="recovery").first_trial


def candidate_query(skill: Skill, since: int = 0) -> str:
    """The SQL that selects the experiences a skill's model may be built from: its successes
    in the search phases, from trial ``since`` on. (A flip's first successes recovered by the
    rule; an action that hopped on after the rule may fall after the R fitted later, and on
    C1 such anchors made the validation fail at 1.2–1.8 m.)"""
    since_sql = f"AND trial_id >= {since} " if since else ""
    if skill.model_kind == "nearest":
        columns = ", ".join([*(f"init_{k}" for k in skill.init_params), *skill.task_params])
        return (
            f"SELECT trial_id, action, {columns}, measures['spread'] AS spread "
            f"FROM experiences WHERE skill = '{skill.name}' AND success "
            f"AND phase IN ('achieve', 'explore') {since_sql}ORDER BY trial_id"
        )
    param = skill.task_params[0]
    lo, hi, _ = skill.explore_grid[param]
    return (
        f"SELECT trial_id, action, {param}, measures['spread'] AS spread "
        f"FROM experiences WHERE skill = '{skill.name}' AND success "
        f"AND phase IN ('achieve', 'explore') AND {param} >= {lo} AND {param} < {hi} "
        f"{since_sql}ORDER BY trial_id"
    )
