"""Block (a): minimum-jerk references and the target-speed schedule."""

import math

import numpy as np
import pytest

from tendon_walker_env.config import GaitConfig
from tendon_walker_env.sim.gait import (
    CADENCE_FACTOR_RANGE,
    CADENCE_REFERENCE_FROUDE,
    RANDOM_ACCEL_MIN_FRACTION,
    SWING_KNEE_PEAK_TAU,
    SWING_KNEE_TOUCHDOWN_RAD,
    SWING_THIGH_TAU,
    NominalGait,
    SpeedProfile,
    blend,
)


def test_blend_starts_and_ends_at_rest_and_is_symmetric():
    assert blend(0.2, -0.5, 0.0, 0.4) == (0.2, 0.0, 0.0)
    assert blend(0.2, -0.5, 1.0, 0.4) == pytest.approx((-0.5, 0.0, 0.0))
    assert blend(0.2, -0.5, -1.0, 0.4) == (0.2, 0.0, 0.0)  # held outside [0, 1]
    assert blend(0.2, -0.5, 2.0, 0.4) == pytest.approx((-0.5, 0.0, 0.0))
    middle = blend(0.2, -0.5, 0.5, 0.4)
    assert middle[0] == pytest.approx(-0.15)  # half way at half time
    assert middle[2] == pytest.approx(0.0, abs=1e-12)  # the inflection point
    # Minimum jerk peaks at 15/8 of the mean rate.
    assert middle[1] == pytest.approx(1.875 * (-0.7) / 0.4)


def test_blend_derivatives_match_finite_differences():
    duration, h = 0.4, 1e-6
    for tau in (0.1, 0.37, 0.8):
        q, qd, qdd = blend(0.2, -0.5, tau, duration)
        q_plus, qd_plus, _ = blend(0.2, -0.5, tau + h / duration, duration)
        assert (q_plus - q) / h == pytest.approx(qd, rel=1e-4)
        assert (qd_plus - qd) / h == pytest.approx(qdd, rel=1e-3)


def test_swing_references_reach_their_targets():
    gait = NominalGait(GaitConfig(), leg_length_m=0.72, swing_time_s=0.4)
    assert gait.swing_thigh(SWING_THIGH_TAU, -0.3, 0.25)[0] == pytest.approx(0.25)
    assert gait.swing_knee(SWING_KNEE_PEAK_TAU, 0.15)[0] == pytest.approx(0.9)
    assert gait.swing_knee(1.0, 0.15) == pytest.approx((SWING_KNEE_TOUCHDOWN_RAD, 0.0, 0.0))


@pytest.mark.parametrize("pitch", [-0.1, -0.05, 0.0])
def test_swing_ankle_holds_the_configured_foot_pitch(pitch):
    gait = NominalGait(GaitConfig(swing_foot_pitch_rad=pitch), leg_length_m=0.72, swing_time_s=0.4)
    # The foot's world pitch is the shank's rotation minus the ankle angle.
    angle, rate, acceleration = gait.swing_ankle(0.2, 1.5)
    assert 0.2 - angle == pytest.approx(pitch)
    assert (rate, acceleration) == (1.5, 0.0)
    assert gait.swing_ankle(0.9, 1.5) == (0.5, 0.0, 0.0)  # dorsiflexion capped


@pytest.mark.parametrize("pitch", [-0.31, 0.11, math.nan])
def test_swing_foot_pitch_out_of_range_is_refused(pitch):
    with pytest.raises(ValueError, match="swing_foot_pitch_rad"):
        GaitConfig(swing_foot_pitch_rad=pitch)


def test_faster_target_places_the_foot_further_ahead():
    gait = NominalGait(GaitConfig(), leg_length_m=0.72, swing_time_s=0.4)
    assert gait.touchdown_thigh_angle_rad(1.0) > gait.touchdown_thigh_angle_rad(0.5) > 0.0


@pytest.mark.parametrize(("accel", "start", "bound"), [(0.7, 0.5, 1.0), (-0.7, 1.0, 0.5)])
def test_speed_profile_ramps_at_accel_until_the_bound(accel, start, bound):
    profile = SpeedProfile(
        GaitConfig(
            speed_mps=start,
            accel_mps2=accel,
            speed_min_mps=0.5,
            speed_max_mps=1.0,
            speed_profile="single",
        )
    )
    profile.reset()
    assert profile.target(3.0) == (start, 0.0)  # steady cycles first
    profile.start_ramp(3.0)
    speed, target_accel = profile.target(3.2)
    assert speed == pytest.approx(start + accel * 0.2)
    assert target_accel == accel
    assert profile.target(10.0) == (bound, 0.0)
    times = np.linspace(3.0, 3.7, 8)
    speeds = [profile.target(t)[0] for t in times]
    assert np.all(np.sign(np.diff(speeds)) == np.sign(accel))


def _walk_profile(profile, cycle_s=0.5, seconds=20.0, dt_s=0.01):
    """Drive ``profile`` with a cycle every ``cycle_s``; (times, speeds, accels)."""
    times = np.arange(0.0, seconds, dt_s)
    speeds, accels, cycles = [], [], 0
    for t in times:
        if t >= (cycles + 1) * cycle_s:
            cycles += 1
            profile.cycle_completed(float(t), cycles)
        speed, accel = profile.target(float(t))
        speeds.append(speed)
        accels.append(accel)
    return times, np.array(speeds), np.array(accels)


def test_alternating_profile_ramps_back_and_forth_with_holds_between():
    gait = GaitConfig(
        speed_mps=0.8,
        accel_mps2=0.5,
        speed_min_mps=0.5,
        speed_max_mps=1.0,
        steady_cycles=2,
        speed_profile="alternating",
        hold_cycles=3,
    )
    profile = SpeedProfile(gait)
    profile.reset()
    times, speeds, accels = _walk_profile(profile)
    assert np.all(speeds[times < 1.0] == 0.8)  # the steady cycles
    assert speeds.min() == 0.5 and speeds.max() == 1.0
    assert set(np.unique(accels)) == {-0.5, 0.0, 0.5}
    # Ramps alternate in sign, each from one bound (or the start) to the other.
    signs = np.sign(accels)
    starts = np.flatnonzero((signs[1:] != 0) & (signs[:-1] == 0)) + 1
    ramp_signs = signs[starts]
    assert ramp_signs[0] == 1.0 and np.all(ramp_signs[1:] == -ramp_signs[:-1])
    assert len(starts) >= 6
    # The next ramp starts at the hold_cycles-th cycle completion after the bound was
    # reached: a hold lasts between hold_cycles - 1 and hold_cycles cycles of 0.5 s.
    ends = np.flatnonzero((signs[1:] == 0) & (signs[:-1] != 0)) + 1
    holds = times[starts[1:]] - times[ends[: len(starts) - 1]]
    assert np.all(holds > 2.0 * 0.5) and np.all(holds <= 3.0 * 0.5 + 0.011)
    # Within a ramp the speed moves at the requested rate.
    k = starts[1]
    assert speeds[k + 10] - speeds[k] == pytest.approx(-0.5 * 0.1, abs=1e-9)


def test_random_profile_draws_each_ramp_from_the_seed_within_the_documented_range():
    gait = GaitConfig(
        speed_mps=0.8,
        accel_mps2=-1.0,
        speed_min_mps=0.5,
        speed_max_mps=1.0,
        speed_profile="random",
        hold_cycles=1,
    )

    def accels(seed):
        profile = SpeedProfile(gait)
        profile.reset(np.random.default_rng(seed))
        _, _, a = _walk_profile(profile, seconds=30.0)
        nonzero = a[a != 0.0]
        return nonzero[np.r_[True, np.diff(nonzero) != 0]]  # one value per ramp

    first, again, other = accels(0), accels(0), accels(1)
    np.testing.assert_array_equal(first, again)
    assert first[0] < 0.0  # the first ramp goes the way accel_mps2 points
    assert np.all(np.sign(first[1:]) == -np.sign(first[:-1]))
    magnitudes = np.abs(first)
    assert np.all((magnitudes >= RANDOM_ACCEL_MIN_FRACTION * 1.0) & (magnitudes <= 1.0))
    assert np.ptp(magnitudes) > 0.1  # drawn, not constant
    assert not np.array_equal(first[: len(other)], other[: len(first)])


def test_cadence_law_shortens_steps_with_speed_by_dynamic_similarity():
    gait = NominalGait(
        GaitConfig(), leg_length_m=0.72, swing_time_s=0.4, cadence_exponent=0.4, gravity_mps2=9.81
    )
    v_ref = gait.cadence_reference_speed_mps
    assert v_ref == pytest.approx(math.sqrt(CADENCE_REFERENCE_FROUDE * 9.81 * 0.72))
    assert gait.step_duration_s(v_ref) == pytest.approx(0.4)
    durations = [gait.step_duration_s(v) for v in (0.5 * v_ref, v_ref, 1.5 * v_ref)]
    assert durations[0] > durations[1] > durations[2]
    assert durations[2] == pytest.approx(0.4 * 1.5**-0.4)
    low, high = CADENCE_FACTOR_RANGE
    assert gait.step_duration_s(1e-6) == pytest.approx(0.4 * high)  # clipped
    assert gait.step_duration_s(100.0) == pytest.approx(0.4 * low)
    # Two walkers at the same Froude number: the same step duration in units of sqrt(L/g).
    small = NominalGait(GaitConfig(), 0.18, 0.2, 0.4, 9.81)
    froude = 0.3
    big_t = gait.step_duration_s(math.sqrt(froude * 9.81 * 0.72)) / 0.4
    small_t = small.step_duration_s(math.sqrt(froude * 9.81 * 0.18)) / 0.2
    assert big_t == pytest.approx(small_t)
    fixed = NominalGait(GaitConfig(), leg_length_m=0.72, swing_time_s=0.4)
    assert fixed.step_duration_s(0.3) == fixed.step_duration_s(1.5) == 0.4


def test_levels_profile_ramps_between_drawn_levels_and_holds_each():
    gait = GaitConfig(
        speed_mps=0.7,
        accel_mps2=1.2,
        speed_min_mps=0.6,
        speed_max_mps=0.9,
        steady_cycles=1,
        speed_profile="levels",
        speed_levels=4,
        hold_cycles=2,
    )

    def walk(seed):
        profile = SpeedProfile(gait)
        profile.reset(np.random.default_rng(seed))
        return profile, _walk_profile(profile, seconds=60.0)

    profile, (_, speeds, accels) = walk(0)
    levels = profile.speed_levels_mps()
    np.testing.assert_allclose(levels, [0.6, 0.7, 0.8, 0.9])
    # Every ramp ends on a level other than the one it started from, and the speed is
    # held there (a hold) before the next ramp.
    signs = np.sign(accels)
    starts = np.flatnonzero((signs[1:] != 0) & (signs[:-1] == 0)) + 1
    ends = np.flatnonzero((signs[1:] == 0) & (signs[:-1] != 0)) + 1
    assert len(ends) >= 10
    for k in ends:
        assert np.min(np.abs(levels - speeds[k])) < 1e-12
    for k in starts[1:]:
        assert np.min(np.abs(levels - speeds[k - 1])) < 1e-12
    assert np.all(np.abs(np.diff(speeds[ends])) > 0.05)  # a new level each time
    # Both directions, every level, magnitudes within the random profile's range.
    assert {1.0, -1.0} <= set(np.unique(signs[starts]))
    for level in levels:
        assert np.any(np.abs(speeds[ends] - level) < 1e-12)
    magnitudes = np.unique(np.abs(accels[accels != 0.0]))
    assert np.all((magnitudes >= RANDOM_ACCEL_MIN_FRACTION * 1.2 - 1e-12) & (magnitudes <= 1.2))
    assert speeds.min() >= 0.6 - 1e-12 and speeds.max() <= 0.9 + 1e-12
    # The draws come from the seed.
    _, (_, again, _) = walk(0)
    _, (_, other, _) = walk(1)
    np.testing.assert_array_equal(speeds, again)
    assert not np.array_equal(speeds, other)


def test_levels_profile_needs_distinct_bounds():
    gait = GaitConfig(speed_mps=0.7, speed_min_mps=0.7, speed_max_mps=0.7, speed_profile="levels")
    with pytest.raises(ValueError, match="speed_max_mps > speed_min_mps"):
        gait.resolved(0.72, 9.81)
