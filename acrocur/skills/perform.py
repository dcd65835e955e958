"""Perform: skills one after another in one simulation, from rest (``acrocur perform``).

A perform trial's spec carries its links in ``chain`` (JSON, resolved by ``acrocur/perform.py``).
From standing at rest, each link in order:

- ``stand`` (first only): stand ``time`` s, the hip held upright;
- ``hop``: ``hops`` hops on the gait at ``speed``, each corrected by the gait's feedback;
- ``flip`` (first, or after a stand): the flip's action;
- ``hop-flip`` / ``hop-roll``: ``PRE_HOPS + HOLD_HOPS`` hops on the gait at its approach speed,
  as acrobatics holds them, then the skill's action.

A speed is reached from rest by ``RUN_UP`` hops (the hop model's action, at most its verified
range's fastest; a faster link ramps on from there), and hopping by a ramp of the gait
(``recovery.SettlingRecovery``). A flip, hop-flip or hop-roll is followed by ``RECOVERY_HOPS``
recovery hops with the R it was learned with. Measures, for link K from 1: ``speed_K`` (m/s),
``length_K``, ``height_K`` (m), ``ok_K``, ``on_target_K``; ``failed_link``, the link whose stage
fell (0: none).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from acrocur.action import Action
from acrocur.experience_log import PERFORM
from acrocur.recovery import RECOVERY_HOPS
from acrocur.simulator import Episode, Simulator
from acrocur.skills.acrobatics import HOLD_HOPS, RAMP_HOPS, RAMP_MOST, ROLLS
from acrocur.skills.base import Skill, trial_outcome
from acrocur.skills.from_hop import PRE_HOPS
from acrocur.skills.hop import STEADY_FROM
from acrocur.skills.sequence import Sequence, Stage
from acrocur.trial import TrialOutcome, TrialSpec

STAND = "stand"
RUN_UP = STEADY_FROM - 1  # hops from rest before a link's own hops
# The links a perform takes: skill -> the parameters its link may give. ``hops`` and ``time``
# shape the sequence; the others are the skill's, answered by its model.
LINK_PARAMS: dict[str, tuple[str, ...]] = {
    "hop": ("speed", "hops"),
    "flip": ("length", "height"),
    "hop-flip": ("speed", "length", "height"),
    "hop-roll": ("speed", "length", "height"),
    STAND: ("time",),
}
FROM_REST = ("flip",)  # skills that start standing: a first link, or after a stand
DEFAULT_HOPS = 5  # a hop link's hops where it gives no ``hops``


class Perform(Skill):
    """The trial kind of a perform: not learned, run from its chain (the skills' models it
    calls on travel in the spec's context: hop, the gait library, each skill's R)."""

    name = PERFORM
    task_params = ()
    explore_grid: dict = {}
    tolerance: dict = {}
    paper_range: dict = {}
    model_kind = "none"

    @property
    def space(self):
        raise NotImplementedError("perform has no action space: it runs the skills' actions")

    def seed_action(self) -> Action:
        raise NotImplementedError("perform has no seed: it runs the skills' actions")

    def achieve_score(self, outcome: TrialOutcome) -> float:
        raise NotImplementedError("perform is not searched")

    def quality(self, outcome: TrialOutcome) -> float:
        raise NotImplementedError("perform is not searched")

    def run_trial(self, sim: Simulator, spec: TrialSpec) -> TrialOutcome:
        chain = json.loads(spec.chain)
        names = {n for n, _ in spec.context}
        gaits = self.model_of(spec, "gaits") if "gaits" in names else None
        recoveries = {
            link["skill"]: self.recovery_of(spec, link["skill"])
            for link in chain
            if link["skill"] not in ("hop", STAND)
        }
        hop = self.model_of(spec, "hop")
        top = hop.verified[1] if hop.verified else None
        stages, where = perform_stages(chain, recoveries, on_gait=gaits is not None, run_up_top=top)
        seq = Sequence(stages, hop, gaits=gaits, settling=True)
        sim.reset(*sim.rest_state())
        if chain[0]["skill"] == STAND:
            sim.stand(chain[0]["request"]["time"])
        ep = seq.run(sim)
        failure = seq.failure(ep)
        failed = seq.failed_stage(ep)
        failed_link = next((k for k, w in enumerate(where) if failed in w.span), None)
        achieved = link_outcomes(chain, where, seq, ep, failed_link)
        achieved["failed_link"] = 0.0 if failed_link is None else failed_link + 1.0
        return trial_outcome(spec, ep, achieved, failure)


def link_speed(link: dict[str, Any]) -> float | None:
    """m/s: the speed a link hops at, a hop's own or a skill's approach; None for one from
    rest."""
    if link["skill"] == "hop":
        return link["request"]["speed"]
    return link.get("init", {}).get("speed")


@dataclass(frozen=True)
class LinkStages:
    """Where a link lies in its perform's stages: ``span``, all of its own (those that get the
    figure to it too), and ``hops``, those hopped at its speed (a hop's, or the approach's)."""

    span: range
    hops: range


def perform_stages(
    chain: list[dict[str, Any]],
    recoveries: dict[str, Any],
    *,
    on_gait: bool,
    run_up_top: float | None = None,
) -> tuple[list[Stage], list[LinkStages]]:
    """The stages of a perform's links, and where each link lies in them. ``recoveries``: each
    skill's fitted R (None: the rule); ``on_gait``: whether a gait library holds the hops (else
    the hop model's actions do); ``run_up_top``: the fastest hop from rest (m/s, the hop
    model's verified top), a faster first link's gait ramped to from there."""
    stages: list[Stage] = []
    where: list[LinkStages] = []
    hopping = False  # whether the figure is hopping already (not at rest)
    for i, link in enumerate(chain):
        start, name, label = len(stages), link["skill"], f"{link['skill']} #{i + 1}"
        speed = link_speed(link)
        hops = range(start, start)
        if speed is not None:
            if not hopping:
                # One action repeated from rest speeds up and falls above the hop model's
                # range (docs/decisions.md, "Hop's range is its performs'"): the gaits take it on.
                faster = on_gait and run_up_top is not None and speed > run_up_top
                run_up = run_up_top if faster else speed
                stages += [
                    Stage("hop", f"run-up hop {k + 1} before {label}", speed=run_up)
                    for k in range(RUN_UP)
                ]
                if faster:  # on the gait at the run-up's speed first: the ramp starts from it
                    stages += Sequence.hops(run_up, HOLD_HOPS, before=label, on_gait=True)
                    stages += Sequence.ramp(speed, RAMP_HOPS, before=label, most=RAMP_MOST)
            elif on_gait:
                stages += Sequence.ramp(speed, RAMP_HOPS, before=label, most=RAMP_MOST)
            kind = "gait" if on_gait else "hop"
            if name == "hop":
                n, text = link.get("hops", DEFAULT_HOPS), "of"
            else:
                n, text = PRE_HOPS + HOLD_HOPS, "before"
            hops = range(len(stages), len(stages) + n)
            stages += [Stage(kind, f"hop {k + 1} {text} {label}", speed=speed) for k in range(n)]
            hopping = True
        if name not in ("hop", STAND):
            stages.append(
                Stage(
                    "skill",
                    f"the {label}",
                    action=Action.from_list(link["action"]),
                    body_contact=name in ROLLS,
                    from_start=name in ROLLS,
                    recovery=recoveries.get(name),
                )
            )
            after = link_speed(chain[i + 1]) if i + 1 < len(chain) else None
            # a link may ask for fewer recovery hops: 0 ends the perform at its landing (the
            # landings a learned skill's recovery cases are fitted on, recovery_cases.py)
            hops_after = link.get("recovery_hops", RECOVERY_HOPS)
            stages += Sequence.recovery(hops_after, after=label, toward=after)
            hopping = True
        where.append(LinkStages(range(start, len(stages)), hops))
    return stages, where


def link_outcomes(
    chain: list[dict[str, Any]],
    where: list[LinkStages],
    seq: Sequence,
    ep: Episode,
    failed_link: int | None,
) -> dict[str, float]:
    """Each link's measures (``speed_K``, ``length_K``, ``height_K``, ``ok_K``, ``on_target_K``;
    K from 1) and their counts (``links``, ``landed``, ``on_target``)."""
    results = iter(seq.skill_results(ep))
    out: dict[str, float] = {"links": float(len(chain))}
    landed = on_target = 0
    for k, (link, stages) in enumerate(zip(chain, where, strict=True), start=1):
        name = link["skill"]
        got: dict[str, float] = {}
        if stages.hops:
            speed = seq.mean_speed(ep, stages.hops[0], stages.hops[-1])
            if speed is not None:
                got["speed"] = speed
        if name not in ("hop", STAND):
            r = next(results)
            if r.landed:
                got.update(length=r.length, height=r.height)
        ok = failed_link is None or k - 1 < failed_link
        hit = ok and all(
            param in got and abs(got[param] - value) <= link["tolerance"][param]
            for param, value in link["request"].items()
            if param in link.get("tolerance", {})
        )
        landed += ok
        on_target += hit
        out.update({f"{p}_{k}": v for p, v in got.items() if math.isfinite(v)})
        out[f"ok_{k}"], out[f"on_target_{k}"] = float(ok), float(hit)
    out.update(landed=float(landed), on_target=float(on_target))
    return out
