"""The analytic walker of eqs. (6)-(7): conservation, analytic limits, similarity, torque law."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tendon_walker_env.analysis import analytic, scaling


def _lossless(mass_kg: float = 30.0, **kwargs) -> analytic.WalkerParams:
    base = analytic.WalkerParams.for_mass(mass_kg)
    return analytic.WalkerParams(
        mass_kg=base.mass_kg,
        leg_length_m=base.leg_length_m,
        stiffness_npm=kwargs.pop("stiffness_npm", base.stiffness_npm),
        damping_nspm=0.0,
        angular_damping_nms=0.0,
        cp_tracking=kwargs.pop("cp_tracking", 0.0),
        **kwargs,
    )


def _start(params: analytic.WalkerParams, speed_mps: float) -> np.ndarray:
    alpha = params.touchdown_angle(speed_mps)
    r0 = params.leg_length_m - params.mass_kg * params.gravity_mps2 / params.stiffness_npm
    return analytic.touchdown_state(
        np.array([r0]), np.array([speed_mps]), np.array([0.0]), np.array([alpha])
    )[:4, 0]


def test_energy_is_conserved_in_a_stance_without_damping_or_torque():
    params = _lossless()
    times, states, status = analytic.integrate_stance(params, 1.0, _start(params, 1.0))
    assert status == analytic.STATUS_OK
    assert states[2, -1] == pytest.approx(params.touchdown_angle(1.0), abs=1e-9)
    energy = analytic.stance_energy_j(params, states)
    assert times.size > 50
    assert np.max(np.abs(energy - energy[0])) / energy[0] < 1e-8


def test_torque_work_changes_the_energy_by_exactly_that_work():
    params = _lossless(cp_tracking=0.4)
    _, states, status = analytic.integrate_stance(params, 1.0, _start(params, 1.0), 5.0)
    assert status == analytic.STATUS_OK
    energy = analytic.stance_energy_j(params, states)
    net_work_j = params.mass_kg * (2.0 * states[4, -1] - states[5, -1])  # W+ - W- = 2 W+ - |W|
    assert net_work_j > 1.0
    assert energy[-1] - energy[0] == pytest.approx(net_work_j, rel=1e-6)


def test_step_to_step_transition_keeps_position_velocity_and_energy():
    params = analytic.WalkerParams.for_mass(80.0)
    _, states, _ = analytic.integrate_stance(params, 1.5, _start(params, 1.5), 10.0)
    end = states[:, -1:]
    vx, vz = analytic.cartesian_velocity(end)
    alpha = np.array([params.touchdown_angle(1.5)])
    new = analytic.touchdown_state(end[0], vx, vz, alpha)
    np.testing.assert_allclose(analytic.cartesian_velocity(new), (vx, vz), rtol=1e-12)
    height_before = end[0] * np.cos(end[2])
    assert new[0] * np.cos(new[2]) == pytest.approx(height_before[0], rel=1e-12)
    assert analytic.stance_energy_j(params, new)[0] == pytest.approx(
        analytic.stance_energy_j(params, end)[0], rel=1e-12
    )
    assert new[1, 0] < 0.0  # the new leg meets the COM in compression: the collision


def test_stiff_leg_at_small_angles_is_the_linear_inverted_pendulum():
    # Analytic limit: r = l0 (rigid) and small theta give theta'' = (g / l0) theta, whose
    # solution from (-alpha, w) reaches +alpha at t = asinh(...) / sqrt(g / l0) in closed form.
    params = _lossless(
        stiffness_npm=2000.0 * 30.0 * 9.81 / scaling.leg_length_m(30.0), touchdown_angle_rad=0.03
    )
    l0, g, alpha = params.leg_length_m, params.gravity_mps2, 0.03
    omega = math.sqrt(g / l0)
    theta_dot0 = 0.2
    start = np.array([l0 - params.mass_kg * g / params.stiffness_npm, 0.0, -alpha, theta_dot0])
    times, _, status = analytic.integrate_stance(params, 1.0, start)
    assert status == analytic.STATUS_OK
    # theta(t) = -alpha cosh(w t) + (theta_dot0 / w) sinh(w t) = alpha
    a, b = -alpha, theta_dot0 / omega
    e_wt = (alpha + math.sqrt(alpha**2 - (a**2 - b**2))) / (a + b)
    expected = math.log(e_wt) / omega
    assert times[-1] == pytest.approx(expected, rel=5e-3)


def test_dynamic_similarity_same_froude_and_accel_give_the_same_walk():
    small, large = analytic.WalkerParams.for_mass(0.5), analytic.WalkerParams.for_mass(80.0)
    froude, accel = 0.2, 0.5
    speeds = [
        scaling.speed_at_froude(froude, p.leg_length_m, p.gravity_mps2) for p in (small, large)
    ]
    walks = analytic.simulate_walks([small, large], speeds, [accel, accel])
    assert all(w.valid for w in walks)
    a, b = walks
    assert a.recovery.recovery_ratio == pytest.approx(b.recovery.recovery_ratio, rel=1e-8)
    assert a.cavagna.recovery_ratio == pytest.approx(b.cavagna.recovery_ratio, rel=1e-8)
    assert a.cost_of_transport == pytest.approx(b.cost_of_transport, rel=1e-8)
    ratio = scaling.time_scale_s(large.leg_length_m, 9.81) / scaling.time_scale_s(
        small.leg_length_m, 9.81
    )
    assert b.cycle_duration_s / a.cycle_duration_s == pytest.approx(ratio, rel=1e-8)


def test_for_mass_follows_the_scaling_laws():
    walkers = [analytic.WalkerParams.for_mass(m) for m in (0.5, 30.0, 80.0)]
    for w in walkers:
        assert w.leg_length_m == pytest.approx((w.mass_kg / 80.0) ** (1 / 3))
        k_dimless = w.stiffness_npm * w.leg_length_m / (w.mass_kg * w.gravity_mps2)
        assert k_dimless == pytest.approx(analytic.DEFAULT_DIMENSIONLESS_STIFFNESS)
        zeta = w.damping_nspm / (2 * math.sqrt(w.stiffness_npm * w.mass_kg))
        assert zeta == pytest.approx(analytic.DEFAULT_DAMPING_RATIO)
    assert walkers[0].leg_length_m == pytest.approx(0.184, abs=1e-3)
    assert walkers[1].leg_length_m == pytest.approx(0.721, abs=1e-3)
    # k ~ m^(2/3)
    assert walkers[2].stiffness_npm / walkers[1].stiffness_npm == pytest.approx(
        (80 / 30) ** (2 / 3)
    )


def test_torque_law_meets_the_requested_average_acceleration():
    params = analytic.WalkerParams.for_mass(30.0)
    accels = [-0.3, 0.0, 0.4, 1.2]
    walks = analytic.simulate_walks([params] * 4, [0.9] * 4, accels, keep_trajectory=True)
    for walk, accel in zip(walks, accels, strict=True):
        assert walk.valid, walk.status
        assert walk.accel_achieved_mps2 == pytest.approx(accel, abs=2e-4)
        traj = walk.trajectory
        assert traj.vx_mps[0] == pytest.approx(0.9, rel=1e-3)  # the cycle starts at v_in
        assert walk.recovery.delta_e_kf_cycle_j == pytest.approx(
            0.5 * params.mass_kg * (traj.vx_mps[-1] ** 2 - traj.vx_mps[0] ** 2)
        )
    torques = [w.torque_nm for w in walks]
    assert torques == sorted(torques)  # more acceleration needs more torque
    assert walks[1].torque_nm > 0.0  # steady walking still pays for the dashpot's losses


def test_walks_that_fail_are_flagged_not_silently_included():
    big, small = analytic.WalkerParams.for_mass(30.0), analytic.WalkerParams.for_mass(0.5)
    walks = analytic.simulate_walks([big, small], [0.6, 1.6], [-1.2, 0.0])
    assert walks[0].status == analytic.STATUS_STALLED  # braking 1.2 m/s^2 from 0.6 m/s: stops
    assert walks[1].status == analytic.STATUS_FLIGHT  # Froude 1.4: the leg would leave the ground
    for walk in walks:
        assert not walk.valid
        assert walk.recovery is None
        assert math.isnan(walk.cost_of_transport)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mass_kg": -1.0}, "mass_kg"),
        ({"leg_length_m": 0.0}, "leg_length_m"),
        ({"stiffness_npm": -5.0}, "stiffness_npm"),
        ({"damping_nspm": -1.0}, "damping_nspm"),
        ({"cp_tracking": 1.0}, "cp_tracking"),
        ({"touchdown_angle_rad": 1.2}, "touchdown_angle_rad"),
    ],
)
def test_bad_parameters_name_the_field(kwargs, field):
    base = dict(
        mass_kg=30.0,
        leg_length_m=0.7,
        stiffness_npm=7000.0,
        damping_nspm=100.0,
        angular_damping_nms=0.0,
    )
    base.update(kwargs)
    with pytest.raises(ValueError, match=field):
        analytic.WalkerParams(**base)


def test_bad_walk_requests_are_rejected():
    params = analytic.WalkerParams.for_mass(30.0)
    with pytest.raises(ValueError, match=r"accel_mps2=1.5 is outside the allowed range"):
        analytic.simulate_walk(params, 1.0, 1.5)
    with pytest.raises(ValueError, match="speed_mps"):
        analytic.simulate_walk(params, 0.0, 0.0)
    with pytest.raises(ValueError, match="one entry per walk"):
        analytic.simulate_walks([params], [1.0, 1.0], [0.0])
