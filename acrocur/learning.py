"""What the commands do, as library functions: start or resume a run, run one phase by hand,
ask a skill model for an action and simulate it.

Everything is checked before anything is written: a bad body, skill, budget or a run folder of
other settings fails with nothing on disk changed.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from acrocur import morphology as morphology_mod
from acrocur import replay as replay_mod
from acrocur import robust, run_folder, skill_model
from acrocur.action import Action
from acrocur.candidates import generalize_phase
from acrocur.curriculum import Curriculum
from acrocur.curriculum_plan import DEFAULT_PLAN, load_plan, parse_plan, plan_as_dicts, select
from acrocur.documents import INT64_MAX
from acrocur.experience_log import (
    ExperienceLog,
    check_files,
    read_batches,
    remove_leftovers,
)
from acrocur.mjcf import DEFAULT_TIMESTEP
from acrocur.morphology import Morphology
from acrocur.phases.achieve import Achieve
from acrocur.phases.explore import Explore
from acrocur.progress import Progress
from acrocur.run_folder import RunConfig, RunError
from acrocur.run_lock import LOCK_FILE, RunLock
from acrocur.run_models import trial_context
from acrocur.runner import Runner, make_runner
from acrocur.skills import make_skill, skill_class
from acrocur.stop_signals import StopOnSignals
from acrocur.trial import TrialSpec

DEFAULT_TRIALS = 20_000  # the paper: all skills in 20,000 trials
DEFAULT_SEED = 1


@dataclass(frozen=True)
class LearnResult:
    run_dir: Path
    trials: int
    wall_s: float
    trials_per_s: float  # trials simulated by this call per second of wall time
    models: dict[str, skill_model.Model | None]


def changed_versions(run_dir: Path) -> str | None:
    """What of the versions that shape trials differs from those ``run_dir`` started with
    (``run_folder.changed_versions``); None for a new run."""
    if not (Path(run_dir) / run_folder.RUN_TOML).is_file():
        return None
    return run_folder.changed_versions(run_folder.read(run_dir))


def plan_run(
    run_dir: Path,
    *,
    morphology: str | None,
    trials: int | None,
    skills: Sequence[str] | None,
    seed: int | None,
    timestep: float | None,
    curriculum: Path | None = None,
) -> tuple[RunConfig, list]:
    """Check a learn request against the body, the curriculum and an existing run folder."""
    run_dir = Path(run_dir)
    existing = run_folder.read(run_dir) if (run_dir / run_folder.RUN_TOML).exists() else None
    if (
        existing is None
        and run_dir.exists()
        and any(p.name != LOCK_FILE for p in run_dir.iterdir())
    ):
        raise RunError(
            f"{run_dir} exists and is not a run folder (no run.toml); name a new or empty folder"
        )
    if trials is not None and not 1 <= trials <= INT64_MAX:
        raise RunError(f"--trials must be in [1, {INT64_MAX}], got {trials}")
    lo, hi = run_folder.TIMESTEP_RANGE
    if timestep is not None and not (lo <= timestep <= hi):
        raise RunError(f"--timestep must be in [{lo}, {hi}] s, got {timestep}")
    if seed is not None and not (0 <= seed <= INT64_MAX):
        raise RunError(f"--seed must be in [0, {INT64_MAX}], got {seed}")
    if existing is not None:
        plan = _stored_plan(run_dir, existing, curriculum)
        morph = (
            morphology_mod.resolve(morphology)
            if morphology
            else run_folder.stored_morphology(existing)
        )
        rounds = run_folder.stored_rounds(existing)
        if trials is not None and trials < rounds[-1]:
            raise RunError(
                f"{run_dir} has a budget of {rounds[-1]} trials; a resume can raise it "
                f"(--trials N, N > {rounds[-1]}), not lower it to {trials}"
            )
        if trials is not None and trials > rounds[-1]:
            rounds = (*rounds, trials)
        config = RunConfig(
            morphology=morph,
            seed=seed if seed is not None else existing["seed"],
            timestep=timestep if timestep is not None else existing["timestep"],
            trials=rounds[-1],
            skills=tuple(skills) if skills else tuple(existing["skills"]),
            rounds=rounds,
            plan=tuple(plan_as_dicts(plan)),
            stored_id=existing["run_id"],
        )
        run_folder.check_compatible(existing, config, run_dir)
        # The skills fix how each round's trials are split, so a run continues only with the
        # ones it was started with.
        if list(config.skills) != list(existing["skills"]):
            raise RunError(
                f"{run_dir} was started with skills {','.join(existing['skills'])}; "
                f"it continues only with those, not {','.join(config.skills)}"
            )
    else:
        morph = morphology_mod.resolve(morphology or "C1")
        plan = load_plan(curriculum or DEFAULT_PLAN)
        config = RunConfig(
            morphology=morph,
            seed=seed if seed is not None else DEFAULT_SEED,
            timestep=timestep if timestep is not None else DEFAULT_TIMESTEP,
            trials=trials if trials is not None else DEFAULT_TRIALS,
            skills=tuple(e.name for e in select(plan, skills)),
            plan=tuple(plan_as_dicts(plan)),
        )
    firm = config.morphology.contact.timeconst
    if firm < 2 * config.timestep:
        # MuJoCo would take 2 × the time step instead, silently: a softer ground than asked
        raise RunError(
            f"{config.morphology.source or config.morphology.name}: field contact.timeconst "
            f"({firm} s) must be at least twice the time step ({config.timestep} s); raise it "
            f"or give a smaller --timestep"
        )
    entries = select(plan, config.skills)
    rounds, least = config.budget_rounds, 3 * len(entries)
    if len(rounds) == 1 and config.trials < least:
        raise RunError(
            f"--trials {config.trials} is too few for {len(entries)} skill(s); "
            f"give at least {least}"
        )
    if len(rounds) > 1 and rounds[-1] - rounds[-2] < least:
        raise RunError(
            f"--trials {rounds[-1]} raises the budget by {rounds[-1] - rounds[-2]}, too few "
            f"for {len(entries)} skill(s); raise it by at least {least}"
        )
    return config, entries


def _stored_plan(run_dir: Path, existing: dict, curriculum: Path | None) -> list:
    """The curriculum a run was started with: a resume follows it (its batches were drawn from
    it); another one given is refused. A run from before plans were kept: the one given."""
    stored = existing.get("curriculum")
    if not stored:
        return load_plan(curriculum or DEFAULT_PLAN)
    plan = parse_plan(stored, run_dir / run_folder.RUN_TOML)
    if curriculum is not None and load_plan(curriculum) != plan:
        raise RunError(
            f"{run_dir} was started with another curriculum than {curriculum} (see its "
            f"run.toml); it continues only with its own: leave out --curriculum"
        )
    return plan


def learn(
    run_dir: Path,
    config: RunConfig,
    entries: list,
    *,
    workers: int | None = None,
    progress: Progress | None = None,
    backend: str = "local",
    address: str | None = None,
    robust_requests: int = robust.REQUESTS,
) -> LearnResult:
    """Start or resume the curriculum in ``run_dir`` (already checked by :func:`plan_run`).

    One writer at a time (:class:`~acrocur.run_lock.RunLock`); a file in the tables that is
    not one of the run's batches stops it before anything is written; what a killed run left
    half-done is removed; Ctrl-C or SIGTERM ends it after the batch in flight
    (:class:`~acrocur.stop_signals.Interrupted`); a write that fails raises
    :class:`~acrocur.atomic_file.WriteError` with the trials before it whole.
    ``robust_requests``: what each learned skill's robust reliability is measured over (0:
    not measured)."""
    run_dir = Path(run_dir)
    check_files(run_dir)  # before the lock: a refused run is left exactly as it was
    with RunLock(run_dir), StopOnSignals() as stop:
        remove_leftovers(run_dir)
        before = run_folder.read(run_dir) if (run_dir / run_folder.RUN_TOML).exists() else {}
        sessions = [*before.get("sessions", []), run_folder.new_session()]
        run_folder.write(
            run_dir,
            config,
            created=before.get("created"),
            sessions=sessions,
            started_with=before.get("versions"),
        )
        progress = progress or Progress(config.trials, enabled=False)
        with _running(
            config.morphology,
            config.timestep,
            progress,
            workers=workers,
            backend=backend,
            address=address,
        ) as runner:
            curriculum = Curriculum(
                run_dir,
                config.morphology,
                _log(run_dir, config),
                runner,
                seed=config.seed,
                progress=progress,
                stop=stop,
                robust_requests=robust_requests,
            )
            models = curriculum.learn(entries, config.budget_rounds)
    return LearnResult(run_dir, curriculum.next_trial, progress.elapsed, progress.rate, models)


@contextmanager
def _running(
    morph: Morphology,
    timestep: float,
    progress: Progress,
    *,
    workers: int | None,
    backend: str = "local",
    address: str | None = None,
) -> Iterator[Runner]:
    """A runner for the duration of some work, closed (with the progress line) at its end."""
    runner = make_runner(morph, timestep, workers, backend=backend, address=address)
    try:
        yield runner
    finally:
        runner.close()
        progress.close()


def _log(run_dir: Path, config: RunConfig) -> ExperienceLog:
    return ExperienceLog(
        run_dir,
        run_id=config.run_id,
        morphology=config.morphology.name,
        digest=config.morphology.digest,
        seed=config.seed,
        timestep=config.timestep,
    )


def open_run(run_dir: Path) -> tuple[dict[str, Any], Morphology]:
    doc = run_folder.read(run_dir)
    return doc, run_folder.stored_morphology(doc)


def query(
    run_dir: Path,
    skill: str,
    request: dict[str, float],
    *,
    simulate: bool = False,
    motion: list | None = None,
) -> dict[str, Any]:
    """The action a skill model returns for a request; with ``simulate``, its outcome too, and
    the motion appended to ``motion`` where a list is given (for pictures)."""
    skill_class(skill)  # an unknown skill is named as such, before any file is read
    doc, morph = open_run(run_dir)
    model = skill_model.load(run_dir, skill)
    for param in model.answers:
        if param not in request:
            raise RunError(f"a {skill} query needs --{param}")
    for param, value in request.items():
        if param in model.params and not math.isfinite(value):
            raise RunError(f"--{param} must be a finite number, got {value}")
    # a free parameter (one that follows from the others) may be asked too: the nearest point
    # then weighs it, but the verified range does not hold it
    request = {k: request[k] for k in model.params if k in request}
    action = model.answer(request)
    answer: dict[str, Any] = {
        "skill": skill,
        "request": dict(request),
        "in_range": model.covers(request),
        # the range its answer holds: hop's actions answer the verified one (its performed
        # range runs on where the gaits' feedback holds the hops, performed_range.py)
        "range": (
            model.verified_range if isinstance(model, skill_model.ChainModel) else model.range
        ),
        **({"follows": list(model.free)} if model.free else {}),
        **({"performed": model.range} if getattr(model, "performed", None) else {}),
        "action": action.to_list(),
        # the initial conditions the action is run from: a learned approach (hop-flip, hop-roll)
        "approach": model.approach(request),
    }
    if simulate:
        the_skill = make_skill(skill, morph)
        spec = TrialSpec(
            -1,
            skill,
            "query",
            action,
            init=answer["approach"],
            request=dict(request),
            context=trial_context(run_dir, the_skill, the_skill.carried),
        )
        out, recorded = replay_mod.simulate(morph, doc["timestep"], spec, record=motion is not None)
        if motion is not None:
            motion.append(recorded)
        params = (*the_skill.init_params, *the_skill.task_params)
        answer["outcome"] = {
            "success": out.success,
            **{k: out.achieved[k] for k in params if k in out.achieved},
            "failure": out.failure,
            "landings": len(out.landings),
            "sim_time": out.sim_time,
        }
    return answer


def shown_params(request: dict[str, float], answer: dict[str, Any]) -> list[str]:
    """The parameters a query's outcome is shown in: those asked, then those that follow from
    them (``answer["follows"]``: a hop-flip's or hop-roll's height) and were not asked."""
    return [*request, *(k for k in answer.get("follows", ()) if k not in request)]


def query_chain(
    run_dir: Path, seed: int | None, *, simulate: bool = False, motion: list | None = None
) -> dict[str, Any]:
    """A random acrobatics chain drawn with ``seed`` from the run's skill models; with
    ``simulate``, its outcome too."""
    if seed is None:
        raise RunError("an acrobatics query needs --seed (which random chain to draw)")
    doc, morph = open_run(run_dir)
    skill = make_skill("acrobatics", morph)
    skill.bind(trial_context(run_dir, skill))
    context = trial_context(run_dir, skill, skill.carried)
    # the points the run's chains phase qualified and the pairs it dropped, where it has run
    # (phases/chains.py)
    learned = skill_model.model_path(run_dir, "acrobatics").is_file()
    chains = skill_model.load(run_dir, "acrobatics") if learned else None
    qualified = chains.qualified if chains else None
    avoid = set(chains.avoid) if chains else set()
    try:
        chain = skill.sample_chain(np.random.default_rng(seed), qualified=qualified, avoid=avoid)
    except ValueError as e:
        raise RunError(f"{run_dir}: {e}") from None
    answer: dict[str, Any] = {
        "skill": "acrobatics",
        "seed": seed,
        "chain": [
            {"skill": c["skill"], "request": c["request"], "approach": c["init"]}
            # the stored success whose action it is (a flip's blend has none)
            | ({"trial_id": c["trial_id"]} if "trial_id" in c else {})
            for c in chain
        ],
    }
    if simulate:
        spec = TrialSpec(
            -1,
            "acrobatics",
            "query",
            Action.from_list(chain[0]["action"]),
            context=context,
            chain=skill.chain_text(chain),
        )
        out, recorded = replay_mod.simulate(morph, doc["timestep"], spec, record=motion is not None)
        if motion is not None:
            motion.append(recorded)
        answer["outcome"] = {
            "success": out.success,
            "failure": out.failure,
            "landed": int(out.achieved.get("landed", 0)),
            "on_target": int(out.achieved.get("on_target", 0)),
            "landings": len(out.landings),
            "sim_time": out.sim_time,
        }
    return answer


PHASE_DEFAULT_TRIALS = {"achieve": 200, "explore": 1200, "generalize": 600}


def run_phase(
    run_dir: Path,
    skill_name: str,
    phase: str,
    *,
    trials: int | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
) -> str:
    """One phase of one skill on an existing run, continuing its log (the curriculum by hand).

    Achieve starts from the skill's seed action; explore from every success of the skill in the
    log; generalize from the log's candidates, and writes the model."""
    doc, morph = open_run(run_dir)
    skill = make_skill(skill_name, morph)
    if skill.model_kind == "chains":
        raise RunError(
            f"{skill_name} has no {phase} phase: its trials are random chains of the learned "
            f"skills, run by acrocur learn (or drawn one at a time: acrocur query {run_dir} "
            f"{skill_name} --seed N --simulate)"
        )
    with RunLock(run_dir), StopOnSignals() as stop:
        remove_leftovers(run_dir)
        run_folder.add_session(run_dir)
        skill.bind(trial_context(run_dir, skill))
        trials = trials or PHASE_DEFAULT_TRIALS[phase]
        batches = read_batches(run_dir, with_landings=False)
        pairs = [
            (s, o) for specs, outs in batches.values() for s, o in zip(specs, outs, strict=True)
        ]
        next_batch = max(batches, default=-1) + 1
        seed = (doc["seed"], next_batch, 1000 + ("achieve", "explore", "generalize").index(phase))
        p = _phase_by_hand(run_dir, skill, phase, pairs, seed=seed, trials=trials)
        config = RunConfig(
            morph,
            doc["seed"],
            doc["timestep"],
            doc["trials"],
            tuple(doc["skills"]),
            stored_id=doc["run_id"],
        )
        progress = progress or Progress(trials, enabled=False)
        with _running(morph, doc["timestep"], progress, workers=workers) as runner:
            curriculum = Curriculum(
                run_dir,
                morph,
                _log(run_dir, config),
                runner,
                seed=doc["seed"],
                progress=progress,
                replay=False,
                stop=stop,
            )
            curriculum.next_batch = next_batch
            curriculum.next_trial = max((s.trial_id for s, _ in pairs), default=-1) + 1
            progress.count_from(curriculum.next_trial)
            curriculum.drive(skill, p)
    summary = f"{skill_name} {phase}: {p.used} trials"
    if phase == "achieve":
        summary += f", {'a success' if p.successes else 'no success yet'}"
    elif phase == "explore":
        summary += f", {len(p.archive)} cells filled"
    elif p.model is not None:
        skill_model.save(run_dir, p.model)
        summary += f", verified range {p.model.range}, reliability {p.model.reliability}"
    return summary


def _phase_by_hand(run_dir: Path, skill, phase: str, pairs, *, seed, trials: int):
    """The phase, built from what the log holds; refused before any worker starts if the log
    holds too little for it."""
    if phase == "achieve":
        return Achieve(skill, seed=seed, budget=trials)
    if phase == "explore":
        successes = [(s, o) for s, o in pairs if s.skill == skill.name and o.success]
        if not successes:
            raise RunError(
                f"{run_dir} has no successful {skill.name} trial to explore "
                f"from; run acrocur achieve {run_dir} --skill {skill.name} first"
            )
        return Explore(skill, seed=seed, budget=trials, starts=successes)
    p = generalize_phase(skill, run_dir, seed=seed, budget=trials)
    if p.done:
        raise RunError(
            f"{run_dir} has too few successful {skill.name} trials to "
            f"generalize; run acrocur explore {run_dir} --skill {skill.name}"
        )
    return p
