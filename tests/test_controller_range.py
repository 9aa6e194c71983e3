"""The nominal controller over its range: flight, ramps, cadence and dynamic similarity,
and the measurements the acceptance table (eval/speed_tracking.py) is built on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tendon_walker_env.analysis import scaling
from tendon_walker_env.config import ControllerConfig, GaitConfig, WalkerConfig
from tendon_walker_env.sim.rollout import NominalWalk, cycle_speeds, ramps, run_nominal_walk


def _synthetic_walk(accel_mps2: float, ramp_s: tuple[float, float]) -> NominalWalk:
    """A COM moving at 1 m/s, accelerating at ``accel_mps2`` during ``ramp_s``, cycles every
    0.8 s, with the target following the same profile."""
    dt = 0.002
    t = np.arange(0.0, 10.0, dt)
    t0, t1 = ramp_s
    accel = np.where((t >= t0) & (t < t1), accel_mps2, 0.0)
    speed = 1.0 + np.cumsum(accel) * dt
    x = np.cumsum(speed) * dt
    series = {
        "time_s": t,
        "com_x_m": x,
        "target_speed_mps": speed,
        "target_accel_mps2": accel,
        "foot_contact": (np.arange(t.size) % 50 != 0).astype(float),
    }
    return NominalWalk(
        walker=WalkerConfig(),
        gait=GaitConfig(accel_mps2=accel_mps2, speed_profile="single"),
        seconds=10.0,
        seed=0,
        series=series,
        fell=False,
        fall_time_s=None,
        cycle_ticks=list(range(0, t.size, 400)),
        control_period_s=dt,
    )


@pytest.mark.parametrize("accel", [0.7, -1.2])
def test_ramps_measures_the_acceleration_from_cycle_averaged_speeds(accel):
    walk = _synthetic_walk(accel, (3.0, 4.6))
    (ramp,) = ramps(walk)
    assert ramp.start_s == pytest.approx(3.0) and ramp.end_s == pytest.approx(4.6)
    assert ramp.target_accel_mps2 == accel
    # Cycle averages lag and smooth the speed, but over the ramp their change is the ramp's.
    assert ramp.achieved_accel_mps2 == pytest.approx(accel, rel=0.1)
    assert np.all(np.sign(ramp.cycle_accels_mps2) == np.sign(accel))
    mids, speeds = cycle_speeds(walk)
    assert np.all(np.diff(mids) == pytest.approx(0.8))
    assert speeds[0] == pytest.approx(1.0)
    assert walk.flight_fraction() == pytest.approx(1 / 50, abs=1e-3)


def test_a_ramp_still_running_at_the_end_is_left_out():
    assert ramps(_synthetic_walk(0.5, (8.0, 20.0))) == []


def _steady(mass_kg: float, speed_mps: float, seconds: float = 6.0, seed: int = 0, **gains):
    return run_nominal_walk(
        WalkerConfig(mass_kg=mass_kg),
        GaitConfig(speed_mps=speed_mps),
        controller=ControllerConfig(**gains),
        seconds=seconds,
        seed=seed,
    )


def test_a_settled_steady_walk_keeps_a_foot_on_the_ground():
    # The 0.5 kg walker at Froude 0.2 (0.60 m/s): flight 0.5-1.0 % over 20 s in the
    # acceptance table, all of it in the start-up from the initial state (1.7-3.5 % of the
    # first 6 s, none after 2 s, seeds 0-2); at Froude 0.05 the stance leg rebounds (10-19 %
    # at 0.5, 30 and 80 kg).
    walk = _steady(0.5, 0.6)
    assert not walk.fell
    settled = walk.series["time_s"] > 2.0
    assert 1.0 - np.mean(walk.series["foot_contact"][settled]) < 0.005


def test_walkers_at_the_same_froude_number_walk_alike_in_dimensionless_units():
    gaits = {}
    for mass in (30.0, 80.0):
        leg = scaling.leg_length_m(mass)
        g = scaling.STANDARD_GRAVITY_MPS2
        speed = scaling.speed_at_froude(0.1, leg, g)
        walk = _steady(mass, speed, seconds=12.0)
        assert not walk.fell
        mids, speeds = cycle_speeds(walk)
        late = mids > 6.0  # after the start-up (the 80 kg walker stumbles at 2-5 s)
        gaits[mass] = (
            float(np.mean(speeds[late])) / math.sqrt(g * leg),
            float(np.median(np.diff(mids))) / math.sqrt(leg / g),
        )
    (speed_30, cycle_30), (speed_80, cycle_80) = gaits[30.0], gaits[80.0]
    assert speed_30 == pytest.approx(math.sqrt(0.1), rel=0.06)
    assert speed_80 == pytest.approx(speed_30, rel=0.05)
    assert cycle_80 == pytest.approx(cycle_30, rel=0.05)


def test_the_env_default_episode_row_measures_its_ramps():
    """The acceptance table's env-default row (eval/speed_tracking.py) walks the env and
    measures both ramp directions; the up ramps speed it up and the down ramps slow it
    down, and no value is a placeholder."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "eval" / "speed_tracking.py"
    spec = importlib.util.spec_from_file_location("speed_tracking", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    row = module.env_default_episode(0)
    assert not row["fell"]
    assert row["up_ramps"] >= 3 and row["down_ramps"] >= 3
    assert 0.0 < row["up_accel_mps2"] < 1.4
    assert -1.4 < row["down_accel_mps2"] < 0.0
    assert 1.0 / 3.0 <= row["ramp_cycle_fraction"] <= 1.0
    # An exact tracker scores below the commanded 0.7 (holds shorter than the windows), but
    # well above nothing; the walker's error ramp by ramp is a mean square, >= 0.
    assert 0.1 < row["up_perfect_accel_mps2"] < 0.7 and -0.7 < row["down_perfect_accel_mps2"] < -0.1
    assert row["up_error_ms_m2ps4"] >= 0.0 and row["down_error_ms_m2ps4"] >= 0.0


def test_the_soft_swing_ankle_removes_the_chatter_cost():
    """eval/chatter_table.py: with the committed swing-ankle stiffness the walk costs well
    under half of what the stiff ankle (1.5 m g L/rad) costs through the default sensors'
    delay, while with ideal sensors (no delay, the chatter's cause) the two cost alike."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "eval" / "chatter_table.py"
    spec = importlib.util.spec_from_file_location("chatter_table", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    walker, gait = WalkerConfig(mass_kg=30.0), GaitConfig(speed_mps=0.8)
    committed = ControllerConfig().ankle_kp
    soft = module.walk_row(walker, gait, 3.0, 0, {}, committed)
    stiff = module.walk_row(walker, gait, 3.0, 0, {}, module.STIFF_ANKLE_KP)
    assert not soft[1] and not stiff[1]
    assert soft[0] < 0.5 * stiff[0]  # measured 0.48 against 1.36
    ideal_soft = module.walk_row(walker, gait, 3.0, 0, {"ideal": True}, committed)
    ideal_stiff = module.walk_row(walker, gait, 3.0, 0, {"ideal": True}, module.STIFF_ANKLE_KP)
    assert ideal_soft[0] == pytest.approx(ideal_stiff[0], rel=0.1)  # 0.86 and 0.87
    assert "| default sensors |" in module.table(walker, gait, 1.0, 0)
