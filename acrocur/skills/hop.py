"""Hop: from rest, the same action at every landing; the task parameter is the steady speed.

A hop trial emits the action ``HOPS`` times (at the start and at each landing) and ends at the
last landing. Its speed is the mean horizontal COM speed over the steady hops,
αv = (x_com[HOPS] − x_com[STEADY_FROM]) / (t[HOPS] − t[STEADY_FROM]) (m/s), and ``spread`` the
standard deviation of the per-hop speeds over them (m/s): how steady the gait is. A trial
succeeds when every hop lands on the foot and the gait has settled: the mean speeds of the
steady hops' two halves differ by at most ``STEADY_DRIFT`` (a gait alternating long and short
hops is steady; one still speeding up is not, and has no steady speed to learn: ``unsteady``).
A failed trial still reports a speed: its mean COM speed from the start to where it ended.
"""

from __future__ import annotations

import numpy as np

from acrocur.action import Action, Piece
from acrocur.action_space import ActionSpace
from acrocur.simulator import Simulator
from acrocur.skills.base import Skill, trial_outcome
from acrocur.trial import TrialOutcome, TrialSpec

HOPS = 24  # actions emitted in a hop trial
STEADY_FROM = 12  # first landing of the steady part; the ones before are the start from rest
STEADY_DRIFT = 0.15  # m/s: the two halves of the steady hops may differ this much in speed
UNSTEADY = "unsteady"
BACKWARD_COST = 10.0  # landings an achieve score gives for each m/s of hopping backwards


class Hop(Skill):
    name = "hop"
    task_params = ("speed",)
    explore_grid = {"speed": (0.0, 3.0, 0.05)}
    tolerance = {"speed": 0.14}
    paper_range = {"speed": (0.5, 1.9)}

    @property
    def space(self) -> ActionSpace:
        lo, hi = self.morph.hip.range
        return ActionSpace(
            n_pieces=3,
            duration=(0.02 * self.tau, 1.6 * self.tau),
            theta=(max(lo, -1.5), min(hi, 1.5)),
            kp=(self._kp(5.0), self._kp(100.0)),
        )

    def seed_action(self) -> Action:
        """A quick forward lean, a short stiff swing back (the push-off), then the body held
        well forward, softly, until the landing: a steady hop at about 1 m/s on C1."""
        return Action(
            (
                Piece(round(0.27 * self.tau, 4), 0.25, round(self._kp(35.0), 2)),
                Piece(round(0.185 * self.tau, 4), -0.6, round(self._kp(25.0), 2)),
                Piece(0.0, 1.0, round(self._kp(13.0), 2)),
            )
        )

    def run_trial(self, sim: Simulator, spec: TrialSpec) -> TrialOutcome:
        sim.reset(*sim.rest_state())
        ep = sim.run(lambda landing, k: spec.action if k < HOPS else None)
        failure = None
        if ep.completed:
            achieved = steady_speed(ep.landings)
            if achieved["drift"] > STEADY_DRIFT:
                failure = UNSTEADY
        else:
            achieved = {"speed": mean_speed(ep)}
            failure = f"{ep.reason} at action {len(ep.landings) + 1}"
        return trial_outcome(spec, ep, achieved, failure)

    def achieve_score(self, outcome: TrialOutcome) -> float:
        # More landings before the fall is closer to a hop that never falls; among gaits that
        # stand, the steadier is closer to a success. Hopping backwards is no hop to start
        # from: each m/s backwards costs as much as BACKWARD_COST landings.
        score = -float(outcome.n_landings)
        if "drift" in outcome.achieved:
            score += min(outcome.achieved["drift"], 1.0)
        score += BACKWARD_COST * max(0.0, -outcome.achieved.get("speed", 0.0))
        in_grid = outcome.success and self.descriptor(outcome) is not None
        return score - (10.0 if in_grid else 0.0)

    def quality(self, outcome: TrialOutcome) -> float:
        return -outcome.achieved["spread"]


def mean_speed(ep) -> float:
    """m/s: the mean horizontal COM speed over a whole episode, the speed a failed trial had."""
    duration = ep.end.time - ep.start.time
    return (ep.end.com_x - ep.start.com_x) / duration if duration > 0 else 0.0


def steady_speed(landings) -> dict[str, float]:
    """αv and the spread of the per-hop speeds (m/s) over landings STEADY_FROM … HOPS."""
    steady = [L.state for L in landings[STEADY_FROM - 1 : HOPS]]
    x = np.array([s.com_x for s in steady])
    t = np.array([s.time for s in steady])
    per_hop = np.diff(x) / np.diff(t)
    speed = float((x[-1] - x[0]) / (t[-1] - t[0]))
    mid = len(steady) // 2
    first = (x[mid] - x[0]) / (t[mid] - t[0])
    second = (x[-1] - x[mid]) / (t[-1] - t[mid])
    return {
        "speed": speed,
        "spread": float(np.std(per_hop)),
        "drift": float(abs(second - first)),
        "hop_length": float(np.mean(np.diff(x))),
        "hop_time": float(np.mean(np.diff(t))),
    }
