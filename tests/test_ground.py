"""Firm ground: every shipped body dropped upright lands on its foot, not on its leg."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from acrocur import learning, morphology
from acrocur.mjcf import FOOT, GROUND, compile_model
from acrocur.physics import Physics
from acrocur.run_folder import RunError
from acrocur.simulator import REST_KP

SHIPPED = ("C1", "C2", "C3", "C4", "C5")
MOST_SINK = 0.005  # m the foot may sink into the ground (spec §3)


def drop(morph: morphology.Morphology, speed: float) -> tuple[float, set[str]]:
    """Drop the body upright from 2 cm, falling at ``speed`` m/s, hip held at rest stiffness:
    (the foot's deepest sink into the ground in m, the other parts that touched it)."""
    m = compile_model(morph)
    physics = Physics(m)
    d = physics.data
    d.qpos[:] = 0.0
    d.qpos[1] = 0.02  # root_z: the sole 2 cm above the ground
    d.qvel[1] = -speed
    inertia = morph.body.mass * morph.body.length**2 / 3 + morph.hip.armature
    physics.set_pd(REST_KP, 0.0, 2 * np.sqrt(REST_KP * inertia))
    foot = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, FOOT)
    ground = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, GROUND)
    sink, touched = 0.0, set()
    for _ in range(int(0.5 / m.opt.timestep)):
        mujoco.mj_step(m, d)
        for c in d.contact[: d.ncon]:
            if {c.geom1, c.geom2} == {foot, ground}:
                sink = max(sink, -c.dist)
        sd = d.sensordata
        touched |= {"leg"} if sd[physics.sensor_leg] > 0 else set()
        touched |= {"body"} if sd[physics.sensor_body] > 0 else set()
    return sink, touched


def _c1_text() -> str:
    return Path(morphology.resolve("C1").source).read_text()


@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_body_dropped_upright_lands_on_its_foot_and_barely_sinks(name):
    morph = morphology.resolve(name)
    for speed in (1.0, 2.0, 3.0, 4.0):
        sink, touched = drop(morph, speed)
        assert touched == set(), f"{name} at {speed} m/s: {touched} touched the ground"
        assert 0 < sink <= MOST_SINK, f"{name} at {speed} m/s sank {sink * 1000:.1f} mm"


def test_a_ground_as_soft_as_mujocos_default_lets_the_foot_sink_four_times_as_deep(tmp_path):
    # the measurement the firm default rests on (docs/morphologies.md, "The ground"); the leg
    # stays clear all the same, its capsule resting on the foot
    soft = tmp_path / "soft.toml"
    soft.write_text(_c1_text().replace("timeconst = 0.002", "timeconst = 0.02"))
    sink, touched = drop(morphology.load_file(soft), 4.0)
    assert sink > 4 * MOST_SINK and touched == set()


def test_a_body_file_without_the_grounds_time_constant_gets_the_firm_default(tmp_path):
    c1 = morphology.resolve("C1")
    path = tmp_path / "plain.toml"
    path.write_text(_c1_text().replace("timeconst = 0.002", ""))
    plain = morphology.load_file(path)
    assert plain.contact.timeconst == morphology.FIRM_GROUND
    assert plain.digest == c1.digest  # the same values, the same body
    m = compile_model(plain)
    assert {float(m.pair_solref[i, 0]) for i in range(m.npair)} == {morphology.FIRM_GROUND}


@pytest.mark.parametrize("value", ["0", "-0.002", '"firm"'])
def test_an_impossible_time_constant_is_refused_naming_the_field(tmp_path, value):
    path = tmp_path / "bad.toml"
    path.write_text(_c1_text().replace("timeconst = 0.002", f"timeconst = {value}"))
    with pytest.raises(morphology.MorphologyError, match="contact.timeconst"):
        morphology.load_file(path)


def test_a_run_whose_time_step_would_soften_the_ground_is_refused_before_anything_is_written(
    tmp_path,
):
    run = tmp_path / "run"
    with pytest.raises(RunError, match=r"contact.timeconst \(0.002 s\) must be at least twice"):
        learning.plan_run(run, morphology="C1", trials=100, skills=["hop"], seed=1, timestep=0.002)
    assert not run.exists()
