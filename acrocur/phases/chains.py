"""Chains: the acrobatics skill's phase, random chains of the learned skills.

Two steps, each a phase name in the log:

- ``qualify`` (at most ``QUALIFY_SHARE`` of the budget): each candidate point of the chained
  skills is run once as a chain does it (:meth:`Acrobatics.qualifying_chain`), which asks more
  than a skill's trial: to hop on to the next link, and to start again where it was learned.
- ``chains``: random chains (:meth:`Acrobatics.sample_chain`) of the qualified points. In the
  first ``PRUNE_SHARE`` each failure is charged to its link and to its pair with the link before
  (:meth:`Acrobatics.charged_link`); a point or pair charged too often is drawn no more. The
  share of the second half's chains that succeed is the acrobatics model's reliability.

Nothing is searched or fitted: each chained skill answers from its own model (paper: "each
skill returns actions that already lie on reliable manifolds"). Why so: docs/decisions.md.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np

from acrocur.action import Action
from acrocur.phases.base import Draft, Phase
from acrocur.skill_model import ChainReliability
from acrocur.skills.acrobatics import Acrobatics
from acrocur.trial import TrialOutcome, TrialSpec

BATCH = 64
QUALIFY_SHARE = 0.5  # of the phase's budget, at most, for qualifying trials
PRUNE_SHARE = 0.5  # of the chains, the first: failing points are dropped as they show
# A chain of 5 links (spec §9) succeeds 90 % of the time only where each holds about 98 %.
DROP_RATE = 0.05  # a point is dropped where more of the chains it was in fell at it
# Failures charged to a point before its rate is trusted. Few: with a hundred points or more
# chained, each is in only a few chains of the first half.
DROP_AFTER = 2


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
        self._prune_until = int((budget - len(links)) * PRUNE_SHARE)  # chain trials that prune
        self.dropped: dict[str, list[int]] = {name: [] for name in skill.chainable()}
        self._chained: dict[tuple[str, int], list[int]] = {}  # point -> [chains, charged]
        self._paired: dict[tuple[int, int], list[int]] = {}  # (point, next) -> [chains, charged]
        self.avoid: list[tuple[int, int]] = []  # the pairs dropped
        self.pruning_outcomes: list[tuple[int, bool, str | None]] = []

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
        n = min(BATCH, self.remaining)
        if self.pruning:  # a batch prunes or measures, not both
            n = min(n, self._prune_until - len(self.pruning_outcomes))
        drawn, avoid = self.drawn(), set(self.avoid)
        drafts = []
        for _ in range(n):
            chain = self.skill.sample_chain(rng, qualified=drawn, avoid=avoid)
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
        elif self.pruning:
            self.pruning_outcomes += [(o.trial_id, o.success, o.failure) for o in outcomes]
            for spec, out in zip(specs, outcomes, strict=True):
                self._charge(json.loads(spec.chain), out)
            self._drop()
        else:
            self.outcomes += [(o.trial_id, o.success, o.failure) for o in outcomes]
        if self.remaining <= 0:
            self._conclude()

    @property
    def pruning(self) -> bool:
        return len(self.pruning_outcomes) < self._prune_until

    def drawn(self) -> dict[str, list[int]]:
        """The qualified points chains draw now: those not dropped."""
        return {
            k: [t for t in ids if t not in self.dropped[k]] for k, ids in self.qualified.items()
        }

    def _charge(self, chain: list[dict], outcome: TrialOutcome) -> None:
        """Counts a chain for each link it reached, and for each pair of links one after the
        other, and its failure against the link charged and its pair with the link before."""
        charged = None if outcome.success else self.skill.charged_link(outcome.failure)
        reached = chain if charged is None else chain[: charged + 1]
        for i, link in enumerate(reached):
            if "trial_id" in link:
                _count(self._chained, (link["skill"], link["trial_id"]), i == charged)
            if i and "trial_id" in link and "trial_id" in reached[i - 1]:
                pair = (reached[i - 1]["trial_id"], link["trial_id"])
                _count(self._paired, pair, i == charged)

    def _drop(self) -> None:
        """Drops the points charged with more than DROP_RATE of their chains, worst first, while
        a hop-flip or hop-roll point is left to chain (drawing all of them would chain every
        point of the models, qualified or not); and the pairs of points charged so, which
        chains then do not draw one after the other."""
        worst = sorted(
            (
                (charged / n, skill, t)
                for (skill, t), (n, charged) in self._chained.items()
                if _charged_too_often(n, charged)
                and t in self.qualified.get(skill, []) and t not in self.dropped[skill]
            ),
            reverse=True,
        )  # fmt: skip
        for _, skill, t in worst:
            left = self.drawn()
            if skill != "flip" and sum(len(v) for k, v in left.items() if k != "flip") <= 1:
                continue
            self.dropped[skill].append(t)
        self.avoid += sorted(
            pair
            for pair, (n, charged) in self._paired.items()
            if _charged_too_often(n, charged) and pair not in self.avoid
        )

    def _conclude(self) -> None:
        n = len(self.outcomes)
        ok = sum(s for _, s, _ in self.outcomes)
        where: dict[str, int] = {}
        for _, s, failure in self.outcomes:
            if not s:
                # "fall:leg in recovery hop 2 after hop-flip #3" -> "hop-flip" failures
                named = self.skill.named_link(failure)
                key = named[0] if named else "other"
                where[key] = where.get(key, 0) + 1
        drawn = {k: sorted(v) for k, v in self.drawn().items()}
        self.model = ChainReliability(
            skill=self.skill.name,
            skills=self.skill.chainable(),
            reliability=ok / n if n else None,
            validation={
                "trials": n,
                "successes": ok,
                "failures_by_skill": where,
                "candidates": len(self.candidates),
                "qualified": {k: len(v) for k, v in self.qualified.items()},
                # the first half's chains, which dropped the points that made them fail
                "pruning": {
                    "trials": len(self.pruning_outcomes),
                    "successes": sum(s for _, s, _ in self.pruning_outcomes),
                    "dropped": {k: sorted(v) for k, v in self.dropped.items()},
                    "pairs_dropped": len(self.avoid),
                },
            },
            trial_ids=[t for t, _, _ in self.pruning_outcomes + self.outcomes],
            qualified=drawn if any(drawn.values()) else None,
            avoid=list(self.avoid),
        )


def _count(table: dict, key, charged: bool) -> None:
    """One more chain for ``key`` (a point or a pair of points) in ``table``, and one more
    failure charged to it where ``charged``."""
    counts = table.setdefault(key, [0, 0])
    counts[0] += 1
    counts[1] += int(charged)


def _charged_too_often(chains: int, charged: int) -> bool:
    """Whether a point or pair charged with ``charged`` of the ``chains`` it was in is dropped:
    more than DROP_RATE of them, once DROP_AFTER failures are."""
    return charged >= DROP_AFTER and charged > DROP_RATE * chains
