"""Block (a): minimum-jerk references and the target-speed schedule."""

import numpy as np
import pytest

from tendon_walker_env.config import GaitConfig
from tendon_walker_env.gait import (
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


def test_faster_target_places_the_foot_further_ahead():
    gait = NominalGait(GaitConfig(), leg_length_m=0.72, swing_time_s=0.4)
    assert gait.touchdown_thigh_angle_rad(1.0) > gait.touchdown_thigh_angle_rad(0.5) > 0.0


@pytest.mark.parametrize(("accel", "start", "bound"), [(0.7, 0.5, 1.0), (-0.7, 1.0, 0.5)])
def test_speed_profile_ramps_at_accel_until_the_bound(accel, start, bound):
    profile = SpeedProfile(
        GaitConfig(speed_mps=start, accel_mps2=accel, speed_min_mps=0.5, speed_max_mps=1.0)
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
