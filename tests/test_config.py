"""Bad configuration raises ValueError naming the field, the value and the allowed range."""

import re

import pytest

from tendon_walker_env.config import ControllerConfig, GaitConfig, SensorConfig, WalkerConfig


@pytest.mark.parametrize(
    ("factory", "field", "value", "allowed"),
    [
        (WalkerConfig, "mass_kg", -1.0, "[0.1, 500.0]"),
        (WalkerConfig, "tendon_stiffness_scale", -0.5, "[0.0, 10.0]"),
        (WalkerConfig, "actuation", "hydraulic", "'proximal', 'direct'"),
        (GaitConfig, "accel_mps2", 1.5, "[-1.2, 1.2]"),
        (GaitConfig, "accel_mps2", -1.3, "[-1.2, 1.2]"),
        (GaitConfig, "speed_min_mps", -0.2, "(0.0, inf]"),
        (SensorConfig, "latency_s", 0.5, "[0.0, 0.05]"),
        (SensorConfig, "encoder_counts_per_rev", 3, "[16, 16777216]"),
        (ControllerConfig, "control_substeps", 0, "[1, 50]"),
        (ControllerConfig, "trunk_kp", -1.0, "[0.0, 100.0]"),
    ],
)
def test_bad_value_names_field_value_and_range(factory, field, value, allowed):
    with pytest.raises(ValueError) as err:
        factory(**{field: value})
    message = str(err.value)
    assert field in message
    assert repr(value) in message
    assert allowed in message


def test_speed_outside_bounds_is_rejected():
    with pytest.raises(ValueError, match=r"speed_mps=1\.5 .*\[0\.5, 1\.0\]"):
        GaitConfig(speed_mps=1.5, speed_min_mps=0.5, speed_max_mps=1.0)


def test_speed_above_walk_run_transition_is_rejected():
    # sqrt(0.5 g L) for the 0.5 kg walker's 0.18 m leg is 0.95 m/s.
    leg = WalkerConfig(mass_kg=0.5).leg_length_m
    with pytest.raises(ValueError, match=re.escape("speed_max_mps=1.0")):
        GaitConfig(speed_max_mps=1.0).check_walkable(leg, 9.81)
    GaitConfig(speed_mps=0.5, speed_min_mps=0.3, speed_max_mps=0.6).check_walkable(leg, 9.81)


def test_unknown_keyword_and_positional_arguments_fail():
    with pytest.raises(TypeError):
        WalkerConfig(mass=30.0)
    with pytest.raises(TypeError):
        WalkerConfig(30.0)


def test_configs_are_frozen():
    cfg = WalkerConfig()
    with pytest.raises(AttributeError):
        cfg.mass_kg = 10.0


def test_defaults_follow_the_walker_scale():
    small, large = WalkerConfig(mass_kg=0.5), WalkerConfig(mass_kg=80.0)
    ratio = (large.leg_length_m / small.leg_length_m) ** 0.5
    assert large.resolved_timestep_s() / small.resolved_timestep_s() == pytest.approx(ratio)
    assert WalkerConfig().resolved_timestep_s() == pytest.approx(0.002)
    assert WalkerConfig(tendons=False).string_stiffness_factor == 0.0
