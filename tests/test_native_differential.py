"""The compiled controller (native.py, _native.c) against the Python reference, under
random settings and inputs.

``tests/test_native.py`` holds the two backends equal on hand-picked cases; here each
draw of a seed picks a whole configuration at random: the controller's gains from the
boxes ``eval/tune_controller.py`` searches (one objective's box per draw, read from the
script with importlib), the switches that open the controller's other branches (the
pre-emptive push-off, the brake guard, the speed governor, inverse dynamics off, zero
gains, a steep cadence law, slow ticks, a feedforward every few ticks), a speed profile
with random speeds (as Froude numbers, so every one is a walk for the drawn mass) and
accelerations, a log-uniform mass of 0.5-80 kg, strings, actuation, torque limits and
friction, ideal or non-ideal sensors with 0-20 ms of latency, with or without delay
compensation.  The walk is driven as the env drives it and harder: residuals added to the
command, gait commands (``set_gait_command``, a few beyond the env's bounds), pushes on
the trunk, and in some draws a non-finite gait command for a while (the controller takes
its values as given).  A walker that falls lies a little, then starts again from a new
initial state with both controllers reset.

Most draws tick both controllers on one MjData, and at every tick the command and every
state variable of the two must be equal bit for bit (their bytes: a sign of zero or a
NaN's payload counts).  The others step two ``simulation.Simulation``, one per backend
(the compiled one in ``step_env``, the env's path), with the same actions, and compare
their MjData, controllers and step results after every step, bit for bit but for the
work sums (added in another order, to 1e-12).  A failure names the draw's seed and
settings and the first tick (or step) and quantity that differ; ``-k "draw-<seed>]"``
reruns it.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import math
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from tendon_walker_env.analysis import scaling
from tendon_walker_env.config import (
    HEALTHY_HEIGHT_FRACTION,
    HEALTHY_PITCH_RANGE_RAD,
    PRE_PUSH_OFF_GAINS,
    PRE_PUSH_OFF_GAIT,
    SPEED_PROFILES,
    ControllerConfig,
    GaitConfig,
    SensorConfig,
    WalkerConfig,
)
from tendon_walker_env.sim import native, simulation
from tendon_walker_env.sim.controller import NominalController, SpeedGovernor
from tendon_walker_env.sim.model import build_model

pytestmark = pytest.mark.skipif(
    not native.available(), reason="the compiled controller is not built"
)

FAST_DRAWS = 40
"""Draws of the default run (seeds 0 to FAST_DRAWS - 1)."""
SLOW_DRAWS = 200
"""Further draws of the slow run (the seeds after the fast ones)."""
WALK_SWINGS = 16
"""Length of a draw's run in nominal swing times (``swing_time_ts`` sqrt(L/g)): eight
cycles of the nominal gait [-]."""
FALLEN_DWELL_TS = 1.0
"""How long a fallen walker lies before the restart [sqrt(L/g)]."""
PUSH_DURATION_S = 0.02
"""Duration of one push on the trunk [s] (as ``envs/pushes.py``'s)."""
MASS_RANGE_KG = (0.5, 80.0)
"""Masses drawn, log-uniform [kg]."""
FROUDE_RANGE = (0.02, 0.45)
"""Froude numbers v^2 / (g L) of the drawn speeds [-] (below the walk-run limit 0.5)."""
LATENCY_MAX_S = 0.02
"""Largest sensor latency drawn [s]."""
GAIN_NAMES = ("hip_kp", "knee_kp", "ankle_kp", "stance_knee_kp", "stance_ankle_kp")


@functools.cache
def _tuner() -> Any:
    """``eval/tune_controller.py`` as a module (a script, not part of the package)."""
    path = Path(__file__).resolve().parents[1] / "eval" / "tune_controller.py"
    spec = importlib.util.spec_from_file_location("tune_controller", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@dataclasses.dataclass(frozen=True)
class Draw:
    """One random configuration and the schedule of the inputs its walk gets."""

    seed: int
    objective: str
    walker: WalkerConfig
    gait: GaitConfig
    sensors: SensorConfig
    controller: ControllerConfig
    reset_noise_scale: float
    residual_scale: float
    """Residual per unit of action, as a fraction of each actuator's limit [-]."""
    residual_period_ticks: int
    gait_command_period_ticks: int
    """0: no gait commands."""
    gait_command_gain: float
    """Gait commands are uniform in +-gain x ``simulation.GAIT_ACTION_LIMITS`` [-]."""
    push_impulse: float
    """Largest push on the trunk [m sqrt(g L)]; 0: no pushes."""
    push_times_swings: tuple[float, ...]
    """When the pushes start, in nominal swing times from the start of the run [-]."""
    hostile: tuple[int, float, float, float] | None
    """(gait command element, non-finite value, start, length in nominal swing times); only
    in a walk of ticks."""
    ticks_per_env_step: int
    """0: both controllers tick on one MjData; else each steps its own ``Simulation``,
    this many ticks per step (the compiled one in ``step_env``)."""


def _log_uniform(rng: np.random.Generator, low: float, high: float) -> float:
    return float(math.exp(rng.uniform(math.log(low), math.log(high))))


def _changed(cfg: Any) -> dict[str, Any]:
    """The fields of a config that differ from its class's defaults."""
    default = type(cfg)()
    return {
        f.name: getattr(cfg, f.name)
        for f in dataclasses.fields(cfg)
        if getattr(cfg, f.name) != getattr(default, f.name)
    }


def describe(draw: Draw) -> str:
    """The draw's settings, each config by its non-default fields."""
    inputs = {
        f.name: getattr(draw, f.name)
        for f in dataclasses.fields(draw)
        if f.name not in ("seed", "walker", "gait", "sensors", "controller")
    }
    return (
        f"draw-{draw.seed}: WalkerConfig({_changed(draw.walker)}), "
        f"GaitConfig({_changed(draw.gait)}), SensorConfig({_changed(draw.sensors)}), "
        f"ControllerConfig({_changed(draw.controller)}), inputs {inputs}"
    )


def draw_settings(seed: int) -> Draw:
    """The configuration and input schedule of draw ``seed`` (a pure function of it)."""
    tuner = _tuner()
    rng = np.random.default_rng([seed, 0])
    mass_kg = _log_uniform(rng, *MASS_RANGE_KG)
    walker_kw: dict[str, Any] = {
        "mass_kg": mass_kg,
        "strings": bool(rng.random() < 0.8),
        "actuation": "direct" if rng.random() < 0.3 else "proximal",
    }
    if rng.random() < 0.3:
        walker_kw["string_stiffness_scale"] = float(rng.uniform(0.0, 2.0))
    if rng.random() < 0.3:
        walker_kw["friction"] = float(rng.uniform(0.3, 1.5))
    if rng.random() < 0.3:  # limits that clip more of the torques
        base = WalkerConfig(mass_kg=mass_kg)
        for joint in ("hip", "knee", "ankle"):
            scale = float(rng.uniform(0.2, 1.0))
            walker_kw[f"{joint}_torque_limit_nm"] = scale * base.torque_limit_nm(joint)
    walker = WalkerConfig(**walker_kw)

    # The controller: one objective's box of the tuner, on the push-off preset or not.
    objective = str(rng.choice(sorted(tuner.BOXES)))
    pre_push_off = bool(rng.random() < 0.4)
    controller_kw: dict[str, Any] = dict(PRE_PUSH_OFF_GAINS) if pre_push_off else {}
    gait_kw: dict[str, Any] = dict(PRE_PUSH_OFF_GAIT) if pre_push_off else {}
    for name, (kind, low, high) in tuner.BOXES[objective].items():
        (controller_kw if kind == "controller" else gait_kw)[name] = float(rng.uniform(low, high))
    controller_kw.update(tuner.FIXED_BY_OBJECTIVE.get(objective, {}))
    controller_kw.setdefault("brake_guard", bool(rng.random() < 0.5))
    if rng.random() < 0.3:
        controller_kw["speed_max_froude"] = float(rng.uniform(0.05, 0.45))
    if rng.random() < 0.2:
        controller_kw["placement_cd"] = float(rng.uniform(-0.5, 0.5))
    if rng.random() < 0.15:
        controller_kw["inverse_dynamics"] = False
    if rng.random() < 0.1:  # no feedback on the leg joints and no feedforward: zero torques
        controller_kw.update(dict.fromkeys(GAIN_NAMES, 0.0), inverse_dynamics=False)
    controller_kw["control_substeps"] = int(rng.choice([1, 1, 2, 3]))
    controller_kw["feedforward_substeps"] = int(rng.choice([1, 2, 2, 3]))
    ideal = bool(rng.random() < 0.2)
    if not ideal:
        controller_kw["delay_compensation"] = bool(rng.random() < 0.4)
    sensor_kw: dict[str, Any] = {"ideal": ideal}
    if rng.random() < 0.85:  # else one control period
        sensor_kw["latency_s"] = float(rng.uniform(0.0, LATENCY_MAX_S))
    if rng.random() < 0.2:
        sensor_kw["compensated_latency_s"] = float(rng.uniform(0.0, LATENCY_MAX_S))

    # The speed profile: speeds as Froude numbers of this walker's leg, the initial one
    # between the bounds or at one of them.
    speed_unit_mps = math.sqrt(scaling.STANDARD_GRAVITY_MPS2 * walker.leg_length_m)
    low, middle, high = (
        speed_unit_mps * math.sqrt(f) for f in np.sort(rng.uniform(*FROUDE_RANGE, 3))
    )
    if rng.random() < 0.15:  # derived from the mass
        speeds = {}
    else:
        speed = float(rng.choice([low, middle, middle, high]))
        speeds = {"speed_mps": speed, "speed_min_mps": float(low), "speed_max_mps": float(high)}
    accel = 0.0 if rng.random() < 0.2 else float(rng.uniform(-1.2, 1.2))
    gait_kw.update(
        speeds,
        accel_mps2=accel,
        speed_profile=str(rng.choice(SPEED_PROFILES)),
        steady_cycles=int(rng.integers(0, 3)),
        hold_cycles=int(rng.integers(1, 3)),
        speed_levels=int(rng.integers(2, 7)),
    )
    if rng.random() < 0.2:
        gait_kw["swing_knee_flexion_rad"] = float(rng.uniform(0.5, 1.2))
    if rng.random() < 0.2:
        gait_kw["push_off_rad"] = float(rng.uniform(0.0, 0.3))

    # The inputs of the walk.
    residual_scale = 0.0 if rng.random() < 0.4 else float(rng.uniform(0.0, 0.4))
    residual_period_ticks = int(rng.integers(1, 13))
    gait_command_period_ticks = int(rng.integers(5, 61)) if rng.random() < 0.5 else 0
    # Beyond the env's bounds, a step still lasts a positive time (a fraction of -1 would
    # make it 0 s, at which the reference divides by zero).
    gait_command_gain = 1.0 if rng.random() < 0.7 else float(rng.uniform(1.0, 3.0))
    push_impulse = float(rng.uniform(0.05, 0.4)) if rng.random() < 0.4 else 0.0
    push_times = tuple(sorted(rng.uniform(0.0, WALK_SWINGS, int(rng.integers(1, 4))).tolist()))
    hostile = None
    if rng.random() < 0.15:
        hostile = (
            int(rng.integers(0, 3)),
            float(rng.choice([math.nan, math.inf, -math.inf])),
            float(rng.uniform(0.0, 0.7 * WALK_SWINGS)),
            float(rng.uniform(0.2, 2.0)),
        )
    ticks_per_env_step = int(rng.integers(1, 11)) if rng.random() < 0.3 else 0
    if hostile is not None:  # a walk of ticks: an env step refuses a non-finite action
        ticks_per_env_step = 0
    if rng.random() < 0.2:  # past the boxes' 0.8: the cadence law's clip at both ends
        controller_kw["cadence_exponent"] = float(rng.uniform(0.8, 2.0))
    return Draw(
        seed=seed,
        objective=objective,
        walker=walker,
        gait=GaitConfig(**gait_kw),
        sensors=SensorConfig(**sensor_kw),
        controller=ControllerConfig(**controller_kw),
        reset_noise_scale=float(rng.uniform(0.0, 1.5)),
        residual_scale=residual_scale,
        residual_period_ticks=residual_period_ticks,
        gait_command_period_ticks=gait_command_period_ticks,
        gait_command_gain=gait_command_gain,
        push_impulse=push_impulse,
        push_times_swings=push_times if push_impulse > 0.0 else (),
        hostile=hostile,
        ticks_per_env_step=ticks_per_env_step,
    )


@dataclasses.dataclass
class WalkRecord:
    """What a draw's walk went through (for the check of how much the draws exercise)."""

    ticks: int = 0
    steps: int = 0
    cycles: int = 0
    swing_restarts: int = 0
    restarts: int = 0
    pre_push_ticks: int = 0
    """Ticks (env steps, in a walk of env steps) that ended with the push-off on."""
    governed_ticks: int = 0
    """The same with the target speed at the governor's cap."""


class Mismatch(AssertionError):
    """The backends differ (the message names the draw, the tick and the quantity)."""


def _first_difference(
    names: list[str], expected: dict[str, np.ndarray], got: dict[str, np.ndarray]
) -> str | None:
    """The first quantity (in ``names`` order) whose bytes differ, with its values, and
    the names of the others that differ; None if all are equal."""
    differing = [n for n in names if expected[n].tobytes() != got[n].tobytes()]
    if not differing:
        return None
    name = differing[0]
    want, have = np.ravel(expected[name]), np.ravel(got[name])
    if want.shape != have.shape:
        detail = f": shape {want.shape} in Python, {have.shape} compiled"
    else:
        index = int(np.flatnonzero(want.view(np.uint64) != have.view(np.uint64))[0])
        detail = f"[{index}]: Python {float(want[index])!r}, compiled {float(have[index])!r}"
    others = f" (also {', '.join(differing[1:])})" if len(differing) > 1 else ""
    return f"{name}{detail}{others}"


def _controller_difference(reference: Any, compiled: native.NativeController) -> str | None:
    """The first state variable, sensor ring buffer or feedforward command that differs."""
    what = _first_difference(
        list(compiled.state_fields), reference.export_state(), compiled.export_state()
    )
    if what is None:  # the compiled core's ring buffers (not among its state fields)
        histories = compiled._histories
        what = _first_difference(list(histories), reference.sensors.export_state(), histories)
    if what is None:
        what = _first_difference(
            ["command_feedforward"],
            {"command_feedforward": reference.command_feedforward},
            {"command_feedforward": compiled.command_feedforward},
        )
    return what


class _Inputs:
    """A draw's inputs over its walk: what the residual, the gait command and the pushes
    are at each tick (drawn in tick order from the draw's seed)."""

    def __init__(self, draw: Draw, reference: NominalController, nu: int, ctrl_limit) -> None:
        self.draw = draw
        self.period_s = period_s = reference.control_period_s
        swing_s = reference.swing_time_s
        self.ticks = math.ceil(WALK_SWINGS * swing_s / period_s)
        self.rng = np.random.default_rng([draw.seed, 1])
        self.residual_per_action = draw.residual_scale * ctrl_limit
        self.residual = np.zeros(nu)
        self.action = np.zeros(nu)
        self.gait_command = [0.0, 0.0, 0.0]
        self.push_ticks = max(1, round(PUSH_DURATION_S / period_s))
        self.push_starts = {round(t * swing_s / period_s) for t in draw.push_times_swings}
        self.unit_ns = reference.mass_kg * math.sqrt(
            reference.gravity_mps2 * reference.leg_length_m
        )
        self.push_force_n = 0.0
        self.push_left = 0
        self.dwell_ticks = max(1, round(FALLEN_DWELL_TS * reference.time_scale_s / period_s))
        self.hostile_ticks: range = range(0)
        if draw.hostile is not None:
            _, _, start, length = draw.hostile
            self.hostile_ticks = range(
                round(start * swing_s / period_s), round((start + length) * swing_s / period_s)
            )

    def advance(self, tick: int) -> None:
        """The inputs of ``tick``: a new residual, gait command or push when one is due."""
        draw = self.draw
        if draw.gait_command_period_ticks and tick % draw.gait_command_period_ticks == 0:
            action = self.rng.uniform(-1.0, 1.0, 3)
            limits = np.array(simulation.GAIT_ACTION_LIMITS)
            self.gait_command = (draw.gait_command_gain * limits * action).tolist()
        if tick % draw.residual_period_ticks == 0:
            self.action = self.rng.uniform(-1.25, 1.25, self.residual.size)  # some clipped
            self.residual = np.clip(self.action, -1.0, 1.0) * self.residual_per_action
        if self.push_left:
            self.push_left -= 1
        if tick in self.push_starts:
            impulse_ns = self.rng.uniform(-draw.push_impulse, draw.push_impulse) * self.unit_ns
            self.push_force_n = impulse_ns / (self.push_ticks * self.period_s)
            self.push_left = self.push_ticks

    def command(self, tick: int) -> list[float]:
        """The gait command of ``tick``, a non-finite element while the draw's runs."""
        command = list(self.gait_command)
        if tick in self.hostile_ticks:
            element, value, _, _ = self.draw.hostile
            command[element] = value
        return command

    @property
    def push_n(self) -> float:
        """The horizontal force on the trunk now [N]."""
        return self.push_force_n if self.push_left else 0.0

    def stop_push(self) -> None:
        self.push_left = 0


def _fail(draw: Draw, where: str, what: str) -> None:
    raise Mismatch(f"{describe(draw)}\nfirst difference at {where}: {what}")


def walk_ticks(draw: Draw) -> WalkRecord:
    """Both controllers ticking on one MjData, compared at every tick (as
    ``tests/test_native.py`` runs them), the residual added to the command as the env adds
    it; raises ``Mismatch`` at the first difference."""
    walker, gait, sensors, cfg = draw.walker, draw.gait, draw.sensors, draw.controller
    model = build_model(walker)
    data = mujoco.MjData(model)
    reference = NominalController(model, walker, gait, sensors, cfg)
    compiled = native.NativeController(model, walker, gait, sensors, cfg)
    low, high = model.actuator_ctrlrange[:, 0].copy(), model.actuator_ctrlrange[:, 1].copy()
    inputs = _Inputs(draw, reference, model.nu, np.maximum(np.abs(low), np.abs(high)))
    cap_mps = SpeedGovernor.of(cfg, walker.leg_length_m, reference.gravity_mps2).cap_mps
    trunk = model.body("trunk").id
    root_z, root_pitch = (int(model.joint(j).qposadr[0]) for j in ("root_z", "root_pitch"))
    hip_offset_m = float(model.body_pos[trunk, 2])
    record = WalkRecord()
    fallen_ticks = 0

    def restart() -> None:
        simulation.initial_state(
            model,
            data,
            walker,
            reference.gait_cfg,
            np.random.default_rng([draw.seed, 2, record.restarts]),
            draw.reset_noise_scale,
            cap_mps,
        )
        for controller in (reference, compiled):
            controller.reset(data, np.random.default_rng([draw.seed, 3, record.restarts]))

    restart()
    for tick in range(inputs.ticks):
        inputs.advance(tick)
        if draw.gait_command_period_ticks or draw.hostile is not None:
            for controller in (reference, compiled):
                controller.set_gait_command(*inputs.command(tick))
        data.xfrc_applied[trunk, 0] = inputs.push_n
        command = reference.update(data).copy()
        where = f"tick {tick} (walk {record.restarts}, controller time {reference.time_s:.6g} s)"
        what = _first_difference(
            ["command"], {"command": command}, {"command": compiled.update(data)}
        )
        what = what or _controller_difference(reference, compiled)
        if what is not None:
            _fail(draw, where, what)
        record.ticks += 1
        record.steps += reference.step_completed
        record.cycles += reference.cycle_completed
        record.pre_push_ticks += reference.pre_push
        record.governed_ticks += cap_mps > 0.0 and reference.target_speed_mps == cap_mps
        ctrl = np.minimum(np.maximum(command + inputs.residual, low), high)
        # A non-finite command (of a non-finite gait command) is what MuJoCo would zero,
        # with a warning; zeroed here, without one.
        data.ctrl[:] = ctrl if np.isfinite(ctrl).all() else 0.0
        for _ in range(cfg.control_substeps):
            mujoco.mj_step(model, data)
        hip_m = float(data.qpos[root_z]) + hip_offset_m
        pitch_low, pitch_high = HEALTHY_PITCH_RANGE_RAD
        healthy = hip_m >= HEALTHY_HEIGHT_FRACTION * walker.leg_length_m and (
            pitch_low <= float(data.qpos[root_pitch]) <= pitch_high
        )
        fallen_ticks = 0 if healthy else fallen_ticks + 1
        if fallen_ticks > inputs.dwell_ticks:  # it lay for a while: start again
            record.swing_restarts += reference.swing_restarts
            record.restarts += 1
            fallen_ticks = 0
            inputs.stop_push()
            restart()
    record.swing_restarts += reference.swing_restarts
    return record


WORK_RESULTS = ("positive_work_j", "absolute_work_j", "net_work_j")
"""The step results whose sums the backends add in different orders (about 1e-15 apart);
every other result, the energy flow's sums (per joint, per string) among them, is compared
bit for bit."""


def walk_env_steps(draw: Draw) -> WalkRecord:
    """Two ``simulation.Simulation`` of the draw, one per backend (the compiled one steps in
    ``step_env``), given the same actions (residuals and, with gait commands, the gait
    actions); their MjData, controllers and step results compared after every step, bit for
    bit but for the work sums (to 1e-12); raises ``Mismatch`` at the first difference."""
    k = draw.ticks_per_env_step
    sims = [
        simulation.Simulation(
            draw.walker,
            draw.gait,
            draw.sensors,
            dataclasses.replace(draw.controller, backend=backend),
            ticks_per_step=k,
            residual_scale=draw.residual_scale,
            gait_actions=draw.gait_command_period_ticks > 0,
        )
        for backend in ("python", "native")
    ]
    reference, compiled = (sim.controller for sim in sims)
    assert isinstance(reference, NominalController)
    assert isinstance(compiled, native.NativeController)
    model = sims[0].model
    inputs = _Inputs(draw, reference, model.nu, sims[0].actuator_limit)
    cap_mps = SpeedGovernor.of(
        draw.controller, reference.leg_length_m, reference.gravity_mps2
    ).cap_mps
    trunk = sims[0].trunk_body
    record = WalkRecord()
    fallen_steps = 0

    def restart() -> None:
        for sim in sims:
            sim.reset(
                np.random.default_rng([draw.seed, 2, record.restarts]), draw.reset_noise_scale
            )

    restart()
    for step in range(math.ceil(inputs.ticks / k)):
        for tick in range(step * k, (step + 1) * k):
            inputs.advance(tick)  # the step takes its first tick's inputs
            if tick == step * k:
                action = inputs.action.copy()
                gait_action = np.array(inputs.gait_command) / simulation.GAIT_ACTION_LIMITS
                push_n = inputs.push_n
        if sims[0].gait_actions:
            action = np.concatenate([action, gait_action])
        steps_before = reference.step_count
        results = []
        for sim in sims:
            sim.data.xfrc_applied[trunk, 0] = push_n
            results.append(sim.step(action))
        where = f"env step {step} ({k} ticks each; walk {record.restarts}, controller time "
        where += f"{reference.time_s:.6g} s)"
        # The controller first (a difference there is the cause of one in the physics).
        what = _controller_difference(reference, compiled)
        fields = ("qpos", "qvel", "act", "ctrl", "qacc_warmstart", "time")
        what = what or _first_difference(
            [f"data.{f}" for f in fields],
            {f"data.{f}": np.array(getattr(sims[0].data, f)) for f in fields},
            {f"data.{f}": np.array(getattr(sims[1].data, f)) for f in fields},
        )
        expected, got = results[0]._asdict(), results[1]._asdict()
        exact = [name for name in expected if name not in WORK_RESULTS]
        what = what or _first_difference(
            exact,
            {n: np.array(expected[n]) for n in exact},
            {n: np.array(got[n]) for n in exact},
        )
        for name in WORK_RESULTS:
            if what is None and got[name] != pytest.approx(expected[name], rel=1e-12, abs=1e-12):
                what = f"{name}: Python {expected[name]!r}, compiled {got[name]!r}"
        if what is not None:
            _fail(draw, where, what)
        record.ticks += k
        record.steps += reference.step_count - steps_before
        record.cycles += int(results[0].cycle_completed)
        record.pre_push_ticks += reference.pre_push
        record.governed_ticks += cap_mps > 0.0 and reference.target_speed_mps == cap_mps
        fallen_steps = 0 if sims[0].healthy(results[0]) else fallen_steps + 1
        if fallen_steps * k > inputs.dwell_ticks:
            record.swing_restarts += reference.swing_restarts
            record.restarts += 1
            fallen_steps = 0
            inputs.stop_push()
            restart()
    record.swing_restarts += reference.swing_restarts
    return record


@functools.cache
def walk(seed: int) -> WalkRecord:
    """Draw ``seed``'s walk (once per session); a difference fails the calling test."""
    draw = draw_settings(seed)
    try:
        return walk_env_steps(draw) if draw.ticks_per_env_step else walk_ticks(draw)
    except Mismatch as error:
        pytest.fail(str(error), pytrace=False)


@pytest.mark.parametrize("seed", range(FAST_DRAWS), ids=lambda s: f"draw-{s}")
def test_both_backends_agree_bit_for_bit_on_a_random_draw(seed):
    """Draw ``seed``'s walk gives the same command and state in both backends at every tick
    (at every env step, in a walk of env steps)."""
    walk(seed)


@pytest.mark.slow
@pytest.mark.parametrize(
    "seed", range(FAST_DRAWS, FAST_DRAWS + SLOW_DRAWS), ids=lambda s: f"draw-{s}"
)
def test_both_backends_agree_bit_for_bit_on_more_random_draws(seed):
    """As the fast draws, on ``SLOW_DRAWS`` more."""
    walk(seed)


def test_the_fast_draws_open_every_branch_of_the_settings():
    """Between them the fast draws take every objective's box, every speed profile and
    both sides of every switch, and drive the walk with every kind of input."""
    draws = [draw_settings(seed) for seed in range(FAST_DRAWS)]
    assert {d.objective for d in draws} == set(_tuner().BOXES)
    assert {d.gait.speed_profile for d in draws} == set(SPEED_PROFILES)
    sides = {
        "pre-emptive push-off": lambda d: d.controller.pre_push_accel_g > 0.0,
        "brake guard": lambda d: d.controller.brake_guard,
        "speed governor": lambda d: d.controller.speed_max_froude is not None,
        "inverse dynamics": lambda d: d.controller.inverse_dynamics,
        "zero leg gains": lambda d: d.controller.hip_kp == 0.0,
        "a steep cadence law": lambda d: d.controller.cadence_exponent > 1.2,
        "slow ticks": lambda d: d.controller.control_substeps > 1,
        "feedforward every tick": lambda d: d.controller.feedforward_substeps == 1,
        "ideal sensors": lambda d: d.sensors.ideal,
        "delay compensation": lambda d: d.controller.delay_compensation,
        "latency of one tick": lambda d: d.sensors.latency_s is None,
        "speeds derived": lambda d: d.gait.speed_mps is None,
        "direct actuation": lambda d: d.walker.actuation == "direct",
        "strings": lambda d: d.walker.strings,
        "torque limits": lambda d: d.walker.hip_torque_limit_nm is not None,
        "ramp up first": lambda d: d.gait.accel_mps2 > 0.0,
        "ramp down first": lambda d: d.gait.accel_mps2 < 0.0,
        "no steady cycles": lambda d: d.gait.steady_cycles == 0,
        "residuals": lambda d: d.residual_scale > 0.0,
        "gait commands": lambda d: d.gait_command_period_ticks > 0,
        "gait commands past the env's bounds": lambda d: d.gait_command_gain > 1.0,
        "pushes": lambda d: d.push_impulse > 0.0,
        "non-finite step duration": lambda d: d.hostile is not None and d.hostile[0] == 0,
        "non-finite placement or lean": lambda d: d.hostile is not None and d.hostile[0] > 0,
        "env steps": lambda d: d.ticks_per_env_step > 0,
        "env steps of several ticks": lambda d: d.ticks_per_env_step > 1,
        "env steps with gait actions": lambda d: (
            d.ticks_per_env_step > 0 and d.gait_command_period_ticks > 0
        ),
    }
    for name, side in sides.items():
        assert {bool(side(d)) for d in draws} == {True, False}, name
    masses_kg = [d.walker.mass_kg for d in draws]
    assert min(masses_kg) < 1.0 and max(masses_kg) > 50.0
    assert any(d.sensors.latency_s is not None and d.sensors.latency_s > 0.015 for d in draws)


def test_the_fast_draws_exercise_the_gait():
    """The fast draws' walks step and complete cycles, restart swings, push off early, walk
    at the governor's cap, fall and start again, and some never fall."""
    records = [walk(seed) for seed in range(FAST_DRAWS)]
    assert sum(r.steps >= 8 for r in records) >= FAST_DRAWS // 2
    assert sum(r.cycles for r in records) >= 3 * FAST_DRAWS
    for name in ("swing_restarts", "restarts", "pre_push_ticks", "governed_ticks"):
        assert sum(getattr(r, name) > 0 for r in records) >= 3, name
    assert any(r.restarts == 0 for r in records)
