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
  draw from every point. In the first half of the chains (``PRUNE_SHARE``) each failure is
  charged to the link it fell at (:meth:`Acrobatics.charged_link`), and a point charged with
  more than ``DROP_RATE`` of the chains it was in (once ``DROP_AFTER`` failures are) is drawn
  no more. The second half draws from the points left, and the share of its chains that
  succeed is the acrobatics model's reliability: what a chain drawn from the model's points
  gives. A chain of 5 needs each link to hold about 98 % of the time, so a point is dropped
  at 5 % charged, after 2 failures. A pair of points, one after the other, is charged and
  dropped the same way, and chains draw the later link again where its pair was dropped: a
  chain's first link starts where its point was learned, so its landing, and what follows it,
  is the same every time, and on C1 (seed 1) one hop-flip point fell in all 20 chains that one
  hop-roll point opened and it followed, and in 4 of its 701 other chains. On C1 the second
  half's chains succeed 97 % / 92 % (seed 1 / seed 2), where at 20 % after 5 failures and
  with no pairs 77 % / 60 % did (docs/decisions.md, "Chains that hold: drop at 5 %, after 2
  failures, and pairs too").

Nothing is searched or fitted: each chained skill answers from its own model (paper: "each
skill returns actions that already lie on reliable manifolds").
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
DROP_RATE = 0.05  # a point is dropped where more of the chains it was in fell at it
# Failures charged to a point before its rate is trusted. Two: seed 2's hop-rolls spread over
# 129 points, 10-20 chains each, and a point falling in 3 of 9 never reached 5 failures.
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
