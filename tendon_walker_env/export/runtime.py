"""The controller side of an export: the residual backends (:class:`OnnxResidual`,
:class:`CResidual`) and :class:`ControllerRuntime`, sensor readings in, actuator commands
out, the nominal controller plus the exported residual.  Imports neither stable_baselines3
nor torch; :func:`run_closed_loop` drives it against the simulated robot.

The runtime is total: every input it accepts gives a finite command, every other input
raises before any state changes.

* Both backends refuse the same observations with the same error
  (:class:`ObservationError`, from :class:`ObservationCheck`, before inference): an element
  that is not finite, or outside the observation bounds the manifest records for its block
  (the env's ``observation_space``; the env clips its observations to them).  The message
  names the element (index, block, MJCF source) and what is allowed.  The C function's own
  return codes (1 + i: not finite; -(1 + i): out of bounds) map to the same error.
* ``ControllerRuntime`` refuses sensor readings outside physical bounds
  (:func:`sensor_bounds`: angles within a turn, the boom's x within a day's walk at the
  forward-speed bound, its z within the hip-height bounds, gyro rates within the
  pitch-rate bound, touch forces finite and not negative), with a ``ValueError`` naming the
  sensor.  The bounds keep a finite but absurd reading (a boom x of 1e200 m) from the
  nominal controller's inverse dynamics (``mj_inverse`` on the measured state), where it
  would make the command NaN; within them every command is finite.
"""

from __future__ import annotations

import collections
import ctypes
import dataclasses
import json
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from tendon_walker_env.config import PROFILE_FIELDS, settings_differences
from tendon_walker_env.export.c_source import compile_c
from tendon_walker_env.export.manifest import (
    ACTION_OUTPUT,
    MANIFEST_FILE,
    OBSERVATION_INPUT,
    ONNX_FILE,
    RESIDUAL_OUTPUT,
    SENSOR_OVERRIDES,
    Export,
    ExportError,
    layout_facts,
    load_export,
)
from tendon_walker_env.tasks.perturbations import PUSH_DURATION_S


# --------------------------------------------------------------------------- the observation check
class ObservationError(ValueError):
    """An observation a residual backend refuses: an element not finite or outside the
    manifest's bounds; the message names the element and what is allowed."""


class ObservationCheck:
    """The one check both backends run before inference: every element finite and within the
    bounds the manifest records for its block (``observation[*].low`` / ``high``)."""

    def __init__(self, export: Export) -> None:
        blocks = export.manifest["observation"]
        self.low = np.concatenate([np.asarray(b["low"], dtype=np.float64) for b in blocks])
        self.high = np.concatenate([np.asarray(b["high"], dtype=np.float64) for b in blocks])
        self._names = [
            (b["name"], i - b["start"], b["mjcf"][i - b["start"]], b["unit"])
            for b in blocks
            for i in range(b["start"], b["stop"])
        ]

    def error(self, observation: np.ndarray, index: int) -> ObservationError:
        """The error naming element ``index`` of ``observation``."""
        block, k, source, unit = self._names[index]
        value = float(observation[index])
        what = "not finite" if not np.isfinite(value) else "outside the bounds"
        return ObservationError(
            f"observation element {index} ({block}[{k}], {source}) is {value!r}, {what}; "
            f"allowed: a finite number in [{float(self.low[index])!r}, "
            f"{float(self.high[index])!r}] [{unit}] "
            "(the manifest's bounds of the block)"
        )

    def __call__(self, observations: np.ndarray) -> None:
        """Raise ``ObservationError`` for the first refused element of ``observations``
        (one observation (n_obs,) or a batch (n, n_obs), row by row)."""
        # NaN fails both comparisons, and the bounds are finite, so this refuses non-finite too.
        ok = (observations >= self.low) & (observations <= self.high)
        if ok.all():
            return
        rows = np.atleast_2d(observations)
        row, index = np.argwhere(~np.atleast_2d(ok))[0]
        raise self.error(rows[row], int(index))


def _observation(export: Export, observations: Any, batch: bool) -> np.ndarray:
    array = np.asarray(observations, dtype=np.float64)
    size = export.observation_size
    if array.shape[-1:] != (size,) or array.ndim != (2 if batch else 1):
        expected = f"(n, {size})" if batch else f"({size},)"
        raise ObservationError(f"the observation must have shape {expected}; got {array.shape}")
    return array


# --------------------------------------------------------------------------- residual backends
class OnnxResidual:
    """The exported policy in onnxruntime (one thread, CPU).

    Calling it with one raw observation (n_obs,) returns the residual (nu,) [actuator units]
    (a reused buffer: copy to keep); ``run`` takes a batch and returns (residual, action).
    Both raise ``ObservationError`` for an observation ``ObservationCheck`` refuses.
    """

    def __init__(self, export: Export) -> None:
        import onnxruntime

        self._export = export
        self.check = ObservationCheck(export)
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = 1  # one observation at a time: threads only cost
        options.inter_op_num_threads = 1
        self._session = onnxruntime.InferenceSession(
            str(export.path / ONNX_FILE), options, providers=["CPUExecutionProvider"]
        )
        # Single observations go through buffers bound once (onnxruntime reads and writes
        # these numpy arrays in place): a quarter faster than session.run's feed dicts.
        self._obs = np.zeros((1, export.observation_size))
        self._residual = np.zeros((1, export.action_size))
        self._binding = self._session.io_binding()
        value = onnxruntime.OrtValue.ortvalue_from_numpy
        self._binding.bind_ortvalue_input(OBSERVATION_INPUT, value(self._obs))
        self._binding.bind_ortvalue_output(RESIDUAL_OUTPUT, value(self._residual))

    def run(self, observations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals and actions of a batch of raw observations (n, n_obs)."""
        obs = np.ascontiguousarray(_observation(self._export, observations, batch=True))
        self.check(obs)
        residual, action = self._session.run(
            [RESIDUAL_OUTPUT, ACTION_OUTPUT], {OBSERVATION_INPUT: obs}
        )
        return residual, action

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        obs = _observation(self._export, observation, batch=False)
        self.check(obs)
        self._obs[0] = obs
        self._session.run_with_iobinding(self._binding)
        return self._residual[0]


class CResidual:
    """The export's C function through ctypes, compiled with ``compiler`` on construction.

    Calling it with one raw observation returns the residual (a reused buffer: copy to keep);
    an observation ``ObservationCheck`` refuses raises ``ObservationError``, as
    ``OnnxResidual`` does; so do the C function's own refusals (its return codes 1 + i and
    -(1 + i), the same element).
    """

    def __init__(self, export: Export, compiler: str = "cc") -> None:
        self._export = export
        self.check = ObservationCheck(export)
        self._build = tempfile.TemporaryDirectory(prefix="tw_policy_")
        self._lib = ctypes.CDLL(str(compile_c(export, self._build.name, compiler)))
        self._infer = self._lib.tw_policy_infer
        self._infer.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        self._infer.restype = ctypes.c_int
        self._obs = np.zeros(export.observation_size)
        self._residual = np.zeros(export.action_size)
        self._obs_address = self._obs.ctypes.data
        self._residual_address = self._residual.ctypes.data

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        obs = _observation(self._export, observation, batch=False)
        self.check(obs)
        self._obs[:] = obs
        code = self._infer(self._obs_address, self._residual_address)
        if code:  # 1 + i not finite, -(1 + i) out of bounds: both the check's error
            raise self.check.error(self._obs, abs(code) - 1)
        return self._residual


BACKENDS = ("onnx", "c")
"""``ControllerRuntime`` backends for the residual: onnxruntime, or the C code via ctypes."""

WALK_DURATION_S = 86_400.0
"""The boom's x encoder counts the distance walked: bounded by a day's walk at the
forward-speed bound (1,150 km for the 30 kg walker)."""


_ANY = float(np.finfo(np.float64).max)  # "any finite number" as a bound


@dataclass(frozen=True)
class Bounds:
    """Physical bounds of a vector of readings: per element low, high and what it is."""

    low: np.ndarray
    high: np.ndarray
    names: tuple[str, ...]
    """Per element: the sensor (or dof) and why its bounds are what they are."""

    def first_refused(self, values: np.ndarray) -> int | None:
        """The index of the first element not finite or outside [low, high], or None."""
        # NaN fails both comparisons and the bounds are finite: this refuses non-finite too.
        ok = (values >= self.low) & (values <= self.high)
        return None if ok.all() else int(np.argmin(ok))

    def describe(self, what: str, values: np.ndarray, index: int) -> str:
        low, high = float(self.low[index]), float(self.high[index])
        allowed = (
            "a finite number"
            if (low, high) == (-_ANY, _ANY)
            else f"a finite number >= {low!r}"
            if high == _ANY
            else f"a finite number in [{low!r}, {high!r}]"
        )
        return (
            f"{what}[{index}] ({self.names[index]}) is {float(values[index])!r}; allowed: {allowed}"
        )


def _block_bound(env: Any, block: str) -> tuple[float, float]:
    index = env.observation_structure[block].start
    return float(env.observation_space.low[index]), float(env.observation_space.high[index])


def sensor_bounds(env: Any) -> Bounds:
    """The physical bounds of every ``sensordata`` element of ``env``'s model, from its
    observation bounds (the env clips its observations to them):

    * hinge encoders (trunk pitch, leg joints): within a turn, the bounds of
      ``joint_angles`` and ``trunk_pitch`` [rad];
    * the boom's z encoder: the ``hip_height`` bounds less the trunk body's height [m];
    * the boom's x encoder: a day's walk (``WALK_DURATION_S``) at the ``forward_speed``
      bound either way [m];
    * gyro axes: the ``trunk_pitch_rate`` bound [rad/s];
    * touch sensors: a force, not negative [N];
    * any other sensor: finite.
    """
    from tendon_walker_env.sim import model as walker_model

    m = env.model
    angle = _block_bound(env, "joint_angles")
    rate = _block_bound(env, "trunk_pitch_rate")
    speed = _block_bound(env, "forward_speed")
    offset_m = float(m.body_pos[m.body("trunk").id, 2])
    hip = _block_bound(env, "hip_height")
    root_x, root_z = walker_model.ROOT_JOINTS[0], walker_model.ROOT_JOINTS[1]
    low, high, names = [], [], []
    for i in range(m.nsensor):
        sensor = m.sensor(i)
        kind = int(m.sensor_type[i])
        if kind == int(mujoco.mjtSensor.mjSENS_JOINTPOS):
            joint = m.joint(int(m.sensor_objid[i])).name
            if joint == root_x:
                bound = (speed[0] * WALK_DURATION_S, speed[1] * WALK_DURATION_S)
                why = "m, a day's walk at the forward-speed bound"
            elif joint == root_z:
                bound = (hip[0] - offset_m, hip[1] - offset_m)
                why = "m, the hip-height bounds less the trunk's body height"
            else:
                bound, why = angle, "rad, within a turn"
        elif kind == int(mujoco.mjtSensor.mjSENS_GYRO):
            bound, why = rate, "rad/s, the pitch-rate bound"
        elif kind == int(mujoco.mjtSensor.mjSENS_TOUCH):
            bound, why = (0.0, _ANY), "N, a force"
        else:
            bound, why = (-_ANY, _ANY), "finite"
        dim = int(m.sensor_dim[i])
        for k in range(dim):
            low.append(bound[0])
            high.append(bound[1])
            names.append(f"{sensor.name}{f'[{k}]' if dim > 1 else ''}, {why}")
    return Bounds(np.array(low), np.array(high), tuple(names))


def launch_velocity_bounds(env: Any) -> Bounds:
    """Bounds of the launch velocities (the model's dofs): the ``forward_speed`` bound for
    the boom's slides [m/s], the ``joint_velocities`` bound for hinges [rad/s]."""
    m = env.model
    speed = _block_bound(env, "forward_speed")
    rate = _block_bound(env, "joint_velocities")
    low, high, names = [], [], []
    for joint_id in m.dof_jntid:
        joint = m.joint(int(joint_id))
        slide = int(m.jnt_type[int(joint_id)]) == int(mujoco.mjtJoint.mjJNT_SLIDE)
        bound = speed if slide else rate
        low.append(bound[0])
        high.append(bound[1])
        names.append(f"{joint.name}, {'m/s' if slide else 'rad/s'}")
    return Bounds(np.array(low), np.array(high), tuple(names))


# --------------------------------------------------------------------------- the runtime
class ControllerRuntime:
    """The controller-side loop of an export: sensor readings in, actuator commands out.

    Every control tick, ``tick(sensordata)`` runs the nominal controller (the paper's Fig. 3
    a-d; its compiled core when built) on the readings and returns ``clip(nominal +
    residual, ctrl_low, ctrl_high)``; every ``ticks_per_policy_step`` ticks (and at
    ``reset``) it forms the observation from the controller's state and computes the next
    residual with the exported policy.  This is, tick for tick, what the env's ``step``
    does with the policy's action, so in simulation it reproduces the env's rollout.

    The controller side is the env of the manifest's keywords (``env_kwargs``), built but
    never stepped: its MuJoCo model serves the controller's inverse dynamics, its
    ``sensordata`` the readings, its ``ctrl`` the command last sent (which the controller's
    delay compensation, ``delay_compensation=True``, steps its model with), its
    ``observation()`` the observation.  The rebuilt layout
    (observation blocks and bounds, actuators, sensors, timing) must equal the manifest's.

    Args:
        export: An ``Export`` or an export directory (checked by ``load_export``).
        backend: ``"onnx"`` (onnxruntime) or ``"c"`` (the C code, compiled with ``cc``).
        sensor_overrides: Env keywords of ``SENSOR_OVERRIDES`` to change for hardware
            (e.g. ``sensor_noise_scale=0``: real encoders bring their own noise); the
            measurement pipeline (quantisation, latency, velocity filter) is the env's.

    Raises:
        ExportError: for a bad export, a layout this package does not build, walker, gait,
            sensor or controller settings other than the manifest's (the residual would
            correct another nominal walk; the sensors are not compared when overridden),
            ideal sensors (they read the true state), an unknown backend or override,
            ``env_kwargs`` the env refuses (naming the keyword).

    ``tick`` and ``reset`` raise ``ValueError`` naming the sensor (or dof) for readings
    outside :func:`sensor_bounds` (launch velocities outside
    :func:`launch_velocity_bounds`), before any state changes: within them every command
    is finite.
    """

    def __init__(
        self, export: Export | Path | str, backend: str = "onnx", **sensor_overrides: Any
    ) -> None:
        from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv

        self.export = export if isinstance(export, Export) else load_export(export)
        manifest = self.export.manifest
        if backend not in BACKENDS:
            raise ExportError(f"backend={backend!r} is not allowed; expected one of {BACKENDS}")
        unknown = sorted(set(sensor_overrides) - set(SENSOR_OVERRIDES))
        if unknown:
            raise ExportError(f"cannot override {unknown}; allowed: {', '.join(SENSOR_OVERRIDES)}")
        kwargs: dict[str, Any] = {  # the env's keywords, as JSON read them (lists as tuples)
            key: tuple(value) if isinstance(value, list) else value
            for key, value in {**manifest["env_kwargs"], **sensor_overrides}.items()
        }
        try:
            self.env = TendonWalkerEnv(**kwargs)
        except (TypeError, ValueError) as err:  # the env names the keyword and what is allowed
            reason = " ".join(str(err).split())  # one line
            raise ExportError(
                f"{self.export.path / MANIFEST_FILE}: its 'env_kwargs' do not build the env: "
                f"{reason}"
            ) from None
        if self.env.sensor_config.ideal:
            self.env.close()
            raise ExportError(
                f"{self.export.path / MANIFEST_FILE}: ideal_sensors=True reads the true state "
                "every tick, which a robot does not have; export a run trained with the "
                "measurement system (ideal_sensors=False)"
            )
        facts = json.loads(json.dumps(layout_facts(self.env)))
        for key, value in facts.items():
            if manifest[key] != value:
                self.env.close()
                raise ExportError(
                    f"{self.export.path / MANIFEST_FILE}: its {key!r} differs from what this "
                    "package builds from its env_kwargs; export the run again with this package"
                )
        current = self.env.nominal_settings()
        if sensor_overrides:  # the sensors were changed on purpose; the rest must agree
            del current["sensors"]
        differences = settings_differences(manifest["settings"], current)
        if differences:
            self.env.close()
            raise ExportError(
                f"{self.export.path / MANIFEST_FILE}: the residual corrects another nominal "
                f"walk than this package builds ({'; '.join(differences[:5])}); run it with the "
                "package version it was exported with, or train and export again"
            )
        self.controller = self.env.controller
        self._frame = self.env.data  # the readings go here; the controller reads nothing else
        self._residual_fn = (
            OnnxResidual(self.export) if backend == "onnx" else CResidual(self.export)
        )
        self.backend = backend
        self.ticks_per_policy_step = int(manifest["timing"]["ticks_per_policy_step"])
        self.ctrl_low = np.array([a["ctrl_low"] for a in manifest["actions"]])
        self.ctrl_high = np.array([a["ctrl_high"] for a in manifest["actions"]])
        self.sensordata_size = int(self.env.model.nsensordata)
        self.sensor_bounds = sensor_bounds(self.env)
        """The readings ``tick`` and ``reset`` accept (``sensor_bounds``)."""
        self.launch_velocity_bounds = launch_velocity_bounds(self.env)
        self.command = np.zeros(self.export.action_size)
        """The last command [actuator units] (reused by every tick)."""
        self.residual = np.zeros(self.export.action_size)
        """The residual in use [actuator units]."""
        self.observation = np.zeros(self.export.observation_size)
        """The observation the residual was computed from."""
        self.tick_count = 0

    def _readings(self, sensordata: np.ndarray) -> None:
        readings = np.asarray(sensordata, dtype=np.float64)
        if readings.shape != (self.sensordata_size,):
            raise ValueError(
                f"sensordata must be {self.sensordata_size} finite numbers in the manifest's "
                f"'sensors' order; got shape {readings.shape}"
            )
        refused = self.sensor_bounds.first_refused(readings)
        if refused is not None:
            raise ValueError(
                self.sensor_bounds.describe("sensordata", readings, refused)
                + " (the sensor's physical bounds); the reading was not used"
            )
        self._frame.sensordata[:] = readings

    def _policy_step(self) -> None:
        self.observation = self.env.observation()
        self.residual = np.array(self._residual_fn(self.observation))

    def set_speed_profile(self, **profile: Any) -> None:
        """Command the walks from the next :meth:`reset` with another target-speed profile:
        ``profile`` holds fields of ``config.PROFILE_FIELDS`` (``speed_profile``,
        ``speed_mps``, ``accel_mps2``, ``speed_min_mps``, ``speed_max_mps``, ...) over the
        manifest's.  Every speed must lie in the speeds the export was trained on (the
        manifest's ``speed_min_mps`` to ``speed_max_mps``) and the acceleration's magnitude
        within its ``accel_mps2``: the policy observes the target and never saw others.
        ``ValueError`` names a field that is not the profile's or a value out of range."""
        trained = self.env.gait_config
        unknown = sorted(set(profile) - set(PROFILE_FIELDS))
        if unknown:
            raise ValueError(
                f"set_speed_profile: {', '.join(unknown)} not allowed; the profile's fields "
                f"are {', '.join(PROFILE_FIELDS)}"
            )
        gait = dataclasses.replace(trained, **profile)
        low, high = trained.speed_min_mps, trained.speed_max_mps
        for name in ("speed_mps", "speed_min_mps", "speed_max_mps"):
            value = getattr(gait, name)
            if not low - 1e-12 <= value <= high + 1e-12:
                raise ValueError(
                    f"{name}={value!r} is not allowed: the export was trained on target "
                    f"speeds in [{low:.4g}, {high:.4g}] m/s"
                )
        if abs(gait.accel_mps2) > abs(trained.accel_mps2) + 1e-12:
            raise ValueError(
                f"accel_mps2={gait.accel_mps2!r} is not allowed: the export was trained on "
                f"accelerations up to {abs(trained.accel_mps2):g} m/s^2"
            )
        self.controller.set_speed_profile(gait)

    def reset(
        self, sensordata: np.ndarray, launch_qvel: np.ndarray, rng: np.random.Generator
    ) -> None:
        """Start a walk: the readings at the start, the known launch velocities (the model's
        dofs, the manifest's ``dofs`` order; the velocity estimator starts from them, as on
        the boom) and the generator of the modelled sensor noise and the speed profile's
        draws (the env draws both from its ``np_random``)."""
        qvel = np.asarray(launch_qvel, dtype=np.float64)
        if qvel.shape != self._frame.qvel.shape:
            raise ValueError(
                f"launch_qvel must be {self._frame.qvel.shape[0]} finite numbers; "
                f"got shape {qvel.shape}"
            )
        refused = self.launch_velocity_bounds.first_refused(qvel)
        if refused is not None:
            raise ValueError(self.launch_velocity_bounds.describe("launch_qvel", qvel, refused))
        self._readings(sensordata)
        self._frame.qvel[:] = qvel
        self._frame.ctrl[:] = 0.0  # the robot at rest, as the env's reset leaves it
        self.controller.reset(self._frame, rng)
        self.tick_count = 0
        self._policy_step()

    def tick(self, sensordata: np.ndarray) -> np.ndarray:
        """One control tick: the readings in, the actuator command out (``command``, reused)."""
        self._readings(sensordata)
        nominal = self.controller.update(self._frame)
        # clip(nominal + residual) as the env's step does it, so the numbers are the same.
        np.add(nominal, self.residual, out=self.command)
        np.maximum(self.command, self.ctrl_low, out=self.command)
        np.minimum(self.command, self.ctrl_high, out=self.command)
        # The command sent, where the controller's delay compensation reads the last one.
        self._frame.ctrl[:] = self.command
        self.tick_count += 1
        if self.tick_count % self.ticks_per_policy_step == 0:
            self._policy_step()
        return self.command

    def close(self) -> None:
        self.env.close()


@dataclass(frozen=True)
class ClosedLoop:
    """A closed-loop run of a ``ControllerRuntime`` against the simulated robot."""

    observations: np.ndarray
    """(policy steps + 1, n_obs): at reset and after every policy step."""
    residuals: np.ndarray
    """(policy steps + 1, nu): the residual computed from each observation [actuator units]."""
    ticks: int
    fell: bool
    distance_m: float
    """Root x travelled [m]."""
    target_distance_m: float
    """The controller's target speed integrated over the ticks run [m]."""
    positive_work_j: float
    """Positive actuator work over the run (every physics step's max(force x velocity, 0)
    summed over the actuators) [J]."""
    weight_n: float
    """The robot's weight [N]."""
    push_impulse_ns: float = 0.0
    """The pushes' impulse delivered before the run ended, signed (+ forward) [N s]."""

    @property
    def cost_of_transport(self) -> float:
        """Positive actuator work over weight x distance (eq. 5) [-]; NaN without travel."""
        if self.distance_m <= 0.0:
            return float("nan")
        return self.positive_work_j / (self.weight_n * self.distance_m)


PUSH_IMPULSE_MAX_NS = 1000.0
"""Largest |impulse| of one push of :func:`run_closed_loop` [N s]."""


def _check_pushes(pushes: Any) -> list[tuple[float, float]]:
    checked = []
    for push in pushes:
        if not isinstance(push, tuple | list) or len(push) != 2:
            raise ValueError(f"pushes: {push!r} is not a (start [s], impulse [N s]) pair")
        start_s, impulse_ns = float(push[0]), float(push[1])
        if not (np.isfinite(start_s) and start_s >= 0.0):
            raise ValueError(f"pushes: start {push[0]!r} s must be a finite time >= 0")
        if not (np.isfinite(impulse_ns) and abs(impulse_ns) <= PUSH_IMPULSE_MAX_NS):
            raise ValueError(
                f"pushes: impulse {push[1]!r} N s must be finite, within "
                f"+-{PUSH_IMPULSE_MAX_NS:g} (+ forward)"
            )
        checked.append((start_s, impulse_ns))
    return checked


def run_closed_loop(
    runtime: ControllerRuntime,
    seed: int,
    ticks: int,
    reading_delay_ticks: int = 0,
    pushes: Any = (),
) -> ClosedLoop:
    """``runtime`` driving the simulated robot for ``ticks`` control ticks or until it falls.

    The robot is a MuJoCo model of the manifest's walker, started as the env's
    ``reset(seed=seed)`` starts it (``simulation.initial_state`` with the env's reset noise,
    drawn from the generator gymnasium makes of ``seed``, which then feeds the runtime's
    sensor noise), stepped ``physics_steps_per_tick`` times per tick with the runtime's
    command.  A fall is the env's rule (hip height and trunk pitch), checked after every
    policy step.  With ``reading_delay_ticks = n > 0`` the robot's readings reach the
    runtime ``n`` ticks late, as a real sensing delay would (until ``n`` ticks have passed,
    the reading at the start); build the runtime with ``sensor_latency_s=0`` then, and for a
    delay-compensated export ``compensated_latency_s`` = ``n`` ticks.  ``pushes``: (start
    [s], impulse [N s], + forward) pairs, each a horizontal force on the robot's trunk held
    for ``tasks.perturbations.PUSH_DURATION_S`` (as the env's pushes), which the runtime
    does not know of.  Raises ``ValueError`` with ``domain_randomization`` (the robot here
    is the nominal one), a negative delay or a malformed push.
    """
    from tendon_walker_env.sim import model as walker_model
    from tendon_walker_env.sim.simulation import initial_state

    env = runtime.env
    config = env.config
    if config.randomization.domain_randomization or config.randomization.perturbations:
        raise ValueError(
            "run_closed_loop simulates the nominal robot; domain_randomization must be 0 and "
            "perturbations empty"
        )
    if isinstance(reading_delay_ticks, bool) or not isinstance(reading_delay_ticks, int):
        raise ValueError(f"reading_delay_ticks={reading_delay_ticks!r} is not an integer")
    if reading_delay_ticks < 0:
        raise ValueError(f"reading_delay_ticks={reading_delay_ticks} must be >= 0")
    schedule = _check_pushes(pushes)
    model = walker_model.build_model(env.walker_config)
    data = mujoco.MjData(model)
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))  # gymnasium's
    gait = runtime.controller.gait_cfg  # the commanded profile (``set_speed_profile``)
    initial_state(model, data, env.walker_config, gait, rng, config.randomization.reset_noise_scale)
    root = {name: int(model.joint(name).qposadr[0]) for name in walker_model.ROOT_JOINTS}
    hip_offset_m = float(model.body_pos[model.body("trunk").id, 2])
    low_m = config.termination.healthy_height_fraction * env.walker_config.leg_length_m
    pitch_low, pitch_high = config.termination.healthy_pitch_range_rad
    x_start = float(data.qpos[root["root_x"]])
    runtime.reset(data.sensordata, data.qvel, rng)
    # Readings in flight, oldest first; none kept without a delay (the tick reads them live).
    late = collections.deque(
        [data.sensordata.copy()] * reading_delay_ticks, maxlen=reading_delay_ticks
    )
    observations, residuals = [runtime.observation], [runtime.residual]
    substeps, fell, done = env.physics_substeps, False, 0
    timestep_s, tick_s = float(model.opt.timestep), substeps * float(model.opt.timestep)
    positive_work_j, target_distance_m, delivered_ns = 0.0, 0.0, 0.0
    trunk_force = data.xfrc_applied[model.body("trunk").id]  # a view: force xyz, torque xyz
    push_steps = max(1, round(PUSH_DURATION_S / timestep_s))
    starts = {round(start_s / timestep_s): impulse_ns for start_s, impulse_ns in schedule}
    physics_step, push_left, push_force_n = 0, 0, 0.0
    while done < ticks and not fell:
        if reading_delay_ticks:
            reading = late[0]
            late.append(data.sensordata.copy())
        else:
            reading = data.sensordata
        data.ctrl[:] = runtime.tick(reading)
        target_distance_m += float(runtime.controller.target_speed_mps) * tick_s
        for _ in range(substeps):
            if physics_step in starts:
                push_left = push_steps
                push_force_n = starts[physics_step] / (push_steps * timestep_s)
            trunk_force[0] = push_force_n if push_left > 0 else 0.0
            mujoco.mj_step(model, data)
            if push_left > 0:
                delivered_ns += push_force_n * timestep_s
                push_left -= 1
            physics_step += 1
            power = data.actuator_force * data.actuator_velocity
            positive_work_j += float(np.maximum(power, 0.0).sum()) * timestep_s
        done += 1
        if runtime.tick_count % runtime.ticks_per_policy_step == 0:
            observations.append(runtime.observation)
            residuals.append(runtime.residual)
            pitch = float(data.qpos[root["root_pitch"]])
            fell = not (
                np.isfinite(data.qpos).all()
                and data.qpos[root["root_z"]] + hip_offset_m >= low_m
                and pitch_low <= pitch <= pitch_high
            )
    return ClosedLoop(
        np.array(observations),
        np.array(residuals),
        done,
        fell,
        float(data.qpos[root["root_x"]]) - x_start,
        target_distance_m,
        positive_work_j,
        float(mujoco.mj_getTotalmass(model)) * -float(model.opt.gravity[2]),
        delivered_ns,
    )
