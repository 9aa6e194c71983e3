"""The compiled nominal controller: ``_native.c`` behind the ``NominalController`` interface.

``NominalController`` (controller.py) is the reference, written for reading; it costs about
3.3 times the physics it drives, the compiled one 0.5 times (``bench/bench_controller.py``).
``NativeController`` runs the same per-tick code compiled (``tendon_walker_env/_native.c``,
built by ``pip install``) and gives the same numbers bit for bit; ``tests/test_native.py``
runs both side by side and compares every state variable at every tick.  Construction and
``reset`` are not ported: a ``NativeController`` builds a reference controller, lets it
set everything up, and copies its parameters and state into the compiled core's buffers.

``step_env`` runs everything of an environment step up to the reward (residual, control
ticks, physics steps, actuator work, divergence check, COM velocity, string energy) in one
call; the environment uses it.

``make_controller`` picks the implementation from ``ControllerConfig.backend``:
``"native"``, ``"python"`` or ``"auto"`` (native when the extension is built, else the
reference with a warning).

The compiled core calls ``mj_step``, ``mj_inverse``, ``mj_jac`` and ``mj_subtreeVel`` of
the libmujoco that the ``mujoco`` Python bindings loaded, through function pointers, and
reads MjData arrays through their addresses; it includes no MuJoCo header, so it does not
depend on the layout of MuJoCo's structs.  A MuJoCo *error* (not a warning; the walker's
model raises none in normal use) inside a compiled call cannot become a Python exception
and may abort the process; the Python backend raises it.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import importlib.util
import math
import os
import warnings
from typing import Any

import mujoco
import numpy as np

from tendon_walker_env import controller as reference
from tendon_walker_env import gait
from tendon_walker_env import model as walker_model
from tendon_walker_env.config import ControllerConfig, GaitConfig, SensorConfig, WalkerConfig

INSTABILITY_WARNINGS = (
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
    int(mujoco.mjtWarning.mjWARN_BADQACC),
)
"""MuJoCo warnings that mean the simulation diverged (MuJoCo resets the state on them)."""

STEP_RESULT = (
    "positive_work_j",
    "absolute_work_j",
    "cycle_completed",
    "diverged",
    "x_before_m",
    "x_after_m",
    "root_z_m",
    "root_pitch_rad",
    "com_z_m",
    "com_vx_mps",
    "com_vz_mps",
    "string_energy_j",
    "com_x_m",
    "x_velocity_mps",
)
"""The entries of ``NativeController.step_env``'s result, in order (trunk-subtree COM;
root coordinates of the floating base; the last six are 0 when the step diverged)."""


class NativeUnavailableError(RuntimeError):
    """The compiled core or MuJoCo's shared library cannot be loaded."""


def _parse_fields(text: str) -> dict[str, tuple[int, int]]:
    """``"a:1,b:2 * 6,"`` -> {"a": (offset 0, size 1), "b": (1, 12)}."""
    fields, offset = {}, 0
    for entry in filter(None, text.split(",")):
        name, size_text = entry.split(":")
        size = math.prod(int(factor) for factor in size_text.split("*"))
        fields[name] = (offset, size)
        offset += size
    return fields


@functools.cache
def _library() -> tuple[ctypes.CDLL, dict[str, Any]]:
    """The compiled core (ctypes) and its layout; raises NativeUnavailableError."""
    spec = importlib.util.find_spec("tendon_walker_env._native")
    if spec is None or spec.origin is None:
        raise NativeUnavailableError(
            "the compiled controller tendon_walker_env._native is not built; reinstall with "
            "`pip install -e .` (needs a C compiler) or pass backend='python'"
        )
    lib = ctypes.CDLL(spec.origin)
    lib.tw_layout.restype = ctypes.c_char_p
    lib.tw_tick.argtypes = [ctypes.c_void_p]
    lib.tw_tick.restype = None
    lib.tw_set_action.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    lib.tw_set_action.restype = ctypes.c_int
    lib.tw_env_step.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_void_p]
    lib.tw_env_step.restype = None
    sections = dict(part.split(":", 1) for part in lib.tw_layout().decode().split(";"))
    sizes = (ctypes.c_int * 7)()
    lib.tw_sizes(sizes)
    layout = {
        "params": _parse_fields(sections["params"]),
        "state": _parse_fields(sections["state"]),
        "context": [name for name in sections["context"].split(",") if name],
        "param_count": sizes[0],
        "state_count": sizes[1],
        "max_nu": sizes[3],
        "max_nv": sizes[4],
        "noise_per_tick": sizes[5],
        "warnings": sizes[6],
    }
    if sizes[2] != len(layout["context"]):
        raise NativeUnavailableError("tendon_walker_env._native: context layout mismatch")
    layout["context_type"] = type(  # tw_context: one pointer per name, in order
        "Context",
        (ctypes.Structure,),
        {"_fields_": [(name, ctypes.c_void_p) for name in layout["context"]]},
    )
    return lib, layout


@functools.cache
def _mujoco_functions() -> dict[str, int]:
    """Addresses of mj_step, mj_inverse, mj_jac in the libmujoco the bindings loaded."""
    folder = os.path.dirname(mujoco.__file__)
    candidates = sorted(
        glob.glob(os.path.join(folder, "libmujoco*.so*"))
        + glob.glob(os.path.join(folder, "libmujoco*.dylib"))
        + glob.glob(os.path.join(folder, "mujoco.dll"))
    )
    if not candidates:
        raise NativeUnavailableError(f"no MuJoCo shared library found in {folder}")
    lib = ctypes.CDLL(candidates[0])
    return {
        name: ctypes.cast(getattr(lib, name), ctypes.c_void_p).value
        for name in ("mj_step", "mj_inverse", "mj_jac", "mj_subtreeVel")
    }


def _load_error() -> NativeUnavailableError | OSError | None:
    """Why the compiled controller cannot be used here, or None if it can."""
    try:
        _library()
        _mujoco_functions()
    except (NativeUnavailableError, OSError) as error:
        return error
    return None


def available() -> bool:
    """Whether the compiled controller can be used here."""
    return _load_error() is None


def _indices(index: slice | np.ndarray | int) -> np.ndarray:
    if isinstance(index, slice):
        return np.arange(index.start, index.stop)
    return np.atleast_1d(np.asarray(index))


def _reference_getters() -> dict[str, Any]:
    """How to read each state field off a reference ``NominalController``."""

    def ramp(ctrl: reference.NominalController) -> float:
        start = ctrl.profile.ramp_start_s
        return math.nan if start is None else start

    return {
        "sensor_q": lambda ctrl: ctrl.sensors.q,
        "sensor_qd": lambda ctrl: ctrl.sensors.qd,
        "sensor_contact": lambda ctrl: ctrl.sensors.contact,
        "sensor_head": lambda ctrl: ctrl.sensors._head,
        "ramp_start_s": ramp,
    }


def reference_state(ctrl: reference.NominalController) -> dict[str, np.ndarray]:
    """Every state field of the compiled core, read off a reference controller."""
    _, layout = _library()
    getters = _reference_getters()
    state = {}
    for name, (_, size) in layout["state"].items():
        if name in getters:
            value = getters[name](ctrl)
        elif hasattr(ctrl, name):
            value = getattr(ctrl, name)
        else:
            value = getattr(ctrl, "_" + name)
        array = np.asarray(value, dtype=float).ravel()
        if name == "command":
            array = np.concatenate([array, np.zeros(size - array.size)])
        state[name] = array
    return state


class _Sensors:
    """The measurement system's outputs, as ``MeasurementSystem`` exposes them (views)."""

    def __init__(self, q: np.ndarray, qd: np.ndarray, contact: np.ndarray) -> None:
        self.q, self.qd, self.contact = q, qd, contact


_NO_COPY = (
    "a NativeController holds addresses of its own buffers and cannot be pickled or copied; "
    "build a new one (TendonWalkerEnv pickles and copies by its arguments)"
)

_FLOAT_FIELDS = (
    "time_s",
    "step_time_s",
    "swing_clock_s",
    "phase",
    "target_speed_mps",
    "target_accel_mps2",
    "accel_demand_mps2",
    "speed_integral_mps2",
    "step_speed_offset_mps",
    "step_speed_mps",
    "cop_offset_m",
    "trunk_pitch_rad",
    "trunk_pitch_rate_radps",
    "forward_speed_mps",
    "mean_speed_mps",
    "trunk_lean_ref_rad",
    "push_off_ref_rad",
)
_INT_FIELDS = ("stance_side", "step_count", "cycle_count", "swing_restarts")
_BOOL_FIELDS = ("step_completed", "cycle_completed")
_ARRAY_FIELDS = (
    "q_meas",
    "qd_meas",
    "q_ref",
    "qd_ref",
    "qdd_ref",
    "tracking_error_rad",
    "tau_feedback_nm",
    "tau_feedforward_nm",
    "tau_command_nm",
)


class NativeController:
    """``NominalController`` with its per-tick code compiled; same arguments, same outputs.

    The outputs ``NominalController`` documents (``q_meas`` ... ``cycle_completed``,
    ``command``, ``command_feedforward``, ``sensors.q`` / ``qd`` / ``contact``) are
    read-only views of the compiled core's state; ``sensors.contact`` holds 0.0 / 1.0.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        walker_cfg: WalkerConfig,
        gait_cfg: GaitConfig | None = None,
        sensor_cfg: SensorConfig | None = None,
        controller_cfg: ControllerConfig | None = None,
    ) -> None:
        self._lib, layout = _library()
        functions = _mujoco_functions()
        self._layout = layout
        ref = self._reference = reference.NominalController(
            model, walker_cfg, gait_cfg, sensor_cfg, controller_cfg
        )
        if model.nu > layout["max_nu"] or model.nv > layout["max_nv"]:
            raise ValueError(
                f"the compiled controller supports nu <= {layout['max_nu']} and nv <= "
                f"{layout['max_nv']}; this model has nu={model.nu}, nv={model.nv}"
            )
        for name in (
            "model",
            "walker_cfg",
            "gait_cfg",
            "sensor_cfg",
            "cfg",
            "gravity_mps2",
            "mass_kg",
            "leg_length_m",
            "time_scale_s",
            "control_period_s",
            "swing_time_s",
            "gait",
            "torque_limit_nm",
            "ctrl_low",
            "ctrl_high",
        ):
            setattr(self, name, getattr(ref, name))
        self._params = np.zeros(layout["param_count"])
        self._state = np.zeros(layout["state_count"])
        self._views = {
            name: self._state[offset : offset + size]
            for name, (offset, size) in layout["state"].items()
        }
        self.command = self._views["command"][: model.nu]
        self.sensors = _Sensors(
            self._views["sensor_q"], self._views["sensor_qd"], self._views["sensor_contact"]
        )
        depth = len(ref.sensors._gyro_history)
        self._pos_history = np.zeros((depth, ref.sensors._pos_history.shape[1]))
        self._gyro_history = np.zeros(depth)
        self._contact_history = np.zeros((depth, ref.sensors._contact_history.shape[1]))
        self._noise = np.zeros((1, layout["noise_per_tick"]))
        self._ideal = ref.sensor_cfg.ideal
        self.action = np.zeros(model.nu)
        """The action ``step_env`` reads (in [-1, 1] after clipping); write it in place."""
        self.residual = np.zeros(model.nu)
        """The residual of the last ``step_env`` [actuator units]."""
        self._work = np.zeros(len(STEP_RESULT))
        self._pack_params(ref)
        self._context = layout["context_type"]()
        c = self._context
        c.params, c.state = self._params.ctypes.data, self._state.ctypes.data
        c.pos_history = self._pos_history.ctypes.data
        c.gyro_history = self._gyro_history.ctypes.data
        c.contact_history = self._contact_history.ctypes.data
        c.noise = self._noise.ctypes.data
        c.model = model._address
        c.tendon_stiffness = model.tendon_stiffness.ctypes.data  # randomised in place
        c.tendon_lengthspring = model.tendon_lengthspring.ctypes.data
        c.id_model, c.id_data = ref.id_model._address, ref.id_data._address
        c.id_qpos, c.id_qvel = ref.id_data.qpos.ctypes.data, ref.id_data.qvel.ctypes.data
        c.id_qacc = ref.id_data.qacc.ctypes.data
        c.id_qfrc_inverse = ref.id_data.qfrc_inverse.ctypes.data
        c.id_xpos, c.id_xmat = ref.id_data.xpos.ctypes.data, ref.id_data.xmat.ctypes.data
        c.id_subtree_com = ref.id_data.subtree_com.ctypes.data
        c.mj_step, c.mj_inverse = functions["mj_step"], functions["mj_inverse"]
        c.mj_jac, c.mj_subtreeVel = functions["mj_jac"], functions["mj_subtreeVel"]
        c.residual = self.residual.ctypes.data
        self._context_address = ctypes.addressof(c)
        self._work_address = self._work.ctypes.data
        self._action_address = self.action.ctypes.data
        self._data: mujoco.MjData | None = None
        self._rng = ref.sensors._rng
        self._pack_state()

    def __getstate__(self) -> None:
        raise TypeError(_NO_COPY)

    def __deepcopy__(self, memo: dict) -> NativeController:
        raise TypeError(_NO_COPY)

    # ----------------------------------------------------------------- set-up
    def _pack_params(self, ref: reference.NominalController) -> None:
        s, cfg, gait_cfg = ref.sensors, ref.cfg, ref.gait_cfg
        routes = np.array(ref._routes)
        values = {
            "ideal": ref.sensor_cfg.ideal,
            "depth": len(s._gyro_history),
            "pos_adr": _indices(s.pos_adr),
            "dof_adr": _indices(s.dof_adr),
            "touch_adr": _indices(s.touch_adr),
            "gyro_pitch_adr": s.gyro_pitch_adr,
            "contact_threshold_n": s.contact_threshold_n,
            "encoder_step": s.step,
            "noise_std": s.noise_std,
            "gyro_noise_std_radps": ref.sensor_cfg.gyro_noise_std_radps,
            "filter_alpha": s.filter_alpha,
            "control_period_s": ref.control_period_s,
            "swing_time_s": ref.swing_time_s,
            "leg_length_m": ref.gait.leg_length_m,
            "gravity_mps2": ref.gravity_mps2,
            "thigh_m": ref.thigh_m,
            "shank_m": ref.shank_m,
            "speed_alpha": ref._speed_alpha,
            "touchdown_min_tau": reference.TOUCHDOWN_MIN_TAU,
            "swing_restart_tau": reference.SWING_RESTART_TAU,
            "steady_cycles": gait_cfg.steady_cycles,
            "speed_mps": gait_cfg.speed_mps,
            "accel_mps2": gait_cfg.accel_mps2,
            "speed_max_mps": gait_cfg.speed_max_mps,
            "speed_min_mps": gait_cfg.speed_min_mps,
            "speed_ki_per_s": ref.speed_ki_per_s,
            "speed_integral_max_mps2": ref.speed_integral_max_mps2,
            "step_speed_ki": cfg.step_speed_ki,
            "step_speed_max_fraction": cfg.step_speed_max_fraction,
            "placement_cd_per_m": ref.placement_cd_per_m,
            "placement_cv_per_mps": ref.placement_cv_per_mps,
            "swing_thigh_tau": gait.SWING_THIGH_TAU,
            "swing_knee_peak_tau": gait.SWING_KNEE_PEAK_TAU,
            "swing_knee_extended_tau": gait.SWING_KNEE_EXTENDED_TAU,
            "swing_knee_touchdown_rad": gait.SWING_KNEE_TOUCHDOWN_RAD,
            "swing_knee_flexion_rad": gait_cfg.swing_knee_flexion_rad,
            "swing_foot_pitch_rad": gait.SWING_FOOT_PITCH_RAD,
            "swing_ankle_max_rad": gait.SWING_ANKLE_MAX_RAD,
            "stance_knee_settle_tau": gait.STANCE_KNEE_SETTLE_TAU,
            "stance_knee_flexion_rad": gait_cfg.stance_knee_flexion_rad,
            "push_off_start_tau": gait.PUSH_OFF_START_TAU,
            "trunk_lean_rad": gait_cfg.trunk_lean_rad,
            "lean_per_mps": ref.lean_per_mps,
            "max_lean_rad": reference.MAX_LEAN_RAD,
            "push_off_rad": gait_cfg.push_off_rad,
            "push_per_mps": ref.push_per_mps,
            "max_push_off_rad": reference.MAX_PUSH_OFF_RAD,
            "cop_gain_per_s": ref.cop_gain_per_s,
            "inverse_dynamics": cfg.inverse_dynamics,
            "feedforward_substeps": cfg.feedforward_substeps,
            "nv": ref.model.nv,
            "nu": ref.model.nu,
            "measured_qpos": _indices(ref.measured_qpos),
            "measured_dofs": _indices(ref.measured_dofs),
            "leg_dofs": ref.leg_dofs,
            "root_x_dof": ref.root_x_dof,
            "root_z_dof": ref.root_z_dof,
            "foot_body": ref.foot_body,
            "trunk_body": ref.trunk_body,
            "sole_depth_m": ref.sole_depth_m,
            "cop_range_m": ref.cop_range_m,
            "friction": ref.walker_cfg.friction,
            "torque_limit_nm": ref._torque_limits,
            "kp": ref._joint_gains[0][0] + ref._joint_gains[1][0],
            "kd": ref._joint_gains[0][1] + ref._joint_gains[1][1],
            "trunk_kp": ref.trunk_kp,
            "trunk_kd": ref.trunk_kd,
            "push_actuator": routes[:, 0],
            "push_gain": routes[:, 1],
            "pull_actuator": routes[:, 2],
            "pull_gain": routes[:, 3],
            "ctrl_low": ref.ctrl_low,
            "ctrl_high": ref.ctrl_high,
            "timestep_s": ref.model.opt.timestep,
            "nq": ref.model.nq,
            "residual_per_action": np.zeros(ref.model.nu),
            "instability_warnings": INSTABILITY_WARNINGS,
            "warning_stride": 0,  # set by _bind
            "string_count": len(walker_model.string_names()),
            "string_tendons": [
                mujoco.mj_name2id(ref.model, mujoco.mjtObj.mjOBJ_TENDON, name)
                for name in walker_model.string_names()
            ],
        }
        fields = self._layout["params"]
        if set(values) != set(fields):
            raise NativeUnavailableError(
                f"parameter layout mismatch: {sorted(set(values) ^ set(fields))}"
            )
        for name, value in values.items():
            offset, size = fields[name]
            array = np.asarray(value, dtype=float).ravel()
            if array.size > size:
                raise NativeUnavailableError(f"parameter {name} has {array.size} > {size} values")
            self._params[offset : offset + array.size] = array

    def _pack_state(self) -> None:
        """Copy the reference controller's state (after its construction or reset) in."""
        ref = self._reference
        for name, values in reference_state(ref).items():
            self._views[name][:] = values
        self._pos_history[:] = ref.sensors._pos_history
        self._gyro_history[:] = ref.sensors._gyro_history
        self._contact_history[:] = ref.sensors._contact_history
        self._rng = ref.sensors._rng

    def _bind(self, data: mujoco.MjData) -> None:
        """Point the compiled core at ``data``'s arrays (once per MjData)."""
        self._data = data
        c = self._context
        c.data = data._address
        c.sensordata, c.qpos = data.sensordata.ctypes.data, data.qpos.ctypes.data
        c.qvel, c.ctrl = data.qvel.ctypes.data, data.ctrl.ctypes.data
        c.actuator_force = data.actuator_force.ctypes.data
        c.actuator_velocity = data.actuator_velocity.ctypes.data
        c.ten_length = data.ten_length.ctypes.data
        c.subtree_com = data.subtree_com.ctypes.data
        c.subtree_linvel = data.subtree_linvel.ctypes.data
        number = data.warning.number  # a strided view into MjData's warning structs
        c.warning_number = number.ctypes.data
        self._params[self._layout["params"]["warning_stride"][0]] = (
            number.strides[0] // number.itemsize
        )

    def _draw_noise(self, ticks: int) -> None:
        if self._noise.shape[0] < ticks:
            self._noise = np.zeros((ticks, self._noise.shape[1]))
            self._context.noise = self._noise.ctypes.data
        if not self._ideal:  # the reference draws nothing with ideal sensors
            self._rng.standard_normal(out=self._noise[:ticks])

    # ----------------------------------------------------------------- interface
    def reset(self, data: mujoco.MjData, rng: np.random.Generator) -> None:
        """As ``NominalController.reset``."""
        self._reference.reset(data, rng)
        self._pack_state()
        self._bind(data)

    def update(self, data: mujoco.MjData) -> np.ndarray:
        """As ``NominalController.update``: one control tick; returns the (reused) command."""
        if data is not self._data:
            self._bind(data)
        self._draw_noise(1)
        self._lib.tw_tick(self._context_address)
        return self.command

    def set_residual_scale(self, per_action: np.ndarray) -> None:
        """Actuator units per unit of action, for ``step_env`` (one value per actuator)."""
        offset, _ = self._layout["params"]["residual_per_action"]
        self._params[offset : offset + self.model.nu] = per_action

    def step_env(self, data: mujoco.MjData, ticks: int, substeps: int) -> list[float]:
        """Everything of an environment step up to the reward, in one compiled call.

        Reads the ``action`` buffer (write the step's action there first; length nu,
        unclipped): clips it to [-1, 1] and scales it by ``set_residual_scale`` into
        ``residual``; then ``ticks`` control ticks, each followed by ``substeps`` physics
        steps of ``data`` with ``ctrl = clip(command + residual, ctrlrange)``; then the
        divergence check and ``mj_subtreeVel``.  Returns the values ``STEP_RESULT`` names
        (see ``tw_env_step`` in ``_native.c``).

        Raises:
            ValueError: if the action has a non-finite element (nothing is changed, no
                noise is drawn).
        """
        if self._lib.tw_set_action(self._context_address, self._action_address):
            bad = np.flatnonzero(~np.isfinite(self.action))
            raise ValueError(f"action has non-finite elements at {bad}")
        if data is not self._data:
            self._bind(data)
        self._draw_noise(ticks)
        self._lib.tw_env_step(self._context_address, ticks, substeps, self._work_address)
        return self._work.tolist()

    @property
    def command_feedforward(self) -> np.ndarray:
        """The feedforward torques alone mapped to actuator commands (a new array)."""
        return np.array(self._reference._actuator_command(self.tau_feedforward_nm.tolist()))

    @property
    def state_buffer(self) -> np.ndarray:
        """The compiled core's whole state (a view; ``state_fields`` gives the layout)."""
        return self._state

    @property
    def state_fields(self) -> dict[str, tuple[int, int]]:
        """Name -> (offset, size) of every field of ``state_buffer``."""
        return dict(self._layout["state"])

    def state(self) -> dict[str, np.ndarray]:
        """Every state field of the compiled core (copies), as ``reference_state`` names them."""
        return {name: view.copy() for name, view in self._views.items()}


def _float_property(name: str) -> property:
    def get(self: NativeController) -> float:
        return float(self._views[name][0])

    return property(get, doc=f"As ``NominalController.{name}``.")


def _int_property(name: str) -> property:
    def get(self: NativeController) -> int:
        return int(self._views[name][0])

    return property(get, doc=f"As ``NominalController.{name}``.")


def _bool_property(name: str) -> property:
    def get(self: NativeController) -> bool:
        return bool(self._views[name][0])

    return property(get, doc=f"As ``NominalController.{name}``.")


def _array_property(name: str) -> property:
    def get(self: NativeController) -> np.ndarray:
        return self._views[name]

    return property(get, doc=f"As ``NominalController.{name}`` (a view, overwritten each tick).")


for _name in _FLOAT_FIELDS:
    setattr(NativeController, _name, _float_property(_name))
for _name in _INT_FIELDS:
    setattr(NativeController, _name, _int_property(_name))
for _name in _BOOL_FIELDS:
    setattr(NativeController, _name, _bool_property(_name))
for _name in _ARRAY_FIELDS:
    setattr(NativeController, _name, _array_property(_name))


def make_controller(
    model: mujoco.MjModel,
    walker_cfg: WalkerConfig,
    gait_cfg: GaitConfig | None = None,
    sensor_cfg: SensorConfig | None = None,
    controller_cfg: ControllerConfig | None = None,
) -> NativeController | reference.NominalController:
    """The nominal controller in the implementation ``controller_cfg.backend`` asks for.

    ``"auto"``: the compiled one if it loads, else the Python reference with a
    ``RuntimeWarning``.  ``"native"`` raises ``NativeUnavailableError`` if it cannot load.
    """
    cfg = ControllerConfig() if controller_cfg is None else controller_cfg
    args = (model, walker_cfg, gait_cfg, sensor_cfg, cfg)
    if cfg.backend == "python":
        return reference.NominalController(*args)
    error = _load_error()
    if error is None:
        return NativeController(*args)
    if cfg.backend == "native":
        raise NativeUnavailableError(str(error)) from error
    warnings.warn(
        f"{error}; using the Python reference controller (same numbers, about 7x slower)",
        RuntimeWarning,
        stacklevel=2,
    )
    return reference.NominalController(*args)
