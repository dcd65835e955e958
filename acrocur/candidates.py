"""What a skill's generalize phase is built from: the log's successes of its search phases
(achieve, explore), selected in SQL, as the candidates of a chain model or a nearest model."""

from __future__ import annotations

from pathlib import Path

from acrocur import skill_model
from acrocur.action import Action
from acrocur.experience_log import fetch
from acrocur.phases.base import Phase
from acrocur.phases.generalize import Candidate, Generalize
from acrocur.phases.generalize_nearest import Candidate as NearestCandidate
from acrocur.phases.generalize_nearest import GeneralizeNearest
from acrocur.run_models import trained_recovery_path
from acrocur.skills.base import Skill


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
    path = trained_recovery_path(run_dir, skill.name)
    if skill.name not in skill.recovery_skills or path is None:
        return 0
    return skill_model.read(path, kind="recovery").first_trial


def candidate_query(skill: Skill, since: int = 0) -> str:
    """The SQL that selects the experiences a skill's model may be built from: its successes
    in the search phases, from trial ``since`` on. (A flip's first successes recovered by the
    rule; an action that hopped on after the rule may fall after the R fitted later.)"""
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
