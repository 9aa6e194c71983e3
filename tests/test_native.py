"""The compiled controller (native.py, _native.c) against the Python reference.

The reference (controller.NominalController) is what the other controller tests test; the
compiled core must give the same numbers bit for bit, at every tick, for every state
variable, in every configuration that changes which code runs.
"""

from __future__ import annotations

import gymnasium
import mujoco
import numpy as np
import pytest

import tendon_walker_env  # noqa: F401
from tendon_walker_env.config import (
    PRE_PUSH_OFF_GAINS,
    PRE_PUSH_OFF_GAIT,
    ControllerConfig,
    GaitConfig,
    SensorConfig,
    WalkerConfig,
)
from tendon_walker_env.sim import native, simulation
from tendon_walker_env.sim.controller import NominalController
from tendon_walker_env.sim.model import build_model
from tendon_walker_env.sim.simulation import initial_state

pytestmark = pytest.mark.skipif(
    not native.available(), reason="the compiled controller is not built"
)

CASES = {
    "30kg-steady": (
        WalkerConfig(mass_kg=30),
        GaitConfig(speed_mps=0.8, speed_profile="single"),
        SensorConfig(),
        {},
    ),
    "30kg-ramp-up": (
        WalkerConfig(mass_kg=30),
        GaitConfig(speed_mps=0.6, accel_mps2=0.7, steady_cycles=1, speed_profile="single"),
        SensorConfig(),
        {},
    ),
    "80kg-ramp-down": (
        WalkerConfig(mass_kg=80),
        GaitConfig(speed_mps=1.0, accel_mps2=-0.7, steady_cycles=1, speed_profile="single"),
        SensorConfig(),
        {},
    ),
    "30kg-alternating": (
        WalkerConfig(mass_kg=30),
        GaitConfig(
            speed_mps=0.6,
            accel_mps2=1.0,
            speed_min_mps=0.5,
            speed_max_mps=0.8,
            steady_cycles=0,
            speed_profile="alternating",
            hold_cycles=1,
        ),
        SensorConfig(),
        {},
    ),
    "0.5kg-random": (
        WalkerConfig(mass_kg=0.5),
        GaitConfig(
            speed_mps=0.4,
            accel_mps2=-1.2,
            speed_min_mps=0.3,
            speed_max_mps=0.5,
            steady_cycles=1,
            speed_profile="random",
            hold_cycles=1,
        ),
        SensorConfig(),
        {},
    ),
    "30kg-levels": (
        WalkerConfig(mass_kg=30),
        GaitConfig(
            speed_mps=0.7,
            accel_mps2=1.2,
            speed_min_mps=0.5,
            speed_max_mps=0.9,
            steady_cycles=1,
            speed_profile="levels",
            speed_levels=5,
            hold_cycles=1,
        ),
        SensorConfig(),
        {},
    ),
    "80kg-cadence-braking": (
        WalkerConfig(mass_kg=80),
        GaitConfig(
            speed_mps=1.4,
            accel_mps2=-1.2,
            speed_min_mps=0.6,
            speed_max_mps=1.4,
            speed_profile="single",
        ),
        SensorConfig(),
        {
            "cadence_exponent": 0.6,
            "step_speed_min_fraction": 0.4,
            "step_speed_ki": 0.8,
            "placement_ca": 2.0,
        },
    ),
    "30kg-flatter-swing-foot": (
        WalkerConfig(mass_kg=30),
        GaitConfig(
            speed_mps=0.59,
            accel_mps2=0.7,
            steady_cycles=1,
            swing_foot_pitch_rad=-0.05,
            speed_profile="single",
        ),
        SensorConfig(),
        {},
    ),
    "0.5kg-ideal": (
        WalkerConfig(mass_kg=0.5),
        GaitConfig(speed_mps=0.5, speed_min_mps=0.3, speed_max_mps=0.6, speed_profile="single"),
        SensorConfig(ideal=True),
        {},
    ),
    "30kg-direct": (
        WalkerConfig(mass_kg=30, actuation="direct"),
        GaitConfig(speed_mps=0.8, speed_profile="single"),
        SensorConfig(),
        {},
    ),
    "30kg-latency-no-feedforward": (
        WalkerConfig(mass_kg=30),
        GaitConfig(speed_mps=0.8, speed_profile="single"),
        SensorConfig(latency_s=0.006),
        {"inverse_dynamics": False},
    ),
    "30kg-slow-ticks": (
        WalkerConfig(mass_kg=30),
        GaitConfig(speed_mps=0.8, speed_profile="single"),
        SensorConfig(),
        {"control_substeps": 2, "feedforward_substeps": 1},
    ),
    "30kg-delay-compensated-10ms": (
        WalkerConfig(mass_kg=30),
        GaitConfig(speed_mps=0.7, accel_mps2=0.7, steady_cycles=1, speed_profile="single"),
        SensorConfig(latency_s=0.01),
        {"delay_compensation": True},
    ),
    "80kg-delay-compensated-slow-ticks": (
        WalkerConfig(mass_kg=80),
        GaitConfig(speed_mps=0.9, speed_profile="single"),
        SensorConfig(latency_s=0.012),
        {"delay_compensation": True, "control_substeps": 2},
    ),
    "30kg-pre-push-off-steady": (
        WalkerConfig(mass_kg=30),
        GaitConfig(**PRE_PUSH_OFF_GAIT, speed_mps=1.2, speed_max_mps=1.2, speed_profile="single"),
        SensorConfig(),
        PRE_PUSH_OFF_GAINS,
    ),
    "80kg-pre-push-off-ramp-delay-compensated": (
        WalkerConfig(mass_kg=80),
        GaitConfig(
            speed_mps=1.0,
            accel_mps2=0.7,
            speed_max_mps=1.6,
            steady_cycles=1,
            speed_profile="single",
        ),
        SensorConfig(),
        {**PRE_PUSH_OFF_GAINS, "delay_compensation": True},
    ),
    "30kg-pre-push-off-slow-ticks": (
        WalkerConfig(mass_kg=30),
        GaitConfig(**PRE_PUSH_OFF_GAIT, speed_mps=0.8, speed_profile="single"),
        SensorConfig(),
        {**PRE_PUSH_OFF_GAINS, "control_substeps": 2, "feedforward_substeps": 1},
    ),
    "30kg-pre-push-off-guarded-down-ramp": (
        WalkerConfig(mass_kg=30),
        GaitConfig(
            **PRE_PUSH_OFF_GAIT,
            speed_mps=1.2,
            accel_mps2=-1.2,
            speed_min_mps=0.3,
            speed_max_mps=1.2,
            steady_cycles=1,
            speed_profile="single",
        ),
        SensorConfig(),
        {**PRE_PUSH_OFF_GAINS, "brake_guard": True},
    ),
    "0.5kg-pre-push-off-governed-ramp": (  # the ramp passes the governor's 0.80 m/s
        WalkerConfig(mass_kg=0.5),
        GaitConfig(
            **PRE_PUSH_OFF_GAIT,
            speed_mps=0.6,
            accel_mps2=0.7,
            speed_min_mps=0.6,
            speed_max_mps=0.93,
            steady_cycles=1,
            speed_profile="single",
        ),
        SensorConfig(),
        PRE_PUSH_OFF_GAINS,
    ),
    "0.5kg-pre-push-off-governed-from-the-start": (
        WalkerConfig(mass_kg=0.5),
        GaitConfig(**PRE_PUSH_OFF_GAIT, speed_mps=0.93, speed_profile="single"),
        SensorConfig(),
        PRE_PUSH_OFF_GAINS,
    ),
    "30kg-delay-compensated-10ms-jitter": (
        WalkerConfig(mass_kg=30),
        GaitConfig(speed_mps=0.8, speed_profile="single"),
        SensorConfig(latency_s=0.01, latency_jitter_ticks=1),
        {"delay_compensation": True},
    ),
    "80kg-pre-push-off-capture-step-jitter": (
        WalkerConfig(mass_kg=80),
        GaitConfig(**PRE_PUSH_OFF_GAIT, speed_mps=1.0, speed_profile="single"),
        SensorConfig(latency_s=0.004, latency_jitter_ticks=2),
        {**PRE_PUSH_OFF_GAINS, "capture_step": True},
    ),
    "30kg-pre-push-off-delay-compensated-10ms": (
        WalkerConfig(mass_kg=30),
        GaitConfig(speed_mps=1.0, accel_mps2=0.7, speed_max_mps=1.4, speed_profile="single"),
        SensorConfig(latency_s=0.01),
        {**PRE_PUSH_OFF_GAINS, "delay_compensation": True},
    ),
}


def _walk_both(walker, gait, sensors, cfg, before_tick=None, after_tick=None, shove=None):
    """Both backends on one MjData for 3 s, every state variable compared at every tick;
    ``before_tick(tick, controllers)`` may change their inputs, ``after_tick(reference)``
    sees the reference after each tick; ``shove`` (first tick, ticks, force [N]): a
    horizontal force on the trunk over those ticks.  Returns the reference controller."""
    model = build_model(walker)
    data = mujoco.MjData(model)
    trunk = model.body("trunk").id
    reference = NominalController(model, walker, gait, sensors, cfg)
    compiled = native.NativeController(model, walker, gait, sensors, cfg)
    initial_state(model, data, walker, gait, np.random.default_rng(1), noise_scale=1.0)
    reference.reset(data, np.random.default_rng(2))
    compiled.reset(data, np.random.default_rng(2))
    for tick in range(round(3.0 / reference.control_period_s)):
        if before_tick is not None:
            before_tick(tick, (reference, compiled))
        if shove is not None:
            first, ticks, force_n = shove
            data.xfrc_applied[trunk, 0] = force_n if first <= tick < first + ticks else 0.0
        command = reference.update(data).copy()
        np.testing.assert_array_equal(compiled.update(data), command, err_msg=f"tick {tick}")
        expected, got = reference.export_state(), compiled.export_state()
        for name, values in expected.items():
            np.testing.assert_array_equal(got[name], values, err_msg=f"{name} at tick {tick}")
        data.ctrl[:] = command
        for _ in range(cfg.control_substeps):
            mujoco.mj_step(model, data)
        if after_tick is not None:
            after_tick(reference)
    return reference


@pytest.mark.parametrize("case", CASES)
def test_native_controller_matches_the_reference_bit_for_bit(case):
    walker, gait, sensors, gains = CASES[case]
    cfg = ControllerConfig(**gains)
    pushes = []
    reference = _walk_both(
        walker, gait, sensors, cfg, after_tick=lambda r: pushes.append(r.pre_push)
    )
    assert reference.step_count >= 4  # it walked: touchdowns, swings and cycles ran
    if cfg.pre_push_accel_g > 0.0:  # the pre-emptive push-off's code ran
        assert sum(pushes) > 0
    else:
        assert not any(pushes)
    if gait.speed_profile != "single":  # ramps ended at a bound and the next ones began
        assert reference.profile.segment >= 3
    if "governed" in case:  # the speed governor's cap bound
        assert reference.target_speed_mps == reference.governor_speed_mps > 0.0


def test_both_backends_agree_bit_for_bit_through_a_capture_step():
    """A backward shove of 0.5 m sqrt(g L) (40 N s at 30 kg) at 1.2 s: the capture window
    moves the foot and the walker steps backward, on both backends alike."""
    walker = WalkerConfig(mass_kg=30)
    gait = GaitConfig(speed_mps=0.75, speed_profile="single")
    cfg = ControllerConfig(capture_step=True)
    impulse_ns = 0.5 * 30.0 * np.sqrt(9.81 * walker.leg_length_m)
    active, backward = [], []

    def record(reference):
        active.append(reference.capture_active)
        if reference.step_completed:  # the new stance foot behind the old one
            new = reference.stance_side
            backward.append(reference._reach_m[new] > reference._reach_m[1 - new])

    _walk_both(
        walker, gait, SensorConfig(), cfg, after_tick=record, shove=(600, 10, -impulse_ns / 0.02)
    )
    assert sum(active) > 0 and any(backward)


def test_both_backends_agree_bit_for_bit_under_a_changing_gait_command():
    """The gait actions' inputs (``set_gait_command``) changed every 15 ticks."""
    commands = np.random.default_rng(9).uniform(-1, 1, (100, 3)) * simulation.GAIT_ACTION_LIMITS

    def set_command(tick, controllers):
        if tick % 15 == 0:
            for controller in controllers:
                controller.set_gait_command(*commands[(tick // 15) % len(commands)])

    durations = []

    def record(reference):
        if reference.step_completed:
            durations.append(reference.step_duration_s)

    gait = GaitConfig(speed_mps=0.7, accel_mps2=0.7, steady_cycles=1, speed_profile="single")
    cfg = ControllerConfig()
    _walk_both(WalkerConfig(mass_kg=30), gait, SensorConfig(), cfg, set_command, record)
    # The command changed the plan: steps of several durations, some off the cadence law's.
    assert len(durations) >= 4 and len(set(durations)) == len(durations)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"accel_mps2": 0.7},
        {"actuation": "direct", "domain_randomization": 0.2},
        {"accel_mps2": 0.7, "gait_actions": True},
    ],
)
def test_env_gives_the_same_episode_with_either_backend(kwargs):
    envs = [
        gymnasium.make("TendonWalker-v0", controller_backend=b, **kwargs)
        for b in ("native", "python")
    ]
    assert isinstance(envs[0].unwrapped.controller, native.NativeController)
    assert isinstance(envs[1].unwrapped.controller, NominalController)
    # Half-range random residuals: the walk survives them for the 150 steps (full-range ones
    # topple the default walker after about 115 steps, one cycle).
    actions = np.random.default_rng(3).uniform(-0.5, 0.5, (150, *envs[0].action_space.shape))
    (obs_n, info_n), (obs_p, info_p) = (env.reset(seed=4) for env in envs)
    np.testing.assert_array_equal(obs_n, obs_p)
    assert info_n == info_p
    for k, action in enumerate(actions):
        obs_n, reward_n, term_n, trunc_n, info_n = envs[0].step(action)
        obs_p, reward_p, term_p, trunc_p, info_p = envs[1].step(action)
        np.testing.assert_array_equal(obs_n, obs_p, err_msg=f"step {k}")
        assert (term_n, trunc_n) == (term_p, trunc_p)
        # Work sums add in a different order (C: one by one, numpy: pairwise).
        assert reward_n == pytest.approx(reward_p, rel=1e-12, abs=1e-12)
        assert info_n.keys() == info_p.keys()
        for key, value in info_p.items():
            if isinstance(value, float):
                assert info_n[key] == pytest.approx(value, rel=1e-12, abs=1e-12), key
            else:
                assert info_n[key] == value, key
        if term_n:
            break
    assert info_n["cycle_count"] >= 2


def test_a_non_finite_action_changes_nothing():
    env = gymnasium.make("TendonWalker-v0", controller_backend="native").unwrapped
    twin = gymnasium.make("TendonWalker-v0", controller_backend="native").unwrapped
    action = np.full(env.action_space.shape, 0.3)
    for e in (env, twin):
        e.reset(seed=5)
        e.step(action)
    bad = action.copy()
    bad[[2, 7]] = [np.nan, np.inf]
    with pytest.raises(ValueError, match=r"non-finite elements at \[2 7\]"):
        env.step(bad)
    # The failed call drew no sensor noise and moved nothing: the walk goes on as the twin's.
    for _ in range(5):
        obs, _, _, _, _ = env.step(action)
        obs_twin, _, _, _, _ = twin.step(action)
        np.testing.assert_array_equal(obs, obs_twin)
    np.testing.assert_array_equal(env.data.qpos, twin.data.qpos)


def test_make_controller_picks_the_backend(monkeypatch):
    walker, gait = WalkerConfig(), GaitConfig()
    model = build_model(walker)

    def make(backend):
        return simulation.make_controller(
            model, walker, gait, None, ControllerConfig(backend=backend)
        )

    assert isinstance(make("python"), NominalController)
    assert isinstance(make("native"), native.NativeController)
    assert isinstance(make("auto"), native.NativeController)

    def missing():
        raise native.NativeUnavailableError("tendon_walker_env.sim._native is not built")

    monkeypatch.setattr(native, "_library", missing)
    with pytest.warns(RuntimeWarning, match="using the Python reference controller"):
        assert isinstance(make("auto"), NominalController)
    with pytest.raises(native.NativeUnavailableError, match="not built"):
        make("native")


def test_a_bad_backend_is_rejected_by_name():
    with pytest.raises(ValueError, match="backend='fortran'"):
        ControllerConfig(backend="fortran")
    with pytest.raises(ValueError, match="controller_backend='fortran'"):
        gymnasium.make("TendonWalker-v0", controller_backend="fortran")


def test_the_compiled_core_calls_the_bindings_mujoco():
    """mj_step through the function pointer is the bindings' mj_step (same library)."""
    env = gymnasium.make("TendonWalker-v0", controller_backend="native").unwrapped
    env.reset(seed=6)
    twin = mujoco.MjData(env.model)
    twin.qpos[:], twin.qvel[:] = env.data.qpos, env.data.qvel
    twin.act[:], twin.time = env.data.act, env.data.time
    twin.qacc_warmstart[:] = env.data.qacc_warmstart
    mujoco.mj_forward(env.model, twin)
    controller = env.controller
    controller.action[:] = 0.0
    controller.step_env(env.data, 1, 1)  # one tick, one mj_step
    twin.ctrl[:] = env.data.ctrl
    mujoco.mj_step(env.model, twin)
    np.testing.assert_array_equal(env.data.qpos, twin.qpos)
    np.testing.assert_array_equal(env.data.qvel, twin.qvel)


def test_copies_are_refused_but_the_env_copies_and_pickles_by_its_arguments():
    import copy
    import pickle

    env = gymnasium.make("TendonWalker-v0", controller_backend="native", accel_mps2=0.7).unwrapped
    with pytest.raises(TypeError, match="cannot be pickled or copied"):
        copy.deepcopy(env.controller)
    with pytest.raises(TypeError, match="cannot be pickled or copied"):
        pickle.dumps(env.controller)
    for twin in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        assert twin.controller is not env.controller
        obs, _ = twin.reset(seed=7)
        np.testing.assert_array_equal(obs, env.reset(seed=7)[0])
        action = np.full(env.action_space.shape, 0.1)
        np.testing.assert_array_equal(twin.step(action)[0], env.step(action)[0])


def test_an_mjdata_of_another_model_is_refused_by_both_backends():
    walker, other_walker = WalkerConfig(), WalkerConfig(mass_kg=80, actuation="direct")
    model, other = build_model(walker), build_model(other_walker)
    data, foreign = mujoco.MjData(model), mujoco.MjData(other)
    initial_state(model, data, walker, GaitConfig())
    for ctrl in (
        NominalController(model, walker, GaitConfig()),
        native.NativeController(model, walker, GaitConfig()),
    ):
        ctrl.reset(data, np.random.default_rng(0))
        with pytest.raises(ValueError, match="another model"):
            ctrl.update(foreign)
        with pytest.raises(ValueError, match="another model"):
            ctrl.reset(foreign, np.random.default_rng(0))
    compiled = native.NativeController(model, walker, GaitConfig())
    compiled.reset(data, np.random.default_rng(0))
    with pytest.raises(ValueError, match="another model"):
        compiled.step_env(foreign, 1, 1)


def test_the_layout_is_the_one_source_of_the_name_tables():
    """Every exposed state field of the compiled core is an output of the reference, every
    internal one is not, and the step results are simulation.StepResult's fields."""
    layout = native.layout()
    reference = NominalController(build_model(WalkerConfig()), WalkerConfig(), GaitConfig())
    compiled = native.NativeController(reference.model, WalkerConfig(), GaitConfig())
    for name, kind in layout["state_kinds"].items():
        if kind == "P":
            assert not hasattr(reference, name), name
            continue
        value = getattr(compiled, name)
        expected = getattr(reference, name)
        assert type(value) is type(expected) or isinstance(expected, np.ndarray), name
        np.testing.assert_array_equal(value, expected, err_msg=name)
    assert layout["result"] == simulation.StepResult._fields
    assert set(reference.export_parameters()) | set(compiled._step_parameters(reference.model)) == (
        set(layout["params"])
    )


@pytest.mark.parametrize("export", ["export_parameters", "export_state"])
def test_a_reference_that_drifts_from_the_core_is_refused_naming_the_field(monkeypatch, export):
    original = getattr(NominalController, export)

    def drifted(self):
        values = original(self)
        values.pop("swing_time_s" if export == "export_parameters" else "phase")
        values["extra_constant"] = 1.0
        return values

    monkeypatch.setattr(NominalController, export, drifted)
    missing = "swing_time_s" if export == "export_parameters" else "phase"
    with pytest.raises(native.NativeUnavailableError, match=rf"{missing}.*extra_constant"):
        native.NativeController(build_model(WalkerConfig()), WalkerConfig(), GaitConfig())


def test_a_controller_constant_is_one_edit_in_python(monkeypatch):
    """A module constant of the reference reaches the compiled core as a parameter: changing
    it in Python changes both backends the same way."""
    from tendon_walker_env.sim import controller as controller_module
    from tendon_walker_env.sim import gait as gait_module

    monkeypatch.setattr(controller_module, "PHASE_FRACTION_MAX", 0.6)
    monkeypatch.setattr(gait_module, "TOUCHDOWN_LEG_FRACTION", 0.7)
    walker, gait = WalkerConfig(), GaitConfig(speed_mps=0.8)
    model = build_model(walker)
    data = mujoco.MjData(model)
    reference = NominalController(model, walker, gait, SensorConfig(ideal=True))
    compiled = native.NativeController(model, walker, gait, SensorConfig(ideal=True))
    initial_state(model, data, walker, gait)
    reference.reset(data, np.random.default_rng(0))
    compiled.reset(data, np.random.default_rng(0))
    phases = []
    for _ in range(400):
        command = reference.update(data).copy()
        np.testing.assert_array_equal(compiled.update(data), command)
        assert compiled.phase == reference.phase
        phases.append(reference.phase)
        data.ctrl[:] = command
        mujoco.mj_step(model, data)
    assert max(p % 0.5 for p in phases) <= 0.3 + 1e-12  # half of the patched 0.6


def test_the_compiled_step_runs_without_mujoco_timers_and_restores_the_callback():
    """The bindings' timer callback (``mjcb_time``) is unset only inside the compiled
    calls: afterwards it is the same as before, and the steps' ``mj_step`` timings stay 0
    while their count advances (a reset's own ``mj_forward`` keeps its timing)."""
    import ctypes

    callback = ctypes.c_void_p.from_address(native._mujoco_functions()["mjcb_time"])
    before = callback.value
    env = gymnasium.make("TendonWalker-v0")
    env.reset(seed=0)
    data = env.unwrapped.data
    data.timer[mujoco.mjtTimer.mjTIMER_STEP].duration = 0.0
    data.timer[mujoco.mjtTimer.mjTIMER_STEP].number = 0
    for _ in range(3):
        env.step(np.zeros(env.action_space.shape))
    assert callback.value == before
    step = data.timer[mujoco.mjtTimer.mjTIMER_STEP]
    sim = env.unwrapped._simulation
    assert step.number == 3 * sim.ticks_per_step * sim.physics_substeps
    assert step.duration == 0.0
    # Outside the compiled calls MuJoCo times as before (when the bindings installed a timer).
    if before:
        mujoco.mj_step(env.unwrapped.model, data)
        assert data.timer[mujoco.mjtTimer.mjTIMER_STEP].duration > 0.0
    env.close()
