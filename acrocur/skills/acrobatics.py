"""Acrobatics: a random chain of flips, hop-flips and hop-rolls, recovery hops between (spec §5).

A chain of ``CHAIN_LENGTH`` skills is drawn from the run's learned models, parameters uniform in
each verified range, actions the models' answers. A flip starts from rest, so it may open a chain
only; a hop-flip or hop-roll is done as it was learned, after ``PRE_HOPS`` hops at its speed αv,
and ``HOLD_HOPS`` more. Between them the skill before recovers (``recovery.py``) toward that αv
until it lands on that gait (``RAMP_MOST`` hops at most). A chain succeeds when every stage lands
on its foot and every skill turns fully; its measures count the skills ``landed`` and
``on_target``, with each one's length and height (m). The spec carries the chain as drawn
(``TrialSpec.chain``), so a row replays without the models.

A skill from a hop magnifies a change of its start at its landing, so a chain holds only with
the hold hops and *qualified* points (:meth:`candidates`, ``phases/chains.py``; docs/decisions.md).
"""

from __future__ import annotations

import dataclasses
import json
import re
from typing import Any

import numpy as np

from acrocur.action import Action
from acrocur.action_space import ActionSpace
from acrocur.recovery import RECOVERY_HOPS, RecoveryModel
from acrocur.simulator import Simulator
from acrocur.skill_model import ChainModel, NearestModel
from acrocur.skills.base import Skill, trial_outcome
from acrocur.skills.flip import Flip
from acrocur.skills.from_hop import PRE_HOPS
from acrocur.skills.hop import Hop
from acrocur.skills.hop_flip import HopFlip
from acrocur.skills.hop_roll import HopRoll
from acrocur.skills.sequence import Sequence, Stage
from acrocur.trial import TrialOutcome, TrialSpec

CHAIN_LENGTH = 5  # skills per chain (spec §9: random chains of 5 skills)
CHAINED = ("flip", "hop-flip", "hop-roll")
# What a chain link may be, by name: the skills a chain's links are measured as.
_LINK_SKILLS = {cls.name: cls for cls in (Hop, Flip, HopFlip, HopRoll)}
# Draws of a link whose pair with the link before was dropped (phases/chains.py), before the
# last draw is kept anyway: a model left with one point would otherwise draw for ever.
REDRAWS = 20
RAMP_HOPS = 3  # hops between one skill's recovery and the next one's hops at αv
# hops the last may take to reach αv and land on its gait: at RAMP_RATE (0.05 m/s) a hop, a
# catch at 3 m/s comes to 0.1 m/s in 58 at least
RAMP_MOST = 60
ROLLS = ("hop-roll",)  # skills whose body may touch the ground, length from their start
# Hops on the gait at αv before a skill from a hop, beyond the PRE_HOPS it was learned with:
# the gait settles, so the start comes back to the one its point was judged from
# (docs/decisions.md).
HOLD_HOPS = 5
QUALIFY_HOPS = 20  # recovery hops a qualifying trial asks of its point (a skill's trial: 5)
QUALIFY_REQUESTS = 2000  # random requests in a box: the points answering them are candidates


class Acrobatics(Skill):
    name = "acrobatics"
    task_params = ()
    needs = ("hop", "flip", "hop-flip", "hop-roll")
    needs_any = ("hop-flip", "hop-roll")  # it chains those with a verified range
    optional = ("flip",)  # a chain opens with a flip only where the run learned one
    carried = ("hop",)
    # each recovers with the R it was learned with (the flip: its own, fitted mid-explore)
    recovery_skills = ("flip", "hop-flip", "hop-roll")
    explore_grid: dict = {}
    tolerance: dict = {}
    paper_range: dict = {}
    model_kind = "chains"
    validation_share = 0.0  # every trial measures the chaining; none fits anything

    @property
    def space(self) -> ActionSpace:
        raise NotImplementedError("acrobatics has no action space: it chains other skills'")

    def seed_action(self) -> Action:
        raise NotImplementedError("acrobatics has no seed: it chains other skills' actions")

    def achieve_score(self, outcome: TrialOutcome) -> float:
        return -float(outcome.achieved.get("landed", 0))

    def quality(self, outcome: TrialOutcome) -> float:
        return float(outcome.achieved.get("on_target", 0))

    # --- chains ----------------------------------------------------------------------------
    def chainable(self) -> list[str]:
        """The chained skills whose bound models have a verified range."""
        return [n for n in CHAINED if n in self._models and self.bound(n).range]

    def sample_chain(
        self,
        rng: np.random.Generator,
        n: int = CHAIN_LENGTH,
        qualified: dict[str, list[int]] | None = None,
        avoid: set[tuple[int, int]] = frozenset(),
    ) -> list[dict]:
        """A random chain of ``n`` skills from the bound models: [{skill, init, request,
        action}], parameters uniform in each model's verified range. With ``qualified`` (trial
        ids of the candidates that qualified, per skill), each request is answered by the
        nearest qualified point, and only skills with one are drawn; where no hop-flip or
        hop-roll point qualified, every point. A link whose point would follow the one before
        as a pair in ``avoid`` (trial ids, the earlier first) is drawn again, up to
        ``REDRAWS`` times."""
        usable = self.chainable()
        if qualified is not None and any(qualified.get(s) for s in usable if s != "flip"):
            usable = [s for s in usable if qualified.get(s)]
        else:
            qualified = None
        later = [s for s in usable if s != "flip"]
        if not later:
            raise ValueError("no hop-flip or hop-roll model with a verified range to chain")
        models = {
            name: self._restricted(name, None if qualified is None else qualified[name])
            for name in usable
        }
        chain: list[dict] = []
        for i in range(n):
            pool = usable if i == 0 else later
            before = chain[-1].get("trial_id") if chain else None
            for _ in range(REDRAWS):
                link = _draw_link(rng, pool, models)
                if (before, link.get("trial_id")) not in avoid:
                    break
            chain.append(link)
        return chain

    def _restricted(self, name: str, ids: list[int] | None):
        """Skill ``name``'s bound model, answering from the points (or anchors) of trials
        ``ids`` only (None: all)."""
        model = self.bound(name)
        if ids is None:
            return model
        keep = set(ids)
        if isinstance(model, NearestModel):
            return dataclasses.replace(
                model, points=[p for p in model.points if p.trial_id in keep]
            )
        return _NearestAnchor(model, [a for a in model.anchors if a.trial_id in keep])

    # --- qualifying --------------------------------------------------------------------------
    def candidates(self, name: str) -> list[dict]:
        """The links a chain may draw from skill ``name``'s model, to be qualified: a nearest
        model's points that answer ``QUALIFY_REQUESTS`` random requests in its verified box (a
        box may be answered by points outside it), or a chain model's anchors in its verified
        range; each as a chain link with the ``trial_id`` of its point."""
        model = self.bound(name)
        if isinstance(model, ChainModel):
            lo, hi = model.verified
            chosen = [(a.trial_id, {model.param: a.s}, {}, a.action) for a in model.anchors]
            chosen = [c for c in chosen if lo <= c[1][model.param] <= hi]
        else:
            # the points that answer requests in its box, not all near it: fewer to qualify,
            # and their chains hold as well (docs/decisions.md)
            ids = model.answering(QUALIFY_REQUESTS)
            chosen = []
            for p in model.points:
                if p.trial_id in ids:
                    values = dict(zip(model.params, p.values, strict=True))
                    init = {k: values.pop(k) for k in model.init_params}
                    chosen.append((p.trial_id, values, init, p.action))
        return [
            {
                "skill": name,
                "init": init,
                "request": request,
                "action": action.to_list(),
                "trial_id": tid,
            }
            for tid, request, init, action in sorted(chosen, key=lambda c: c[0])
        ]

    def chain_speed(self) -> float:
        """m/s: where a qualifying trial's recovery heads, as a chain's heads for its next
        skill: the middle of the chained hop-flip and hop-roll speed ranges."""
        ranges = [self.bound(n).range["speed"] for n in self.chainable() if n != "flip"]
        return float(np.mean([(lo + hi) / 2 for lo, hi in ranges]))

    def qualifying_chain(self, link: dict) -> list[dict]:
        """``link``'s skill as a chain does it; a skill from a hop then again, after its own
        recovery and a ramp back to its speed, as a later link of a chain; the last followed
        by ``QUALIFY_HOPS`` recovery hops heading for :meth:`chain_speed`."""
        last = {**link, "recovery_hops": QUALIFY_HOPS, "toward": self.chain_speed()}
        return [last] if link["skill"] == "flip" else [link, last]

    @staticmethod
    def named_link(failure: str | None) -> tuple[str, int] | None:
        """The skill and index of the link a failed chain's stage names ("fall:leg in recovery
        hop 2 after hop-flip #3": ("hop-flip", 2)); None where it names none."""
        named = re.search(r"(\S+) #(\d+)$", failure or "")
        return None if named is None else (named.group(1), int(named.group(2)) - 1)

    @staticmethod
    def charged_link(failure: str | None) -> int | None:
        """The index of the link a failed chain is charged to, from where it fell (its
        ``failure``, "fall:leg in speed-change hop 2 before hop-flip #3"): the skill whose own
        stage or recovery hops fell, and for the ramp and hops before a later skill, the skill
        before, whose landing they could not carry. None where no link is named."""
        named = Acrobatics.named_link(failure)
        if named is None:
            return None
        i = named[1]
        return i - 1 if " before " in failure and i > 0 else i

    @staticmethod
    def chain_text(chain: list[dict]) -> str:
        return json.dumps(chain, sort_keys=True)

    def stages(self, chain: list[dict[str, Any]], recoveries: dict | None = None) -> list[Stage]:
        """The chain's stages; ``recoveries``: the fitted R of each chained skill that has one."""
        recoveries = recoveries or {}
        stages: list[Stage] = []
        fallback = self._fallback(recoveries)
        for i, link in enumerate(chain):
            label = f"{link['skill']} #{i + 1}"
            if link["skill"] != "flip":
                speed = link["init"]["speed"]
                if i > 0:  # from the recovery hops' speed to this skill's, a step at a time
                    stages += Sequence.ramp(speed, RAMP_HOPS, before=label, most=RAMP_MOST)
                # as it was qualified: on the gait at αv where a fitted recovery brings a library
                hops = PRE_HOPS + HOLD_HOPS
                stages += Sequence.hops(speed, hops, before=label, on_gait=fallback is not None)
            stages.append(
                Stage(
                    "skill",
                    f"the {label}",
                    action=Action.from_list(link["action"]),
                    body_contact=link["skill"] in ROLLS,
                    from_start=link["skill"] in ROLLS,
                    recovery=recoveries.get(link["skill"]) or fallback,
                )
            )
            # toward the next skill's speed; the last link of a qualifying chain names its own
            after = chain[i + 1]["init"].get("speed") if i + 1 < len(chain) else link.get("toward")
            n = link.get("recovery_hops", RECOVERY_HOPS)
            stages += Sequence.recovery(n, after=label, toward=after)
        return stages

    def _fallback(self, recoveries: dict) -> RecoveryModel | None:
        """The first fitted R of the chained skills: the recovery of a skill that has none of
        its own (a flip of a run whose flip fitted none), and the bearer of the run's gait
        library."""
        return next((recoveries[n] for n in self.recovery_skills if recoveries.get(n)), None)

    def run_trial(self, sim: Simulator, spec: TrialSpec) -> TrialOutcome:
        chain = json.loads(spec.chain)
        recoveries = {n: self.recovery_of(spec, n) for n in self.recovery_skills}
        fitted = self._fallback(recoveries)
        gaits = fitted.gaits if fitted is not None else None  # every fitted R carries the library
        hop = self.model_of(spec, "hop")
        seq = Sequence(self.stages(chain, recoveries), hop, gaits=gaits, settling=True)
        first = chain[0]
        if gaits is not None and first["skill"] != "flip":  # its hops start on their gait
            sim.reset(*gaits.landing_pose(sim, first["init"]["speed"]))
        else:
            sim.reset(*sim.rest_state())
        ep = seq.run(sim)
        results = seq.skill_results(ep)
        achieved: dict[str, float] = {"skills": float(len(chain))}
        landed = on_target = 0
        for i, (link, r) in enumerate(zip(chain, results, strict=True), start=1):
            if not (r.landed and r.full_turn):
                continue
            landed += 1
            achieved[f"length_{i}"], achieved[f"height_{i}"] = r.length, r.height
            tol = _tolerance(link["skill"])
            got = {"length": r.length, "height": r.height}
            on_target += all(
                abs(got[k] - v) <= tol[k] for k, v in link["request"].items() if k in got
            )
        achieved.update(landed=float(landed), on_target=float(on_target))
        failure = seq.failure(ep)
        return trial_outcome(spec, ep, achieved, failure)


def _tolerance(skill: str) -> dict[str, float]:
    return _LINK_SKILLS[skill].tolerance


class _NearestAnchor:
    """A chain model (the flip's) answering with its nearest anchor among ``anchors``, never a
    blend: a blend was not qualified."""

    def __init__(self, model: ChainModel, anchors: list):
        self.range, self.param, self.anchors = model.range, model.param, anchors

    def approach(self, request: dict[str, float]) -> dict[str, float]:
        return {}

    def nearest(self, request: dict[str, float]):
        v = request[self.param]
        return min(self.anchors, key=lambda a: (abs(a.s - v), a.trial_id))

    def answer(self, request: dict[str, float]) -> Action:
        return self.nearest(request).action


def _draw_link(rng: np.random.Generator, pool: list[str], models: dict) -> dict:
    """One chain link: a skill of ``pool``, its parameters uniform in its model's range, the
    model's answer, and the trial id of the point answering (where one does)."""
    name = pool[int(rng.integers(len(pool)))]
    model = models[name]
    values = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in model.range.items()}
    link = {
        "skill": name,
        "init": model.approach(values),  # the learned approach nearest the request
        "request": values,
        "action": model.answer(values).to_list(),
    }
    point = _point(model, values)
    if point is not None:  # the trial whose action it is: SQL can ask which fail
        link["trial_id"] = point
    return link


def _point(model, request: dict[str, float]) -> int | None:
    """The trial id of the stored success that answers ``request``; None for a blend."""
    if isinstance(model, (NearestModel, _NearestAnchor)):
        return model.nearest(request).trial_id
    return None
