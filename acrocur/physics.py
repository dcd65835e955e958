"""A thin, named layer over ``MjData``: what the figure is doing, read by name, not by index.

Everything else reads the simulation through :class:`Physics` (``foot_contact()``,
``com()``, ``highest_point()``), so no other module indexes ``qpos`` by hand.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import mujoco
import numpy as np

from acrocur import mjcf as names

# A float64 sample's most significant byte, in memory: 0 for 0.0, not 0 for a contact flag 1.0.
_HIGH_BYTE = 7 if sys.byteorder == "little" else 0
_TO_FLAG = bytes([0] + [1] * 255)  # bytes.translate table: any non-zero byte becomes 1
_BADQPOS, _BADQVEL, _BADQACC = (
    int(w)
    for w in (
        mujoco.mjtWarning.mjWARN_BADQPOS,
        mujoco.mjtWarning.mjWARN_BADQVEL,
        mujoco.mjtWarning.mjWARN_BADQACC,
    )
)


def folded(angle: float) -> float:
    """rad: ``angle`` folded to ±π."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class FigureState:
    """The figure at one instant, in world coordinates (m, m/s, rad, rad/s)."""

    time: float  # s
    qpos: tuple[float, ...]
    qvel: tuple[float, ...]
    com_x: float
    com_z: float
    com_vx: float
    com_vz: float
    foot_x: float  # x of the foot's centre
    pitch: float  # rad, the leg's angle from vertical, positive tipped forward
    hip: float  # rad

    @property
    def folded_pitch(self) -> float:
        """rad: ``pitch`` folded to ±π. A flip lands a full turn on from where it took off, in
        the same pose as far as hopping on is concerned."""
        return folded(self.pitch)


class Physics:
    """Named read-outs and controls of one acrobot model and its data."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData | None = None):
        self.model = model
        self.data = data if data is not None else mujoco.MjData(model)
        m = model
        jnt = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
        self._q_x = m.jnt_qposadr[jnt(names.ROOT_X)]
        self._q_z = m.jnt_qposadr[jnt(names.ROOT_Z)]
        self._q_rot = m.jnt_qposadr[jnt(names.ROOT_ROT)]
        self._q_hip = m.jnt_qposadr[jnt(names.HIP)]
        self._v_hip = m.jnt_dofadr[jnt(names.HIP)]
        act = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n)  # noqa: E731
        self._a_kp = act(names.ACT_STIFFNESS)
        self._a_target = act(names.ACT_TARGET)
        self._a_kd = act(names.ACT_DAMPING)
        sensor = lambda n: m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, n)]  # noqa: E731
        self.sensor_foot = int(sensor(names.SENSOR_FOOT))
        self.sensor_leg = int(sensor(names.SENSOR_LEG))
        self.sensor_body = int(sensor(names.SENSOR_BODY))
        self.sensor_foot_x = int(sensor(names.SENSOR_FOOT_POS))  # x is the first of 3
        sensor_id = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, n)  # noqa: E731
        self._hist = {
            key: (int(m.sensor_historyadr[sensor_id(n)]), int(m.sensor_dim[sensor_id(n)]))
            for key, n in (
                ("foot", names.SENSOR_FOOT),
                ("leg", names.SENSOR_LEG),
                ("body", names.SENSOR_BODY),
                ("foot_pos", names.SENSOR_FOOT_POS),
            )
        }
        self._leg_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, names.LEG)
        self._foot_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, names.FOOT)
        site_names = (
            names.SITE_BODY_TOP,
            names.SITE_HIP,
            names.SITE_ANKLE,
            names.SITE_HEEL,
            names.SITE_TOE,
        )
        self._sites = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n) for n in site_names]
        )
        self._site_radius = m.site_size[self._sites, 0].copy()
        height_ids = [sensor_id(names.HEIGHT_SENSORS + n) for n in site_names]
        # sensordata index of each site's z, and its history address
        self._height_z = np.array([m.sensor_adr[i] + 2 for i in height_ids])
        self._height_hist = [int(m.sensor_historyadr[i]) for i in height_ids]
        self._sole_hist = (self._height_hist[3], self._height_hist[4])  # heel, toe
        self._timestep = float(m.opt.timestep)
        self._foot_radius = float(m.geom_size[self._foot_geom, 0])
        # The three contact sensors' histories lie side by side, one block of (2 + 2n) each.
        n = names.HISTORY
        adrs = [self._hist[key][0] for key in ("foot", "leg", "body")]
        assert adrs[1] - adrs[0] == adrs[2] - adrs[1] == 2 + 2 * n, "contact sensors not adjacent"
        self._contact_block = adrs[0]
        self.history_size = names.HISTORY
        # Live views of MjData's buffers, made once: making a view costs as much as reading it.
        self._history = self.data.history
        self._contact_values = self._history[adrs[0] : adrs[0] + 3 * (2 + 2 * n)].reshape(
            3, 2 + 2 * n
        )[:, 2 + n :]
        self._qpos, self._qvel = self.data.qpos, self.data.qvel
        self._warnings = self.data.warning.number
        # where every sensor's history keeps the index of its newest sample
        self._cursors = np.array(
            [adr + 1 for adr in m.sensor_historyadr if adr >= 0], dtype=np.intp
        )
        assert (m.sensor_history[m.sensor_historyadr >= 0, 0] == n).all(), "histories differ"
        # history address and qpos / qvel index of every joint's state sensors
        self._state_hist = []
        for j in range(m.njnt):
            joint = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
            self._state_hist.append(
                (
                    int(m.sensor_historyadr[sensor_id(names.STATE_POS + joint)]),
                    int(m.jnt_qposadr[j]),
                    int(m.sensor_historyadr[sensor_id(names.STATE_VEL + joint)]),
                    int(m.jnt_dofadr[j]),
                )
            )

    # --- stepping ------------------------------------------------------------------------
    def step_over(self, seconds: float) -> None:
        """One physics step lasting ``seconds`` (a landing's strike, up to its touchdown), the
        model's time step kept."""
        m = self.model
        dt = m.opt.timestep
        m.opt.timestep = seconds
        try:
            mujoco.mj_step(m, self.data)
        finally:
            m.opt.timestep = dt

    # --- control -------------------------------------------------------------------------
    def set_pd(self, kp: float, theta: float, kd: float) -> None:
        """Hip torque becomes clip(kp·(theta − θ) − kd·θ̇) from the next step on."""
        ctrl = self.data.ctrl
        ctrl[self._a_kp] = kp
        ctrl[self._a_target] = kp * theta
        ctrl[self._a_kd] = kd

    # --- read-outs -----------------------------------------------------------------------
    def foot_contact(self) -> bool:
        return self.data.sensordata[self.sensor_foot] > 0

    def hip_angle(self) -> float:
        return float(self.data.qpos[self._q_hip])

    def hip_velocity(self) -> float:
        return float(self.data.qvel[self._v_hip])

    def hip_torque(self) -> float:
        """N·m: the (clipped) actuator torque at the hip in the last step."""
        return float(self.data.qfrc_actuator[self._v_hip])

    def foot_x(self) -> float:
        """m: the foot centre's x at the start of the last step."""
        return float(self.data.sensordata[self.sensor_foot_x])

    def highest_point(self) -> float:
        """m above z = 0 of the figure's highest surface point at the start of the last step."""
        return float(np.max(self.data.sensordata[self._height_z] + self._site_radius))

    # --- sensor history: the last k steps, oldest first ----------------------------------
    def _recent(self, adr: int, dim: int, k: int) -> np.ndarray:
        """``(k, dim)`` values of one sensor over the last k steps (k ≤ history size)."""
        n = self.history_size
        h = self.data.history
        cursor = int(h[adr + 1])  # index of the newest sample
        rows = (np.arange(cursor - k + 1, cursor + 1)) % n
        values = h[adr + 2 + n : adr + 2 + n + n * dim].reshape(n, dim)
        return values[rows]

    def recent_contacts(self, k: int) -> tuple[bytes, bytes, bytes]:
        """(foot, leg, body) contact flags of the last k steps, one byte a step (1: touching),
        oldest first. Read as the samples' high bytes: far cheaper than numpy at this size."""
        n = self.history_size
        cursor = int(self._history[self._contact_block + 1])  # index of the newest sample
        first = cursor + 1 - k
        values = self._contact_values
        if first >= 0:  # no wrap-around
            f = values[:, first : cursor + 1].tobytes()[_HIGH_BYTE::8].translate(_TO_FLAG)
            return f[:k], f[k : 2 * k], f[2 * k :]
        old, new = -first, cursor + 1  # samples before and after the ring's end
        a = values[:, n + first :].tobytes()[_HIGH_BYTE::8].translate(_TO_FLAG)
        b = values[:, :new].tobytes()[_HIGH_BYTE::8].translate(_TO_FLAG)
        return (
            a[:old] + b[:new],
            a[old : 2 * old] + b[new : 2 * new],
            a[2 * old :] + b[2 * new :],
        )

    def velocities_within(self, limit: float) -> bool:
        """Every qvel coordinate within ±limit (m/s or rad/s); a NaN is not."""
        return all(-limit < v < limit for v in self._qvel.tolist())

    def warnings(self) -> bytes:
        """MuJoCo's warning counters, as bytes to compare."""
        return self._warnings.tobytes()

    def bad_states(self) -> int:
        """How often MuJoCo has found a NaN, infinite or huge qpos, qvel or qacc (and reset the
        data) since the last reset."""
        w = self._warnings
        return w.item(_BADQPOS) + w.item(_BADQVEL) + w.item(_BADQACC)

    def set_warnings(self, saved: bytes) -> None:
        self._warnings[:] = np.frombuffer(saved, dtype=self._warnings.dtype)

    def save(self) -> tuple[float, bytes, bytes, bytes]:
        """(time, qpos, qvel, ctrl): the state the next step depends on (no warm start)."""
        d = self.data
        return d.time, self._qpos.tobytes(), self._qvel.tobytes(), d.ctrl.tobytes()

    def restore(self, saved: tuple[float, bytes, bytes, bytes]) -> None:
        d = self.data
        d.time = saved[0]
        self._qpos[:] = np.frombuffer(saved[1])
        self._qvel[:] = np.frombuffer(saved[2])
        d.ctrl[:] = np.frombuffer(saved[3])

    def rewind(self, back: int, time: float) -> None:
        """Set the state to the one the step ``back`` steps before the newest started from
        (``back`` < history size), at ``time``: exact, from the state sensors' history.

        Every sensor's history is rewound with it, to end at the sample before that state's:
        MuJoCo records a sample only at a time later than its newest, so left as it was, the
        steps up to the old newest time would go unrecorded and their samples read as the
        stale ones of the steps undone."""
        n, h = self.history_size, self._history
        for pos_adr, q, vel_adr, v in self._state_hist:
            i = (int(h[pos_adr + 1]) - back) % n
            self._qpos[q] = h[pos_adr + 2 + n + i]
            self._qvel[v] = h[vel_adr + 2 + n + i]
        h[self._cursors] = (h[self._cursors] - (back + 1)) % n
        self.data.time = time

    def foot_x_ago(self, back: int) -> float:
        """m: the foot x sampled ``back`` steps before the newest sample (0: the newest)."""
        h, n = self._history, self.history_size
        adr = self._hist["foot_pos"][0]
        i = (int(h.item(adr + 1)) - back) % n
        return h.item(adr + 2 + n + 3 * i)

    def sole_clearance(self) -> tuple[float, float]:
        """(m, m/s): height of the foot's lowest point above z = 0, and its rate, from the
        heel and toe sites over the last two steps."""
        h, n = self._history, self.history_size
        lowest, rate = math.inf, 0.0
        for adr in self._sole_hist:
            cursor = int(h.item(adr + 1))
            base = adr + 2 + n
            z = h.item(base + 3 * cursor + 2)
            if z < lowest:
                lowest = z
                rate = (z - h.item(base + 3 * ((cursor - 1) % n) + 2)) / self._timestep
        return lowest - self._foot_radius, rate

    def sole_height(self) -> float:
        """m: the foot's lowest point above z = 0 at the current qpos (kinematics computed)."""
        mujoco.mj_kinematics(self.model, self.data)
        return float(self.data.site_xpos[self._sites[3:5], 2].min()) - self._foot_radius

    def foot_depth(self) -> float:
        """m: how deep the foot is in the ground at the current qpos (0: not touching)."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        depth = 0.0
        for i in range(d.ncon):
            c = d.contact[i]
            if self._foot_geom in (c.geom1, c.geom2):
                depth = max(depth, -float(c.dist))
        return depth

    def recent_heights(self, k: int) -> np.ndarray:
        """``(k,)`` highest point of the figure over the last k steps."""
        zs = np.stack([self._recent(adr, 3, k)[:, 2] for adr in self._height_hist], axis=1)
        return np.max(zs + self._site_radius, axis=1)

    def state(self) -> FigureState:
        """The current state, with COM and foot computed for the current qpos and qvel."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_subtreeVel(m, d)
        com = d.subtree_com[self._leg_body]
        vel = d.subtree_linvel[self._leg_body]
        return FigureState(
            time=float(d.time),
            qpos=tuple(float(v) for v in d.qpos),
            qvel=tuple(float(v) for v in d.qvel),
            com_x=float(com[0]),
            com_z=float(com[2]),
            com_vx=float(vel[0]),
            com_vz=float(vel[2]),
            foot_x=float(d.geom_xpos[self._foot_geom, 0]),  # of the current qpos
            pitch=float(d.qpos[self._q_rot]),
            hip=float(d.qpos[self._q_hip]),
        )
