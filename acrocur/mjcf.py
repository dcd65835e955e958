"""Morphology → MJCF, through ``mujoco.MjSpec``.

The figure lives in the x–z plane (x forward, z up). The leg is the root body, free in the plane
through two slides and a hinge about y; the body hangs on the hip hinge at the leg's top; the foot
is fixed below the leg's lower end, or hinged there on a passive sprung ankle (``[ankle]``). The
figure's geoms collide with the ground through explicit pairs only, none with each other, so
MuJoCo skips its broad phase.

The hip is driven by three actuators whose sum is the critically damped PD of spec §4, run inside
MuJoCo between the piece boundaries: ``hip_stiffness`` (ctrl = kp, force −kp·θ), ``hip_target``
(ctrl = kp·θd, force kp·θd) and ``hip_damping`` (ctrl = kd, force −kd·θ̇); the hip's
``actuatorfrcrange`` clips their sum to the torque limit, as a clip of τ would.
"""

from __future__ import annotations

import mujoco

from acrocur.morphology import Morphology
from acrocur.terrain import PIT_DEPTH, Terrain

DEFAULT_TIMESTEP = 0.0005  # s, the paper's

# Names the rest of the code reads the model by.
GROUND = "ground"
LEG, BODY, FOOT = "leg", "body", "foot"
ROOT_X, ROOT_Z, ROOT_ROT, HIP, ANKLE = "root_x", "root_z", "root_rot", "hip", "ankle"
ACT_STIFFNESS, ACT_TARGET, ACT_DAMPING = "hip_stiffness", "hip_target", "hip_damping"
SENSOR_FOOT, SENSOR_LEG, SENSOR_BODY = "foot_contact", "leg_contact", "body_contact"
SENSOR_FOOT_POS = "foot_pos"  # the foot's centre
HEIGHT_SENSORS = "height_"  # prefix of the framepos sensors on the extremity sites
STATE_POS, STATE_VEL = "qpos_", "qvel_"  # prefixes of the jointpos / jointvel sensors, by joint
# Steps of sensor history MuJoCo keeps: the chunked stepper reads a chunk's events from it.
HISTORY = 128
# Sites on the figure's extremities; the highest point is the highest site plus its radius.
SITE_BODY_TOP, SITE_HIP, SITE_ANKLE, SITE_HEEL, SITE_TOE = "body_top", "hip", "ankle", "heel", "toe"

TERRAIN = "terrain_"  # prefix of a terrain's geoms (_add_terrain)
# The figure's geoms, each paired with the ground (_add_ground_pairs).
FIGURE_GEOMS = (LEG, BODY, FOOT)


def build_spec(
    morph: Morphology, *, timestep: float = DEFAULT_TIMESTEP, terrain: Terrain | None = None
) -> mujoco.MjSpec:
    """The MJCF of a body standing at the origin, with its foot's sole at z = 0; on flat ground,
    or on ``terrain`` (:func:`_add_terrain`)."""
    spec = mujoco.MjSpec()
    spec.modelname = f"acrocur_{morph.name}"
    spec.option.timestep = timestep
    # Euler keeps the actuator PD explicit, so it equals a PD computed in Python step by step.
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    # Without the solver's warm start a step depends on (time, qpos, qvel, ctrl) alone, all of
    # which the sensor history keeps: the chunked stepper takes any past step's state from it
    # instead of stepping again (simulator.py), for a little more solver work per step.
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)
    spec.compiler.degree = False
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720

    world = spec.worldbody
    world.add_light(
        name="sun", pos=[0, -2, 4], dir=[0, 0.4, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    )
    world.add_geom(
        name=GROUND,
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 0.05],  # infinite plane
        friction=[morph.contact.friction, 0.005, 0.0001],
        contype=0,  # collides through the pairs of _add_ground_pairs only
        conaffinity=0,
        rgba=[0.82, 0.82, 0.78, 1],
    )

    foot, leg, body = morph.foot, morph.leg, morph.body
    ankle_height = 2 * foot.radius  # the leg's lower end sits on the foot capsule
    leg_b = world.add_body(name=LEG, pos=[0, 0, ankle_height])
    leg_b.add_joint(name=ROOT_X, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    leg_b.add_joint(name=ROOT_Z, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
    leg_b.add_joint(name=ROOT_ROT, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
    # The leg's capsule rests on the foot: its lower sphere is centred one radius above the
    # ankle point, so a foot pressed into the ground keeps the leg clear of it.
    _capsule(leg_b, LEG, (0, 0, leg.radius), (0, 0, leg.length), leg.radius, leg.mass, morph)
    leg_b.add_site(name=SITE_ANKLE, pos=[0, 0, 0], size=[leg.radius, 0, 0])

    body_b = leg_b.add_body(name=BODY, pos=[0, 0, leg.length])
    body_b.add_joint(
        name=HIP,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=[0, 1, 0],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        range=list(morph.hip.range),
        armature=morph.hip.armature,
        actfrclimited=mujoco.mjtLimited.mjLIMITED_TRUE,
        actfrcrange=[-morph.hip.torque_limit, morph.hip.torque_limit],
    )
    _capsule(body_b, BODY, (0, 0, 0), (0, 0, body.length), body.radius, body.mass, morph)
    body_b.add_site(name=SITE_HIP, pos=[0, 0, 0], size=[body.radius, 0, 0])
    body_b.add_site(name=SITE_BODY_TOP, pos=[0, 0, body.length], size=[body.radius, 0, 0])

    foot_b = leg_b.add_body(name=FOOT, pos=[0, 0, 0])
    if morph.ankle is not None:
        foot_b.add_joint(
            name=ANKLE,
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 1, 0],
            stiffness=morph.ankle.stiffness,
            damping=morph.ankle.damping,
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            range=list(morph.ankle.range),
        )
    half = foot.length / 2 - foot.radius
    z = -foot.radius
    _capsule(
        foot_b,
        FOOT,
        (foot.offset - half, 0, z),
        (foot.offset + half, 0, z),
        foot.radius,
        foot.mass,
        morph,
    )
    foot_b.add_site(name=SITE_HEEL, pos=[foot.offset - half, 0, z], size=[foot.radius, 0, 0])
    foot_b.add_site(name=SITE_TOE, pos=[foot.offset + half, 0, z], size=[foot.radius, 0, 0])

    _add_ground_pairs(spec, morph)
    if terrain is not None:
        _add_terrain(spec, morph, terrain)
    _add_pd_actuators(spec)
    _add_contact_sensors(spec)
    _add_state_sensors(spec, [ROOT_X, ROOT_Z, ROOT_ROT, HIP] + ([ANKLE] if morph.ankle else []))
    spec.worldbody.add_camera(
        name="side",
        pos=[0, -6, 1.0],
        xyaxes=[1, 0, 0, 0, 0, 1],
        mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
    )
    return spec


def compile_model(
    morph: Morphology, *, timestep: float = DEFAULT_TIMESTEP, terrain: Terrain | None = None
) -> mujoco.MjModel:
    return build_spec(morph, timestep=timestep, terrain=terrain).compile()


def to_xml(morph: Morphology, *, timestep: float = DEFAULT_TIMESTEP) -> str:
    spec = build_spec(morph, timestep=timestep)
    spec.compile()  # to_xml needs a compiled spec
    return spec.to_xml()


def hip_inertia(morph: Morphology) -> float:
    """kg·m²: the effective inertia I of the critically damped PD, kd = 2·sqrt(kp·I).

    The body link's moment of inertia about the hip axis (a uniform rod, m·L²/3) plus the hip's
    armature: what the hip drives when the leg is held by the ground, which is where the PD has
    to be well damped. In flight the reduced inertia is smaller, so the PD is overdamped there,
    never oscillating."""
    return morph.body.mass * morph.body.length**2 / 3 + morph.hip.armature


def _capsule(parent, name, p0, p1, radius, mass, morph) -> None:
    parent.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[*p0, *p1],
        size=[radius, 0, 0],
        mass=mass,
        friction=[morph.contact.friction, 0.005, 0.0001],
        contype=0,  # collides through the pairs of _add_ground_pairs only
        conaffinity=0,
        condim=3,
        rgba={LEG: [0.25, 0.45, 0.75, 1], BODY: [0.85, 0.45, 0.2, 1], FOOT: [0.2, 0.2, 0.2, 1]}[
            name
        ],
    )


def _add_ground_pairs(spec: mujoco.MjSpec, morph: Morphology) -> None:
    """Each figure geom against the ground, with the parameters MuJoCo would mix for the two.

    Explicit pairs instead of contype/conaffinity bits: with no geom left for it, MuJoCo's broad
    phase (a sort and a filter of every geom pair) does not run."""
    for geom in FIGURE_GEOMS:
        _pair(spec, GROUND, geom, morph)


def _pair(spec: mujoco.MjSpec, world_geom: str, geom: str, morph: Morphology) -> None:
    """One contact pair, as firm as the body file's ``contact.timeconst`` (MuJoCo's solref,
    critically damped; MuJoCo takes at least twice the time step, ``learning.plan_run``
    refuses less)."""
    f = morph.contact.friction
    spec.add_pair(
        name=f"{world_geom}_{geom}",
        geomname1=world_geom,
        geomname2=geom,
        condim=3,
        friction=[f, f, 0.005, 0.0001, 0.0001],  # slide twice, spin, roll twice
        solref=[morph.contact.timeconst, 1.0],
    )


def _add_terrain(spec: mujoco.MjSpec, morph: Morphology, terrain: Terrain) -> None:
    """A terrain's obstacles, boxes on the ground paired with the figure's geoms as the ground
    is (the contact sensors, anything of the world, see them); and its gaps, drawn only.

    The ground stays the plane every skill was learned on. A gap is a dark pit ``PIT_DEPTH``
    deep in pictures, and the traversal fails a landing with any of its foot over one
    (``traverse.control``). Not carved out of the ground: a ground of boxes would differ where they
    end from the one the jumps were rehearsed on, and the traversal's hops with it
    (docs/decisions.md)."""
    f = morph.contact.friction
    for i, g in enumerate(terrain.gaps):
        spec.worldbody.add_geom(
            name=f"{TERRAIN}gap_{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=[g.start + g.width / 2, 0, -PIT_DEPTH / 2 + 0.001],
            size=[g.width / 2, 0.5, PIT_DEPTH / 2],
            contype=0,
            conaffinity=0,
            rgba=[0.12, 0.12, 0.14, 1],
        )
    for i, o in enumerate(terrain.obstacles):
        name = f"{TERRAIN}obstacle_{i}"
        spec.worldbody.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=[o.start + o.width / 2, 0, o.height / 2],
            size=[o.width / 2, 0.5, o.height / 2],
            friction=[f, 0.005, 0.0001],
            contype=0,  # collides through its pairs only
            conaffinity=0,
            rgba=[0.55, 0.42, 0.32, 1],
        )
        for geom in FIGURE_GEOMS:
            _pair(spec, name, geom, morph)


def _add_pd_actuators(spec: mujoco.MjSpec) -> None:
    affine = mujoco.mjtGain.mjGAIN_AFFINE
    for name, gain in ((ACT_STIFFNESS, [0, -1, 0]), (ACT_DAMPING, [0, 0, -1])):
        act = spec.add_actuator(name=name, target=HIP, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.gaintype = affine
        act.gainprm[:3] = gain
        act.biastype = mujoco.mjtBias.mjBIAS_NONE
    target = spec.add_actuator(name=ACT_TARGET, target=HIP, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    target.gainprm[0] = 1.0


def _add_contact_sensors(spec: mujoco.MjSpec) -> None:
    """Flags 'this geom touches anything of the world' (ground or terrain), the foot's position
    and the extremities' positions, each with ``HISTORY`` steps of history. Sensors read the
    state a step starts from, so they never change the dynamics."""
    for sensor_name, geom in ((SENSOR_FOOT, FOOT), (SENSOR_LEG, LEG), (SENSOR_BODY, BODY)):
        s = spec.add_sensor(name=sensor_name, type=mujoco.mjtSensor.mjSENS_CONTACT)
        s.objtype = mujoco.mjtObj.mjOBJ_GEOM
        s.objname = geom
        s.reftype = mujoco.mjtObj.mjOBJ_BODY
        s.refname = "world"
        s.intprm[:3] = [1, 0, 1]  # data="found", reduce none, num=1
        s.nsample = HISTORY
    positions = [(SENSOR_FOOT_POS, mujoco.mjtObj.mjOBJ_GEOM, FOOT)]
    positions += [
        (HEIGHT_SENSORS + site, mujoco.mjtObj.mjOBJ_SITE, site)
        for site in (SITE_BODY_TOP, SITE_HIP, SITE_ANKLE, SITE_HEEL, SITE_TOE)
    ]
    for sensor_name, objtype, objname in positions:
        s = spec.add_sensor(name=sensor_name, type=mujoco.mjtSensor.mjSENS_FRAMEPOS)
        s.objtype = objtype
        s.objname = objname
        s.nsample = HISTORY


def _add_state_sensors(spec: mujoco.MjSpec, joints: list[str]) -> None:
    """Every joint's position and velocity, with ``HISTORY`` steps of history: with the time,
    the whole state each step started from (the warm start is off), exact to the bit."""
    for prefix, kind in (
        (STATE_POS, mujoco.mjtSensor.mjSENS_JOINTPOS),
        (STATE_VEL, mujoco.mjtSensor.mjSENS_JOINTVEL),
    ):
        for joint in joints:
            s = spec.add_sensor(name=prefix + joint, type=kind)
            s.objtype = mujoco.mjtObj.mjOBJ_JOINT
            s.objname = joint
            s.nsample = HISTORY
