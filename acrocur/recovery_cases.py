"""A learned skill's recovery cases: the landings its model makes from the starts a sequence
gives, each with the transition hops found to recover it (``recovery.Case``).

The landings of a skill's search trials, all from one gait's fixed landing, are not the ones a
sequence meets: from hops at other speeds the same request lands elsewhere, and one pair of
transition hops recovers only some of them. Once a skill is learned, requests drawn as its
robust reliability draws them (``robust.draw``, from a seed of their own; ``landings_for`` its
budget) are performed to their landing. On every ``CHECK_EVERY``-th landing the cases are
checked; on each other one a CMA-ES, from the R's transitions, looks for transition hops that
stand ``HOPS`` hops and end upright, from the landing and from ``NEARBY`` landings about it
(``NEARBY_SCALE``): a landing a sequence meets is never exactly a case's, and hops that stand
from one landing alone fall from a third of those a fifth of a scale away. The solved landings
are the cases, kept where they recover more of the checked landings than the R's transitions
alone (docs/decisions.md, "Recovery cases").
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from acrocur import gaits, robust
from acrocur.action import Action
from acrocur.action_space import ActionSpace
from acrocur.phases import cmaes
from acrocur.physics import FigureState
from acrocur.recovery import RECOVERY_HOPS, TRANSITIONS, Case, RecoveryModel
from acrocur.run_models import context_text
from acrocur.skills.sequence import FULL_TURN_SLACK, UPRIGHT

LANDINGS = 600  # requests performed to their landing, at most
TRIALS_PER_LANDING = 3  # of the skill's budget: a small run fits few cases, and fast
CHECK_EVERY = 4  # every 4th landing checks the cases rather than making one
HOPS = 8  # hops after the landing a case's transitions must stand, ending upright
GENERATIONS = 15
POPSIZE = 10
SIGMA = 0.15  # unit-cube step of a case's CMA-ES
NEARBY = 8  # landings about a case's that its transitions are solved to stand from too
NEARBY_SCALE = 0.2  # their offset on each axis of the landing vector, in LQR scales (σ)
PROGRESS_EVERY = 60  # landings searched between progress lines


def model_digest(model) -> str:
    """A short digest of a skill model as its answers depend on it (not its robust
    reliability): the cases fitted for it name it, so a later round's model fits its own."""
    return hashlib.sha256(context_text(model).encode()).hexdigest()[:16]


def landings_for(budget: int) -> int:
    """Requests a skill of ``budget`` trials fits its cases from."""
    return min(LANDINGS, budget // TRIALS_PER_LANDING)


def met_landings(
    run_dir: Path, skill: str, runner, *, seed: tuple[int, ...], n: int = LANDINGS
) -> list[FigureState]:
    """The full-turn landings of ``n`` random requests of ``skill``
    (``robust.request_specs``), each performed from its start to the skill's landing on
    ``runner``."""
    drawn = robust.request_specs(run_dir, skill, seed=seed, n=n, phase="cases", last_hops=0)
    if drawn is None:
        return []
    _, specs = drawn
    landings = []
    for outcome in runner.run(specs):
        if not outcome.success or not outcome.landings:
            continue
        before = outcome.landings[-2].state.pitch if len(outcome.landings) > 1 else 0.0
        land = outcome.landings[-1].state
        if abs(abs(land.pitch - before) - 2 * math.pi) <= FULL_TURN_SLACK:
            landings.append(land)
    return landings


def stands(sim, model: RecoveryModel, landing: FigureState, hops: int = HOPS) -> float:
    """Hops ``model`` stands from ``landing`` as a sequence recovers (its ramp waiting for each
    gait), of ``hops``; ``hops`` + 1 where all land, less a share of one for each of the
    ``RECOVERY_HOPS``-th and the last landing that leans past ``UPRIGHT`` (as
    ``sequence.stood`` ranks a lean): a skill's last recovery hop is judged upright."""
    sim.reset(np.array(landing.qpos), np.array(landing.qvel))
    recovering = model.start(landing, settling=True)
    ep = sim.run(lambda L, k: recovering.next(L.state if L else landing) if k < hops else None)
    if not ep.completed:
        return float(len(ep.landings))
    judged = {min(RECOVERY_HOPS, hops) - 1, hops - 1}
    leans = [max(0.0, abs(ep.landings[k].state.folded_pitch) - UPRIGHT) for k in judged]
    return hops + 1 - sum(over / (over + UPRIGHT) for over in leans)


def nearby(sim, landing: FigureState, n: int, seed: tuple[int, ...]) -> list[FigureState]:
    """``n`` landings about ``landing``: its landing vector moved by a normal offset of
    ``NEARBY_SCALE`` LQR scales on each axis (``gaits.posed``), from ``seed``."""
    rng = np.random.default_rng(list(seed))
    soles, e = gaits.sole_ids(sim), gaits.landing_vector(landing)
    out = []
    for _ in range(n):
        moved = e + rng.normal(0.0, NEARBY_SCALE, e.shape) * gaits.STATE_SCALE
        sim.reset(*gaits.posed(sim, soles, landing.qpos, landing.qvel, moved))
        out.append(sim.physics.state())
    return out


def _solve(sim, item) -> list | None:
    """The transitions (as lists) that stand ``HOPS`` hops upright from a landing and from the
    most of its ``nearby`` landings: the first that stand from all (the R's own where they
    do), else of those a CMA-ES from the R's found to stand from the landing, the one that
    stands the most hops from the nearby ones; None where none stands from the landing.
    ``item``: (R dict without cases, the hop's action space, the landing, the search's seed)."""
    model_dict, space, landing, seed = item
    base = RecoveryModel.from_dict(model_dict)
    dim = space.dim
    goal = HOPS + 1
    around = nearby(sim, landing, NEARBY, (*seed, 1))

    def model_of(x: np.ndarray) -> RecoveryModel:
        moves = [space.from_unit(x[i * dim : (i + 1) * dim]) for i in range(TRANSITIONS)]
        return dataclasses.replace(base, transitions=moves)

    def score(model: RecoveryModel) -> tuple[float, bool]:
        """(minus the hops stood from the landing and, where it stands, the nearby ones' mean;
        whether it stands from all)."""
        own = stands(sim, model, landing)
        if own < goal:
            return -own, False
        others = [stands(sim, model, s) for s in around]
        return -own - float(np.mean(others)), min(others) >= goal

    x0 = np.concatenate([space.to_unit(a) for a in base.transitions])
    best, all_stand = score(base)
    found = base if best <= -goal else None
    if all_stand:
        return [a.to_list() for a in base.transitions]
    es = cmaes.start(x0, SIGMA, POPSIZE, seed)
    for _ in range(GENERATIONS):
        xs = [np.clip(np.asarray(x), 0.0, 1.0) for x in es.ask()]
        scores = []
        for x in xs:
            model = model_of(x)
            s, all_stand = score(model)
            if all_stand:
                return [a.to_list() for a in model.transitions]
            if s <= -goal and s < best:
                best, found = s, model
            scores.append(s)
        es.tell(xs, scores)
    return None if found is None else [a.to_list() for a in found.transitions]


def _check(sim, item) -> tuple[bool, bool]:
    """Whether a checked landing stands ``HOPS`` hops and ends upright: (with the R's
    transitions, with its cases). ``item``: (R dict, landing)."""
    model_dict, landing = item
    model = RecoveryModel.from_dict(model_dict)
    alone = dataclasses.replace(model, cases=[])
    return stands(sim, alone, landing) >= HOPS + 1, stands(sim, model, landing) >= HOPS + 1


def fit(
    runner,
    model: RecoveryModel,
    space: ActionSpace,
    landings: list[FigureState],
    *,
    seed: tuple[int, ...],
    progress: Callable[[int, int], None] | None = None,
) -> RecoveryModel:
    """``model`` with cases made from ``landings`` (all but every ``CHECK_EVERY``-th), and
    ``cases_check`` saying how many of those checked each recovered; without the cases where
    they recover no more of them than the transitions alone. ``progress(done, total)``: after
    every ``PROGRESS_EVERY`` landings searched."""
    base = dataclasses.replace(model, cases=[], cases_check={})
    checked = landings[::CHECK_EVERY]
    made = [s for k, s in enumerate(landings) if k % CHECK_EVERY]
    items = [(base.to_dict(), space, s, (*seed, k)) for k, s in enumerate(made)]
    found: list = []
    for start in range(0, len(items), PROGRESS_EVERY):
        found += runner.map(_solve, items[start : start + PROGRESS_EVERY])
        if progress:
            progress(len(found), len(items))
    cases = [
        Case(tuple(gaits.landing_vector(s)), tuple(Action.from_list(a) for a in moves))
        for s, moves in zip(made, found, strict=True)
        if moves is not None
    ]
    with_cases = dataclasses.replace(base, cases=cases)
    results = runner.map(_check, [(with_cases.to_dict(), s) for s in checked])
    check = {
        "landings": len(checked),
        "solved": f"{len(cases)} of {len(made)}",
        "recovered_by_transitions": sum(a for a, _ in results),
        "recovered_by_cases": sum(b for _, b in results),
    }
    kept = check["recovered_by_cases"] > check["recovered_by_transitions"]
    return dataclasses.replace(with_cases if kept else base, cases_check={**check, "kept": kept})
