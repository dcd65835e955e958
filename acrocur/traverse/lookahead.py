"""The planner's forward model: from a landing of the traversal, a jump (its recovery and a few
cruise hops after) or a line-up hop simulated on the traversal's terrain, every landing checked
for free ground.

The figure's world is deterministic and a landing's (qpos, qvel) is its whole state (no warm
start, ``simulator.Loop``), so what it foresees is what then happens, bit for bit
(``tests/test_traverse.py``). It is a rehearsal made at the take-off itself: the rehearsals'
nearest take-off alone often tells wrongly, since take-offs close together can differ.
"""

from __future__ import annotations

import numpy as np

from acrocur.simulator import Episode, Simulator
from acrocur.terrain import Terrain
from acrocur.traverse.control import foot_free
from acrocur.traverse.jumps import Jump
from acrocur.traverse.rehearsal import RehearsalControl


class Lookahead:
    """Jumps and hops simulated ahead on ``terrain`` for the traversal of ``way`` (a
    ``Runway``: its body, timestep, gaits, cruise speed and recoveries); ``runs`` counts
    them."""

    def __init__(self, way, terrain: Terrain):
        self.way, self.terrain = way, terrain
        self.sim = Simulator(way.morph, timestep=way.timestep, terrain=terrain)
        self.runs = 0  # jumps and hops simulated so far
        self.episode: Episode | None = None  # the last one simulated

    def succeeds(self, state, jump: Jump) -> bool:
        """Whether ``jump`` fired from landing ``state`` lands on free ground, turns in full
        and its recovery holds the cruise gait again without a fall (and ``SETTLE_HOPS``
        cruise hops after it land on free ground too)."""
        self.runs += 1
        way, sim = self.way, self.sim
        sim.reset(np.asarray(state.qpos), np.asarray(state.qvel))
        control = RehearsalControl(
            sim.physics.state(),
            way.gaits,
            way.cruise,
            way.recoveries,
            jump.as_link(),
            terrain=self.terrain,
            foot=way.morph.foot.length,
        )
        ep = self.episode = sim.run(control, allow_body_contact=control.body_allowed)
        fired = control.fired[0] if control.fired else None
        return bool(control.failure is None and ep.completed and fired and fired.landing)

    def hop(self, state, speed: float, then: int = 0) -> tuple[list, bool]:
        """(landings, whether they ended in a fall): the landings (their states) of one gait
        hop at ``speed`` m/s from landing ``state`` and ``then`` cruise hops after it, up to
        the first that falls or lands off free ground (and without that one)."""
        self.runs += 1
        sim, gaits, foot = self.sim, self.way.gaits, self.way.morph.foot.length
        sim.reset(np.asarray(state.qpos), np.asarray(state.qvel))

        def free(landing) -> bool:
            return foot_free(self.terrain, landing.state.foot_x, foot)

        def hops(landing, k):
            if landing is None:
                return gaits.hop_at(speed, state)
            if k > then or not free(landing):
                return None
            return gaits.hop_at(self.way.cruise, landing.state)

        ep = sim.run(hops)
        landings = ep.landings
        if landings and not free(landings[-1]):
            landings = landings[:-1]  # only the last: the hops stop there
        return [L.state for L in landings], not ep.completed
