"""Build the planar tendon biped as an ``MjModel`` from a ``WalkerConfig``, in memory (MjSpec).

The robot is a boom-mounted planar biped: a trunk carried by three root joints
(``root_x`` slide, ``root_z`` slide, ``root_pitch`` hinge, all in the sagittal x-z plane),
and two legs of thigh, shank and foot.  Each foot touches the floor only with a heel and a
toe sphere; nothing else collides (no self-collision), which keeps ``mj_step`` cheap.

Sign conventions (all joints hinge about the world y axis):

===============  ==========================================================
joint            positive direction
===============  ==========================================================
``root_pitch``   trunk leans forward
``hip_*``        flexion (thigh forward of the trunk)
``knee_*``       flexion (shank behind the thigh); 0 is a straight leg
``ankle_*``      dorsiflexion (toe up)
===============  ==========================================================

Elastic strings (spatial tendons, ``springlength="0 L"``: they pull only when stretched
beyond their slack length L, and are inert when slack), one set per leg:

* ``achilles_<side>``: shank back to heel; stretched by dorsiflexion in stance (Achilles).
* ``knee_spring_<side>``: thigh front to shank front across the knee; stretched by knee
  flexion (patellar tendon), so it catches the stance knee and the swinging shank.
* ``hip_spring_<side>``: trunk front to thigh front; stretched by hip extension in late
  stance and returns the energy at swing initiation (hip flexor, iliopsoas-like).

Actuation (``WalkerConfig.actuation``):

* ``"proximal"``: hip motors act on the hips; knee and ankle motors sit on the trunk and
  drive the joints through cables.  Each cable is a fixed tendon over a joint pulley of
  radius r (length +-r q, an ideal Bowden/idler routing that only loads its own joint) with
  a general actuator whose control is the cable tension [N] in [0, tau_max / r]: cables
  only pull, so each joint has an antagonistic pair.  Actuators, in order:
  ``hip_left_motor, hip_right_motor, knee_left_flexor, knee_left_extensor,
  knee_right_flexor, knee_right_extensor, ankle_left_dorsiflexor, ankle_left_plantarflexor,
  ankle_right_dorsiflexor, ankle_right_plantarflexor``.
* ``"direct"``: one torque motor per joint [N m], in [-tau_max, tau_max], the knee and
  ankle motors' mass on the segment above the joint.  Actuators, in order:
  ``hip_left_motor, hip_right_motor, knee_left_motor, knee_right_motor, ankle_left_motor,
  ankle_right_motor``.

Every length is the 80 kg / 1.0 m reference design times ``scaling.length_scale(mass)``;
masses are fractions of ``mass_kg``; string stiffnesses keep ``k L / (m g)`` fixed, so
they grow as m^(2/3); time constants (timestep, contact softness) scale with sqrt(L/g).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from tendon_walker_env.analysis import scaling
from tendon_walker_env.config import WalkerConfig

INSTABILITY_WARNINGS = (
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
    int(mujoco.mjtWarning.mjWARN_BADQACC),
)
"""MuJoCo warnings that mean the simulation diverged (MuJoCo resets the state on them)."""

SIDES = ("left", "right")
LEG_JOINTS = ("hip", "knee", "ankle")
ROOT_JOINTS = ("root_x", "root_z", "root_pitch")

# Reference geometry, in leg lengths (hip to sole = 1).
THIGH_LENGTH = 0.45
SHANK_LENGTH = 0.45
ANKLE_HEIGHT = 0.10
HEEL_X = -0.06
TOE_X = 0.16
CONTACT_RADIUS = 0.02
TRUNK_LENGTH = 0.5
HIP_WIDTH = 0.08  # lateral offset, for display only: the robot is planar
PULLEY_RADIUS = 0.04

# Mass fractions of the walker (knee and ankle motors come on top, see motor_mass_kg).
TRUNK_MASS_FRACTION = 0.62
THIGH_MASS_FRACTION = 0.08
SHANK_MASS_FRACTION = 0.05
FOOT_MASS_FRACTION = 0.02

# Joint armature (reflected motor inertia) [m L^2] and damping [m g L sqrt(L/g)].
ARMATURE = 0.002
JOINT_DAMPING = 0.005

# Contact time constant [sqrt(L/g)] (0.02 s at 30 kg, MuJoCo's default there).
CONTACT_TIMECONST = 0.074


@dataclass(frozen=True)
class StringSpec:
    """Nominal design of one elastic string, in reference (leg-length) units."""

    name: str
    dimensionless_stiffness: float
    """k L / (m g) [-] at string_stiffness_scale = 1."""
    slack_stretch: float
    """Slack length minus the length in the neutral pose, in leg lengths [-]."""


STRINGS = (
    StringSpec("achilles", 60.0, 0.0),
    StringSpec("knee_spring", 25.0, 0.004),
    StringSpec("hip_spring", 10.0, 0.0),
)


def actuator_names(actuation: str) -> tuple[str, ...]:
    """Actuator names in model order for ``actuation`` ("proximal" or "direct")."""
    hips = tuple(f"hip_{s}_motor" for s in SIDES)
    if actuation == "direct":
        return hips + tuple(f"{j}_{s}_motor" for j in ("knee", "ankle") for s in SIDES)
    cables = []
    for joint, pair in (
        ("knee", ("flexor", "extensor")),
        ("ankle", ("dorsiflexor", "plantarflexor")),
    ):
        for side in SIDES:
            cables += [f"{joint}_{side}_{pair[0]}", f"{joint}_{side}_{pair[1]}"]
    return hips + tuple(cables)


def string_names() -> tuple[str, ...]:
    """Names of the elastic-string tendons in model order."""
    return tuple(f"{spec.name}_{side}" for side in SIDES for spec in STRINGS)


def string_kinds() -> tuple[int, ...]:
    """Index in :data:`STRINGS` of each string of ``string_names()``, in that order."""
    return tuple(kind for _ in SIDES for kind in range(len(STRINGS)))


def _add_capsule(body, name, start, end, radius, mass, rgba):
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[*start, *end],
        size=[radius, 0, 0],
        mass=mass,
        contype=0,
        conaffinity=0,
        rgba=rgba,
    )


def _add_point_mass(body, name, pos, radius, mass):
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        pos=pos,
        size=[radius, 0, 0],
        mass=mass,
        contype=0,
        conaffinity=0,
        rgba=[0.2, 0.2, 0.2, 1],
    )


def _add_hinge(body, name, axis_sign, limits, damping, armature):
    body.add_joint(
        name=name,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=[0, axis_sign, 0],
        range=list(limits),
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        damping=damping,
        armature=armature,
    )


def _build_spec(cfg: WalkerConfig) -> mujoco.MjSpec:
    s = scaling.length_scale(cfg.mass_kg)
    leg = cfg.leg_length_m
    m = cfg.mass_kg
    g = scaling.STANDARD_GRAVITY_MPS2
    ts = scaling.time_scale_s(leg, g)
    motor = cfg.resolved_motor_mass_kg()
    direct = cfg.actuation == "direct"
    armature = ARMATURE * m * leg**2
    damping = JOINT_DAMPING * m * g * leg * ts

    spec = mujoco.MjSpec()
    spec.modelname = "tendon_walker"
    spec.compiler.degree = False
    opt = spec.option
    opt.timestep = cfg.resolved_timestep_s()
    opt.gravity = [0.0, 0.0, -g]
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    # Four sphere-plane contacts converge in a few Newton iterations.
    opt.iterations = 20
    opt.ls_iterations = 10
    timeconst = max(CONTACT_TIMECONST * ts, 2.0 * opt.timestep)
    spec.stat.extent = 2.0 * leg
    spec.stat.center = [0, 0, 0.6 * leg]

    world = spec.worldbody
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 0.05 * leg],
        rgba=[0.8, 0.8, 0.8, 1],
        friction=[cfg.friction, 0.005, 0.0001],
        contype=1,
        conaffinity=0,
    )
    world.add_light(name="sun", pos=[0, -3 * leg, 4 * leg], dir=[0, 0.6, -0.8])

    trunk = world.add_body(name="trunk", pos=[0, 0, leg])
    trunk.add_joint(name="root_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    trunk.add_joint(name="root_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
    trunk.add_joint(name="root_pitch", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
    trunk_mass = TRUNK_MASS_FRACTION * m + (0.0 if direct else 4.0 * motor)
    # The trunk capsule's COM sits a fifth of a leg above the hips.
    _add_capsule(
        trunk,
        "trunk_geom",
        [0, 0, -0.05 * leg],
        [0, 0, 0.45 * leg],
        0.08 * s,
        trunk_mass,
        [0.3, 0.5, 0.8, 1],
    )
    trunk.add_site(name="imu", pos=[0, 0, 0.2 * leg])
    trunk.add_camera(
        name="side",
        pos=[0, -3.0 * leg, 0.0],
        xyaxes=[1, 0, 0, 0, 0, 1],
        mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
    )

    for side, y in zip(SIDES, (HIP_WIDTH * s, -HIP_WIDTH * s), strict=True):
        trunk.add_site(name=f"hip_spring_{side}_origin", pos=[0.06 * s, y, 0.10 * s])
        thigh = trunk.add_body(name=f"thigh_{side}", pos=[0, y, 0])
        _add_hinge(thigh, f"hip_{side}", -1, (-1.2, 1.8), damping, armature)
        _add_capsule(
            thigh,
            f"thigh_{side}_geom",
            [0, 0, 0],
            [0, 0, -THIGH_LENGTH * leg],
            0.04 * s,
            THIGH_MASS_FRACTION * m,
            [0.7, 0.4, 0.3, 1],
        )
        thigh.add_site(name=f"hip_spring_{side}_insertion", pos=[0.05 * s, 0, -0.15 * s])
        thigh.add_site(name=f"knee_spring_{side}_origin", pos=[0.05 * s, 0, -0.35 * s])
        if direct:
            _add_point_mass(thigh, f"knee_{side}_motor_mass", [0, 0, -0.40 * s], 0.04 * s, motor)

        shank = thigh.add_body(name=f"shank_{side}", pos=[0, 0, -THIGH_LENGTH * leg])
        _add_hinge(shank, f"knee_{side}", 1, (-0.05, 2.4), damping, armature)
        _add_capsule(
            shank,
            f"shank_{side}_geom",
            [0, 0, 0],
            [0, 0, -SHANK_LENGTH * leg],
            0.035 * s,
            SHANK_MASS_FRACTION * m,
            [0.7, 0.5, 0.3, 1],
        )
        shank.add_site(name=f"knee_spring_{side}_insertion", pos=[0.045 * s, 0, -0.10 * s])
        shank.add_site(name=f"achilles_{side}_origin", pos=[-0.04 * s, 0, -0.20 * s])
        if direct:
            _add_point_mass(shank, f"ankle_{side}_motor_mass", [0, 0, -0.40 * s], 0.04 * s, motor)

        foot = shank.add_body(name=f"foot_{side}", pos=[0, 0, -SHANK_LENGTH * leg])
        _add_hinge(foot, f"ankle_{side}", -1, (-0.8, 0.6), damping, armature)
        sole_z = (-ANKLE_HEIGHT + CONTACT_RADIUS) * leg
        _add_capsule(
            foot,
            f"foot_{side}_geom",
            [HEEL_X * leg, 0, sole_z],
            [TOE_X * leg, 0, sole_z],
            0.015 * s,
            FOOT_MASS_FRACTION * m,
            [0.4, 0.4, 0.4, 1],
        )
        foot.add_site(name=f"achilles_{side}_insertion", pos=[HEEL_X * leg, 0, -0.03 * s])
        for part, x in (("heel", HEEL_X), ("toe", TOE_X)):
            pos = [x * leg, 0, sole_z]
            foot.add_geom(
                name=f"{part}_{side}",
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                pos=pos,
                size=[CONTACT_RADIUS * leg, 0, 0],
                mass=0.0,
                contype=0,
                conaffinity=1,
                condim=3,
                friction=[cfg.friction, 0.005, 0.0001],
                solref=[timeconst, 1.0],
                rgba=[0.1, 0.1, 0.1, 1],
            )
            # Touch sensors sum normal forces of contacts inside this site's volume.
            foot.add_site(
                name=f"{part}_{side}_site", pos=pos, size=[1.5 * CONTACT_RADIUS * leg, 0, 0]
            )

    _add_strings(spec, cfg)
    _add_actuators(spec, cfg)
    _add_sensors(spec)
    return spec


def _add_strings(spec: mujoco.MjSpec, cfg: WalkerConfig) -> None:
    """The elastic strings' paths (their stiffness and slack length: ``_set_string_properties``)."""
    for side in SIDES:
        for string in STRINGS:
            tendon = spec.add_tendon(name=f"{string.name}_{side}")
            tendon.wrap_site(f"{string.name}_{side}_origin")
            tendon.wrap_site(f"{string.name}_{side}_insertion")
            tendon.width = 0.005 * cfg.leg_length_m
            tendon.rgba = [0.9, 0.8, 0.1, 1]


def _add_actuators(spec: mujoco.MjSpec, cfg: WalkerConfig) -> None:
    radius = PULLEY_RADIUS * cfg.leg_length_m
    hip_limit = cfg.torque_limit_nm("hip")
    for side in SIDES:
        spec.add_actuator(
            name=f"hip_{side}_motor",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            target=f"hip_{side}",
            ctrlrange=[-hip_limit, hip_limit],
            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )
    if cfg.actuation == "direct":
        for joint in ("knee", "ankle"):
            limit = cfg.torque_limit_nm(joint)
            for side in SIDES:
                spec.add_actuator(
                    name=f"{joint}_{side}_motor",
                    trntype=mujoco.mjtTrn.mjTRN_JOINT,
                    target=f"{joint}_{side}",
                    ctrlrange=[-limit, limit],
                    ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                )
        return
    # A cable reels in to act, so its tendon length is chosen to shrink in the direction it
    # drives; gear -1 then turns a tension T >= 0 into the joint torque +-r T.
    pairs = {
        "knee": (("flexor", -1.0), ("extensor", 1.0)),
        "ankle": (("dorsiflexor", -1.0), ("plantarflexor", 1.0)),
    }
    for joint, pair in pairs.items():
        limit = cfg.torque_limit_nm(joint) / radius
        for side in SIDES:
            for role, sign in pair:
                name = f"{joint}_{side}_{role}"
                cable = spec.add_tendon(name=f"{name}_cable")
                cable.wrap_joint(f"{joint}_{side}", sign * radius)
                spec.add_actuator(
                    name=name,
                    trntype=mujoco.mjtTrn.mjTRN_TENDON,
                    target=f"{name}_cable",
                    gear=[-1.0, 0, 0, 0, 0, 0],
                    ctrlrange=[0.0, limit],
                    ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                )


def _add_sensors(spec: mujoco.MjSpec) -> None:
    for joint in ROOT_JOINTS + tuple(f"{j}_{s}" for s in SIDES for j in LEG_JOINTS):
        spec.add_sensor(
            name=f"{joint}_pos",
            type=mujoco.mjtSensor.mjSENS_JOINTPOS,
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
            objname=joint,
        )
    spec.add_sensor(
        name="trunk_gyro",
        type=mujoco.mjtSensor.mjSENS_GYRO,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="imu",
    )
    for side in SIDES:
        for part in ("heel", "toe"):
            spec.add_sensor(
                name=f"{part}_{side}_touch",
                type=mujoco.mjtSensor.mjSENS_TOUCH,
                objtype=mujoco.mjtObj.mjOBJ_SITE,
                objname=f"{part}_{side}_site",
            )


def _set_string_properties(model: mujoco.MjModel, cfg: WalkerConfig) -> None:
    """Stiffness and slack length of each string, measured on the compiled neutral pose: the
    design of ``cfg`` (its ``<string>_stiffness_mg_per_l`` and ``<string>_slack_l``), or
    :data:`STRINGS`' where it gives None."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_tendon(model, data)
    leg = cfg.leg_length_m
    weight_n = cfg.mass_kg * scaling.STANDARD_GRAVITY_MPS2
    for side in SIDES:
        for string in STRINGS:
            tid = model.tendon(f"{string.name}_{side}").id
            slack_l = getattr(cfg, f"{string.name}_slack_l")
            slack_l = string.slack_stretch if slack_l is None else slack_l
            relative = getattr(cfg, f"{string.name}_stiffness_mg_per_l")
            relative = string.dimensionless_stiffness if relative is None else relative
            slack = data.ten_length[tid] + slack_l * leg
            stiffness = relative * weight_n / leg
            model.tendon_stiffness[tid] = cfg.string_stiffness_factor * stiffness
            # springlength "0 L": a dead band from 0 to L, so the string only pulls beyond L.
            model.tendon_lengthspring[tid] = [0.0, slack]


def build_model(cfg: WalkerConfig | None = None) -> mujoco.MjModel:
    """Compile the walker described by ``cfg`` (defaults: ``WalkerConfig()``)."""
    cfg = WalkerConfig() if cfg is None else cfg
    model = _build_spec(cfg).compile()
    _set_string_properties(model, cfg)
    return model


def string_energy_j(model: mujoco.MjModel, data: mujoco.MjData, tendon_ids: np.ndarray) -> float:
    """Elastic energy [J] stored in the strings ``tendon_ids`` (only stretch beyond slack).

    Summed string by string in ``tendon_ids`` order, each term ``k * stretch * stretch``, as
    the compiled env step (``_native.c``) sums it: both backends give the same bits (a
    BLAS dot product adds in an order of its own)."""
    length, stiffness = data.ten_length.tolist(), model.tendon_stiffness.tolist()
    slack = model.tendon_lengthspring[:, 1].tolist()
    energy = 0.0
    for t in np.asarray(tendon_ids).tolist():
        stretch = length[t] - slack[t]
        if stretch > 0.0:
            energy += stiffness[t] * stretch * stretch
    return 0.5 * energy


def string_ids(model: mujoco.MjModel) -> np.ndarray:
    """Tendon ids of the elastic strings, in ``string_names()`` order."""
    return np.array([model.tendon(name).id for name in string_names()])


def actuator_joints(model: mujoco.MjModel) -> np.ndarray:
    """Index in :data:`LEG_JOINTS` of the leg joint each actuator moves, in actuator order:
    a motor's joint, or the one joint that a cable's fixed tendon wraps (either side).

    Raises:
        ValueError: if an actuator moves something else, or a cable wraps several joints.
    """
    kinds = []
    for a in range(model.nu):
        target = int(model.actuator_trnid[a, 0])
        if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
            joints = [target]
        elif model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_TENDON:
            start = int(model.tendon_adr[target])
            wraps = range(start, start + int(model.tendon_num[target]))
            joints = [int(model.wrap_objid[w]) for w in wraps]
            if any(model.wrap_type[w] != mujoco.mjtWrap.mjWRAP_JOINT for w in wraps):
                joints = []
        else:
            joints = []
        names = [model.joint(j).name.rsplit("_", 1)[0] for j in joints]
        if len(names) != 1 or names[0] not in LEG_JOINTS:
            raise ValueError(
                f"actuator {model.actuator(a).name!r} does not move exactly one leg joint "
                f"({', '.join(LEG_JOINTS)}): it moves {names or 'no joint'}"
            )
        kinds.append(LEG_JOINTS.index(names[0]))
    return np.array(kinds, dtype=int)


def contiguous_index(indices) -> slice | np.ndarray:
    """``indices`` as a slice when they are consecutive (cheaper to index with), else an array."""
    array = np.asarray(indices, dtype=int)
    if array.size and np.array_equal(array, np.arange(array[0], array[0] + array.size)):
        return slice(int(array[0]), int(array[0]) + array.size)
    return array


def standing_height_m(cfg: WalkerConfig) -> float:
    """Height of the hip joints [m] with straight legs and flat feet on the floor."""
    return cfg.leg_length_m * (THIGH_LENGTH + SHANK_LENGTH + ANKLE_HEIGHT)


def foot_contact_offsets_m(cfg: WalkerConfig) -> tuple[float, float]:
    """Heel and toe contact x offsets from the ankle, along the foot [m]."""
    return HEEL_X * cfg.leg_length_m, TOE_X * cfg.leg_length_m


__all__ = [
    "LEG_JOINTS",
    "ROOT_JOINTS",
    "SIDES",
    "STRINGS",
    "actuator_joints",
    "actuator_names",
    "build_model",
    "contiguous_index",
    "foot_contact_offsets_m",
    "standing_height_m",
    "string_energy_j",
    "string_ids",
    "string_kinds",
    "string_names",
]
