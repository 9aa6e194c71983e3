"""The controller side of an export: the residual backends (:class:`OnnxResidual`,
:class:`CResidual`) and :class:`ControllerRuntime`, sensor readings in, actuator commands
out, the nominal controller plus the exported residual.  Imports neither stable_baselines3
nor torch; :func:`run_closed_loop` drives it against the simulated robot.
"""

from __future__ import annotations

import ctypes
import json
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from tendon_walker_env.config import settings_differences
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


# --------------------------------------------------------------------------- residual backends
class OnnxResidual:
    """The exported policy in onnxruntime (one thread, CPU).

    Calling it with one raw observation (n_obs,) returns the residual (nu,) [actuator units]
    (a reused buffer: copy to keep); ``run`` takes a batch and returns (residual, action).
    """

    def __init__(self, export: Export) -> None:
        import onnxruntime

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
        obs = np.ascontiguousarray(observations, dtype=np.float64)
        residual, action = self._session.run(
            [RESIDUAL_OUTPUT, ACTION_OUTPUT], {OBSERVATION_INPUT: obs}
        )
        return residual, action

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        self._obs[0] = observation
        self._session.run_with_iobinding(self._binding)
        return self._residual[0]


class CResidual:
    """The export's C function through ctypes, compiled with ``compiler`` on construction.

    Calling it with one raw observation returns the residual (a reused buffer: copy to keep);
    a non-finite observation element raises ``ValueError`` naming it.
    """

    def __init__(self, export: Export, compiler: str = "cc") -> None:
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
        self._obs[:] = observation
        code = self._infer(self._obs_address, self._residual_address)
        if code:
            raise ValueError(f"observation element {code - 1} is {self._obs[code - 1]}, not finite")
        return self._residual


BACKENDS = ("onnx", "c")
"""``ControllerRuntime`` backends for the residual: onnxruntime, or the C code via ctypes."""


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
    never stepped: its MuJoCo model serves the controller's inverse dynamics and its
    ``sensordata`` the readings, its ``observation()`` the observation.  The rebuilt layout
    (observation blocks and bounds, actuators, sensors, timing) must equal the manifest's.

    Args:
        export: An ``Export`` or an export directory (checked by ``load_export``).
        backend: ``"onnx"`` (onnxruntime) or ``"c"`` (the C code, compiled with ``cc``).
        sensor_overrides: Env keywords of ``SENSOR_OVERRIDES`` to change for hardware
            (e.g. ``sensor_noise_scale=0``: real encoders bring their own noise); the
            measurement pipeline (quantisation, latency, velocity filter) is the env's.

    Raises:
        ExportError: for a bad export, a layout this package no longer builds, walker, gait,
            sensor or controller settings other than the manifest's (the residual would
            correct another nominal walk; the sensors are not compared when overridden),
            ideal sensors (they read the true state), an unknown backend or override.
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
        self.env = TendonWalkerEnv(**kwargs)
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
        self.command = np.zeros(self.export.action_size)
        """The last command [actuator units] (reused by every tick)."""
        self.residual = np.zeros(self.export.action_size)
        """The residual in use [actuator units]."""
        self.observation = np.zeros(self.export.observation_size)
        """The observation the residual was computed from."""
        self.tick_count = 0

    def _readings(self, sensordata: np.ndarray) -> None:
        readings = np.asarray(sensordata, dtype=np.float64)
        if readings.shape != (self.sensordata_size,) or not np.isfinite(readings).all():
            raise ValueError(
                f"sensordata must be {self.sensordata_size} finite numbers in the manifest's "
                f"'sensors' order; got shape {readings.shape}"
                + ("" if readings.shape != (self.sensordata_size,) else " with non-finite values")
            )
        self._frame.sensordata[:] = readings

    def _policy_step(self) -> None:
        self.observation = self.env.observation()
        self.residual = np.array(self._residual_fn(self.observation))

    def reset(
        self, sensordata: np.ndarray, launch_qvel: np.ndarray, rng: np.random.Generator
    ) -> None:
        """Start a walk: the readings at the start, the known launch velocities (the model's
        dofs, the manifest's ``dofs`` order; the velocity estimator starts from them, as on
        the boom) and the generator of the modelled sensor noise and the speed profile's
        draws (the env draws both from its ``np_random``)."""
        self._readings(sensordata)
        qvel = np.asarray(launch_qvel, dtype=np.float64)
        if qvel.shape != self._frame.qvel.shape or not np.isfinite(qvel).all():
            raise ValueError(f"launch_qvel must be {self._frame.qvel.shape[0]} finite numbers")
        self._frame.qvel[:] = qvel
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


def run_closed_loop(runtime: ControllerRuntime, seed: int, ticks: int) -> ClosedLoop:
    """``runtime`` driving the simulated robot for ``ticks`` control ticks or until it falls.

    The robot is a MuJoCo model of the manifest's walker, started as the env's
    ``reset(seed=seed)`` starts it (``simulation.initial_state`` with the env's reset noise,
    drawn from the generator gymnasium makes of ``seed``, which then feeds the runtime's
    sensor noise), stepped ``physics_steps_per_tick`` times per tick with the runtime's
    command.  A fall is the env's rule (hip height and trunk pitch), checked after every
    policy step.  Raises ``ValueError`` with ``domain_randomization`` (the robot here is
    the nominal one).
    """
    from tendon_walker_env.sim import model as walker_model
    from tendon_walker_env.sim.simulation import initial_state

    env = runtime.env
    config = env.config
    if config.domain_randomization:
        raise ValueError(
            "run_closed_loop simulates the nominal robot; domain_randomization must be 0"
        )
    model = walker_model.build_model(env.walker_config)
    data = mujoco.MjData(model)
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))  # gymnasium's
    initial_state(model, data, env.walker_config, env.gait_config, rng, config.reset_noise_scale)
    root = {name: int(model.joint(name).qposadr[0]) for name in walker_model.ROOT_JOINTS}
    hip_offset_m = float(model.body_pos[model.body("trunk").id, 2])
    low_m = config.healthy_height_fraction * env.walker_config.leg_length_m
    pitch_low, pitch_high = config.healthy_pitch_range_rad
    x_start = float(data.qpos[root["root_x"]])
    runtime.reset(data.sensordata, data.qvel, rng)
    observations, residuals = [runtime.observation], [runtime.residual]
    substeps, fell, done = env.physics_substeps, False, 0
    while done < ticks and not fell:
        data.ctrl[:] = runtime.tick(data.sensordata)
        for _ in range(substeps):
            mujoco.mj_step(model, data)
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
    )
