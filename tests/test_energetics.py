"""Recovery ratio (eqs. 1-4, generalised), Cavagna's form and cost of transport (eq. 5)."""

from __future__ import annotations

import numpy as np
import pytest

from tendon_walker_env.analysis import energetics

N = 201
T = np.linspace(0.0, 1.0, N)
WAVE = 10.0 * (1.0 - np.cos(2.0 * np.pi * T))  # one full fluctuation [J], starts and ends at 0


def test_pure_exchange_between_potential_and_kinetic_energy_recovers_everything():
    e_p, e_kf, e_kv = 100.0 + WAVE, 200.0 - WAVE, np.zeros(N)
    rr = energetics.recovery_ratio(e_kv, e_kf, e_p)
    assert rr.recovery_ratio == pytest.approx(1.0, abs=1e-12)
    assert rr.w_star_j == pytest.approx(0.0, abs=1e-9)
    assert rr.p_j == pytest.approx(20.0, rel=1e-6)
    assert energetics.recovery_ratio_cavagna(e_kv, e_kf, e_p).recovery_ratio == pytest.approx(1.0)


def test_in_phase_fluctuations_recover_nothing():
    e_p, e_kf, e_kv = 100.0 + WAVE, 200.0 + 0.5 * WAVE, 0.1 * WAVE
    rr = energetics.recovery_ratio(e_kv, e_kf, e_p)
    assert rr.recovery_ratio == pytest.approx(0.0, abs=1e-12)
    assert energetics.recovery_ratio_cavagna(e_kv, e_kf, e_p).recovery_ratio == pytest.approx(
        0.0, abs=1e-12
    )


def test_steady_walk_agrees_with_cavagna_where_the_definitions_coincide():
    # Steady (D = 0) and vertical kinetic energy rising and falling with the potential energy:
    # then pos(dE_p + dE_kv) = pos(dE_p) + pos(dE_kv) and the two forms must agree.
    rng = np.random.default_rng(3)
    harmonics = sum(
        rng.normal() * np.sin(2 * np.pi * k * T) + rng.normal() * (1 - np.cos(2 * np.pi * k * T))
        for k in (1, 2, 3)
    )
    e_p = 50.0 + 5.0 * harmonics
    e_kv = 0.2 * (e_p - e_p.min())
    e_kf = 300.0 - 3.0 * harmonics + 2.0 * np.sin(2 * np.pi * 5 * T)
    e_kf[-1] = e_kf[0]
    general = energetics.recovery_ratio(e_kv, e_kf, e_p)
    classic = energetics.recovery_ratio_cavagna(e_kv, e_kf, e_p)
    assert general.delta_e_kf_cycle_j == 0.0
    assert 0.0 < general.recovery_ratio < 1.0
    assert general.recovery_ratio == pytest.approx(classic.recovery_ratio, rel=1e-12)


def test_uniform_acceleration_is_not_counted_as_lost_recovery():
    # Perfect exchange plus a uniform ramp of forward kinetic energy (constant propulsive power):
    # the generalised ratio discounts the ramp, Cavagna's classic form does not.
    ramp = 30.0 * T
    e_p, e_kf, e_kv = 100.0 + WAVE, 200.0 - WAVE + ramp, np.zeros(N)
    general = energetics.recovery_ratio(e_kv, e_kf, e_p)
    assert general.delta_e_kf_cycle_j == pytest.approx(30.0)
    assert general.recovery_ratio == pytest.approx(1.0, abs=1e-9)
    assert general.k_f_j == pytest.approx(energetics.recovery_ratio(e_kv, e_kf - ramp, e_p).k_f_j)
    assert energetics.recovery_ratio_cavagna(e_kv, e_kf, e_p).recovery_ratio < 0.9


def test_uniform_deceleration_counts_the_absorbed_energy_as_external_work():
    # The reading of DESIGN.md: W* = sum pos(dE_ext) - D, so braking (D < 0) adds |D| to W*.
    ramp = -30.0 * T
    e_p, e_kf, e_kv = 100.0 + WAVE, 200.0 - WAVE + ramp, np.zeros(N)
    general = energetics.recovery_ratio(e_kv, e_kf, e_p)
    assert general.w_star_j == pytest.approx(30.0)
    expected = 1.0 - 30.0 / (general.k_v_j + general.p_j + general.k_f_j)
    assert general.recovery_ratio == pytest.approx(expected)


def test_recovery_from_com_matches_energy_series():
    mass, g = 30.0, 9.81
    z = 0.7 + 0.02 * np.sin(2 * np.pi * T)
    vx = 1.0 - 0.1 * np.sin(2 * np.pi * T)
    vz = 0.02 * 2 * np.pi * np.cos(2 * np.pi * T)
    general, classic = energetics.recovery_from_com(T, z, vx, vz, mass, g)
    energies = energetics.com_energies(z, vx, vz, mass, g)
    assert general == energetics.recovery_ratio(energies.e_kv_j, energies.e_kf_j, energies.e_p_j)
    assert classic == energetics.recovery_ratio_cavagna(
        energies.e_kv_j, energies.e_kf_j, energies.e_p_j
    )
    np.testing.assert_allclose(energies.e_p_j, mass * g * z)
    np.testing.assert_allclose(energies.e_ext_j, 0.5 * mass * (vx**2 + vz**2) + mass * g * z)


def test_cost_of_transport_positive_and_absolute_work():
    mass, g, speed, dt = 30.0, 9.81, 1.2, 0.001
    t = np.arange(0.0, 2.0, dt)
    power = np.stack([50.0 + 20.0 * np.sin(2 * np.pi * t), -10.0 * np.ones_like(t)], axis=1)
    positive = energetics.positive_work_j(power, dt)
    absolute = energetics.absolute_work_j(power, dt)
    assert positive == pytest.approx(50.0 * 2.0, rel=1e-6)
    assert absolute == pytest.approx(50.0 * 2.0 + 10.0 * 2.0, rel=1e-6)
    cot = energetics.cost_of_transport(positive, mass, g, speed * 2.0)
    assert cot == pytest.approx(50.0 / (mass * g * speed), rel=1e-6)


GOOD = (np.zeros(5), np.arange(5.0), -(np.arange(5.0) ** 2))


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: energetics.recovery_ratio(np.zeros(4), np.zeros(5), np.zeros(5)), "equal lengths"),
        (lambda: energetics.recovery_ratio([0.0, 1.0], [1.0, 0.0], [0.0, 1.0]), "at least 3"),
        (lambda: energetics.recovery_ratio([0, np.nan, 0], [1, 0, 1], [0, 1, 0]), "non-finite"),
        (lambda: energetics.recovery_ratio(np.ones(5), np.ones(5), np.ones(5)), "undefined"),
        (
            lambda: energetics.recovery_ratio_cavagna(np.ones(5), np.ones(5), np.ones(5)),
            "undefined",
        ),
        (lambda: energetics.recovery_ratio(np.zeros((2, 3)), np.zeros(3), np.zeros(3)), "1-D"),
        (lambda: energetics.com_energies(*GOOD, mass_kg=0.0, gravity_mps2=9.81), "mass_kg"),
        (lambda: energetics.com_energies(*GOOD, mass_kg=1.0, gravity_mps2=-9.81), "gravity"),
        (lambda: energetics.check_uniform_time([0.0, 0.1, 0.1, 0.3]), "increase strictly"),
        (lambda: energetics.check_uniform_time([0.0, 0.1, 0.3, 0.4]), "uniformly spaced"),
        (lambda: energetics.cost_of_transport(10.0, 30.0, 9.81, 0.0), "distance_m"),
        (lambda: energetics.cost_of_transport(-1.0, 30.0, 9.81, 1.0), "work_j"),
        (lambda: energetics.cost_of_transport(10.0, -30.0, 9.81, 1.0), "mass_kg"),
        (lambda: energetics.positive_work_j([1.0, np.inf], 0.01), "non-finite"),
        (lambda: energetics.positive_work_j([1.0, 2.0], 0.0), "dt_s"),
    ],
)
def test_bad_input_raises_a_value_error_that_says_what_is_wrong(call, message):
    with pytest.raises(ValueError, match=message):
        call()
