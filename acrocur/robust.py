"""Robust reliability: a skill as a user meets it, from where a sequence leaves the figure.

``REQUESTS`` random requests inside the skill's verified range, each a perform
(``skills/perform.py``) from rest that first hops a random 5-9 hops (``PRE_HOPS``) at a random
speed of hop's range (its performed one, ``performed_range.py``) or, before a flip, stands a
random 0.3-1.0 s (``STAND_RANGE``).
Acrobatics: random chains of ``CHAIN_LENGTH`` links, a flip, hop-flip or hop-roll and then
hop-flips and hop-rolls. A request succeeds where the perform does and every link after the
start comes on target (``perform.TOLERANCE_SHARE``). Seeded by the run's seed and the skill, and
kept as ``acrocur perform`` links (floats written exactly), so any request can be performed again
by hand, bit for bit.

The plain ``reliability`` is measured from the start a skill was learned in (the gait's fixed
landing, or rest); this one from real starts.
"""

from __future__ import annotations

import collections
import re
from pathlib import Path
from typing import Any

import numpy as np

from acrocur import perform as perform_mod
from acrocur.skills.acrobatics import CHAIN_LENGTH, CHAINED
from acrocur.skills.perform import STAND

REQUESTS = 100  # random requests a skill's robust reliability is measured over
PRE_HOPS = (5, 9)  # hops from rest before the request, at least and at most
STAND_RANGE = (0.3, 1.0)  # s a flip stands before it, at least and at most


def draw(
    skill: str, models: dict[str, Any], rng: np.random.Generator, n: int = REQUESTS
) -> list[list[str]]:
    """``n`` random requests of ``skill`` as perform links, each after its start. ``models``:
    the run's models with a verified range, by skill."""
    requests = []
    for _ in range(n):
        body = _body(skill, models, rng)
        requests.append([start_link(body[0], models, rng), *body])
    return requests


def _body(skill: str, models: dict[str, Any], rng: np.random.Generator) -> list[str]:
    """The links of one request: the skill's, or an acrobatics chain's."""
    if skill != "acrobatics":
        return [_link(skill, models[skill], rng)]
    usable = [s for s in CHAINED if s in models]
    later = [s for s in usable if s != "flip"]
    names = [usable[int(rng.integers(len(usable)))]]
    names += [later[int(rng.integers(len(later)))] for _ in range(CHAIN_LENGTH - 1)]
    return [_link(name, models[name], rng) for name in names]


def start_link(first: str, models: dict[str, Any], rng: np.random.Generator) -> str:
    """The start before a request whose first link is ``first`` (a link, or a skill's name): a
    stand before a flip, else hops from rest at a random speed of hop's range."""
    if first.split(":")[0] == "flip":
        return f"{STAND}:time={rng.uniform(*STAND_RANGE)!r}"
    lo, hi = models["hop"].range["speed"]
    hops = int(rng.integers(PRE_HOPS[0], PRE_HOPS[1] + 1))
    return f"hop:speed={rng.uniform(lo, hi)!r},hops={hops}"


def _link(skill: str, model, rng: np.random.Generator) -> str:
    """A link of ``skill`` with each parameter its request gives uniform in the verified range
    (written exactly: a float's repr reads back as the same float)."""
    values = {k: rng.uniform(*model.range[k]) for k in model.answers}
    return f"{skill}:" + ",".join(f"{k}={v!r}" for k, v in values.items())


def request_specs(
    run_dir: Path,
    skill: str,
    *,
    seed: tuple[int, ...],
    n: int,
    phase: str,
    last_hops: int | None = None,
) -> tuple[list[list[str]], list] | None:
    """``n`` random requests of ``skill`` in ``run_dir`` (:func:`draw`, seeded by ``seed``) as
    perform links and as the perform specs of ``phase``; ``last_hops``: the last link's recovery
    hops where not the perform's own. None where the skill has no verified range to draw from."""
    wanted = {"hop", skill} if skill != "acrobatics" else {"hop", *CHAINED}
    skills = perform_mod.run_skills(run_dir, wanted, missing_ok=True)
    models = {k: m for k, m in skills.models.items() if m.range}
    if skill == "acrobatics":
        if not any(s in models for s in CHAINED if s != "flip"):
            return None
    elif skill not in models or "hop" not in models:
        return None
    drawn = draw(skill, models, np.random.default_rng(seed), n)
    specs = []
    for k, links in enumerate(drawn):
        chain = perform_mod.resolve(perform_mod.parse(links), skills.models)
        if last_hops is not None:
            chain[-1]["recovery_hops"] = last_hops
        specs.append(perform_mod.spec_of(chain, skills, trial_id=k, phase=phase))
    return drawn, specs


def measure(
    run_dir: Path, skill: str, runner, *, seed: tuple[int, ...], n: int = REQUESTS
) -> dict[str, Any] | None:
    """The robust reliability of ``skill`` in ``run_dir``, from ``n`` requests run on
    ``runner``; None where the skill has no verified range to draw them from."""
    drawn = request_specs(run_dir, skill, seed=seed, n=n, phase="robust")
    if drawn is None:
        return None
    requests, specs = drawn
    outcomes = runner.run(specs)
    trials = []
    for links, outcome in zip(requests, outcomes, strict=True):
        hit = on_target(outcome, len(links))
        trials.append(
            {
                "links": links,
                "success": outcome.success,
                "on_target": bool(hit),
                "failure": outcome.failure,
            }
        )
    succeeded = sum(t["on_target"] for t in trials)
    failures = collections.Counter(
        _kind(t["failure"]) if t["failure"] else "off target" for t in trials if not t["on_target"]
    )
    return {
        "reliability": succeeded / len(trials),
        "requests": len(trials),
        "succeeded": succeeded,
        "fell": sum(not t["success"] for t in trials),
        "failures": dict(failures.most_common()),
        "seed": list(seed),
        "trials": trials,
    }


def on_target(outcome, links: int) -> bool:
    """Whether a perform of ``links`` links, the first a start, succeeded with every later link
    on target."""
    a = outcome.achieved
    return outcome.success and all(a.get(f"on_target_{k}", 0.0) for k in range(2, links + 1))


def _kind(failure: str) -> str:
    """A failure without its numbers: 'fall:body in recovery hop N after hop-flip #N'."""
    return re.sub(r"\d+", "N", failure)
