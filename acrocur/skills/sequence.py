"""A trial as a sequence of stages (spec §5): hops at a speed, a skill's action, recovery hops.

One action is emitted per stage, at the start and at each landing; a ramp stage repeats until
its speed is reached. A skill's stage ends at its landing; the recovery hop after it checks the
turn (one full turn, either way round) and hands the hops on to the skill's recovery
(``recovery.py``) or, without a fitted one, to the rule's hop speed R(s). A sequence that ends on
recovery hops must end upright, the leg within ``UPRIGHT`` of vertical (else ``fall:lean``).
:meth:`Sequence.failure` says which stage failed, :meth:`Sequence.skill_results` what each
skill's motion achieved:

    length  αl = x_foot(landing) − x_foot(take-off)     (m; a roll's from the foot at its start)
    height  αh = the figure's highest point above the ground in the skill's stage (m)
    turn       = pitch(landing) − pitch(skill start)    (rad)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acrocur.action import Action
from acrocur.gaits import GaitLibrary
from acrocur.recovery import (
    RECOVERY_HOPS,
    Recovering,
    RecoveryModel,
    SettlingRecovery,
    recovery_speed,
)
from acrocur.simulator import Episode, Simulator
from acrocur.skill_model import ChainModel
from acrocur.trial import TrialOutcome

FULL_TURN_SLACK = 0.8  # rad: a flip or roll turns 2π ± this before it lands
NO_FULL_TURN = "no full turn"
# rad: the leg's greatest lean from vertical at the last recovery landing. A figure that lands
# five recovery hops while it tips over slowly is falling, not hopping on (docs/decisions.md).
UPRIGHT = 0.2
LEANING = "fall:lean"


def stood(outcome: TrialOutcome) -> float:
    """How near a trial came to success, in landings (``Skill.stood``, the hop-roll's): the
    landings it stood, less a share of one for leaning past ``UPRIGHT`` at the end (its measure
    ``lean``), so that a ``fall:lean`` leaning 0.4 rad ranks half a landing below one that ends
    upright and above any that fell a landing sooner. Without the share every lean failure
    ranks alike, and CMA-ES has nothing to follow toward an upright ending."""
    over = max(0.0, outcome.achieved.get("lean", 0.0) - UPRIGHT)
    return outcome.n_landings - over / (over + UPRIGHT)


@dataclass(frozen=True)
class Stage:
    # "hop" (at ``speed``, the hop model's action), "gait" (at ``speed``, held on the gait
    # library's orbit by feedback), "skill" (``action``), "recover" (at R of the last landing;
    # a fitted recovery ramps toward ``speed`` where given), "ramp" (from R toward ``speed``:
    # ``share`` of the way by the rule; with a fitted recovery, repeated until its gait is at
    # ``speed``, ``repeats`` hops at most)
    kind: str
    label: str  # where a failure happened: "hop 3", "the hop-flip", "recovery hop 2"
    action: Action | None = None
    speed: float | None = None
    body_contact: bool = False  # the body may touch the ground (a roll)
    from_start: bool = False  # a skill's length counts from its start, not its take-off
    share: float = 1.0  # how far a ramp hop has come from R to ``speed``
    repeats: int = 1  # a ramp's hops at most, with a fitted recovery
    # the R a skill's recovery hops use, fitted where the skill was learned with one; None: the
    # rule (the flip)
    recovery: RecoveryModel | None = None


@dataclass
class SkillResult:
    """What one skill stage of a sequence achieved; ``landed`` False where it never landed."""

    landed: bool
    length: float = math.nan
    height: float = math.nan
    turn: float = math.nan
    full_turn: bool = False
    recovery_speed: float = math.nan
    spread: float = 0.0  # m/s, std of the recovery hops' speeds after it
    body_touched: bool = False  # the body touched the ground in it (allowed only in a roll)


class Sequence:
    """The controller of one trial's stages, and the reading of its episode."""

    def __init__(
        self,
        stages: list[Stage],
        hop: ChainModel,
        recovering: Recovering | None = None,
        gaits: GaitLibrary | None = None,
        settling: bool = False,
    ):
        """``recovering``: a fitted recovery already under way where the stages begin with its
        hops (a sequence started from a landing rather than from rest); ``gaits``: the library
        the "gait" stages hop on; ``settling``: the skills' recoveries ramp as a chain's do,
        waiting for each gait (``recovery.SettlingRecovery``)."""
        self.stages = stages
        self.hop = hop
        self.gaits = gaits
        self.settling = settling
        # skill stage -> (pitch, foot x, the action's index in the episode)
        self._start: dict[int, tuple[float, float, int]] = {}
        self._recovery: float | None = None  # m/s, the rule's R
        self._recovering = recovering  # the fitted recovery under way
        self._caught: dict[int, float] = {}  # skill stage -> speed its recovery caught, m/s
        self._emitted: list[int] = []  # the stage of each action emitted
        # m/s, per action emitted: the gait a fitted recovery held (NaN for any other action)
        self.held: list[float] = []
        self.turn_failed_at: int | None = None  # the stage a turn check ended the trial at

    @staticmethod
    def recovery(
        n: int = RECOVERY_HOPS, after: str = "", toward: float | None = None
    ) -> list[Stage]:
        suffix = f" after {after}" if after else ""
        return [Stage("recover", f"recovery hop {i + 1}{suffix}", speed=toward) for i in range(n)]

    @staticmethod
    def ramp(speed: float, n: int, before: str = "", most: int = 1) -> list[Stage]:
        """``n`` hops changing speed evenly from the last R toward ``speed`` by the rule; with
        a fitted recovery, the last of them repeats until its gait is there (``most`` hops)."""
        suffix = f" before {before}" if before else ""
        return [
            Stage(
                "ramp",
                f"speed-change hop {i + 1}{suffix}",
                speed=speed,
                share=(i + 1) / (n + 1),
                repeats=most if i == n - 1 else 1,
            )
            for i in range(n)
        ]

    @staticmethod
    def hops(speed: float, n: int, before: str = "", on_gait: bool = False) -> list[Stage]:
        """``n`` hops at ``speed``: the hop model's action, or with ``on_gait`` the gait
        library's hop with its feedback."""
        suffix = f" before {before}" if before else ""
        kind = "gait" if on_gait else "hop"
        return [Stage(kind, f"hop {i + 1}{suffix}", speed=speed) for i in range(n)]

    def run(self, sim: Simulator) -> Episode:
        start = sim.physics.state()
        return sim.run(
            lambda landing, k: self._control(landing, k, start),
            allow_body_contact=self.body_contact_allowed,
            track_height=True,
        )

    def body_contact_allowed(self, k: int) -> bool:
        """Whether the body may touch the ground while action ``k`` (0-based, already emitted)
        runs: where its stage's motion allows it (a roll). An action's index is its stage's
        only until a ramp hop repeats (in a chain, until its gait reaches the next skill's
        speed); judged by the stage of their index, the rolls after one would fall on touching."""
        return self.stages[self._emitted[k]].body_contact

    def _next_stage(self) -> int:
        """The stage of the next action: the one after the last, or the last again where it is
        a ramp whose fitted recovery has not reached its speed."""
        if not self._emitted:
            return 0
        i = self._emitted[-1]
        stage, r = self.stages[i], self._recovering
        if stage.kind == "ramp" and r is not None and r.gait is not None:
            repeated = len(self._emitted) - self._emitted.index(i)
            if repeated < stage.repeats and not r.holds(stage.speed):
                return i
        return i + 1

    def _control(self, landing, k: int, start) -> Action | None:
        i = self._next_stage()
        if i >= len(self.stages):
            return None
        stage = self.stages[i]
        state = landing.state if landing is not None else start
        if i > 0 and self.stages[i - 1].kind == "skill" and self._emitted[-1] == i - 1:
            skill = self.stages[i - 1]
            pitch0, _, _ = self._start[i - 1]
            if abs(abs(state.pitch - pitch0) - 2 * math.pi) > FULL_TURN_SLACK:
                self.turn_failed_at = i - 1
                return None
            self._recovery = recovery_speed(self.hop, state)
            r = skill.recovery
            self._recovering = r.start(state, self.settling) if r is not None else None
        if stage.kind == "ramp" and self.gaits is not None and self._hopped_on_gait(i):
            # a ramp from hops at a speed (a perform's hop link): the gait held ramps on from
            # the one nearest this landing, waiting for each, as a chain's recovery ramps
            moving = RecoveryModel([], self.gaits, stage.speed)
            self._recovering = SettlingRecovery(moving, [], stage.speed)
        self._emitted.append(i)
        self.held.append(math.nan)
        if stage.kind == "skill":
            self._start[i] = (state.pitch, state.foot_x, k)
            return stage.action
        if stage.kind == "hop":
            return self.hop.action_for(stage.speed)
        if stage.kind == "gait":
            return self.gaits.hop_at(stage.speed, state)
        if self._recovering is not None:  # recover or ramp, with the fitted recovery
            action = self._recovering.next(state, toward=stage.speed)
            self.held[-1] = self._recovering.speed
            skill_stage = max((j for j in self._start if j < i), default=None)
            caught = self._recovering.gait is not None
            if skill_stage is not None and caught and skill_stage not in self._caught:
                self._caught[skill_stage] = self._recovering.speed
            return action
        if stage.kind == "ramp":
            return self.hop.action_for(
                self._recovery + stage.share * (stage.speed - self._recovery)
            )
        return self.hop.action_for(self._recovery)

    def _hopped_on_gait(self, i: int) -> bool:
        """Whether stage ``i`` follows hops at a speed (gait or hop stages), not a recovery."""
        return i > 0 and self._emitted[-1] == i - 1 and self.stages[i - 1].kind in ("gait", "hop")

    # --- reading the episode -----------------------------------------------------------------
    def failure(self, ep: Episode) -> str | None:
        """None for a whole sequence; else why and where: "fall:leg in recovery hop 1", or
        "fall:lean in recovery hop 5" where the recovery hops all land but the last leaves the
        figure leaning over (``UPRIGHT``)."""
        stage = self.failed_stage(ep)
        if stage is None:
            return None
        if self.turn_failed_at is not None:
            return f"{NO_FULL_TURN} in {self.stages[stage].label}"
        if not ep.completed:
            return f"{ep.reason} in {self.stages[stage].label}"
        return f"{LEANING} in {self.stages[stage].label}"

    def failed_stage(self, ep: Episode) -> int | None:
        """The index of the stage the sequence failed in (:meth:`failure`); None for a whole
        one."""
        if self.turn_failed_at is not None:
            return self.turn_failed_at
        if not ep.completed:
            return self._emitted[min(len(ep.landings), len(self._emitted) - 1)]
        lean = self.final_lean(ep)
        if lean is not None and lean > UPRIGHT:
            return len(self.stages) - 1
        return None

    def mean_speed(self, ep: Episode, first: int, last: int) -> float | None:
        """m/s: the mean COM speed over the hops of stages ``first`` … ``last`` (one action
        each), from the state the first took off from to the landing of the last; None where
        the last did not land."""
        if first not in self._emitted or last not in self._emitted:
            return None
        a, b = self._emitted.index(first), self._emitted.index(last) + 1  # actions, landings
        if b > len(ep.landings):
            return None
        s0 = ep.start if a == 0 else ep.landings[a - 1].state
        s1 = ep.landings[b - 1].state
        return (s1.com_x - s0.com_x) / (s1.time - s0.time)

    def final_lean(self, ep: Episode) -> float | None:
        """rad: how far the leg leans from vertical at the last landing, where the sequence
        ends on recovery hops and every stage landed; else None."""
        whole = ep.completed and self.turn_failed_at is None and bool(ep.landings)
        if not (whole and self.stages and self.stages[-1].kind == "recover"):
            return None
        return abs(ep.landings[-1].state.folded_pitch)

    def skill_results(self, ep: Episode) -> list[SkillResult]:
        """One result per skill stage, in order."""
        out = []
        for i, stage in enumerate(self.stages):
            if stage.kind != "skill":
                continue
            k = self._start.get(i, (0, 0, len(ep.landings)))[2]  # the skill's action
            if k >= len(ep.landings):
                out.append(SkillResult(False))
                continue
            land = ep.landings[k]  # the landing that ends the skill's stage
            pitch0, foot0, _ = self._start[i]
            turn = land.state.pitch - pitch0
            take_off = foot0 if stage.from_start else land.takeoff_foot_x
            recovery = [L.state for L in ep.landings[k + 1 : k + 1 + RECOVERY_HOPS]]
            out.append(
                SkillResult(
                    landed=True,
                    length=land.state.foot_x - take_off,
                    height=land.peak_height,
                    turn=turn,
                    full_turn=abs(abs(turn) - 2 * math.pi) <= FULL_TURN_SLACK,
                    recovery_speed=(
                        self._caught.get(i, math.nan)
                        if stage.recovery is not None
                        else recovery_speed(self.hop, land.state)
                    ),
                    spread=hop_spread(recovery),
                    body_touched=k in ep.body_touched,
                )
            )
        return out


def hop_spread(states) -> float:
    """m/s: the standard deviation of the COM speeds of the hops between ``states`` (landing
    states in order; 0 with fewer than three)."""
    if len(states) < 3:
        return 0.0
    x = np.array([s.com_x for s in states])
    t = np.array([s.time for s in states])
    return float(np.std(np.diff(x) / np.diff(t)))
