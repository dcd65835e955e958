import math

import mujoco
import numpy as np
import pytest

from acrocur import mjcf
from acrocur.action import Action, Piece
from acrocur.simulator import DIVERGED, DONE, FALL_BODY, NO_LANDING, Frames, Simulator
from acrocur.skills import make_skill


@pytest.fixture(scope="module")
def sim(c1):
    return Simulator(c1, timestep=mjcf.DEFAULT_TIMESTEP)


def _run(sim, action, n=3, **kw):
    sim.reset(*sim.rest_state())
    return sim.run(lambda landing, k: action if k < n else None, **kw)


def test_standing_still_never_lands_and_ends_by_the_time_limit(sim):
    ep = _run(sim, Action((Piece(0.0, 0.0, 300.0),)))
    assert ep.reason == NO_LANDING and not ep.landings
    assert ep.time == pytest.approx(3.0, abs=0.01)


def test_throwing_the_body_down_is_a_fall(sim):
    assert _run(sim, Action((Piece(0.0, -2.5, 3000.0),))).reason == FALL_BODY


def test_the_seed_hop_lands_again_and_again_and_repeats_bit_for_bit(sim, c1):
    seed = make_skill("hop", c1).seed_action()
    first = _run(sim, seed, n=5, track_height=True)
    second = _run(sim, seed, n=5, track_height=True)
    assert first.reason == DONE and len(first.landings) == 5
    for a, b in zip(first.landings, second.landings, strict=True):
        assert a.step == b.step
        np.testing.assert_array_equal(a.state.qpos, b.state.qpos)
        np.testing.assert_array_equal(a.state.qvel, b.state.qvel)
    assert all(0.5 < L.peak_height < 3.0 for L in first.landings)
    assert all(L.state.time - L.takeoff_time >= 0.03 for L in first.landings)


def test_the_actuator_pd_follows_a_pd_computed_in_python(c1):
    """The PD runs as actuators; a loop applying τ = clip(kp(θd−θ) − kd·θ̇) itself agrees."""
    m = mjcf.compile_model(c1)
    fast, ref = mujoco.MjData(m), mujoco.MjData(m)
    hip = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, mjcf.HIP)]
    kp, theta = 500.0, 0.9
    kd = 2 * math.sqrt(kp * mjcf.hip_inertia(c1))
    ids = [
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n)
        for n in (mjcf.ACT_STIFFNESS, mjcf.ACT_TARGET, mjcf.ACT_DAMPING)
    ]
    fast.ctrl[ids] = [kp, kp * theta, kd]
    for _ in range(2000):
        mujoco.mj_step(m, fast)
        tau = kp * (theta - ref.qpos[hip]) - kd * ref.qvel[hip]
        ref.qfrc_applied[hip] = max(-c1.hip.torque_limit, min(c1.hip.torque_limit, tau))
        mujoco.mj_step(m, ref)
    np.testing.assert_allclose(fast.qpos, ref.qpos, atol=1e-9)


@pytest.mark.parametrize("name", ["C1", "C2", "C5"])
def test_the_ground_pairs_collide_as_the_geoms_collision_bits_did(name):
    """The figure meets the ground through explicit pairs, which skip the broad phase. Against
    the same model colliding by contype/conaffinity bits (the mixing MuJoCo does itself), a
    motion that falls onto the body gives the same steps, bit for bit."""
    from acrocur import morphology

    morph = morphology.resolve(name)
    by_bits = mjcf.build_spec(morph)
    for pair in list(by_bits.pairs):
        by_bits.delete(pair)
    for g in by_bits.geoms:
        g.contype, g.conaffinity = (0, 1) if g.name == mjcf.GROUND else (1, 0)
        g.solref = [morph.contact.timeconst, 1.0]  # the pairs' firmness, as both geoms mix it
    paired, bits = mjcf.compile_model(morph), by_bits.compile()
    assert paired.npair == 3 and bits.npair == 0
    a, b = mujoco.MjData(paired), mujoco.MjData(bits)
    rng = np.random.default_rng(0)
    touched = set()
    for k in range(400):  # 2 s: hops and kicks, then the figure on the ground
        if k % 20 == 0:
            kp = rng.uniform(50.0, 3000.0)
            a.ctrl[:] = b.ctrl[:] = [kp, kp * rng.uniform(-2.0, 2.0), 2 * math.sqrt(kp)]
        mujoco.mj_step(paired, a, nstep=10)
        mujoco.mj_step(bits, b, nstep=10)
        np.testing.assert_array_equal(a.qpos, b.qpos)
        np.testing.assert_array_equal(a.qvel, b.qvel)
        assert a.ncon == b.ncon
        touched |= {mujoco.mj_id2name(paired, mujoco.mjtObj.mjOBJ_GEOM, c.geom2) for c in a.contact}
    # the leg, its capsule resting on the foot, reaches the ground in no motion like this one
    assert {mjcf.BODY, mjcf.FOOT} <= touched


@pytest.mark.parametrize(
    ("track_height", "body_contact"), [(False, False), (True, False), (True, True)]
)
def test_the_chunked_stepper_gives_the_reference_episode_bit_for_bit(
    sim, c1, track_height, body_contact
):
    """MuJoCo stepping in C between events, with states taken back from the sensor history,
    against the plain one-step loop, on 40 random hop actions around the seed (falls,
    stumbles and clean hops among them); with the body allowed to touch, as in a roll."""
    hop = make_skill("hop", c1)
    x0 = hop.space.to_unit(hop.seed_action())
    rng = np.random.default_rng(42)
    reasons = set()
    for _ in range(40):
        action = hop.space.from_unit(np.clip(x0 + rng.normal(0, 0.08, x0.shape), 0, 1))
        kw = dict(n=12, track_height=track_height, allow_body_contact=lambda k: body_contact)
        ref = _run(sim, action, stepper="reference", **kw)
        fast = _run(sim, action, stepper="chunked", **kw)
        assert (fast.reason, fast.steps, fast.time) == (ref.reason, ref.steps, ref.time)
        assert fast.landings == ref.landings  # states, take-offs and peaks, exactly
        assert (fast.end, fast.controls) == (ref.end, ref.controls)
        reasons.add(ref.reason)
    # both kinds of ending were exercised (with body contact allowed, no fall of the body)
    assert DONE in reasons and (FALL_BODY in reasons) != body_contact


def test_a_timeout_and_a_fall_end_at_the_same_step_in_both_steppers(sim):
    for action in (Action((Piece(0.0, 0.0, 300.0),)), Action((Piece(0.0, -2.5, 3000.0),))):
        ref = _run(sim, action, stepper="reference")
        ref_qpos = sim.physics.data.qpos.copy()
        fast = _run(sim, action, stepper="chunked")
        assert (fast.reason, fast.steps, fast.landings) == (ref.reason, ref.steps, ref.landings)
        np.testing.assert_array_equal(sim.physics.data.qpos, ref_qpos)


@pytest.mark.parametrize("speed", [1e11, math.nan])
def test_a_bad_state_is_a_divergence_at_the_step_mujoco_finds_it_in_both_steppers(sim, speed):
    q, v = sim.rest_state()
    v = v.copy()
    v[-1] = speed  # the hip spinning impossibly fast
    episodes = []
    for stepper in ("reference", "chunked"):
        sim.reset(q, v)
        episodes.append(
            sim.run(
                lambda landing, k: Action((Piece(0.0, 0.0, 300.0),)) if k < 1 else None,
                stepper=stepper,
            )
        )
    ref, fast = episodes
    assert ref.reason == DIVERGED and ref.steps == 1
    assert (fast.reason, fast.steps, fast.end) == (ref.reason, ref.steps, ref.end)


def test_a_landing_is_the_instant_the_foot_reaches_the_ground(sim, c1):
    """Dropped from heights a hundredth of a step's fall apart, the figure lands at times that
    move with the height, not by whole steps, and each landing state has its foot touching
    the ground, not in it."""
    hold = Action((Piece(0.0, 0.0, 300.0),))
    q0, v0 = sim.rest_state()
    fall_per_step = 2.0 * mjcf.DEFAULT_TIMESTEP  # m: about 2 m/s at a 0.2 m drop
    times, depths = [], []
    for i in range(6):
        q = q0.copy()
        q[1] += 0.2 + 0.01 * i * fall_per_step
        sim.reset(q, v0)
        ep = sim.run(lambda landing, k: hold if k < 1 else None)
        assert ep.reason == DONE and len(ep.landings) == 1
        times.append(ep.landings[0].state.time)
        sim.reset(ep.landings[0].state.qpos, ep.landings[0].state.qvel)
        depths.append(sim.physics.foot_depth())
    steps = np.diff(times) / mjcf.DEFAULT_TIMESTEP
    assert (steps > 0).all() and (steps < 0.05).all(), steps  # a hundredth of a step each
    assert max(depths) < 1e-5  # m


def test_an_observer_sees_each_step_kept_once_and_the_landings_among_them(sim, c1):
    """A landing undoes the steps past its touchdown; the frames kept are then one per step
    the episode counts, in time order, each landing's state among them and the end last."""
    seed = make_skill("hop", c1).seed_action()
    frames = Frames(lambda d: (d.time, d.qpos.copy()))
    sim.observer = frames
    try:
        ep = _run(sim, seed, n=4)
    finally:
        sim.observer = None
    assert ep.completed and len(ep.landings) == 4
    times = np.array([t for t, _ in frames.frames])
    assert len(frames.frames) == ep.steps + 1 and (np.diff(times) > 0).all()
    for L in ep.landings:
        t, q = frames.frames[L.step]
        assert t == L.state.time and tuple(q) == L.state.qpos
    assert [s for s, _ in ep.touchdowns] == [L.step for L in ep.landings]
    assert ep.time == pytest.approx(times[-1] - times[0])
    np.testing.assert_array_equal(frames.frames[-1][1], ep.end.qpos)
