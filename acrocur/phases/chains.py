"""Chains: the acrobatics skill's one phase, random chains of the learned skills.

Every trial is a fresh random chain (:meth:`Acrobatics.sample_chain`, fixed by the phase's seed
and the batch); nothing is searched or fitted, since each chained skill answers from its own
model (paper: "each skill returns actions that already lie on reliable manifolds"). The result
is the share of chains that succeed, kept as the acrobatics model's reliability.
"""

from __future__ import annotations

from collections.abc import Sequence

from acrocur.action import Action
from acrocur.phases.base import Draft, Phase
from acrocur.skill_model import ChainReliability
from acrocur.skills.acrobatics import Acrobatics
from acrocur.trial import TrialOutcome, TrialSpec

BATCH = 64


class Chains(Phase):
    name = "chains"

    def __init__(self, skill: Acrobatics, *, seed: tuple[int, ...], budget: int):
        super().__init__(seed=seed, budget=budget)
        self.skill = skill
        self.outcomes: list[tuple[int, bool, str | None]] = []
        self.model: ChainReliability | None = None

    def ask(self, batch: int) -> list[Draft]:
        rng = self.rng(batch)
        drafts = []
        for _ in range(min(BATCH, self.remaining)):
            chain = self.skill.sample_chain(rng)
            first = Action.from_list(chain[0]["action"])
            drafts.append(Draft(first, chain=self.skill.chain_text(chain)))
        return drafts

    def _tell(self, specs: Sequence[TrialSpec], outcomes: Sequence[TrialOutcome]) -> None:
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
        self.model = ChainReliability(
            skill=self.skill.name,
            skills=self.skill.chainable(),
            reliability=ok / n if n else None,
            validation={"trials": n, "successes": ok, "failures_by_skill": where},
            trial_ids=[t for t, _, _ in self.outcomes],
        )
