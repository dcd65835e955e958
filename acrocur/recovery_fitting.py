"""The recovery fits of a run: which landings a skill's recovery R is fitted from, and the fit
itself, once per skill (a resumed run finds it in models/), on the gait library of the run's
hop model. Simulation outside the trials, on the runner's workers."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from acrocur import gaits, recovery, skill_model
from acrocur.experience_log import as_dicts, connect, landing_state
from acrocur.morphology import Morphology
from acrocur.physics import FigureState
from acrocur.run_models import gait_library, recovery_path
from acrocur.runner import Runner
from acrocur.skills import make_skill
from acrocur.skills.base import Skill
from acrocur.skills.from_hop import PRE_HOPS
from acrocur.skills.sequence import FULL_TURN_SLACK

RECOVERY_FIT_SEED = 9  # the seed's last part for a recovery fit (phases use 0, 1, 2)


def fit(
    run_dir: Path,
    morph: Morphology,
    timestep: float,
    runner: Runner,
    skill: Skill,
    *,
    earlier_skills: Sequence[str],
    seed: tuple[int, int],
    first_trial: int,
    progress: Callable[[str], None],
    landings: Sequence[tuple[int, FigureState]] | None = None,
    hops: int = recovery.FIT_HOPS,
    own: bool = False,
) -> bool:
    """Fit the recovery for ``skill``'s trials from ``landings`` (default: the landing states of
    the log's successes) to stand ``hops`` hops, once. ``earlier_skills``: the plan's skills
    before it, whose Rs are taken over or start the search; ``seed``: (run seed, skill index);
    ``first_trial``: the first trial the R recovers. ``own``: the one fitted mid-search from
    the skill's own landings, which supersedes the one before it; that one, for a skill that
    fits its own, is an R fitted before it, taken as it is: the latest that is no other skill's
    own, else the latest. Whether there is one now (none: no gait to recover onto)."""
    path = recovery_path(run_dir, skill.name, own=own)
    if path.is_file():
        return True
    # The Rs fitted before this one, each with whether it is a skill's own: taken over, or
    # where the search may start (recovery.fit scores them)
    earlier = [
        (recovery_path(run_dir, n, own=mine), mine)
        for n in earlier_skills
        for mine in (False, True)
    ]
    if own:
        earlier.append((recovery_path(run_dir, skill.name), False))
    fitted = [(skill_model.read(p, kind="recovery"), mine) for p, mine in earlier if p.is_file()]
    if not own and skill.refits_recovery_at is not None and fitted:
        # A skill that fits its own R part-way takes an R fitted before it until then: fitted
        # now, its R would learn other skills' landings, as that one did. The latest that is no
        # other skill's own (where there is one): an own R learned that skill's landings alone.
        taken = [m for m, mine in fitted if not mine] or [m for m, _ in fitted]
        model = dataclasses.replace(taken[-1], first_trial=first_trial)
        skill_model.save(run_dir, model, name=path.stem)
        return True
    hop = skill_model.load(run_dir, "hop")
    lo, hi = hop.verified
    try:
        library = gait_library(run_dir, morph, timestep, hop)
    except gaits.NoGait:
        # No gait to recover onto: the skill's trials recover by the rule, as before any R.
        return False
    model = recovery.fit(
        runner,
        library,
        make_skill("hop", morph).space,
        (lo + hi) / 2,
        recovery_landings(run_dir) if landings is None else landings,
        seed=(*seed, RECOVERY_FIT_SEED),
        starts=[m.transitions for m, _ in fitted],
        hops=hops,
        progress=lambda g, n, s: progress(f"recovery {g}/{n}"),
    )
    model.first_trial = first_trial
    skill_model.save(run_dir, model, name=path.stem)
    return True


def fit_own(
    run_dir: Path, morph: Morphology, timestep: float, runner: Runner, skill: Skill, **kw
) -> bool:
    """Fit ``skill``'s own R from its full-turn landings before ``first_trial``, failed
    recoveries too, where there are ``recovery.MIN_FIT_LANDINGS`` of them, to stand the trial's
    own recovery hops: it is to recover what the R before let fall. Only earlier trials count,
    so a resumed run decides as the run it resumes did. Whether there were enough (its trials
    from here on recover with their own R). ``kw``: as :func:`fit`'s."""
    landings = recovery_landings(run_dir, turned=skill.name, before=kw["first_trial"])
    if len(landings) < recovery.MIN_FIT_LANDINGS:
        return False
    return fit(
        run_dir,
        morph,
        timestep,
        runner,
        skill,
        landings=landings,
        hops=recovery.RECOVERY_HOPS,
        own=True,
        **kw,
    )


# The landing that ends a skill's own stage, per skill whose trials recover after it.
SKILL_LANDING = {"flip": 1, "hop-flip": PRE_HOPS + 1, "hop-roll": PRE_HOPS + 1}


def recovery_landings(
    run_dir: Path, turned: str | None = None, before: int | None = None
) -> list[tuple[int, FigureState]]:
    """Landing states the recovery is fitted from: where a successful flip, hop-flip or hop-roll
    of the search phases landed, ``recovery.STATES`` of them evenly over the log (by trial id):
    the landings the recovery before held for five hops, which this one is to hold for longer.
    (Fitted on every full-turn landing instead, failed recoveries too, the search phases found
    fewer successes: docs/decisions.md.)

    With ``turned`` (a skill's name), that skill's landings after a full turn instead, the
    failed recoveries too: a skill's own R (flip, hop-flip, hop-roll), fitted to recover what
    the R before it did not. With ``before``, only the trials with a smaller id."""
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
