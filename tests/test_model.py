"""The MuJoCo walker: names, scaling by mass, slack strings, actuation variants."""

import mujoco
import numpy as np
import pytest

from tendon_walker_env.analysis import scaling
from tendon_walker_env.config import WalkerConfig
from tendon_walker_env.sim.model import (
    STRINGS,
    actuator_names,
    build_model,
    standing_height_m,
    string_energy_j,
    string_names,
)

MASSES_KG = (0.5, 30.0, 80.0)


def _id(model, kind, name):
    index = mujoco.mj_name2id(model, kind, name)
    assert index >= 0, name
    return index


@pytest.mark.parametrize("mass", MASSES_KG)
def test_mass_leg_length_and_string_stiffness_follow_the_scaling_laws(mass):
    cfg = WalkerConfig(mass_kg=mass)
    model = build_model(cfg)
    assert mujoco.mj_getTotalmass(model) == pytest.approx(mass, rel=1e-9)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    hip_z = data.xpos[_id(model, mujoco.mjtObj.mjOBJ_BODY, "thigh_left")][2]
    heel = _id(model, mujoco.mjtObj.mjOBJ_GEOM, "heel_left")
    sole_z = data.geom_xpos[heel][2] - model.geom_size[heel][0]
    assert hip_z - sole_z == pytest.approx(scaling.leg_length_m(mass), rel=1e-9)
    assert standing_height_m(cfg) == pytest.approx(scaling.leg_length_m(mass))
    gravity = -model.opt.gravity[2]
    for spec in STRINGS:
        k = model.tendon_stiffness[_id(model, mujoco.mjtObj.mjOBJ_TENDON, f"{spec.name}_left")]
        assert k * cfg.leg_length_m / (mass * gravity) == pytest.approx(
            spec.dimensionless_stiffness
        )
    assert model.opt.timestep == pytest.approx(cfg.resolved_timestep_s())


def test_stiffness_grows_as_mass_to_two_thirds():
    k = [build_model(WalkerConfig(mass_kg=m)).tendon_stiffness[0] for m in (0.5, 80.0)]
    assert k[1] / k[0] == pytest.approx((80.0 / 0.5) ** (2.0 / 3.0), rel=1e-9)
    assert scaling.leg_length_m(30.0) == pytest.approx(0.72, abs=0.005)
    assert scaling.leg_length_m(0.5) == pytest.approx(0.18, abs=0.005)


def test_every_element_is_named_and_root_joints_are_planar():
    model = build_model(WalkerConfig())
    for kind, count in (
        (mujoco.mjtObj.mjOBJ_BODY, model.nbody),
        (mujoco.mjtObj.mjOBJ_JOINT, model.njnt),
        (mujoco.mjtObj.mjOBJ_TENDON, model.ntendon),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu),
        (mujoco.mjtObj.mjOBJ_SITE, model.nsite),
        (mujoco.mjtObj.mjOBJ_SENSOR, model.nsensor),
        (mujoco.mjtObj.mjOBJ_GEOM, model.ngeom),
    ):
        names = [mujoco.mj_id2name(model, kind, i) for i in range(count)]
        assert all(names), kind
        assert len(set(names)) == len(names)
    types = [
        model.jnt_type[_id(model, mujoco.mjtObj.mjOBJ_JOINT, j)]
        for j in ("root_x", "root_z", "root_pitch")
    ]
    assert types == [
        mujoco.mjtJoint.mjJNT_SLIDE,
        mujoco.mjtJoint.mjJNT_SLIDE,
        mujoco.mjtJoint.mjJNT_HINGE,
    ]
    colliding = [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i)
        for i in range(model.ngeom)
        if model.geom_conaffinity[i] or model.geom_contype[i]
    ]
    assert sorted(colliding) == sorted(
        ["floor", "heel_left", "toe_left", "heel_right", "toe_right"]
    )


def _ankle_string_state(model, ankle_rad):
    data = mujoco.MjData(model)
    ankle = _id(model, mujoco.mjtObj.mjOBJ_JOINT, "ankle_left")
    data.qpos[model.jnt_qposadr[ankle]] = ankle_rad
    mujoco.mj_forward(model, data)
    achilles = _id(model, mujoco.mjtObj.mjOBJ_TENDON, "achilles_left")
    stretch = data.ten_length[achilles] - model.tendon_lengthspring[achilles, 1]
    return stretch, data.qfrc_spring[model.jnt_dofadr[ankle]], data


def test_strings_pull_only_when_stretched():
    model = build_model(WalkerConfig())
    stretch, torque, data = _ankle_string_state(model, -0.2)  # plantar-flexed: slack
    assert stretch < 0.0 and torque == 0.0
    assert string_energy_j(model, data, np.arange(6)) == 0.0
    stretch, torque, data = _ankle_string_state(model, 0.3)  # dorsiflexed: stretched
    k = model.tendon_stiffness[_id(model, mujoco.mjtObj.mjOBJ_TENDON, "achilles_left")]
    assert stretch > 0.0
    assert torque < 0.0  # it pulls the toe down (plantar-flexion)
    assert string_energy_j(model, data, np.arange(6)) == pytest.approx(0.5 * k * stretch**2)


@pytest.mark.parametrize(
    "cfg", [WalkerConfig(strings=False), WalkerConfig(string_stiffness_scale=0)]
)
def test_without_tendons_it_is_the_same_robot_with_no_string_force(cfg):
    with_strings, without = build_model(WalkerConfig()), build_model(cfg)
    strings = [_id(without, mujoco.mjtObj.mjOBJ_TENDON, n) for n in string_names()]
    assert np.all(without.tendon_stiffness[strings] == 0.0)
    assert (without.nq, without.nbody, without.nu) == (
        with_strings.nq,
        with_strings.nbody,
        with_strings.nu,
    )
    np.testing.assert_array_equal(without.body_mass, with_strings.body_mass)
    _, torque, _ = _ankle_string_state(without, 0.3)
    assert torque == 0.0


def test_proximal_cables_only_pull_and_direct_motors_sit_on_the_legs():
    proximal = build_model(WalkerConfig(actuation="proximal"))
    direct = build_model(WalkerConfig(actuation="direct"))
    names = [
        mujoco.mj_id2name(proximal, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(proximal.nu)
    ]
    assert tuple(names) == actuator_names("proximal") and proximal.nu == 10
    assert direct.nu == 6
    cables = [i for i, n in enumerate(names) if not n.endswith("_motor")]
    assert len(cables) == 8
    assert np.all(proximal.actuator_ctrlrange[cables, 0] == 0.0)
    assert np.all(proximal.actuator_ctrlrange[cables, 1] > 0.0)
    assert mujoco.mj_getTotalmass(direct) == pytest.approx(mujoco.mj_getTotalmass(proximal))
    shank = _id(direct, mujoco.mjtObj.mjOBJ_BODY, "shank_left")
    trunk = _id(direct, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    assert direct.body_mass[shank] > proximal.body_mass[shank]
    assert direct.body_mass[trunk] < proximal.body_mass[trunk]
