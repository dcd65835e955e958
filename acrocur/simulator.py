"""Event-driven simulation: at every landing a controller emits the next motor action.

Two steppers run the same event logic (:class:`Loop`) and give the same episode, bit for bit: the
reference, one ``mj_step`` at a time, and the chunked one, MuJoCo stepping in C between piece
boundaries (whole physics steps, ``round(duration / timestep)``), events read from the sensors'
history. An *event* is one of

- a **landing**: the foot touches the world after ``min_flight`` s of flight (less: a rocking foot),
  at the instant it reaches the ground, between steps (:meth:`Loop._touchdown`);
- a **fall**: the leg touches the world, or the body does where the skill does not allow it;
- **no landing**: ``max_stage_time`` s since the last action without a landing;
- **divergence**: a NaN, infinite or huge value, or a speed beyond ``MAX_SPEED`` (m/s, rad/s).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from acrocur.action import Action
from acrocur.mjcf import compile_model, hip_inertia
from acrocur.morphology import Morphology
from acrocur.physics import FigureState, Physics
from acrocur.terrain import Terrain

# MuJoCo prints its warnings and appends them to MUJOCO_LOG.TXT in the working folder. Here a
# bad state is an outcome, recorded as a diverged trial: the messages go to logging instead.
_log = logging.getLogger("acrocur.mujoco")
mujoco.set_mju_user_warning(lambda message: _log.debug("MuJoCo: %s", message))

REST_KP = 300.0  # N·m/rad, the hip stiffness holding the body upright at rest
SETTLE_TIME = 0.5  # s the figure stands before a trial starts from rest
MIN_FLIGHT = 0.03  # s without any contact before a foot contact counts as a landing
MAX_STAGE_TIME = 3.0  # s an action may run without a landing
MAX_SPEED = 200.0  # m/s or rad/s in any coordinate: beyond it the simulation has diverged

CHUNKED, REFERENCE = "chunked", "reference"
LAND = "land"  # an event of the loop, not a reason an episode ends
# Steps between divergence checks. A chunk never crosses one, so they are rare: each cuts a chunk.
HEALTH_EVERY = 1024
MIN_CHUNK = 8  # shortest chunk of the chunked stepper, steps
# Of the free-fall time to touchdown, the share a flight chunk runs: a chunk that runs past the
# landing wastes its steps after it, one that stops short costs one more chunk.
TOUCHDOWN_SHARE = 0.6
TOUCHDOWN_LEAST = 0.01  # of a step: the shortest a landing's strike step is done again over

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
    step: int  # physics steps before the landing state (the last one a strike's share)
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
    end: FigureState | None = None  # the state the episode ended in
    # (step, kp, theta, kd) at every change of the hip controls: enough to replay the episode's
    # physics as bare mj_step calls (acrocur bench)
    controls: list[tuple[int, float, float, float]] = field(default_factory=list)
    # (step, s) of every landing: the step-th physics step lasted s, up to the touchdown
    touchdowns: list[tuple[int, float]] = field(default_factory=list)
    # actions (0-based) in which the body touched the ground where it was allowed (a roll)
    body_touched: set[int] = field(default_factory=set)

    @property
    def completed(self) -> bool:
        return self.reason == DONE


class Frames:
    """An observer (``Simulator.observer``) keeping ``frame(data)`` of the state after every
    step: ``frames[k]`` after k steps. A landing undoes the steps past its touchdown, so a step
    seen again replaces its frame and drops those after it."""

    def __init__(self, frame: Callable[[mujoco.MjData], Any]):
        self.frame = frame
        self.frames: list = []

    def __call__(self, step: int, d: mujoco.MjData) -> None:
        del self.frames[step:]
        self.frames.append(self.frame(d))


# controller(landing or None at the start, number of actions emitted so far) -> next action
Controller = Callable[[Landing | None, int], Action | None]


class Simulator:
    """One body's model and data, reused trial after trial."""

    def __init__(
        self,
        morph: Morphology,
        *,
        timestep: float,
        stepper: str = CHUNKED,
        terrain: Terrain | None = None,
    ):
        """``terrain``: gaps and obstacles in the scene (``terrain.py``); flat ground without."""
        if stepper not in (CHUNKED, REFERENCE):
            raise ValueError(f"stepper must be {CHUNKED!r} or {REFERENCE!r}, got {stepper!r}")
        self.morph = morph
        self.timestep = timestep
        self.stepper = stepper
        # When a list: every episode run is appended with its start (qpos, qvel) (for bench).
        self.recorder: list | None = None
        # When set: called with (steps taken, MjData) at the start and after every step (for
        # pictures and videos; see Frames); episodes then run on the reference stepper, which
        # gives the same ones.
        self.observer: Callable[[int, mujoco.MjData], None] | None = None
        self.terrain = terrain
        self.model = compile_model(morph, timestep=timestep, terrain=terrain)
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

    def stand(self, seconds: float) -> None:
        """Stand ``seconds`` (whole steps) from the current state, the hip held upright as at
        rest: a perform's wait before a flip."""
        self.physics.set_pd(REST_KP, 0.0, self.kd(REST_KP))
        steps = self.steps_of(seconds)
        if steps:
            mujoco.mj_step(self.model, self.physics.data, nstep=steps)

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
        stepper: str | None = None,
    ) -> Episode:
        """Run from the current state until the controller stops or an event ends it.

        ``allow_body_contact(k)`` says whether the body may touch the ground while action k
        (0-based) runs, as in a roll. ``track_height`` records each flight's peak height.
        ``stepper``: "chunked" (the default: MuJoCo steps in C between events) or
        "reference" (one step at a time); both give the same episode, bit for bit."""
        if self.recorder is not None:
            d = self.physics.data
            start = (d.qpos.copy(), d.qvel.copy())
        loop = Loop(self, controller, allow_body_contact, track_height)
        if self.observer is not None:
            self.observer(0, self.physics.data)
            loop.run_reference()
        elif (stepper or self.stepper) == REFERENCE:
            loop.run_reference()
        else:
            loop.run_chunked()
        if self.recorder is not None:
            self.recorder.append((start, loop.ep))
        return loop.ep

    def _schedule(self, action: Action) -> list[tuple[int, float, float]]:
        """(start offset in steps, kp, theta) of each piece; the last holds on."""
        out, offset = [], 0
        for p in action.pieces:
            out.append((offset, p.kp, p.theta))
            offset += self.steps_of(p.duration)
        return out

    def _healthy(self) -> bool:
        """No coordinate beyond MAX_SPEED (a NaN fails the comparisons too)."""
        return self.physics.velocities_within(MAX_SPEED)


def _either(a: bytes, b: bytes) -> bytes:
    """Byte-wise OR of two flag strings of one length."""
    return (int.from_bytes(a, "little") | int.from_bytes(b, "little")).to_bytes(len(a), "little")


class Loop:
    """One episode's event state machine, fed step by step (reference) or chunk by chunk.

    The chunked stepper steps MuJoCo ``k`` steps in C, reads the steps' contact flags (and foot
    position and heights) from the sensor history, and runs the same event logic over them,
    run by run of contact and flight. Where a landing or a fall happens inside a chunk, the
    steps after it ran on without it; the state goes back to the event step's, which the
    state sensors' history holds exactly (there is no warm start, so (time, qpos, qvel) is the
    whole state), and the episode is the reference's, step for step."""

    def __init__(self, sim: Simulator, controller: Controller, allow_body_contact, track_height):
        self.sim, self.controller = sim, controller
        self.allow_body_contact, self.track_height = allow_body_contact, track_height
        self.m, self.d, self.ph = sim.model, sim.physics.data, sim.physics
        self.min_flight = max(1, sim.steps_of(MIN_FLIGHT))
        self.max_stage = sim.steps_of(MAX_STAGE_TIME)
        self.ep = Episode(start=self.ph.state())
        self.step = 0
        self.base = (0, self.ep.start.time)  # (step, s): since the last landing, steps are whole
        self.air = 0  # consecutive steps without any contact
        self.takeoff_step, self.takeoff_foot_x = 0, self.ep.start.foot_x
        self.peak = -math.inf
        self.emitted = 0
        self.finished = False
        self.bad_states = self.ph.bad_states()  # MuJoCo's count of bad states so far
        self._begin(controller(None, 0), 0)

    # --- shared ----------------------------------------------------------------------------
    def _begin(self, action: Action | None, step: int) -> None:
        """Start the next action at ``step`` (or finish, if there is none)."""
        if action is None:
            self._finish(DONE)
            return
        self.emitted += 1
        self.body_ok = self.allow_body_contact(self.emitted - 1)
        self.schedule = self.sim._schedule(action)
        self.stage_start = step
        self.peak = -math.inf

    def _finish(self, reason: str) -> None:
        self.ep.reason = reason
        self.ep.steps = self.step
        self.ep.end = self.ph.state()
        self.ep.time = self.ep.end.time - self.ep.start.time
        self.finished = True

    def _apply_pieces(self) -> None:
        offset = self.step - self.stage_start
        while self.schedule and offset >= self.schedule[0][0]:
            _, kp, theta = self.schedule.pop(0)
            kd = self.sim.kd(kp)
            self.ph.set_pd(kp, theta, kd)
            self.ep.controls.append((self.step, kp, theta, kd))

    def _observe(self, foot: bool, leg: bool, body: bool, foot_x, height) -> str | None:
        """The event logic of one step just taken (``self.step`` counts it), up to an event.

        Returns LAND when the foot has just struck after a flight (the caller lands, with the
        state after this step), a reason when the episode ends here, or None. ``foot_x`` and
        ``height`` are callables giving this step's values, read only when needed."""
        if leg or (body and not self.body_ok):
            return FALL_LEG if leg else FALL_BODY
        if body:
            self.ep.body_touched.add(self.emitted - 1)
        if self.track_height and self.air:
            self.peak = max(self.peak, height())
        if foot or body:
            if self.air >= self.min_flight and foot:
                return LAND
            self.air = 0
        else:
            if self.air == 0:
                self.takeoff_step = self.step
                self.takeoff_foot_x = foot_x()
            self.air += 1
        return self._limit()

    def _handle(self, event: str | None) -> None:
        """Act on what :meth:`_observe` saw, the state being that after the event's step."""
        if event is None:
            return
        if event != LAND:
            self._finish(event)
            return
        self._land()
        if self.finished:
            return
        self.air = 0
        reason = self._limit()
        if reason is not None:
            self._finish(reason)

    def _touchdown(self) -> None:
        """Move the landing to the instant the foot reaches the ground. The strike is seen in
        the step after the state first in contact (sensors read a step's start); from the state
        before that one, the step is done again over the share of a step that brings the foot
        to the ground (its depth in the contact state, the sole's fall between the two, linear).
        A landing then falls between whole steps and the action after it starts there: the map
        from one landing to the next has no jumps of a whole step. Two steps are undone, one
        is done: the episode counts one step less, and its controls are those of that step."""
        ph, d, dt = self.ph, self.d, self.sim.timestep
        t = d.time
        ph.rewind(0, t - dt)  # the first state in contact
        depth = ph.foot_depth()
        low = ph.sole_height()
        ph.rewind(0, t - 2 * dt)  # the last in flight
        fall = ph.sole_height() - low
        share = (fall - depth) / fall if fall > 0.0 and depth > 0.0 else 1.0
        self.step -= 1
        controls = self.ep.controls
        if controls[-1][0] >= self.step:  # set for the last step undone: back to the one before
            controls.pop()
            ph.set_pd(*controls[-1][1:])
        strike = min(1.0, max(TOUCHDOWN_LEAST, share)) * dt
        ph.step_over(strike)
        self.ep.touchdowns.append((self.step, strike))
        self.base = (self.step, d.time)
        if self.sim.observer is not None:
            self.sim.observer(self.step, d)

    def _land(self) -> None:
        takeoff_time = self._time_of(self.takeoff_step)
        self._touchdown()
        landing = Landing(
            index=len(self.ep.landings) + 1,
            step=self.step,
            state=self.ph.state(),
            takeoff_time=takeoff_time,
            takeoff_foot_x=self.takeoff_foot_x,
            peak_height=self.peak if self.track_height else None,
        )
        self.ep.landings.append(landing)
        self._begin(self.controller(landing, self.emitted), self.step)

    def _time_of(self, step: int) -> float:
        """s: the time after ``step`` steps, a step since the last landing (or the start)."""
        return self.base[1] + (step - self.base[0]) * self.sim.timestep

    def _limit(self) -> str | None:
        """NO_LANDING or DIVERGED where this step hits a limit (the state is this step's)."""
        if self.step - self.stage_start > self.max_stage:
            return NO_LANDING
        if self.step % HEALTH_EVERY == 0 and not self.sim._healthy():
            return DIVERGED  # too fast: it has gone astray, even if MuJoCo has not noticed
        return None

    # --- the reference: one step at a time -------------------------------------------------
    def run_reference(self) -> None:
        while not self.finished:
            self._reference_step()

    def _reference_step(self) -> None:
        ph, sd = self.ph, self.d.sensordata
        self._apply_pieces()
        mujoco.mj_step(self.m, self.d)
        self.step += 1
        if self.sim.observer is not None:
            self.sim.observer(self.step, self.d)
        if ph.bad_states() != self.bad_states:
            self._finish(DIVERGED)  # MuJoCo found a bad state in this step (and reset it)
            return
        event = self._observe(
            sd[ph.sensor_foot] > 0,
            sd[ph.sensor_leg] > 0,
            sd[ph.sensor_body] > 0,
            ph.foot_x,
            ph.highest_point,
        )
        self._handle(event)

    # --- chunked: MuJoCo steps in C between events -----------------------------------------
    def run_chunked(self) -> None:
        m, d, ph = self.m, self.d, self.ph
        dt = self.sim.timestep
        warnings = ph.warnings()
        while not self.finished:
            self._apply_pieces()
            k = self._chunk_length()
            saved = ph.save()
            mujoco.mj_step(m, d, nstep=k)
            if ph.warnings() != warnings:
                # MuJoCo warned in the chunk, perhaps of a bad state it reset (data, history
                # and all): the chunk once more, one step at a time, as the reference steps it.
                ph.restore(saved)
                ph.set_warnings(warnings)
                for _ in range(k):
                    if not self.finished:
                        self._reference_step()
                warnings = ph.warnings()
                continue
            end, event = self._scan(k, *ph.recent_contacts(k))
            if event is None:
                self._handle(self._limit())
                continue
            # The steps after the event ran on without it: the state goes back to the event
            # step's, which the state sensors' history holds exactly.
            if end + 1 < k:
                t = saved[0]
                for _ in range(end + 1):
                    t += dt  # as MuJoCo advances its time, bit for bit
                ph.rewind(k - end - 2, t)
            self._handle(event)

    def _chunk_length(self) -> int:
        """Steps until the next piece boundary, time limit or health check, at most the
        history the sensors keep; in flight, no further than a landing could come."""
        k = self.ph.history_size
        offset = self.step - self.stage_start
        if self.schedule:
            k = min(k, self.schedule[0][0] - offset)
        k = min(k, self.stage_start + self.max_stage + 1 - self.step)
        k = min(k, HEALTH_EVERY - self.step % HEALTH_EVERY)
        if self.air and self.step:
            k = min(k, max(self.min_flight - self.air, self._steps_to_touchdown()))
        return max(1, k)

    def _steps_to_touchdown(self) -> int:
        """A cautious guess of the steps until the sole reaches the ground, falling freely: a
        chunk that ends before the landing costs no second stepping."""
        h, v = self.ph.sole_clearance()
        if h <= 0:
            return MIN_CHUNK
        g = 9.81
        t = (v + math.sqrt(v * v + 2 * g * h)) / g  # root of h + v·t − g·t²/2 = 0
        return max(MIN_CHUNK, int(TOUCHDOWN_SHARE * t / self.sim.timestep))

    def _scan(self, k: int, foot: bytes, leg: bytes, body: bytes) -> tuple[int, str | None]:
        """The event logic of :meth:`_observe` over a chunk's contact flags, walked run by run
        of contact and of flight with byte searches (a chunk holds only a few runs).

        Accounts for the chunk's steps up to its first event and returns (its index in the
        chunk, the event), with ``self.step`` counting that step; (k − 1, None) if there is
        none. A landing is returned before :meth:`_handle` sees it, as by :meth:`_observe`."""
        fall = leg.find(b"\x01")
        if not self.body_ok:
            at = body.find(b"\x01")
            if at >= 0 and (fall < 0 or at < fall):
                fall = at
        quiet = fall if fall >= 0 else k  # steps before the fall
        touching = _either(foot, body) if b"\x01" in body else foot
        air0, air, pos, takeoff, land = self.air, self.air, 0, -1, -1
        if air == 0 and quiet and touching[0] == 0:
            takeoff = 0
        while pos < quiet:
            hit = touching.find(b"\x01", pos, quiet)  # the next step in contact
            if hit < 0:
                air += quiet - pos
                break
            air += hit - pos
            if air >= self.min_flight and foot[hit]:
                land = hit
                break
            air = 0
            pos = touching.find(b"\x00", hit, quiet)  # the next take-off
            if pos < 0:
                break
            takeoff = pos
        if land >= 0:
            end, event = land, LAND
        elif fall >= 0:
            end, event = fall, FALL_LEG if leg[fall] else FALL_BODY
        else:
            end, event = k - 1, None
        if self.body_ok and b"\x01" in body[: end + 1]:
            self.ep.body_touched.add(self.emitted - 1)
        if takeoff >= 0:
            self.takeoff_step = self.step + takeoff + 1
            self.takeoff_foot_x = self.ph.foot_x_ago(k - 1 - takeoff)
        if self.track_height and event != FALL_LEG and event != FALL_BODY:
            # airborne steps: those after a step without contact (or after a flight, at the
            # chunk's start), through the landing
            before = (b"\x00" if air0 else b"\x01") + touching[:end]
            airborne = np.frombuffer(before, dtype=np.uint8) == 0
            if airborne.any():
                heights = self.ph.recent_heights(k)[: end + 1]
                self.peak = max(self.peak, float(heights[airborne].max()))
        self.air = air
        self.step += end + 1
        return end, event
