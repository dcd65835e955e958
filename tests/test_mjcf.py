import math

import mujoco
import numpy as np
import pytest

from acrocur import mjcf, morphology
from acrocur.physics import Physics

BODIES = ["C1", "C2", "C3", "C4", "C5"]


@pytest.mark.parametrize("name", BODIES)
def test_every_body_compiles_with_its_masses_and_every_element_named(name):
    morph = morphology.resolve(name)
    m = mjcf.compile_model(morph)
    assert math.isclose(float(np.sum(m.body_mass)), morph.total_mass, rel_tol=1e-12)
    for objtype, count in (
        (mujoco.mjtObj.mjOBJ_GEOM, m.ngeom),
        (mujoco.mjtObj.mjOBJ_JOINT, m.njnt),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu),
        (mujoco.mjtObj.mjOBJ_SENSOR, m.nsensor),
    ):
        for i in range(count):
            assert mujoco.mj_id2name(m, objtype, i), f"unnamed {objtype} {i}"
    assert m.opt.timestep == mjcf.DEFAULT_TIMESTEP
    has_ankle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, mjcf.ANKLE) >= 0
    assert has_ankle == (morph.ankle is not None)


@pytest.mark.parametrize("name", BODIES)
def test_the_sole_of_the_foot_starts_on_the_ground(name):
    m = mjcf.compile_model(morphology.resolve(name))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    foot = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, mjcf.FOOT)
    radius = m.geom_size[foot, 0]
    assert d.geom_xpos[foot, 2] - radius == pytest.approx(0.0, abs=1e-12)


def test_export_is_mjcf_that_mujoco_loads_back(c1):
    xml = mjcf.to_xml(c1)
    m = mujoco.MjModel.from_xml_string(xml)
    assert m.nu == 3 and float(np.sum(m.body_mass)) == pytest.approx(11.0)


def test_the_actuators_are_the_critically_damped_pd_clipped_to_the_torque_limit(c1):
    m = mjcf.compile_model(c1)
    ph = Physics(m)
    d = ph.data
    rng = np.random.default_rng(42)
    inertia = mjcf.hip_inertia(c1)
    for _ in range(50):
        d.qpos[:] = rng.uniform(-0.5, 0.5, m.nq)
        d.qvel[:] = rng.uniform(-8, 8, m.nv)
        kp, theta = float(rng.uniform(10, 3000)), float(rng.uniform(-1.5, 1.5))
        kd = 2 * math.sqrt(kp * inertia)
        ph.set_pd(kp, theta, kd)
        mujoco.mj_forward(m, d)
        tau = kp * (theta - ph.hip_angle()) - kd * ph.hip_velocity()
        expected = max(-c1.hip.torque_limit, min(c1.hip.torque_limit, tau))
        assert ph.hip_torque() == pytest.approx(expected, rel=1e-12, abs=1e-9)
