"""Chains: the acrobatics skill's phase, random chains of the learned skills.

Two steps, each a phase name in the log:

- ``qualify``: each candidate point of the chained skills (:meth:`Acrobatics.candidates`) is
  run once as a chain does it: a hop-flip or hop-roll twice in a row, the second after its
  own recovery and a ramp back to its speed, then a longer recovery
  (:meth:`Acrobatics.qualifying_chain`). A skill's trial asks 5 recovery hops, and a chain
  asks its skills to hop on to the next and to start again where they were learned. On C1
  (seed 1) 10 of the 93 hop-flip points that answer its box qualify; chains drawn from all 93
  never succeeded (0 of 2,000), from the 10, 66 % do (a one-link qualification, 12 points:
  25 %). At most half the budget goes here (``QUALIFY_SHARE``), the candidates spread evenly
  by trial id.
- ``chains``: every further trial is a fresh random chain (:meth:`Acrobatics.sample_chain`,
  fixed by the phase's seed and the batch) of qualified points only; a skill none of whose
  points qualified is not chained, and where no hop-flip or hop-roll point qualified, chains
  draw from every point. The share of chains that succeed is the acrobatics model's reliability.

Nothing is searched or fitted: each chained skill answers from its own model (paper: "each
skill returns actions that already lie on reliable manifolds").
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from acrocur.action import Action
from acrocur.phases.base import Draft, Phase
from acrocur.skill_model import ChainReliability
from acrocur.skills.acrobatics import Acrobatics
from acrocur.trial import TrialOutcome, TrialSpec

BATCH = 64
QUALIFY_SHARE = 0.5  # of the phase's budget, at most, for qualifying trials


class Chains(Phase):
    def __init__(self, skill: Acrobatics, *, seed: tuple[int, ...], budget: int):
        super().__init__(seed=seed, budget=budget)
        self.skill = skill
        self.outcomes: list[tuple[int, bool, str | None]] = []
        self.model: ChainReliability | None = None
        links = [link for name in skill.chainable() for link in skill.candidates(name)]
        most = int(budget * QUALIFY_SHARE)
        if len(links) > most:
            links = [links[i] for i in np.linspace(0, len(links) - 1, most).astype(int)]
        self.candidates = links
        self.qualified: dict[str, list[int]] = {name: [] for name in skill.chainable()}
        self._asked = 0  # candidates asked so far

    @property
    def name(self) -> str:  # the phase its trials are logged under
        return "qualify" if self.qualifying else "chains"

    @property
    def qualifying(self) -> bool:
        return self._asked < len(self.candidates)

    def ask(self, batch: int) -> list[Draft]:
        if self.qualifying:
            links = self.candidates[self._asked : self._asked + min(BATCH, self.remaining)]
            return [
                Draft(
                    Action.from_list(link["action"]),
                    chain=self.skill.chain_text(self.skill.qualifying_chain(link)),
                )
                for link in links
            ]
        rng = self.rng(batch)
        drafts = []
        for _ in range(min(BATCH, self.remaining)):
            chain = self.skill.sample_chain(rng, qualified=self.qualified)
            first = Action.from_list(chain[0]["action"])
            drafts.append(Draft(first, chain=self.skill.chain_text(chain)))
        return drafts

    def _tell(self, specs: Sequence[TrialSpec], outcomes: Sequence[TrialOutcome]) -> None:
        if self.qualifying:
            links = self.candidates[self._asked : self._asked + len(outcomes)]
            self._asked += len(outcomes)
            for link, out in zip(links, outcomes, strict=True):
                if out.success:
                    self.qualified[link["skill"]].append(link["trial_id"])
        else:
            self.outcomes += [(o.trial_id, o.success, o.failure) for o in outcomes]
        if self.remaining <= 0:
            self._conclude()

    def _conclude(self) -> None:
        n = len(self.outcomes)
        ok = sum(s for _, s, _ in self.outcomes)
        where: dict[str, int] = {}
        for _, s, failure in self.outcomes:
            if not s:
                # "fall:leg in recovery hop 2 after hop-flip #3" -> "hop-flip" failures
                stage = (failure or "").rsplit(" ", 2)
                key = stage[-2] if len(stage) >= 2 and stage[-1].startswith("#") else "other"
                where[key] = where.get(key, 0) + 1
        qualified = {k: sorted(v) for k, v in self.qualified.items()}
        self.model = ChainReliability(
            skill=self.skill.name,
            skills=self.skill.chainable(),
            reliability=ok / n if n else None,
            validation={
                "trials": n,
                "successes": ok,
                "failures_by_skill": where,
                "candidates": len(self.candidates),
                "qualified": {k: len(v) for k, v in qualified.items()},
            },
            trial_ids=[t for t, _, _ in self.outcomes],
            qualified=qualified if any(qualified.values()) else None,
        )
