"""Bad configuration raises ValueError naming the field, the value and the allowed range."""

import dataclasses
import math
import re

import numpy as np
import pytest

import tendon_walker_env.tasks  # noqa: F401  (registers the built-in reward terms)
from tendon_walker_env.analysis import scaling
from tendon_walker_env.analysis.scaling import STANDARD_GRAVITY_MPS2, WALK_FROUDE_MAX, froude_number
from tendon_walker_env.config import (
    ControllerConfig,
    EnvConfig,
    GaitConfig,
    SensorConfig,
    WalkerConfig,
    env_arguments_table,
    settings_differences,
    settings_record,
)
from tendon_walker_env.config.env import (
    KEYWORD_ALIASES,
    SECTIONS,
    TaskConfig,
    apply_overrides,
    keyword_fields,
)
from tendon_walker_env.sim.controller import NominalController
from tendon_walker_env.sim.model import build_model


@pytest.mark.parametrize(
    ("factory", "field", "value", "allowed"),
    [
        (WalkerConfig, "mass_kg", -1.0, "[0.1, 500.0]"),
        (WalkerConfig, "string_stiffness_scale", -0.5, "[0.0, 10.0]"),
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
    assert WalkerConfig(strings=False).string_stiffness_factor == 0.0


# ----------------------------------------------------------------- types of values
def ENV(**kwargs):
    """The env config of flat keywords (the env's own way in)."""
    return EnvConfig.from_kwargs(kwargs)


@pytest.mark.parametrize(
    ("factory", "field", "value"),
    [
        (WalkerConfig, "mass_kg", "30"),
        (WalkerConfig, "mass_kg", None),
        (WalkerConfig, "mass_kg", True),
        (WalkerConfig, "mass_kg", 30 + 0j),
        (WalkerConfig, "mass_kg", [30.0]),
        (GaitConfig, "speed_mps", "0.8"),
        (SensorConfig, "angle_noise_std_rad", "2e-4"),
        (ControllerConfig, "control_substeps", 1.0),
        (ENV, "mass_kg", "30"),
        (ENV, "speed_max_mps", "1.0"),
        (ENV, "policy_period_s", "0.02"),
        (ENV, "steady_cycles", 2.0),
        (ENV, "width", "480"),
        (ENV, "height", True),
        (ENV, "strings", 1),
        (ENV, "ideal_sensors", "false"),
        (ENV, "terminate_when_unhealthy", None),
        (ENV, "healthy_pitch_range_rad", None),
        (ENV, "healthy_pitch_range_rad", (-0.8, 0.0, 0.8)),
        (ENV, "healthy_pitch_range_rad", "-0.8,0.8"),
        (ENV, "healthy_pitch_range_rad", ("-0.8", 0.8)),
        (ENV, "healthy_pitch_range_rad", (0.1, 0.8)),
        (ENV, "healthy_pitch_range_rad", (-0.8, math.nan)),
        (ENV, "actuation", None),
    ],
)
def test_a_value_of_the_wrong_type_raises_value_error_naming_the_field(factory, field, value):
    with pytest.raises(ValueError, match=re.escape(field)):
        factory(**{field: value})


def test_numpy_numbers_are_real_numbers():
    assert WalkerConfig(mass_kg=np.float32(30.0)).mass_kg == 30.0
    assert WalkerConfig(mass_kg=np.int64(30)).leg_length_m == WalkerConfig().leg_length_m
    assert GaitConfig(steady_cycles=np.int64(3)).steady_cycles == 3


def test_pitch_range_is_stored_as_a_tuple_of_floats():
    assert ENV(healthy_pitch_range_rad=[-1, 0.5]).termination.healthy_pitch_range_rad == (-1.0, 0.5)


# ----------------------------------------------------------------- defaults at every mass
@pytest.mark.parametrize("mass_kg", [0.1, 0.5, 30.0, 80.0, 500.0])
def test_every_env_default_builds_and_walks_at_every_mass(mass_kg):
    cfg = ENV(mass_kg=mass_kg)
    walker = cfg.walker_config()
    cfg.sensor_config(), cfg.controller_config()
    gait = cfg.gait_config().resolved(walker.leg_length_m, STANDARD_GRAVITY_MPS2)
    assert gait.speed_min_mps <= gait.speed_mps <= gait.speed_max_mps
    top = froude_number(gait.speed_max_mps, walker.leg_length_m, STANDARD_GRAVITY_MPS2)
    assert 0.0 < top <= WALK_FROUDE_MAX
    controller = NominalController(build_model(walker), walker, cfg.gait_config())
    assert controller.gait_cfg == gait


def test_derived_speeds_keep_the_froude_number_and_are_the_30_kg_speeds_at_30_kg():
    assert scaling.default_speeds_mps(WalkerConfig(mass_kg=30.0).leg_length_m) == (0.8, 0.5, 1.0)
    small, large = WalkerConfig(mass_kg=0.5).leg_length_m, WalkerConfig(mass_kg=80.0).leg_length_m
    for v_small, v_large in zip(
        scaling.default_speeds_mps(small), scaling.default_speeds_mps(large), strict=True
    ):
        assert froude_number(v_small, small, 9.81) == pytest.approx(
            froude_number(v_large, large, 9.81), rel=1e-12
        )
        assert v_small < v_large
    # Dynamic similarity under another gravity too: the Froude number, not the speed, is kept.
    moon = scaling.default_speeds_mps(small, 1.62)
    reference = froude_number(0.8, WalkerConfig(mass_kg=30.0).leg_length_m, 9.81)
    assert froude_number(moon[0], small, 1.62) == pytest.approx(reference, rel=1e-12)


def test_resolved_derives_only_what_is_missing_and_widens_bounds_to_a_given_speed():
    leg = WalkerConfig(mass_kg=0.5).leg_length_m
    speed, low, high = scaling.default_speeds_mps(leg)
    assert GaitConfig().resolved(leg, 9.81) == GaitConfig(
        speed_mps=speed, speed_min_mps=low, speed_max_mps=high
    )
    fast = GaitConfig(speed_mps=0.7).resolved(leg, 9.81)
    assert (fast.speed_min_mps, fast.speed_mps, fast.speed_max_mps) == (low, 0.7, 0.7)
    slow = GaitConfig(speed_mps=0.1).resolved(leg, 9.81)
    assert (slow.speed_min_mps, slow.speed_mps, slow.speed_max_mps) == (0.1, 0.1, high)
    # A derived speed moves into given bounds; given bounds are kept.
    above = GaitConfig(speed_min_mps=0.45).resolved(leg, 9.81)
    assert (above.speed_min_mps, above.speed_mps, above.speed_max_mps) == (0.45, 0.45, high)
    below = GaitConfig(speed_max_mps=0.3).resolved(leg, 9.81)
    assert (below.speed_min_mps, below.speed_mps, below.speed_max_mps) == (low, 0.3, 0.3)
    given = GaitConfig(speed_mps=0.5, speed_min_mps=0.3, speed_max_mps=0.6)
    assert given.resolved(leg, 9.81) == given


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"speed_mps": 0.9, "speed_max_mps": 0.6}, "speed_mps"),
        ({"speed_mps": 0.2, "speed_min_mps": 0.3}, "speed_mps"),
        ({"speed_min_mps": 0.6, "speed_max_mps": 0.5}, "speed_max_mps"),
        ({"speed_mps": 0.0}, "speed_mps"),
        ({"speed_max_mps": 0.0}, "speed_max_mps"),
    ],
)
def test_given_speeds_are_checked_at_construction(kwargs, field):
    with pytest.raises(ValueError, match=re.escape(field)):
        GaitConfig(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"speed_max_mps": 1.0}, "speed_max_mps"),  # above sqrt(0.5 g L) = 0.95 m/s
        ({"speed_mps": 0.97}, "speed_mps"),  # the widened bound is a run too; speed is named
        ({"speed_min_mps": 0.96}, "speed_min_mps"),
    ],
)
def test_resolved_speeds_must_be_a_walk_and_the_error_names_the_field(kwargs, field):
    leg = WalkerConfig(mass_kg=0.5).leg_length_m
    with pytest.raises(ValueError, match=re.escape(field)):
        GaitConfig(**kwargs).resolved(leg, 9.81)
    with pytest.raises(ValueError, match=re.escape(field)):
        ENV(mass_kg=0.5, **kwargs)


# ----------------------------------------------------------------- the env's keywords
def test_unknown_env_keyword_lists_the_allowed_ones():
    with pytest.raises(
        ValueError, match=r"unknown keyword.*mass\b.*allowed: .*mass_kg.*render_mode"
    ):
        EnvConfig.from_kwargs({"mass": 30.0})


def test_env_config_builds_the_other_configs():
    cfg = ENV(
        mass_kg=80.0,
        speed_mps=0.7,
        accel_mps2=0.5,
        steady_cycles=1,
        speed_profile="random",
        hold_cycles=3,
        tendons=False,
        tendon_stiffness_scale=2.0,
        actuation="direct",
        ideal_sensors=True,
        sensor_latency_s=0.004,
        sensor_noise_scale=2.0,
        controller_backend="python",
    )
    assert cfg.walker_config() == WalkerConfig(
        mass_kg=80.0, strings=False, string_stiffness_scale=2.0, actuation="direct"
    )
    assert cfg.gait_config() == GaitConfig(
        speed_mps=0.7, accel_mps2=0.5, steady_cycles=1, speed_profile="random", hold_cycles=3
    )
    sensors = cfg.sensor_config()
    assert sensors.ideal and sensors.latency_s == 0.004
    assert sensors.gyro_noise_std_radps == 2.0 * SensorConfig().gyro_noise_std_radps
    assert cfg.controller_config() == ControllerConfig(backend="python")


def _text(value) -> str:
    """How a user types ``value`` after ``--env-kwargs key=``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "none"
    if isinstance(value, tuple) and value and isinstance(value[0], tuple):
        return ",".join(f"{name}={magnitude!r}" for name, magnitude in value)
    if isinstance(value, tuple):
        return ",".join(v if isinstance(v, str) else repr(v) for v in value)
    return str(value)


NON_DEFAULT_ENV = ENV(
    mass_kg=0.5,
    speed_mps=0.45,
    accel_mps2=-0.3,
    speed_min_mps=0.2,
    speed_max_mps=0.6,
    steady_cycles=3,
    speed_profile="single",
    speed_levels=5,
    hold_cycles=4,
    tendons=False,
    tendon_stiffness_scale=0.5,
    actuation="direct",
    residual_scale=0.1,
    gait_actions=True,
    tracking_reward_weight=2.0,
    speed_reward_weight=0.5,
    cost_of_transport_reward_weight=0.25,
    recovery_reward_weight=3.0,
    healthy_reward=0.5,
    tracking_scale_rad=0.2,
    speed_scale=0.05,
    cost_of_transport_scale=0.5,
    speed_window_s=0.3,
    cost_of_transport_window_s=0.4,
    nominal_speed_factor=1.1,
    control_period_s=0.01,
    ideal_sensors=True,
    sensor_latency_s=0.003,
    compensated_latency_s=0.004,
    pre_push_off=True,
    capture_step=True,
    sensor_noise_scale=0.5,
    domain_randomization=0.1,
    reset_noise_scale=0.5,
    push_impulse=0.3,
    terminate_when_unhealthy=False,
    healthy_height_fraction=0.5,
    healthy_pitch_range_rad=(-0.7, 0.9),
    width=64,
    height=32,
    controller_backend="python",
    perturbations=(("payload", 1.2), ("slope", 2.0)),
    command_profiles=("levels", "steady"),
    achilles_stiffness_mg_per_l=40.0,
    knee_spring_stiffness_mg_per_l=30.0,
    hip_spring_stiffness_mg_per_l=5.0,
    achilles_slack_l=0.01,
    knee_spring_slack_l=0.0,
    hip_spring_slack_l=-0.01,
)
DELAY_COMPENSATED_ENV = apply_overrides(
    NON_DEFAULT_ENV,
    {"ideal_sensors": False, "delay_compensation": True, "sensor_latency_jitter_ticks": 1},
)
"""The fields NON_DEFAULT_ENV cannot set: delay compensation and latency jitter need
non-ideal sensors."""


@pytest.mark.parametrize(
    "cfg",
    [EnvConfig(), NON_DEFAULT_ENV, DELAY_COMPENSATED_ENV],
    ids=["defaults", "non-defaults", "delay-compensated"],
)
def test_from_strings_round_trips_every_field(cfg):
    keywords = cfg.keywords()
    defaults = EnvConfig().keywords()
    if cfg is NON_DEFAULT_ENV:  # the two cover every keyword with a value of its own
        assert set(keywords) == set(defaults)
        assert [k for k, v in defaults.items() if keywords[k] == v] == [
            "sensor_latency_jitter_ticks",
            "delay_compensation",
            "recovery_reward_scale",  # unused: these terms have no scale
            "alive_reward_scale",
        ]
        assert DELAY_COMPENSATED_ENV.controller.delay_compensation
    pairs = {k: _text(v) for k, v in keywords.items()}
    assert EnvConfig.from_strings(pairs) == cfg
    assert apply_overrides(None, keywords) == cfg
    assert EnvConfig.from_strings({}) == EnvConfig()


@pytest.mark.parametrize(
    ("pairs", "message"),
    [
        ({"mass": "30"}, "unknown keyword argument(s) mass"),
        ({"mass_kg": "thirty"}, "mass_kg='thirty' is not allowed; expected a real number"),
        ({"mass_kg": "none"}, "mass_kg='none' is not allowed; expected a real number"),
        ({"mass_kg": "nan"}, "mass_kg=nan is not finite"),
        ({"mass_kg": "600"}, "mass_kg=600.0 is outside the allowed range [0.1, 500.0]"),
        ({"speed_mps": "fast"}, "speed_mps='fast' is not allowed; expected a real number or none"),
        ({"steady_cycles": "2.5"}, "steady_cycles='2.5' is not allowed; expected an integer"),
        ({"ideal_sensors": "yes"}, "ideal_sensors='yes' is not allowed; expected a bool"),
        ({"healthy_pitch_range_rad": "0.8"}, "healthy_pitch_range_rad='0.8' is not allowed"),
        ({"healthy_pitch_range_rad": "-1,0,1"}, "healthy_pitch_range_rad='-1,0,1'"),
        ({"healthy_pitch_range_rad": "0.1,0.8"}, "healthy_pitch_range_rad[0]=0.1"),
        ({"actuation": "hydraulic"}, "actuation='hydraulic' is not allowed"),
        ({"control_period_s": "__import__('os')"}, "control_period_s="),
    ],
)
def test_from_strings_errors_name_the_keyword_and_what_is_expected(pairs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        EnvConfig.from_strings(pairs)


def test_env_arguments_table_lists_every_keyword_with_its_default():
    rows = {}
    for line in env_arguments_table().splitlines()[2:]:
        if not line.startswith("|"):
            break
        keyword, section, default, meaning = (cell.strip() for cell in line.strip("|").split("|"))
        rows[keyword.strip("`")] = (section, default, meaning)
    fields = keyword_fields()
    assert list(rows) == [*fields, "render_mode"]
    defaults = EnvConfig().keywords()
    for keyword, (section, name) in fields.items():
        f = next(f for f in dataclasses.fields(SECTIONS[section]) if f.name == name)
        assert rows[keyword][0] == section
        default = rows[keyword][1]
        assert default == (f'"{f.default}"' if isinstance(f.default, str) else repr(f.default))
        assert rows[keyword][2] == f.metadata["doc"]
        # The documented default is the one a bare EnvConfig() has.
        assert defaults[keyword] == f.default


def test_every_older_spelling_means_its_keyword_and_both_at_once_is_an_error():
    for old, new in KEYWORD_ALIASES.items():
        value = {"strings": False, "policy_period_s": 0.01}.get(new, 0.3)
        assert ENV(**{old: value}) == ENV(**{new: value})
        with pytest.raises(ValueError, match="both given"):
            ENV(**{old: value, new: value})


def test_sections_are_given_whole_or_as_mappings_and_flat_keywords_go_over_them():
    by_mapping = ENV(reward={"speed_window_s": 1.0}, task={"accel_mps2": 0.5})
    assert by_mapping.reward.speed_window_s == 1.0 and by_mapping.task.accel_mps2 == 0.5
    assert ENV(task=TaskConfig(accel_mps2=0.5)).task == by_mapping.task
    assert ENV(task={"accel_mps2": 0.5}, accel_mps2=0.3).task.accel_mps2 == 0.3
    with pytest.raises(ValueError, match=r"unknown field\(s\) accel of task; allowed: speed_mps"):
        ENV(task={"accel": 0.5})
    with pytest.raises(ValueError, match="expected a TaskConfig or a mapping"):
        ENV(task=0.5)


def test_a_record_from_before_a_setting_existed_agrees_only_at_the_old_value():
    walker, sensors, controller = WalkerConfig(), SensorConfig(), ControllerConfig()
    before = GaitConfig(swing_foot_pitch_rad=-0.1)  # the walk before the field existed
    old = settings_record(walker, before, sensors, controller)
    del old["gait"]["swing_foot_pitch_rad"]  # as a run recorded before the field existed
    same = settings_record(walker, before, sensors, controller)
    other = settings_record(walker, GaitConfig(swing_foot_pitch_rad=-0.05), sensors, controller)
    assert settings_differences(old, same) == []
    assert settings_differences(old, other) == [
        "gait.swing_foot_pitch_rad: not recorded, this version -0.05"
    ]
    del old["gait"]["trunk_lean_rad"]  # a field without an old value is still a difference
    assert settings_differences(old, same) == [
        f"gait.trunk_lean_rad: not recorded, this version {GaitConfig().trunk_lean_rad!r}"
    ]
