"""A jump's rehearsal: its action fired on flat ground from take-off landings of the cruise gait
(``takeoffs.py``), each time followed by its recovery back to that gait.

The first success gives the jump its motion (:class:`~acrocur.traverse.jumps.Jump`): from the
take-off (the foot's centre at the landing it fires from), the figure's lowest point over each
``BIN`` m of ground it passes, where it lands and where the recovery holds the gait again; each
take-off, whether it succeeded from there. The planner reads what ground a jump comes down on
from the first, and its chance from a take-off from the second.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from acrocur import mjcf as names
from acrocur.action import Action
from acrocur.gaits import GaitLibrary
from acrocur.recovery import RecoveryModel
from acrocur.simulator import Frames, Landing, Simulator
from acrocur.terrain import Terrain
from acrocur.traverse.control import Control
from acrocur.traverse.jumps import BIN, Jump

RECOVERY_MOST = 60  # recovery hops a rehearsal waits for the cruise gait at most
SETTLE_HOPS = 3  # gait hops a rehearsal goes on for after its recovery holds the cruise gait


class RehearsalControl(Control):
    """The control of a rehearsal of ``link`` (a chain link: skill, action): it fires the link
    at once, from the landing the episode starts in, and stops ``SETTLE_HOPS`` cruise hops (the
    link's ``cruise_hops``) after its recovery holds the cruise gait again; a failure where the
    recovery has not in ``RECOVERY_MOST`` hops."""

    def __init__(
        self,
        start,
        gaits: GaitLibrary,
        cruise: float,
        recoveries: dict[str, RecoveryModel],
        link: dict,
        *,
        terrain: Terrain | None = None,
        foot: float = 0.0,
    ):
        super().__init__(start, gaits, cruise, recoveries, terrain=terrain, foot=foot)
        self.link = link

    def begin(self) -> Action:
        return self.fire(self.start, 0, self.link["skill"], self.link["action"])

    def gives_up(self) -> bool:
        if self.recovery_hops < RECOVERY_MOST:
            return False
        self.failure = f"no cruise gait in {RECOVERY_MOST} recovery hops"
        return True

    def on_gait(self, landing: Landing, k: int) -> Action | None:
        hops = self.link.get("cruise_hops", SETTLE_HOPS)
        return None if self.held >= hops else self.cruise_hop(landing.state)


class _Lowest(Frames):
    """An observer keeping, for every step, the x and lowest z of the figure's capsules at a
    few points along each (its lowest point is at one of its ends; the points between give the
    ground it passes over)."""

    ALONG = np.linspace(0.0, 1.0, 5)

    def __init__(self, m: mujoco.MjModel):
        ids = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s)
            for s in (
                names.SITE_HEEL,
                names.SITE_TOE,
                names.SITE_ANKLE,
                names.SITE_HIP,
                names.SITE_BODY_TOP,
            )
        ]
        self.ids = np.array(ids)
        self.radius = m.site_size[self.ids, 0]
        super().__init__(lambda d: d.site_xpos[self.ids][:, [0, 2]].copy())

    def points(self, first: int, last: int) -> tuple[np.ndarray, np.ndarray]:
        """(x, lowest z) of the sampled points of the capsules, steps first..last."""
        f = np.array(self.frames[first : last + 1])  # steps × 5 sites × (x, z)
        r = self.radius
        xs, zs = [], []
        # heel–toe (foot), ankle–hip (leg), hip–top (body)
        for a, b, rad in ((0, 1, r[0]), (2, 3, r[2]), (3, 4, r[3])):
            p = f[:, a, None, :] + self.ALONG[None, :, None] * (f[:, b, None, :] - f[:, a, None, :])
            xs.append(p[..., 0].ravel())
            zs.append(p[..., 1].ravel() - rad)
        return np.concatenate(xs), np.concatenate(zs)


def rehearse(
    sim: Simulator,
    gaits: GaitLibrary,
    cruise: float,
    link: dict,
    recovery: RecoveryModel,
    starts: list[tuple],
) -> Jump | None:
    """``link``'s action fired on flat ground from each landing of ``starts``
    (``takeoffs.takeoffs``), each time followed by its recovery back to the cruise gait; its
    motion from the first that succeeds. None where none does (a fall, no full turn)."""
    works, motion = [], None
    for qpos, qvel, _ in starts:
        sim.reset(qpos, qvel)
        observer = _Lowest(sim.model) if motion is None else None
        control = RehearsalControl(
            sim.physics.state(), gaits, cruise, {link["skill"]: recovery}, link
        )
        sim.observer = observer
        try:
            ep = sim.run(control, allow_body_contact=control.body_allowed)
        finally:
            sim.observer = None
        fired = control.fired[0] if control.fired else None
        ok = control.failure is None and ep.completed and fired and fired.landing is not None
        works.append(bool(ok))
        if ok and motion is None:
            motion = (observer, fired, ep.landings[-1])
    if motion is None:
        return None
    observer, fired, last = motion
    x, z = observer.points(0, last.step)
    x = x - fired.at
    start = math.floor(x.min() / BIN) * BIN
    bins = np.floor((x - start) / BIN).astype(int)
    low = np.full(bins.max() + 1, np.inf)
    np.minimum.at(low, bins, z)
    return Jump(
        link["skill"],
        int(link.get("trial_id", -1)),
        {k: float(v) for k, v in link["request"].items()},
        link["action"],
        round(float(start), 4),
        [round(float(v), 4) if math.isfinite(v) else math.inf for v in low],
        round(fired.landing.state.foot_x - fired.at, 4),
        round(last.state.foot_x - fired.at, 4),
        [[round(float(v), 4) for v in e] for _, _, e in starts],
        works,
    )
