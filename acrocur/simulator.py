"""Event-driven simulation: at every landing a controller emits the next motor action.

The loop here is the plain reference: one ``mj_step`` at a time, events checked after each
step. An *event* is one of

- a **landing**: the foot touches the world after a flight of at least ``min_flight`` seconds
  (shorter gaps are contact flicker of a rocking foot, not a hop);
- a **fall**: the leg touches the world, or the body does where the skill does not allow it;
- **no landing**: ``max_stage_time`` seconds since the last action without a landing;
- **divergence**: a non-finite state or MuJoCo warning.

Piece durations become whole physics steps, ``round(duration / timestep)``, so a schedule is
exactly reproducible and a faster stepper can run the PD in C from boundary to boundary.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from acrocur.action import Action
from acrocur.model import compile_model, hip_inertia
from acrocur.morphology import Morphology
from acrocur.physics import FigureState, Physics

REST_KP = 300.0  # N·m/rad, the hip stiffness holding the body upright at rest
SETTLE_TIME = 0.5  # s the figure stands before a trial starts from rest
MIN_FLIGHT = 0.03  # s without any contact before a foot contact counts as a landing
MAX_STAGE_TIME = 3.0  # s an action may run without a landing
MAX_SPEED = 200.0  # m/s or rad/s in any coordinate: beyond it the simulation has diverged

# What ended an episode. "done": the controller asked for no further action.
DONE, FALL_LEG, FALL_BODY, NO_LANDING, DIVERGED = (
    "done",
    "fall:leg",
    "fall:body",
    "no-landing",
    "diverged",
)


@dataclass(frozen=True)
class Landing:
    """One landing: the state when the foot struck, and the flight that led to it."""

    index: int  # 1 for the first landing of the episode
    step: int  # physics step of the strike
    state: FigureState
    takeoff_time: float  # s, start of the flight
    takeoff_foot_x: float  # m, foot x at take-off
    peak_height: float | None  # m, highest point of the figure in the flight; None: untracked


@dataclass
class Episode:
    """What happened in one run of the event loop."""

    reason: str = DONE
    landings: list[Landing] = field(default_factory=list)
    steps: int = 0
    time: float = 0.0  # s simulated
    start: FigureState | None = None

    @property
    def completed(self) -> bool:
        return self.reason == DONE


# controller(landing or None at the start, number of actions emitted so far) -> next action
Controller = Callable[[Landing | None, int], Action | None]


class Simulator:
    """One body's model and data, reused trial after trial."""

    def __init__(self, morph: Morphology, *, timestep: float):
        self.morph = morph
        self.timestep = timestep
        self.model = compile_model(morph, timestep=timestep)
        self.physics = Physics(self.model)
        self.inertia = hip_inertia(morph)
        self._rest: tuple[np.ndarray, np.ndarray] | None = None

    def kd(self, kp: float) -> float:
        """N·m·s/rad: the critically damping gain for stiffness ``kp``."""
        return 2.0 * math.sqrt(kp * self.inertia)

    def steps_of(self, duration: float) -> int:
        return int(round(duration / self.timestep))

    # --- initial states ------------------------------------------------------------------
    def rest_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(qpos, qvel) of the figure standing still, body upright: computed once by settling."""
        if self._rest is None:
            d = self.physics.data
            mujoco.mj_resetData(self.model, d)
            self.physics.set_pd(REST_KP, 0.0, self.kd(REST_KP))
            mujoco.mj_step(self.model, d, nstep=self.steps_of(SETTLE_TIME))
            qvel = np.zeros_like(d.qvel)  # at rest: drop the last micro-motion
            self._rest = (d.qpos.copy(), qvel)
        return self._rest

    def reset(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        d = self.physics.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mujoco.mj_forward(self.model, d)

    # --- the event loop ------------------------------------------------------------------
    def run(
        self,
        controller: Controller,
        *,
        allow_body_contact: Callable[[int], bool] = lambda k: False,
        track_height: bool = False,
    ) -> Episode:
        """Run from the current state until the controller stops or an event ends it.

        ``allow_body_contact(k)`` says whether the body may touch the ground while action k
        (0-based) runs, as in a roll. ``track_height`` records each flight's peak height."""
        m, d, ph = self.model, self.physics.data, self.physics
        sd = d.sensordata
        i_foot, i_leg, i_body = ph.sensor_foot, ph.sensor_leg, ph.sensor_body
        min_flight = max(1, self.steps_of(MIN_FLIGHT))
        max_stage = self.steps_of(MAX_STAGE_TIME)

        ep = Episode(start=ph.state())
        action = controller(None, 0)
        emitted = 1
        step = 0
        air = 0  # consecutive steps without any contact
        takeoff_step, takeoff_foot_x = 0, ep.start.foot_x
        peak = -math.inf
        body_ok = allow_body_contact(0)
        schedule = self._schedule(action)
        stage_start = 0
        while True:
            offset = step - stage_start
            while schedule and offset >= schedule[0][0]:
                _, kp, theta = schedule.pop(0)
                ph.set_pd(kp, theta, self.kd(kp))
            mujoco.mj_step(m, d)
            step += 1
            foot, leg, body = sd[i_foot] > 0, sd[i_leg] > 0, sd[i_body] > 0
            if leg or (body and not body_ok):
                ep.reason = FALL_LEG if leg else FALL_BODY
                break
            if track_height and air:
                peak = max(peak, ph.highest_point())
            if foot or body:
                if air >= min_flight and foot:
                    landing = Landing(
                        index=len(ep.landings) + 1,
                        step=step,
                        state=ph.state(),
                        takeoff_time=takeoff_step * self.timestep,
                        takeoff_foot_x=takeoff_foot_x,
                        peak_height=peak if track_height else None,
                    )
                    ep.landings.append(landing)
                    action = controller(landing, emitted)
                    if action is None:
                        break
                    emitted += 1
                    body_ok = allow_body_contact(emitted - 1)
                    schedule = self._schedule(action)
                    stage_start = step
                    peak = -math.inf
                air = 0
            else:
                if air == 0:
                    takeoff_step = step
                    takeoff_foot_x = float(d.geom_xpos[ph._foot_geom, 0])
                air += 1
            if step - stage_start > max_stage:
                ep.reason = NO_LANDING
                break
            if step % 64 == 0 and not self._healthy():
                ep.reason = DIVERGED
                break
        ep.steps = step
        ep.time = step * self.timestep
        return ep

    def _schedule(self, action: Action) -> list[tuple[int, float, float]]:
        """(start offset in steps, kp, theta) of each piece; the last holds on."""
        out, offset = [], 0
        for p in action.pieces:
            out.append((offset, p.kp, p.theta))
            offset += self.steps_of(p.duration)
        return out

    def _healthy(self) -> bool:
        d = self.physics.data
        if not self.physics.finite():
            return False
        if np.max(np.abs(d.qvel)) > MAX_SPEED:
            return False
        return not any(w.number for w in (d.warning[i] for i in range(len(d.warning))))
