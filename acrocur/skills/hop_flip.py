"""Hop-flip: a flip thrown from a hop at speed αv (the trial: ``skills/from_hop.py``).

It has no seed of its own: its achieve phase starts from what the flip learned (paper, §3: "a
flip from rest is not much different from a flip from a slow hop"), every anchor of the run's
flip model tried from the slowest verified hop, and explore moves on to faster hops.
"""

from __future__ import annotations

from acrocur.action import Action
from acrocur.action_space import ActionSpace
from acrocur.skills.flip import Flip
from acrocur.skills.from_hop import FromHop


class HopFlip(FromHop):
    name = "hop-flip"
    needs = ("hop", "flip")
    recovery_skills = ("hop-flip",)  # its trials recover with the R fitted for it
    explore_grid = {
        "speed": (0.0, 3.0, 0.1),
        "length": (0.0, 4.0, 0.1),
        "height": (0.8, 3.0, 0.05),
    }
    # 10 % of the paper's ranges (speed: hop's tolerance, the distance unit of the model)
    tolerance = {"speed": 0.14, "length": 0.11, "height": 0.02}
    paper_range = {"speed": (0.5, 1.9), "length": (1.2, 2.3), "height": (1.5, 1.7)}
    explore_scale = Flip.explore_scale  # its successes lie on as thin a manifold as the flip's
    # Its height comes with its length, as a roll's does (skills/hop_roll.py): at one hop speed
    # the successes scatter about a line through their length, wider than a tenth of any height
    # box they could verify; so a request gives the speed and the length (docs/decisions.md).
    follows = ("height",)
    # Its own R a quarter into its explore, as the flip and the hop-roll fit theirs: a hop-flip
    # lands unlike the flip whose R its first trials take.
    refits_recovery_at = 0.25

    @property
    def space(self) -> ActionSpace:
        return Flip(self.morph).space

    def seed_action(self) -> Action:
        """The flip model's action for the middle of its verified range."""
        flip = self.bound("flip")
        lo, hi = flip.verified
        return flip.action_for((lo + hi) / 2)

    def seed_candidates(self) -> list[tuple[Action, dict[str, float]]]:
        init = self.seed_init()
        return [(a.action, init) for a in self.bound("flip").anchors]
