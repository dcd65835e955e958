"""A user's sequence of skills, one simulation from rest: ``acrocur perform RUN LINK ...``.

A link is ``SKILL`` or ``SKILL:key=value,...``, the keys of
:data:`~acrocur.skills.perform.LINK_PARAMS`::

    hop:speed=0.8                    5 hops at 0.8 m/s (hops=N for N of them)
    flip:length=2.0                  first only, or after a stand: a flip starts standing
    hop-flip:speed=1.2,length=2.0    from a 1.2 m/s hop
    hop-roll:speed=1.0,length=1.2    (either may ask height=H too, weighed as the others)
    stand:time=0.5                   first only: stand 0.5 s

A parameter left out is the middle of the skill's verified range; a link is *on target* where
each task parameter it asked for came within ``TOLERANCE_SHARE`` of that range's width. The
trial is ``skills/perform.py``; a bad link is refused (:class:`LinkError`) before it runs.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from acrocur import gaits, run_folder, skill_model
from acrocur import replay as replay_mod
from acrocur.action import Action
from acrocur.experience_log import PERFORM, append_apart, model_text
from acrocur.replay import Motion
from acrocur.run_models import GAITS, context_text, fitted_recovery_path, gait_library
from acrocur.skills import SKILLS
from acrocur.skills.perform import DEFAULT_HOPS, FROM_REST, LINK_PARAMS, STAND
from acrocur.trial import TrialOutcome, TrialSpec

TOLERANCE_SHARE = 0.1  # of a verified range's width: how near its request a link must come
MAX_HOPS = 100  # a hop link's hops at most
STAND_TIME = 0.5  # s a stand link lasts where it gives no ``time``
MAX_STAND = 10.0  # s a stand link may last at most
# Performs are logged with trial ids and batch numbers from here: above any curriculum's, and
# apart from the traversals' (traverse.traversal).
FIRST_ID = 2_000_000
FIRST_BATCH = 800_000


class LinkError(ValueError):
    """A link that cannot be performed: the message names it. A usage error (exit 2)."""


@dataclass(frozen=True)
class Link:
    skill: str
    params: dict[str, float]
    text: str  # as the user wrote it


def parse(texts: list[str]) -> list[Link]:
    """The links of a perform, checked: known skills and keys, finite numbers, and a flip or a
    stand only where the figure stands (first, or a flip after a stand)."""
    if not texts:
        raise LinkError("give at least one link, e.g. hop:speed=0.8")
    links = [_parse_one(text) for text in texts]
    for i, link in enumerate(links):
        standing = i == 0 or (i == 1 and links[0].skill == STAND)
        if link.skill == STAND and i > 0:
            raise LinkError(f"link {link.text!r}: a stand comes first only")
        if link.skill in FROM_REST and not standing:
            raise LinkError(
                f"link {link.text!r}: a {link.skill} starts standing, so it comes first (or "
                f"after a stand), not after {links[i - 1].text!r}"
            )
    if len(links) == 1 and links[0].skill == STAND:
        raise LinkError(f"link {links[0].text!r}: a stand alone performs nothing; add a skill")
    return links


def _parse_one(text: str) -> Link:
    skill, _, rest = text.partition(":")
    if skill not in LINK_PARAMS:
        known = ", ".join(LINK_PARAMS)
        raise LinkError(f"link {text!r}: unknown skill {skill!r} (a link is one of {known})")
    params: dict[str, float] = {}
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        if not eq:
            raise LinkError(f"link {text!r}: {item!r} is not key=value")
        if key not in LINK_PARAMS[skill]:
            keys = ", ".join(LINK_PARAMS[skill])
            raise LinkError(f"link {text!r}: {skill} takes no {key!r} (it takes {keys})")
        if key in params:
            raise LinkError(f"link {text!r}: {key} is given twice")
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not math.isfinite(number):
            raise LinkError(f"link {text!r}: {key} must be a finite number, got {value!r}")
        params[key] = number
    hops = params.get("hops", DEFAULT_HOPS)
    if hops != int(hops) or not 1 <= hops <= MAX_HOPS:
        raise LinkError(f"link {text!r}: hops must be a whole number of 1 to {MAX_HOPS}")
    if skill == STAND and not 0 < params.get("time", STAND_TIME) <= MAX_STAND:
        raise LinkError(f"link {text!r}: time must be more than 0 and at most {MAX_STAND:g} s")
    return Link(skill, params, text)


@dataclass
class RunSkills:
    """What a run's performs call on: its skill models, and the context a perform trial
    carries (the hop model, the gait library where there is one, each skill's fitted R)."""

    models: dict[str, Any]
    context: tuple[tuple[str, str], ...]


def run_skills(run_dir: Path, skills: set[str], *, missing_ok: bool = False) -> RunSkills:
    """The models ``skills`` call on in ``run_dir``; a skill the run has not learned is a
    :class:`LinkError` (left out with ``missing_ok``). The gait library is built on first use
    (``run_models.gait_library``)."""
    doc = run_folder.read(run_dir)
    models: dict[str, Any] = {}
    for name in sorted({"hop", *skills} - {STAND}):
        try:
            models[name] = skill_model.load(run_dir, name)
        except skill_model.NoModel:
            if missing_ok and name != "hop":
                continue
            raise LinkError(
                f"{run_dir} has learned no {name} (no models/{name}.json): no link can ask for one"
            ) from None
    hop = models["hop"]
    context = [("hop", context_text(hop))]
    if hop.verified is not None:
        morph = run_folder.stored_morphology(doc)
        try:
            library = gait_library(run_dir, morph, doc["timestep"], hop)
            context.append((GAITS, model_text(library.to_dict())))
        except gaits.NoGait:
            pass  # no hop gait settles: the hops are the hop model's actions
    for name in sorted(set(models) - {"hop"}):
        path = fitted_recovery_path(run_dir, name)
        if path is not None:
            document = skill_model.read_document(path, "recovery")
            context.append((f"recovery-{name}", model_text(document)))
    return RunSkills(models, tuple(context))


def resolve(links: list[Link], models: dict[str, Any]) -> list[dict[str, Any]]:
    """The perform's chain: each link with its request (parameters left out: the middle of the
    verified range), whether that lies in range, its tolerance, and what its model answers."""
    chain = []
    for link in links:
        if link.skill == STAND:
            chain.append({"skill": STAND, "request": {"time": link.params.get("time", STAND_TIME)}})
            continue
        model = models[link.skill]
        request = {k: v for k, v in link.params.items() if k != "hops"}
        for param in model.answers:
            if param not in request:
                if not model.range:
                    raise LinkError(
                        f"link {link.text!r}: give {param}= (the run's {link.skill} has no "
                        f"verified range to take the middle of)"
                    )
                lo, hi = model.range[param]
                request[param] = (lo + hi) / 2
        entry: dict[str, Any] = {
            "skill": link.skill,
            "request": request,
            # hop's model answers its verified range; performs its performed one (its gaits)
            "in_range": model.performs(request["speed"])
            if link.skill == "hop"
            else model.covers(request),
            "tolerance": tolerance(link.skill, model),
        }
        if link.skill == "hop":
            entry["hops"] = int(link.params.get("hops", DEFAULT_HOPS))
        else:
            entry["action"] = model.answer(request).to_list()
            entry["init"] = model.approach(request)
        chain.append(entry)
    return chain


def tolerance(skill: str, model) -> dict[str, float]:
    """How near each task parameter of ``skill`` must come to its request to be on target:
    ``TOLERANCE_SHARE`` of the verified range's width, or the skill's own tolerance (a tenth of
    the paper's range) for a parameter the range leaves out."""
    cls = SKILLS[skill]
    verified = model.range or {}
    out = {}
    for param in cls.task_params:
        if param in verified:
            lo, hi = verified[param]
            out[param] = TOLERANCE_SHARE * (hi - lo)
        elif param not in getattr(model, "free", ()):
            out[param] = cls.tolerance[param]
    return out


def spec_of(
    chain: list[dict[str, Any]], skills: RunSkills, trial_id: int = -1, phase: str = PERFORM
) -> TrialSpec:
    """The trial spec of a perform's chain. Its action column holds the first skill's action,
    or the hop model's for the first hop's speed."""
    first = next((Action.from_list(link["action"]) for link in chain if "action" in link), None)
    if first is None:
        speed = next(link["request"]["speed"] for link in chain if link["skill"] == "hop")
        first = skills.models["hop"].action_for(speed)
    return TrialSpec(
        trial_id,
        PERFORM,
        phase,
        first,
        chain=json.dumps(chain, sort_keys=True),
        context=skills.context,
    )


def summary(chain: list[dict[str, Any]], outcome: TrialOutcome) -> dict[str, Any]:
    """What ``perform --json`` prints of a perform's outcome (but its trial id)."""
    a = outcome.achieved
    failed = int(a.get("failed_link", 0))
    links = []
    for k, link in enumerate(chain, start=1):
        ok = bool(a.get(f"ok_{k}", 0.0))
        entry = {
            "skill": link["skill"],
            "request": link["request"],
            "outcome": {
                "success": ok,
                **{p: a.get(f"{p}_{k}") for p in ("speed", "length", "height")},
            },
            "failure": outcome.failure if k == failed else (None if ok else "not reached"),
        }
        if link["skill"] != STAND:
            entry.update(
                in_range=link["in_range"],
                on_target=bool(a.get(f"on_target_{k}", 0.0)),
                tolerance=link["tolerance"],
            )
            if link.get("init"):
                entry["approach"] = link["init"]
            if "hops" in link:
                entry["hops"] = link["hops"]
        links.append(entry)
    return {
        "success": outcome.success,
        "failure": outcome.failure,
        "on_target": outcome.success and all(x.get("on_target", True) for x in links),
        "links": links,
        "landings": len(outcome.landings),
        "sim_time": outcome.sim_time,
    }


def perform(
    run_dir: Path, texts: list[str], *, record: bool = False
) -> tuple[dict[str, Any], Motion | None]:
    """Perform the links on the run's body, log the trial, and say what came of it."""
    links = parse(texts)
    doc = run_folder.read(run_dir)
    skills = run_skills(run_dir, {link.skill for link in links})
    chain = resolve(links, skills.models)
    spec = spec_of(chain, skills)
    morph = run_folder.stored_morphology(doc)
    outcome, motion = replay_mod.simulate(morph, doc["timestep"], spec, record=record)
    trial_id = append_apart(
        run_dir,
        PERFORM,
        spec,
        outcome,
        first_id=FIRST_ID,
        first_batch=FIRST_BATCH,
        seed=doc["seed"],
    )
    return {**summary(chain, outcome), "trial_id": trial_id}, motion
