"""Hop recovery: after a flip (or a roll) lands, hop takes over at the speed R(s) of the
landing state s (paper, section 3: R : s → αv, the hop speed most likely to recover).

Two forms:

- the **rule** (:func:`recovery_speed`), used while the log holds no landing of a skill to learn
  from (the flip's trials): the hop speed nearest the landing's own forward COM speed, within
  the hop model's verified range, so the first recovery hop neither brakes nor pushes much;
- the **fitted R** (:class:`RecoveryModel`), learned from the landing states in the log before
  each later skill (:func:`fit`): every sampled landing state is set again in the simulator
  and hopped on from at each of ``SPEEDS`` hop speeds for ``RECOVERY_HOPS`` hops; a new state
  gets the speed that recovered best over its ``NEIGHBOURS`` nearest fitted states (in
  standardised forward and vertical COM speed, pitch and hip angle). Measured on C1 (seed 1):
  of 150 held-out flip landings, the rule recovers 5, the fitted R 12, the best speed for each
  29.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from acrocur.physics import FigureState
from acrocur.skill_model import ChainModel

RECOVERY_HOPS = 5  # hops after the skill's landing (spec §5)
SPEEDS = 10  # hop speeds tried from each landing state, evenly over hop's verified range
STATES = 300  # landing states a fit samples from the log at most
NEIGHBOURS = 5


def recovery_speed(hop: ChainModel, landing: FigureState) -> float:
    """m/s: R(s) by the rule, the hop speed to recover from landing state ``landing``."""
    lo, hi = hop.verified
    return min(hi, max(lo, landing.com_vx))


def features(state: FigureState) -> list[float]:
    """What R looks at: forward and vertical COM speed (m/s), pitch folded to ±π and the hip
    angle (rad)."""
    return [state.com_vx, state.com_vz, state.folded_pitch, state.hip]


@dataclass
class RecoveryModel:
    """R fitted from landing states: ``hops[i, j]``, how many of ``RECOVERY_HOPS`` hops (plus one
    for all of them) state ``i`` stood at speed ``speeds[j]``."""

    speeds: list[float]  # m/s
    states: list[list[float]]  # features of the fitted landing states
    hops: list[list[int]]
    trial_ids: list[int]

    def __post_init__(self) -> None:
        self._x = np.array(self.states, dtype=float).reshape(len(self.states), 4)
        self._mu = self._x.mean(axis=0)
        self._sd = self._x.std(axis=0) + 1e-9
        self._hops = np.array(self.hops, dtype=float).reshape(len(self.states), len(self.speeds))

    def speed_for(self, state: FigureState, default: float) -> float:
        """m/s: the speed that recovered best from the nearest fitted states (ties: slower);
        ``default`` where those tell the speeds apart in nothing."""
        if not self.states:
            return default
        d2 = (((self._x - np.array(features(state))) / self._sd) ** 2).sum(axis=1)
        near = np.argsort(d2, kind="stable")[:NEIGHBOURS]
        total = self._hops[near].sum(axis=0)
        if total.max() == total.min():
            return default
        return float(self.speeds[int(total.argmax())])

    @property
    def recovered(self) -> float:
        """Share of the fitted states that some speed recovered for all the hops."""
        return float((self._hops.max(axis=1) > RECOVERY_HOPS).mean()) if self.states else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "recovery",
            "skill": "recovery",
            "speeds": self.speeds,
            "states": self.states,
            "hops": self.hops,
            "trial_ids": self.trial_ids,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RecoveryModel:
        return cls(d["speeds"], d["states"], d["hops"], d["trial_ids"])


def fit(sim, hop: ChainModel, landings: Sequence[tuple[int, FigureState]]) -> RecoveryModel:
    """R from ``(trial id, landing state)`` pairs: each state hopped on from at every speed."""
    lo, hi = hop.verified
    speeds = [float(v) for v in np.linspace(lo, hi, SPEEDS)]
    states, hops, ids = [], [], []
    for trial_id, state in landings:
        row = []
        for v in speeds:
            action = hop.action_for(v)
            sim.reset(np.array(state.qpos), np.array(state.qvel))
            ep = sim.run(lambda landing, k, a=action: a if k < RECOVERY_HOPS else None)
            row.append(len(ep.landings) + int(ep.completed))
        states.append(features(state))
        hops.append(row)
        ids.append(trial_id)
    return RecoveryModel(speeds, states, hops, ids)
