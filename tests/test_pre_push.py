"""The pre-emptive push-off (``ControllerConfig.pre_push_accel_g``, the preset
``PRE_PUSH_OFF_GAINS`` with ``PRE_PUSH_OFF_GAIT``, the env keyword ``pre_push_off``).

With the preset the nominal walk's top steady speed is higher and the walk stays a walk;
without it (the default) the push-off never runs.  The compiled controller's push-off is
held to the reference's bit for bit in ``tests/test_native.py``.
"""

from __future__ import annotations

import functools
import math
import re

import gymnasium
import mujoco
import numpy as np
import pytest

import tendon_walker_env  # noqa: F401
from tendon_walker_env.config import (
    PRE_PUSH_OFF_GAINS,
    PRE_PUSH_OFF_GAIT,
    ControllerConfig,
    EnvConfig,
    GaitConfig,
    SensorConfig,
    WalkerConfig,
    settings_differences,
    settings_record,
)
from tendon_walker_env.sim import rollout
from tendon_walker_env.sim.controller import NominalController
from tendon_walker_env.sim.model import build_model
from tendon_walker_env.sim.simulation import initial_state

SEEDS = (0, 1)
SECONDS = 12.0
STEADY_S = 6.0
"""The steady speed is the mean COM speed over the walk's last STEADY_S seconds."""
NEW_SETTINGS = (
    "max_lean_rad",
    "pre_push_accel_g",
    "pre_push_lead_ts",
    "pre_push_cop",
    "brake_guard",
    "speed_max_froude",
)


@functools.cache
def _walk(pre_push_off: bool, seed: int) -> rollout.NominalWalk:
    """The 30 kg walker told to walk at 1.5 m/s, beyond its nominal top speed."""
    gains = PRE_PUSH_OFF_GAINS if pre_push_off else {}
    lean = PRE_PUSH_OFF_GAIT if pre_push_off else {}
    return rollout.run_nominal_walk(
        walker=WalkerConfig(mass_kg=30),
        gait=GaitConfig(**lean, speed_mps=1.5, speed_profile="single"),
        controller=ControllerConfig(**gains),
        seconds=SECONDS,
        seed=seed,
    )


def _steady_speed_mps(walk: rollout.NominalWalk) -> float:
    time_s = walk.series["time_s"]
    return float(np.mean(walk.series["forward_speed_mps"][time_s >= SECONDS - STEADY_S]))


@pytest.mark.parametrize("seed", SEEDS)
def test_the_push_off_raises_the_top_speed_and_the_walk_stays_a_walk(seed):
    nominal, pushed = _walk(False, seed), _walk(True, seed)
    assert not nominal.fell and not pushed.fell
    # Measured: 0.99 -> 1.31 m/s; flight 6 % (0.1-0.3 % without): brief flight phases at
    # the top speed, far from a run's 30-40 %.
    assert _steady_speed_mps(pushed) >= _steady_speed_mps(nominal) + 0.3
    assert pushed.flight_fraction() < 0.08


def _pushes(cfg: ControllerConfig, seconds: float = 3.0) -> tuple[list[np.ndarray], int]:
    """The commands of a 30 kg walk at 1.2 m/s under ``cfg`` (Python reference) and the
    number of ticks with the push-off on."""
    walker, gait = WalkerConfig(mass_kg=30), GaitConfig(speed_mps=1.2, speed_profile="single")
    model = build_model(walker)
    data = mujoco.MjData(model)
    controller = NominalController(model, walker, gait, SensorConfig(), cfg)
    initial_state(model, data, walker, gait, np.random.default_rng(1), noise_scale=1.0)
    controller.reset(data, np.random.default_rng(2))
    commands, on = [], 0
    for _ in range(round(seconds / controller.control_period_s)):
        commands.append(controller.update(data).copy())
        on += controller.pre_push
        data.ctrl[:] = commands[-1]
        mujoco.mj_step(model, data)
    return commands, on


def test_the_push_off_is_off_by_default_and_off_means_the_default_walk():
    default = ControllerConfig()
    assert default.pre_push_accel_g == 0.0 and default.max_lean_rad == 0.25
    commands, on = _pushes(default)
    assert on == 0
    # Its other settings do nothing while the push is off: the same walk bit for bit.
    idle = ControllerConfig(pre_push_lead_ts=0.5, pre_push_cop=0.0)
    idle_commands, idle_on = _pushes(idle)
    assert idle_on == 0
    np.testing.assert_array_equal(np.array(idle_commands), np.array(commands))
    _, preset_on = _pushes(ControllerConfig(**PRE_PUSH_OFF_GAINS))
    assert preset_on > 0


def test_the_env_keyword_applies_the_preset_and_round_trips():
    assert EnvConfig().controller_config() == ControllerConfig()
    cfg = EnvConfig.from_strings({"pre_push_off": "true"})
    assert cfg.controller.pre_push_off is True
    assert EnvConfig.from_strings({"pre_push_off": "0"}) == EnvConfig()
    assert cfg.controller_config() == ControllerConfig(**PRE_PUSH_OFF_GAINS)
    assert cfg.gait_config() == GaitConfig(**PRE_PUSH_OFF_GAIT)
    assert EnvConfig().gait_config() == GaitConfig()
    both = EnvConfig.from_kwargs(
        {"pre_push_off": True, "delay_compensation": True, "controller_backend": "python"}
    )
    assert both.controller_config() == ControllerConfig(
        **PRE_PUSH_OFF_GAINS, delay_compensation=True, backend="python"
    )
    env = gymnasium.make("TendonWalker-v0", pre_push_off=True).unwrapped
    assert env.controller_config == ControllerConfig(**PRE_PUSH_OFF_GAINS)
    assert env.gait_config.trunk_lean_rad == PRE_PUSH_OFF_GAIT["trunk_lean_rad"]
    assert env.controller.pre_push is False  # a state output of either backend


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (
            lambda: EnvConfig.from_kwargs({"pre_push_off": 1}),
            "pre_push_off=1 is not allowed; expected True or False",
        ),
        (
            lambda: EnvConfig.from_strings({"pre_push_off": "maybe"}),
            "pre_push_off='maybe' is not allowed; expected a bool",
        ),
        (
            lambda: gymnasium.make("TendonWalker-v0", pre_push_off="yes"),
            "pre_push_off='yes' is not allowed",
        ),
        (
            lambda: ControllerConfig(pre_push_accel_g=-0.5),
            "pre_push_accel_g=-0.5 is outside the allowed range [0.0, 2.0]",
        ),
        (
            lambda: ControllerConfig(pre_push_lead_ts=1.5),
            "pre_push_lead_ts=1.5 is outside the allowed range [0.0, 1.0]",
        ),
        (
            lambda: ControllerConfig(pre_push_cop=1.1),
            "pre_push_cop=1.1 is outside the allowed range [0.0, 1.0]",
        ),
        (lambda: ControllerConfig(pre_push_cop="1"), "pre_push_cop='1' is not a real number"),
        (
            lambda: ControllerConfig(brake_guard=1),
            "brake_guard=1 is not allowed; expected True or False",
        ),
        (
            lambda: ControllerConfig(max_lean_rad=-0.1),
            "max_lean_rad=-0.1 is outside the allowed range [0.0, 1.0]",
        ),
        (
            lambda: ControllerConfig(speed_max_froude=0.0),
            "speed_max_froude=0.0 is outside the allowed range (0.0, 2.0]",
        ),
        (
            lambda: ControllerConfig(speed_max_froude=math.inf),
            "speed_max_froude=inf",
        ),
        (
            lambda: GaitConfig(trunk_lean_rad=0.6),
            "trunk_lean_rad=0.6 is outside the allowed range [-0.5, 0.5]",
        ),
    ],
)
def test_bad_values_are_refused_by_name(make, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        make()


def test_a_record_from_before_the_settings_agrees_with_the_default_walk_only():
    walker, gait, sensors = WalkerConfig(), GaitConfig(), SensorConfig()
    old = settings_record(walker, gait, sensors, ControllerConfig())
    for name in NEW_SETTINGS:
        del old["controller"][name]  # as a run recorded before the settings existed
    current = settings_record(walker, gait, sensors, ControllerConfig())
    assert settings_differences(old, current) == []
    preset = settings_record(walker, gait, sensors, ControllerConfig(**PRE_PUSH_OFF_GAINS))
    # The new settings read as not recorded; every other preset gain as the old value.
    default = ControllerConfig()
    expected = [
        f"controller.{name}: not recorded, this version {value!r}"
        if name in NEW_SETTINGS
        else f"controller.{name}: recorded {getattr(default, name)!r}, this version {value!r}"
        for name, value in PRE_PUSH_OFF_GAINS.items()
        if value != getattr(default, name)
    ]
    assert len(expected) == len(PRE_PUSH_OFF_GAINS)  # the preset sets no gain to its default
    assert sorted(settings_differences(old, preset)) == sorted(expected)
    assert "controller.pre_push_accel_g: not recorded, this version 1.21" in expected
    assert "controller.brake_guard: not recorded, this version True" in expected
    assert "controller.speed_max_froude: not recorded, this version 0.35" in expected


def test_the_acceptance_parameters_file_is_the_preset():
    """``eval/data/pre_push_off_params.json`` (``eval/speed_tracking.py --params``) holds the
    preset's controller and gait keywords and nothing else."""
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "eval" / "data" / "pre_push_off_params.json"
    assert json.loads(path.read_text()) == {
        "controller": dict(PRE_PUSH_OFF_GAINS),
        "gait": dict(PRE_PUSH_OFF_GAIT),
    }


def _tuner():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "eval" / "tune_controller.py"
    spec = importlib.util.spec_from_file_location("tune_controller", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


HAND_SET_AFTER_SEARCH = {"trunk_lean_rad": 0.4, "speed_max_froude": 0.35}
"""The preset's settings set by hand after the search: the lean above the search's box and
the speed governor, which the search did not have."""


def test_the_preset_is_the_last_search_stage_and_two_hand_set_settings():
    """``PRE_PUSH_OFF_GAINS`` and ``PRE_PUSH_OFF_GAIT`` are the fourth search stage's rounded
    best (``eval/data/pre_push_off_stage4_params.json``: exactly the settings that
    ``eval/tune_controller.py --objective push_off_guarded`` searches, inside its box, and
    the one it holds fixed) with the lean raised past the box and the speed governor; its
    ``--start preset`` is the hand-set push-off, not the preset the search produced."""
    import json
    from pathlib import Path

    tuner = _tuner()
    box = tuner.SEARCHED_PUSH_OFF
    fixed = tuner.FIXED_BY_OBJECTIVE["push_off_guarded"]
    assert fixed == {"brake_guard": True}
    data = Path(__file__).resolve().parents[1] / "eval" / "data"
    stage4 = json.loads((data / "pre_push_off_stage4_params.json").read_text())
    preset = {**PRE_PUSH_OFF_GAINS, **PRE_PUSH_OFF_GAIT}
    assert preset == {**stage4["controller"], **stage4["gait"], **HAND_SET_AFTER_SEARCH}
    assert {k: stage4["controller"][k] for k in fixed} == fixed
    searched = {k: v for k, v in stage4["controller"].items() if k not in fixed}
    kinds = {"controller": searched, "gait": stage4["gait"]}
    assert {name: kind for name, (kind, _, _) in box.items()} == {
        name: kind for kind, values in kinds.items() for name in values
    }
    for name, (kind, low, high) in box.items():
        assert low <= kinds[kind][name] <= high, name
    assert stage4["gait"]["trunk_lean_rad"] == box["trunk_lean_rad"][2]  # at the box's bound
    assert PRE_PUSH_OFF_GAIT["trunk_lean_rad"] > box["trunk_lean_rad"][2]
    # The unit-box point of the stage's best maps back to it.
    values = {**kinds["controller"], **kinds["gait"]}
    controller, gait = tuner.configs(tuner.start_point(values, box), box)
    for name, value in {**controller, **gait}.items():
        assert value == pytest.approx(values[name], abs=1e-12), name
    start = tuner.committed_defaults(box, tuner.HAND_SET_PUSH_OFF)
    assert start["pre_push_accel_g"] == 1.0 and start["speed_lean_gain"] == 3.0
    assert start["trunk_lean_rad"] == GaitConfig().trunk_lean_rad


def test_the_tuner_refuses_a_steady_weight_its_objective_does_not_use(capsys):
    tuner = _tuner()
    with pytest.raises(SystemExit) as exit_info:
        tuner.main(["--objective", "speeds", "--steady-weight", "3"])
    assert exit_info.value.code == 2
    message = "--steady-weight is for --objective ramps, gains, push_off or push_off_guarded"
    assert message in capsys.readouterr().err


def test_the_tuner_walks_all_of_its_objectives_walks_unless_told_fewer(capsys):
    """``--cases`` defaults to every walk of the objective (``CASES_BY_OBJECTIVE``), and a
    count beyond them is refused with the objective's own bound."""
    tuner = _tuner()
    assert tuner.build_parser().parse_args(["--objective", "push_off_guarded"]).cases is None
    assert tuner.CASES_BY_OBJECTIVE["push_off_guarded"] is tuner.PUSH_OFF_CASES
    assert tuner.BOXES["push_off_guarded"] is tuner.SEARCHED_PUSH_OFF
    with pytest.raises(SystemExit) as exit_info:
        tuner.main(["--objective", "push_off", "--cases", str(len(tuner.PUSH_OFF_CASES) + 1)])
    assert exit_info.value.code == 2
    assert f"--cases must be in [1, {len(tuner.PUSH_OFF_CASES)}]" in capsys.readouterr().err


def test_the_brake_guard_keeps_the_feedback_from_braking_a_slow_walker():
    """With ``brake_guard`` the acceleration demand is never below the target's own while
    the measured speed is below the target, and the guard does bind on a steep down-ramp
    (the unguarded demand, recomputed from the controller's state, would have braked)."""
    walker = WalkerConfig(mass_kg=30)
    gait = GaitConfig(
        **PRE_PUSH_OFF_GAIT,
        speed_mps=1.2,
        accel_mps2=-1.2,
        speed_min_mps=0.3,
        speed_max_mps=1.2,
        speed_profile="single",
    )
    cfg = ControllerConfig(**{**PRE_PUSH_OFF_GAINS, "brake_guard": True}, backend="python")
    model = build_model(walker)
    data = mujoco.MjData(model)
    controller = NominalController(model, walker, gait, SensorConfig(), cfg)
    initial_state(model, data, walker, gait, np.random.default_rng(3), noise_scale=1.0)
    controller.reset(data, np.random.default_rng(4))
    slow, bound = 0, 0
    for _ in range(round(4.0 / controller.control_period_s)):
        data.ctrl[:] = controller.update(data)
        mujoco.mj_step(model, data)
        target, accel = controller.target_speed_mps, controller.target_accel_mps2
        error = target - controller.mean_speed_mps
        unguarded = accel + controller.cop_gain_per_s * error + controller.speed_integral_mps2
        if controller.forward_speed_mps < target:
            slow += 1
            assert controller.accel_demand_mps2 >= accel
            bound += unguarded < accel
        else:
            assert controller.accel_demand_mps2 == unguarded
    assert slow > 0 and bound > 0, (slow, bound)


def test_the_speed_governor_caps_the_target_at_its_froude_number_and_only_above_it():
    """``speed_max_froude``: a target above sqrt(Fr g L) is walked at that speed with no
    target acceleration, one below it is the profile's own; along a ramp through the cap
    the controller's target is min(profile, cap)."""
    walker = WalkerConfig(mass_kg=0.5)
    gait = GaitConfig(
        speed_mps=0.5, accel_mps2=0.5, speed_min_mps=0.5, speed_max_mps=0.93, speed_profile="single"
    )
    cfg = ControllerConfig(speed_max_froude=0.35, backend="python")
    model = build_model(walker)
    data = mujoco.MjData(model)
    controller = NominalController(model, walker, gait, SensorConfig(), cfg)
    cap = math.sqrt(0.35 * controller.gravity_mps2 * controller.leg_length_m)
    assert cap == pytest.approx(0.795, abs=0.001)  # 0.5 kg: leg 0.184 m
    initial_state(model, data, walker, gait, np.random.default_rng(1), noise_scale=1.0)
    controller.reset(data, np.random.default_rng(2))
    capped = 0
    for _ in range(round(1.5 / controller.control_period_s)):
        data.ctrl[:] = controller.update(data)
        mujoco.mj_step(model, data)
        profile_speed, profile_accel = controller.profile.target(controller.time_s)
        if profile_speed > cap:
            capped += 1
            assert controller.target_speed_mps == cap and controller.target_accel_mps2 == 0.0
        else:
            assert controller.target_speed_mps == profile_speed
            assert controller.target_accel_mps2 == profile_accel
    assert capped > 0  # the ramp went through the cap


def test_a_walker_told_to_walk_beyond_its_range_walks_at_the_governors_cap():
    """The 0.5 kg push-off walker told to walk at 0.93 m/s (Froude 0.48) walks at the cap,
    0.80 m/s; the 30 kg walker's top-speed target (1.5 m/s, Froude 0.32) is below it."""
    pushed = EnvConfig.from_kwargs({"pre_push_off": True})
    for mass, target, capped in ((0.5, 0.93, True), (30.0, 1.5, False)):
        walk = rollout.run_nominal_walk(
            WalkerConfig(mass_kg=mass),
            GaitConfig(**PRE_PUSH_OFF_GAIT, speed_mps=target),
            SensorConfig(),
            pushed.controller_config(),
            seconds=2.0,
            seed=0,
        )
        targets = walk.series["target_speed_mps"]
        assert not walk.fell
        if capped:
            assert np.all(targets == pytest.approx(0.795, abs=0.001))
        else:
            assert np.all(targets == target)
