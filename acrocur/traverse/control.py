"""The control both a rehearsal and a traversal run on (``Simulator.run``): at each landing a
hop on the cruise gait, a jump, or a hop of the jump's recovery back to the cruise gait.

A jump must turn in full and its recovery must hold the cruise gait again before the next
choice; on a terrain, every landing must have the whole foot on free ground. What comes after
(a rehearsal's few settling hops, a traversal's planner) is a subclass's: :meth:`Control.begin`
and :meth:`Control.on_gait`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from acrocur.action import Action
from acrocur.gaits import GaitLibrary
from acrocur.recovery import RECOVERY_HOPS, RecoveryModel
from acrocur.simulator import Landing
from acrocur.skills.acrobatics import ROLLS
from acrocur.skills.sequence import FULL_TURN_SLACK
from acrocur.terrain import Terrain
from acrocur.traverse.jumps import Jump


@dataclass
class Fired:
    """A jump fired in an episode."""

    skill: str
    action: list
    at: float  # m, the take-off's foot centre
    pitch: float  # rad at the take-off
    jump: Jump | None = None  # None in a rehearsal
    landing: Landing | None = None
    time: float = 0.0  # s at the take-off
    # whether the planner's forward model (``Lookahead``) saw it succeed from here; None where
    # it was not asked
    foreseen: bool | None = None


def foot_free(terrain: Terrain, x: float, foot: float) -> bool:
    """Whether a foot ``foot`` m long, its centre at x (m), lies wholly on free ground."""
    return terrain.free(x - foot / 2, x + foot / 2)


class Control:
    """An episode's control from landing state ``start``, on the gait at ``cruise`` m/s: a jump
    once fired is followed by its skill's recovery (``recoveries``) until that holds the cruise
    gait again. With ``terrain``, a landing not wholly on free ground (a foot ``foot`` m long)
    ends the episode in failure."""

    def __init__(
        self,
        start,
        gaits: GaitLibrary,
        cruise: float,
        recoveries: dict[str, RecoveryModel],
        *,
        terrain: Terrain | None = None,
        foot: float = 0.0,
    ):
        self.start, self.gaits, self.cruise, self.recoveries = start, gaits, cruise, recoveries
        self.terrain, self.foot = terrain, foot
        self.mode = "cruise"  # cruise | jump | recover
        self.held = 0  # hops on the cruise gait since it was last caught
        self.recovering = None
        self.recovery_hops = 0
        self.fired: list[Fired] = []
        self.rolls: set[int] = set()  # actions (0-based) that are rolls
        self.failure: str | None = None

    def body_allowed(self, k: int) -> bool:
        return k in self.rolls

    def __call__(self, landing: Landing | None, k: int) -> Action | None:
        if landing is None:
            return self.begin()
        state = landing.state
        if self.terrain is not None:
            where = self.off_ground(state.foot_x)
            if where is not None:
                self.failure = f"landed {where}"
                return None
        if self.mode == "jump":
            fired = self.fired[-1]
            fired.landing = landing
            if abs(abs(state.pitch - fired.pitch) - 2 * math.pi) > FULL_TURN_SLACK:
                self.failure = f"no full turn in the {fired.skill} #{len(self.fired)}"
                return None
            self.recovering = self.recoveries[fired.skill].start(state, settling=True)
            self.mode, self.recovery_hops, self.held = "recover", 0, 0
        if self.mode == "recover":
            if self.recovery_hops >= RECOVERY_HOPS and self.recovering.holds(self.cruise):
                self.mode = "cruise"
            elif self.gives_up():
                return None
            else:
                self.recovery_hops += 1
                return self.recovering.next(state, toward=self.cruise)
        return self.on_gait(landing, k)

    def begin(self) -> Action | None:
        """The action from the landing the episode starts in: a hop on the cruise gait."""
        return self.cruise_hop(self.start)

    def gives_up(self) -> bool:
        """Whether the recovery has hopped too long without holding the cruise gait (saying
        so in ``failure``); never, here."""
        return False

    def on_gait(self, landing: Landing, k: int) -> Action | None:
        """The action from a landing on the cruise gait (none jumped, or the recovery holds
        it): a hop on."""
        return self.cruise_hop(landing.state)

    def cruise_hop(self, state, speed: float | None = None) -> Action:
        """A hop on the gait: at the cruise speed, or at ``speed`` m/s."""
        self.held += 1
        return self.gaits.hop_at(self.cruise if speed is None else speed, state)

    def fire(self, state, k: int, skill: str, action: list, jump: Jump | None = None) -> Action:
        """Fire ``action`` (a jump of ``skill``) from landing ``state``, the episode's k-th."""
        fired = Fired(skill, action, state.foot_x, state.pitch, jump, time=state.time)
        self.fired.append(fired)
        if skill in ROLLS:
            self.rolls.add(k)
        self.mode = "jump"
        return Action.from_list(action)

    def off_ground(self, x: float) -> str | None:
        """Where a landing with the foot's centre at x (m) is not all on free ground, heel to
        toe ("in gap 1 at …", "on obstacle 2 at …"); None where it is. (A gap is drawn, not
        carved: ``mjcf._add_terrain``. A foot any of whose sole is over one falls in.)"""
        if foot_free(self.terrain, x, self.foot):
            return None
        where = self.terrain.feature_at(x, margin=self.foot / 2)
        return ("in " if where.startswith("gap") else "on ") + where
