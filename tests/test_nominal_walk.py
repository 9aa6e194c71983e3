"""The nominal controller really walks; the CLI writes the time series and the summary."""

import csv
import itertools
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tendon_walker_env.config import GaitConfig, WalkerConfig
from tendon_walker_env.sim.rollout import run_nominal_walk, tendon_cycle_stats

ROOT = Path(__file__).resolve().parents[1]


def test_short_walk_under_default_sensors_moves_forward_without_a_fall():
    result = run_nominal_walk(WalkerConfig(mass_kg=30.0), GaitConfig(), seconds=4.0, seed=1)
    assert not result.fell
    assert result.distance_m > 1.0
    assert len(result.recovery_ratios()) >= 3
    assert all(0.0 < ratio < 1.0 for ratio in result.recovery_ratios())
    assert result.rms_tracking_error_rad() < 0.3
    stats = tendon_cycle_stats(result)
    # The strings store energy every cycle and give it back.
    assert np.all(stats.peak_energy_j > 0.0)
    assert np.all(stats.returned_work_j > 0.0)


def test_without_tendons_the_strings_hold_no_energy():
    result = run_nominal_walk(WalkerConfig(strings=False), GaitConfig(), seconds=1.0, seed=0)
    assert np.all(result.series["tendon_energy_j"] == 0.0)


def _nominal_walk_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "eval" / "nominal_walk.py"), *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )


def test_cli_writes_the_csv_and_prints_the_summary(tmp_path):
    out = tmp_path / "walk"
    done = _nominal_walk_cli(
        "--mass",
        "30",
        "--speed",
        "1.0",
        "--accel",
        "0.0",
        "--seconds",
        "5",
        "--seed",
        "2",
        "--out",
        str(out),
    )
    assert done.returncode == 0, done.stderr
    assert "distance" in done.stdout and "recovery ratio" in done.stdout
    with open(out / "nominal_walk.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2500  # one row per 2 ms control tick
    for column in (
        "x_m",
        "com_height_m",
        "forward_speed_mps",
        "target_speed_mps",
        "err_knee_left_rad",
        "actuator_power_w",
        "tendon_energy_j",
    ):
        assert column in rows[0]


def test_cli_rejects_a_speed_beyond_a_walk(tmp_path):
    done = _nominal_walk_cli(
        "--mass", "0.5", "--speed", "1.0", "--seconds", "5", "--out", str(tmp_path / "walk")
    )
    assert done.returncode == 2
    assert "--speed=1.0 is outside the allowed range (0.0, 0.9505]" in done.stderr
    assert not (tmp_path / "walk").exists()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("mass", "gait"),
    [
        (30.0, GaitConfig(speed_mps=1.0)),
        (
            80.0,
            GaitConfig(speed_mps=0.5, accel_mps2=0.7, speed_max_mps=1.0, speed_profile="single"),
        ),
        (0.5, GaitConfig(speed_mps=0.5, speed_min_mps=0.3, speed_max_mps=0.6)),
    ],
)
def test_twenty_seconds_without_a_fall(mass, gait):
    result = run_nominal_walk(WalkerConfig(mass_kg=mass), gait, seconds=20.0, seed=3)
    assert not result.fell
    assert result.distance_m > 2.0


def test_speed_tracking_reports_per_cycle_speeds_of_the_walk():
    from tendon_walker_env.sim.rollout import speed_tracking

    result = run_nominal_walk(WalkerConfig(mass_kg=30.0), GaitConfig(), seconds=4.0, seed=1)
    track = speed_tracking(result, window_s=2.0)
    cycles = len(result.cycle_ticks) - 1
    assert track.cycle_speed_mps.shape == (cycles,) and cycles >= 2
    # Each cycle's speed (COM distance / duration) agrees with the mean of the COM velocity
    # samples over the cycle, an independent column (trapezoidal integral of vx).
    t, vx = result.series["time_s"], result.series["com_vx_mps"]
    ticks = result.cycle_ticks
    for k, (start, end) in enumerate(itertools.pairwise(ticks)):
        window = slice(start, end + 1)
        mean_vx = np.trapezoid(vx[window], t[window]) / (t[end] - t[start])
        assert track.cycle_speed_mps[k] == pytest.approx(mean_vx, rel=0.02)
    np.testing.assert_allclose(track.cycle_target_mps, 0.8)  # derived default at 30 kg
    assert 0.0 < track.mean_speed_last_mps < 2.0
    assert track.target_last_mps == pytest.approx(0.8)
    assert np.isnan(track.ramp_accel_mps2) and np.isnan(track.lag_s)  # steady profile


@pytest.mark.slow
@pytest.mark.parametrize(
    ("speed_mps", "rel"),
    [
        (0.8, 0.05),
        # The searched defaults walk 1.0 m/s targets at 0.90 m/s (seeds 0-3).
        (1.0, 0.12),
        # ... and 0.6 m/s (the searched defaults with the stiff swing ankle stalled here at
        # 0.49-0.51 m/s).
        (0.6, 0.1),
    ],
)
def test_thirty_kilogram_walker_tracks_a_steady_target(speed_mps, rel):
    from tendon_walker_env.sim.rollout import speed_tracking

    gait = GaitConfig(speed_mps=speed_mps)
    result = run_nominal_walk(WalkerConfig(mass_kg=30.0), gait, seconds=20.0, seed=1)
    assert not result.fell
    track = speed_tracking(result)
    assert track.mean_speed_last_mps == pytest.approx(speed_mps, rel=rel)


@pytest.mark.slow
def test_a_slow_walk_does_not_walk_backwards():
    """Seed 0 at a 0.6 m/s target walked backwards (-0.30 m/s over the last 10 s) with the
    searched defaults and the stiff swing ankle (``ankle_kp`` 1.5); it walks now."""
    from tendon_walker_env.sim.rollout import speed_tracking

    result = run_nominal_walk(WalkerConfig(mass_kg=30.0), GaitConfig(speed_mps=0.6), seed=0)
    assert not result.fell
    assert speed_tracking(result).mean_speed_last_mps > 0.3


@pytest.mark.slow
def test_the_stall_seed_keeps_walking():
    # Before swing restarts and the centre-of-pressure speed control, this walk stalled
    # in double support with its swing foot dragging behind: 0.095 m/s over the last 10 s.
    from tendon_walker_env.sim.rollout import speed_tracking

    result = run_nominal_walk(WalkerConfig(mass_kg=30.0), GaitConfig(speed_mps=0.6), seed=2)
    assert not result.fell
    assert speed_tracking(result).mean_speed_last_mps == pytest.approx(0.6, rel=0.15)
