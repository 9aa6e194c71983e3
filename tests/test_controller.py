"""Blocks (b) and (c): inverse dynamics, actuator mapping, phase events, determinism."""

import collections
import importlib.util
import itertools
from pathlib import Path

import mujoco
import numpy as np
import pytest

from tendon_walker_env.config import ControllerConfig, GaitConfig, SensorConfig, WalkerConfig
from tendon_walker_env.sim.controller import LEG_JOINT_NAMES, NominalController
from tendon_walker_env.sim.gait import SWING_ANKLE_MAX_RAD
from tendon_walker_env.sim.model import build_model
from tendon_walker_env.sim.simulation import Simulation, initial_state

_spec = importlib.util.spec_from_file_location(
    "make_controller_reference", Path(__file__).parent / "data" / "make_controller_reference.py"
)
make_controller_reference = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_controller_reference)


def _walker(actuation="proximal", ideal=False, seed=0):
    cfg = WalkerConfig(actuation=actuation)
    model = build_model(cfg)
    data = mujoco.MjData(model)
    gait = GaitConfig()
    ctrl = NominalController(model, cfg, gait, SensorConfig(ideal=ideal))
    rng = np.random.default_rng(seed)
    initial_state(model, data, cfg, ctrl.gait_cfg, rng, noise_scale=1.0)
    ctrl.reset(data, rng)
    return model, data, ctrl


def test_inverse_dynamics_round_trip_with_contacts():
    model, data, _ = _walker()
    rng = np.random.default_rng(3)
    # Press the stance foot into the floor so that contacts are active.
    data.qpos[1] -= 0.002
    mujoco.mj_forward(model, data)
    assert data.ncon > 0
    wanted = rng.normal(0.0, 2.0, model.nv)
    data.qacc[:] = wanted
    mujoco.mj_inverse(model, data)
    forces = data.qfrc_inverse.copy()
    data.qfrc_applied[:] = forces - data.qfrc_actuator
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.qacc, wanted, atol=1e-6)


def test_internal_model_round_trip_of_the_feedforward():
    _, data, ctrl = _walker(ideal=True)
    ctrl.update(data)
    m, d = ctrl.id_model, ctrl.id_data  # the state and accelerations of the last tick
    wanted = d.qacc.copy()
    forces = d.qfrc_inverse.copy()
    check = mujoco.MjData(m)
    check.qpos[:], check.qvel[:] = d.qpos, d.qvel
    check.qfrc_applied[:] = forces
    mujoco.mj_forward(m, check)
    np.testing.assert_allclose(check.qacc, wanted, atol=1e-8)
    np.testing.assert_allclose(wanted[ctrl.leg_dofs], ctrl.qdd_ref)


def test_the_target_acceleration_moves_the_foot_placement_back():
    """With ``placement_ca`` the swing thigh's final angle moves back by placement_ca a* / g
    [rad] (a walker told to speed up lands closer under itself), and not at all without."""
    angles = {}
    for gain in (0.0, 2.0):
        _, data, ctrl = _walker(ideal=True)
        ctrl.cfg = ControllerConfig(placement_ca=gain)
        ctrl._set_gains()
        ctrl.update(data)
        ctrl.swing_clock_s = ctrl.step_duration_s  # the thigh's blend is over
        for accel in (0.0, 0.7):
            ctrl.target_accel_mps2 = accel
            ctrl._references()
            angles[gain, accel] = float(ctrl.q_ref[3 * (1 - ctrl.stance_side)])
    g = ctrl.gravity_mps2
    assert angles[0.0, 0.7] == angles[0.0, 0.0]
    assert angles[2.0, 0.0] == pytest.approx(angles[0.0, 0.0], abs=1e-12)
    assert angles[2.0, 0.7] - angles[2.0, 0.0] == pytest.approx(-2.0 * 0.7 / g, rel=1e-9)


@pytest.mark.parametrize("actuation", ["proximal", "direct"])
def test_joint_torques_reach_the_joints_through_the_actuators(actuation):
    model, data, ctrl = _walker(actuation)
    limit = ctrl.torque_limit_nm
    rng = np.random.default_rng(1)
    torques = rng.uniform(-0.9, 0.9, limit.shape) * limit
    command = np.array(ctrl.actuator_command(torques.tolist()))
    data.ctrl[:] = command
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.qfrc_actuator[ctrl.leg_dofs], torques, rtol=1e-9, atol=1e-9)
    if actuation == "proximal":
        cables = model.actuator_ctrlrange[:, 0] == 0.0
        assert np.all(command[cables] >= 0.0)
        # Each antagonistic pair has one cable slack: the command never co-contracts.
        pairs = command[cables].reshape(-1, 2)
        assert np.all(pairs.min(axis=1) == 0.0)


def test_update_returns_a_clipped_command_and_exposes_the_state():
    model, data, ctrl = _walker()
    command = ctrl.update(data)
    assert command.shape == (model.nu,)
    low, high = model.actuator_ctrlrange.T
    np.testing.assert_array_equal(np.clip(command + 0.0, low, high), command)
    assert 0.0 <= ctrl.phase < 1.0
    for name in (
        "q_meas",
        "qd_meas",
        "q_ref",
        "qd_ref",
        "tracking_error_rad",
        "tau_feedforward_nm",
        "tau_feedback_nm",
    ):
        assert getattr(ctrl, name).shape == (len(LEG_JOINT_NAMES),)
    np.testing.assert_allclose(ctrl.tracking_error_rad, ctrl.q_ref - ctrl.q_meas)
    assert ctrl.target_speed_mps == 0.8  # the 30 kg walker's derived default


def _run(ctrl, model, data, seconds):
    commands, steps, cycles = [], 0, 0
    for _ in range(int(seconds / ctrl.control_period_s)):
        data.ctrl[:] = ctrl.update(data)
        commands.append(data.ctrl.copy())
        steps += ctrl.step_completed
        cycles += ctrl.cycle_completed
        for _ in range(ctrl.cfg.control_substeps):
            mujoco.mj_step(model, data)
    return np.array(commands), steps, cycles


def test_touchdowns_switch_stance_and_two_steps_make_a_cycle():
    """Each step the controller counts is a real touchdown: the new stance foot was on the
    floor in the simulation (its touch sensors, not the controller's switches) within the
    switches' latency (a heel strike may bounce off before the controller hears of it), the
    stance alternates, and every second step ends a cycle."""
    model, data, ctrl = _walker()
    touch = {
        side: [model.sensor(f"{part}_{side}_touch").adr[0] for part in ("heel", "toe")]
        for side in ("left", "right")
    }
    recent = collections.deque(maxlen=ctrl.sensors.latency_ticks + 1)
    stances, cycle_ends = [], []
    for _ in range(int(3.0 / ctrl.control_period_s)):
        recent.append({side: data.sensordata[adr].max() > 0.0 for side, adr in touch.items()})
        data.ctrl[:] = ctrl.update(data)
        if ctrl.step_completed:
            side = ("left", "right")[ctrl.stance_side]
            assert any(r[side] for r in recent), "a step without a touchdown"
            stances.append(ctrl.stance_side)
            cycle_ends.append(ctrl.cycle_completed)
        else:
            assert not ctrl.cycle_completed
        mujoco.mj_step(model, data)
    assert len(stances) >= 4
    assert all(a != b for a, b in itertools.pairwise(stances))
    # The walk starts on the right foot, so steps 2, 4, ... (left stance again) end cycles.
    assert cycle_ends == [k % 2 == 1 for k in range(len(stances))]


def test_same_seed_same_walk_different_seed_different_walk():
    first = _run(*_reorder(_walker(seed=4)), 0.5)[0]
    again = _run(*_reorder(_walker(seed=4)), 0.5)[0]
    other = _run(*_reorder(_walker(seed=5)), 0.5)[0]
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)


def _reorder(walker):
    model, data, ctrl = walker
    return ctrl, model, data


def test_speeds_beyond_a_walk_are_rejected_for_the_small_walker():
    cfg = WalkerConfig(mass_kg=0.5)
    with pytest.raises(ValueError, match="speed_max_mps"):
        NominalController(build_model(cfg), cfg, GaitConfig(speed_max_mps=1.0))


@pytest.mark.parametrize("demand_mps2", [-0.5, 0.3, 50.0, -50.0])
def test_centre_of_pressure_shifts_against_the_demanded_acceleration(demand_mps2):
    _, data, ctrl = _walker(ideal=True)
    ctrl.update(data)
    ctrl.accel_demand_mps2 = demand_mps2
    ctrl._feedforward()
    heel, toe = ctrl.cop_range_m
    assert heel < 0.0 < toe
    assert heel <= ctrl.cop_offset_m <= toe
    com = ctrl.id_data.subtree_com[ctrl.trunk_body]
    height = com[2] - ctrl._point[2]
    wanted = -demand_mps2 * height / ctrl.gravity_mps2
    assert ctrl.cop_offset_m == pytest.approx(min(max(wanted, heel), toe), rel=0.05)


def test_centre_of_pressure_changes_the_stance_ankle_feedforward():
    _, data, ctrl = _walker(ideal=True)
    ctrl.update(data)
    ankle = 3 * ctrl.stance_side + 2
    torques = []
    for demand in (-1.0, 1.0):
        ctrl.accel_demand_mps2 = demand
        ctrl._feedforward()
        torques.append(ctrl.tau_feedforward_nm[ankle])
    # Pushing forward puts the pressure on the heel: the ankle dorsiflexes against the load.
    assert torques[1] > torques[0]


def test_a_swing_left_behind_on_the_ground_starts_again():
    _, data, ctrl = _walker(ideal=True)
    ctrl.update(data)
    swing = 1 - ctrl.stance_side
    ctrl.q_meas[3 * swing] = ctrl.trunk_pitch_rad - 0.5  # thigh far behind the stance leg
    ctrl.sensors.contact[2 * swing] = True  # its heel on the floor
    reach = ctrl._leg_reach_m(ctrl.q_meas.tolist())  # hip ahead of each ankle [m]
    assert reach[swing] > reach[ctrl.stance_side]  # the swing foot is behind the stance foot
    ctrl.swing_clock_s = 1.2 * ctrl.swing_time_s
    steps = ctrl.step_count
    ctrl._advance_phase()
    assert ctrl.swing_restarts == 1
    assert ctrl.swing_clock_s == 0.0
    assert ctrl.step_count == steps  # a restart is not a step


REFERENCE = Path(__file__).parent / "data" / "controller_reference.npz"


def _replay(case_index: int) -> tuple[float, int]:
    """Feed the recorded states of one reference walk open-loop into a fresh controller.

    Returns the largest relative command difference and the number of ticks replayed.
    """
    key = f"c{case_index}_"
    with np.load(REFERENCE) as archive:
        ref = {name: archive[name] for name in archive.files if name.startswith(key)}
    case = tuple(float(v) for v in ref[key + "case"])
    model, data, ctrl, rng = make_controller_reference.setup(case)
    np.testing.assert_array_equal(data.qpos, ref[key + "start_qpos"])
    np.testing.assert_array_equal(data.qvel, ref[key + "start_qvel"])
    ctrl.reset(data, rng)
    command = ref[key + "command"]
    # Relative to the command, with a floor of 1e-6 of the actuator's range near zero.
    floor = 1e-6 * np.max(np.abs(model.actuator_ctrlrange), axis=1)
    worst = 0.0
    for tick in range(command.shape[0]):
        for name in ("qpos", "qvel", "act", "qacc_warmstart"):
            getattr(data, name)[:] = ref[key + name][tick]
        data.time = ref[key + "time"][tick]
        data.ctrl[:] = command[tick - 1] if tick else 0.0
        mujoco.mj_forward(model, data)
        out = ctrl.update(data)
        error = np.max(np.abs(out - command[tick]) / np.maximum(np.abs(command[tick]), floor))
        worst = max(worst, float(error))
        assert error <= 1e-9, f"tick {tick}: command {out} != recorded {command[tick]}"
        assert ctrl.stance_side == ref[key + "stance_side"][tick]
        assert ctrl.step_count == ref[key + "step_count"][tick]
    return worst, command.shape[0]


@pytest.mark.parametrize("case_index", range(len(make_controller_reference.CASES)))
def test_commands_replay_the_recorded_reference(case_index):
    # Recorded by tests/data/make_controller_reference.py; a refactor of the controller or
    # its measurement system must give the same commands on the same states (open loop).
    worst, ticks = _replay(case_index)
    assert ticks > 1000
    assert worst <= 1e-9


def _swing_foot_pitches_rad(pitch_rad: float) -> np.ndarray:
    """World pitch of the swing foot [rad] in late swing of a 3 s walk at 30 kg, where its
    ankle's reference is not capped (``gait.SWING_ANKLE_MAX_RAD``)."""
    walker = WalkerConfig()
    gait = GaitConfig(speed_mps=0.8, swing_foot_pitch_rad=pitch_rad)
    sim = Simulation(walker, gait, SensorConfig(), ControllerConfig(), ticks_per_step=1)
    sim.reset(np.random.default_rng(0), 1.0)
    ctrl, zero, pitches = sim.controller, np.zeros(sim.model.nu), []
    for _ in range(round(3.0 / sim.dt_s)):
        assert sim.healthy(sim.step(zero))
        swing = 3 * (1 - ctrl.stance_side)
        late = 0.6 <= ctrl.swing_clock_s / ctrl.step_duration_s <= 0.95
        if late and ctrl.q_ref[swing + 2] < SWING_ANKLE_MAX_RAD:
            hip, knee, ankle = ctrl.q_meas[swing : swing + 3]
            pitches.append(ctrl.trunk_pitch_rad - hip + knee - ankle)  # shank minus ankle
    return np.array(pitches)


def test_the_swing_foot_is_held_at_the_configured_pitch():
    toe_up, flatter = _swing_foot_pitches_rad(-0.1), _swing_foot_pitches_rad(-0.05)
    # Measured (seed 0): medians -0.058 and -0.033 rad; the swing ankle's PD (ankle_kp 0.5,
    # soft so that the light foot does not chatter) lags its reference.
    assert toe_up.size > 100 and flatter.size > 100
    assert np.median(toe_up) == pytest.approx(-0.1, abs=0.05)
    assert np.median(flatter) == pytest.approx(-0.05, abs=0.05)
    assert np.median(flatter) - np.median(toe_up) > 0.015
