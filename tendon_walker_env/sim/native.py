"""The compiled nominal controller: ``_native.c`` behind the ``NominalController`` interface.

``NominalController`` (controller.py) is the reference, written for reading; the compiled
core runs the same per-tick code many times faster (``bench/bench_controller.py`` measures
the factor; the README quotes it for this project's machine) and gives the same numbers bit
for bit;
``tests/test_native.py`` runs both side by side and compares every state variable at every
tick.  Construction and ``reset`` are not ported: a ``NativeController`` builds a reference
controller, lets it set everything up, and copies in what the reference exports
(``NominalController.export_parameters`` / ``export_state``).  Every name table on this side
(parameters, state fields and how each is exposed, the context's pointers, the step's
results) is read from the compiled core's ``tw_layout()``; a reference whose exports do not
match it is refused with an error naming the fields.

``step_env`` runs one step of ``simulation.Simulation`` (residual, control ticks, physics
steps, actuator work in all and per joint, positive and negative, the strings' stored and
returned energy, divergence check, COM velocity, string energy) in one call.

The compiled core calls seven MuJoCo functions, ``mj_step``, ``mj_inverse``, ``mj_jac``,
``mj_subtreeVel``, (for the pre-emptive push-off and the capture step only)
``mj_kinematics`` and ``mj_comPos``, and (for the capture step only) ``mj_jacSubtreeCom``,
of the libmujoco that the ``mujoco`` Python bindings loaded, through function pointers,
and reads MjData arrays through their addresses; it includes no MuJoCo header, so it does
not depend on the layout of MuJoCo's structs.  Its calls run with MuJoCo's profiling timers
off (the global ``mjcb_time`` unset for their duration and put back after), so the
``timer`` durations of an ``MjData`` stepped here stay 0 (their counts still advance).  It
refuses an ``MjData`` of another model (``ValueError``).  A MuJoCo *error* (not a warning;
the walker's model raises none in normal use) inside a compiled call cannot become a Python
exception and may abort the process; the Python backend raises it.  Not thread-safe: one
controller (and the ``MjData`` it steps) must not be used from two threads at once; MuJoCo
itself crashes on that with either backend.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import importlib.util
import math
import os
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from tendon_walker_env.config import (
    ControllerConfig,
    GaitConfig,
    ResolvedGait,
    SensorConfig,
    WalkerConfig,
)
from tendon_walker_env.sim import controller as reference
from tendon_walker_env.sim import model as walker_model
from tendon_walker_env.sim.gait import NominalGait

_SETUP_ATTRIBUTES = (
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
)
"""What the reference controller computes at construction and the compiled one shares."""

_PROFILE_PARAMETERS = (
    "steady_cycles",
    "profile_mode",
    "hold_cycles",
    "accel_mps2",
    "speed_max_mps",
    "speed_min_mps",
)
"""The compiled core's parameters that the target-speed profile sets (the rest of the
profile, its initial speed and draws, is state, copied at each reset)."""

_SENSOR_HISTORIES = ("pos_history", "gyro_history", "contact_history", "command_history")
"""The measurement system's ring buffers (the last, its delay predictor's): context buffers
of the compiled core."""


class NativeUnavailableError(RuntimeError):
    """The compiled core or MuJoCo's shared library cannot be loaded."""


def _parse_fields(text: str) -> tuple[dict[str, tuple[int, int]], dict[str, str]]:
    """``"a:1,b:2 * 6:A,"`` -> ({"a": (offset 0, size 1), "b": (1, 12)}, {"b": "A"})."""
    fields, kinds, offset = {}, {}, 0
    for entry in filter(None, text.split(",")):
        name, size_text, *kind = entry.split(":")
        size = math.prod(int(factor) for factor in size_text.split("*"))
        fields[name] = (offset, size)
        if kind:
            kinds[name] = kind[0]
        offset += size
    return fields, kinds


@functools.cache
def _library() -> tuple[ctypes.CDLL, dict[str, Any]]:
    """The compiled core (ctypes) and its layout; raises NativeUnavailableError."""
    spec = importlib.util.find_spec("tendon_walker_env.sim._native")
    if spec is None or spec.origin is None:
        raise NativeUnavailableError(
            "the compiled controller tendon_walker_env.sim._native is not built; reinstall with "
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
    sizes = (ctypes.c_int * 8)()
    lib.tw_sizes(sizes)
    params, _ = _parse_fields(sections["params"])
    state, kinds = _parse_fields(sections["state"])
    layout: dict[str, Any] = {
        "params": params,
        "state": state,
        "state_kinds": kinds,
        "context": [name for name in sections["context"].split(",") if name],
        "result": tuple(name for name in sections["result"].split(",") if name),
        "param_count": sizes[0],
        "state_count": sizes[1],
        "max_nu": sizes[3],
        "max_nv": sizes[4],
        "noise_per_tick": sizes[5],
        "warnings": sizes[6],
    }
    if sizes[2] != len(layout["context"]) or sizes[7] != len(layout["result"]):
        raise NativeUnavailableError("tendon_walker_env.sim._native: layout and sizes disagree")
    layout["context_type"] = type(  # tw_context: one pointer per name, in order
        "Context",
        (ctypes.Structure,),
        {"_fields_": [(name, ctypes.c_void_p) for name in layout["context"]]},
    )
    _install_properties(layout)
    return lib, layout


@functools.cache
def _mujoco_functions() -> dict[str, int]:
    """Addresses of the seven MuJoCo functions the compiled core calls, in the libmujoco the
    bindings loaded: mj_step, mj_inverse, mj_jac, mj_subtreeVel, mj_kinematics, mj_comPos,
    mj_jacSubtreeCom;
    and of the global timer callback ``mjcb_time``, which the core's calls run without
    (``_native.c``, ``timers_off``)."""
    folder = os.path.dirname(mujoco.__file__)
    candidates = sorted(
        glob.glob(os.path.join(folder, "libmujoco*.so*"))
        + glob.glob(os.path.join(folder, "libmujoco*.dylib"))
        + glob.glob(os.path.join(folder, "mujoco.dll"))
    )
    if not candidates:
        raise NativeUnavailableError(f"no MuJoCo shared library found in {folder}")
    lib = ctypes.CDLL(candidates[0])
    addresses = {}
    for name in (
        "mj_step",
        "mj_inverse",
        "mj_jac",
        "mj_subtreeVel",
        "mj_kinematics",
        "mj_comPos",
        "mj_jacSubtreeCom",
    ):
        address = ctypes.cast(getattr(lib, name), ctypes.c_void_p).value
        if address is None:  # a null void pointer reads as None
            raise NativeUnavailableError(f"{name} has no address in {candidates[0]}")
        addresses[name] = address
    addresses["mjcb_time"] = ctypes.addressof(ctypes.c_void_p.in_dll(lib, "mjcb_time"))
    return addresses


def load_error() -> NativeUnavailableError | OSError | None:
    """Why the compiled controller cannot be used here, or None if it can."""
    try:
        _library()
        _mujoco_functions()
    except (NativeUnavailableError, OSError) as error:
        return error
    return None


def available() -> bool:
    """Whether the compiled controller can be used here."""
    return load_error() is None


def layout() -> dict[str, Any]:
    """The compiled core's layout: ``params`` and ``state`` (name -> (offset, size)),
    ``state_kinds`` (name -> F, I, B, A, U or P, as ``TW_STATE`` in ``_native.c`` explains),
    ``context`` and ``result`` (names in order), and the core's size limits.  Raises
    NativeUnavailableError."""
    return _library()[1]


def _mismatch(what: str, expected: set[str], got: set[str]) -> NativeUnavailableError:
    missing, extra = sorted(expected - got), sorted(got - expected)
    return NativeUnavailableError(
        f"{what} of the reference controller and the compiled core differ: the core has "
        f"{missing or 'nothing more'} that the reference lacks, the reference has "
        f"{extra or 'nothing more'} that the core lacks; rebuild the extension "
        "(`pip install -e .`) or bring _native.c in line"
    )


class _Sensors:
    """The measurement system's outputs, as ``MeasurementSystem`` exposes them (views)."""

    def __init__(self, q: np.ndarray, qd: np.ndarray, contact: np.ndarray) -> None:
        self.q, self.qd, self.contact = q, qd, contact


_NO_COPY = (
    "a NativeController holds addresses of its own buffers and cannot be pickled or copied; "
    "build a new one (TendonWalkerEnv pickles and copies by its arguments)"
)


class NativeController:
    """``NominalController`` with its per-tick code compiled; same arguments, same outputs.

    The outputs ``NominalController`` documents (``q_meas`` ... ``cycle_completed``,
    ``command``, ``command_feedforward``, ``sensors.q`` / ``qd`` / ``contact``) are
    read-only views of the compiled core's state, one property per exposed state field of
    the layout; ``sensors.contact`` holds 0.0 / 1.0.

    Raises:
        NativeUnavailableError: if the core cannot be loaded or does not match the
            reference (naming the fields).
        ValueError: ``update`` / ``step_env`` on an ``MjData`` of another model.
    """

    if TYPE_CHECKING:
        # Declarations for the type checker only; nothing here exists at run time.  The
        # set-up attributes are copied from the reference controller (_SETUP_ATTRIBUTES,
        # by setattr in __init__), the state properties installed on the class when the
        # core loads (_install_properties, one per exposed field of the layout:
        # controller.STATE_OUTPUTS), read-only views of the compiled core's state.
        model: mujoco.MjModel
        walker_cfg: WalkerConfig
        gait_cfg: ResolvedGait
        sensor_cfg: SensorConfig
        cfg: ControllerConfig
        gravity_mps2: float
        mass_kg: float
        leg_length_m: float
        time_scale_s: float
        control_period_s: float
        swing_time_s: float
        gait: NominalGait
        torque_limit_nm: np.ndarray
        ctrl_low: np.ndarray
        ctrl_high: np.ndarray

        @property
        def time_s(self) -> float: ...

        @property
        def step_time_s(self) -> float: ...

        @property
        def step_duration_s(self) -> float: ...

        @property
        def swing_clock_s(self) -> float: ...

        @property
        def stance_side(self) -> int: ...

        @property
        def step_count(self) -> int: ...

        @property
        def cycle_count(self) -> int: ...

        @property
        def step_completed(self) -> bool: ...

        @property
        def cycle_completed(self) -> bool: ...

        @property
        def swing_restarts(self) -> int: ...

        @property
        def phase(self) -> float: ...

        @property
        def target_speed_mps(self) -> float: ...

        @property
        def target_accel_mps2(self) -> float: ...

        @property
        def accel_demand_mps2(self) -> float: ...

        @property
        def speed_integral_mps2(self) -> float: ...

        @property
        def step_speed_offset_mps(self) -> float: ...

        @property
        def step_speed_mps(self) -> float: ...

        @property
        def cop_offset_m(self) -> float: ...

        @property
        def pre_push(self) -> bool: ...

        @property
        def capture_point_m(self) -> float: ...

        @property
        def capture_foot_m(self) -> float: ...

        @property
        def capture_active(self) -> bool: ...

        @property
        def trunk_pitch_rad(self) -> float: ...

        @property
        def trunk_pitch_rate_radps(self) -> float: ...

        @property
        def forward_speed_mps(self) -> float: ...

        @property
        def mean_speed_mps(self) -> float: ...

        @property
        def trunk_lean_ref_rad(self) -> float: ...

        @property
        def push_off_ref_rad(self) -> float: ...

        @property
        def gait_duration_fraction(self) -> float: ...

        @property
        def gait_placement_rad(self) -> float: ...

        @property
        def gait_lean_rad(self) -> float: ...

        @property
        def q_meas(self) -> np.ndarray: ...

        @property
        def qd_meas(self) -> np.ndarray: ...

        @property
        def q_ref(self) -> np.ndarray: ...

        @property
        def qd_ref(self) -> np.ndarray: ...

        @property
        def qdd_ref(self) -> np.ndarray: ...

        @property
        def tracking_error_rad(self) -> np.ndarray: ...

        @property
        def tau_feedback_nm(self) -> np.ndarray: ...

        @property
        def tau_feedforward_nm(self) -> np.ndarray: ...

        @property
        def tau_command_nm(self) -> np.ndarray: ...

        @property
        def command(self) -> np.ndarray: ...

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
        for name in _SETUP_ATTRIBUTES:
            setattr(self, name, getattr(ref, name))
        self._params = np.zeros(layout["param_count"])
        self._state = np.zeros(layout["state_count"])
        self._views = {}
        for name, (offset, size) in layout["state"].items():
            size = model.nu if layout["state_kinds"][name] == "U" else size
            self._views[name] = self._state[offset : offset + size]
        self.sensors = _Sensors(
            self._views["sensor_q"], self._views["sensor_qd"], self._views["sensor_contact"]
        )
        histories = ref.sensors.export_state()
        self._histories = {name: np.zeros_like(histories[name]) for name in _SENSOR_HISTORIES}
        jitter_draws = 1 if ref.sensors.jitter_ticks else 0  # the latency's, after the rest
        if ref.sensors.noise_per_tick - jitter_draws != layout["noise_per_tick"]:
            raise NativeUnavailableError(
                f"the measurement system draws {ref.sensors.noise_per_tick - jitter_draws} "
                f"encoder and gyro numbers a tick; the compiled core reads "
                f"{layout['noise_per_tick']}"
            )
        self._noise = np.zeros((1, ref.sensors.noise_per_tick))
        self._ideal = ref.sensor_cfg.ideal
        self.action = np.zeros(model.nu)
        """The action ``step_env`` reads (in [-1, 1] after clipping); write it in place."""
        self.residual = np.zeros(model.nu)
        """The residual of the last ``step_env`` [actuator units]."""
        self._result = np.zeros(len(layout["result"]))
        self._pack_params({**ref.export_parameters(), **self._step_parameters(model)})
        self._context = layout["context_type"]()
        c = self._context
        c.params, c.state = self._params.ctypes.data, self._state.ctypes.data
        for name, buffer in self._histories.items():
            setattr(c, name, buffer.ctypes.data)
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
        predictor = ref.sensors.predictor
        if predictor is not None:  # the reference's predictor model and data, stepped here
            pr_data = predictor.data
            c.pr_model, c.pr_data = predictor.model._address, pr_data._address
            c.pr_qpos, c.pr_qvel = pr_data.qpos.ctypes.data, pr_data.qvel.ctypes.data
            c.pr_ctrl = pr_data.ctrl.ctypes.data
            c.pr_qacc_warmstart = pr_data.qacc_warmstart.ctypes.data
            c.pr_warning_number = pr_data.warning.number.ctypes.data
        for name, address in functions.items():
            setattr(c, name, address)
        c.residual = self.residual.ctypes.data
        self._context_address = ctypes.addressof(c)
        self._result_address = self._result.ctypes.data
        self._action_address = self.action.ctypes.data
        self._data: mujoco.MjData | None = None
        self._rng = ref.sensors.rng
        self._pack_state()

    def __getstate__(self) -> None:
        raise TypeError(_NO_COPY)

    def __deepcopy__(self, memo: dict) -> NativeController:
        raise TypeError(_NO_COPY)

    # ----------------------------------------------------------------- set-up
    @staticmethod
    def _step_parameters(model: mujoco.MjModel) -> dict[str, object]:
        """The parameters of ``step_env`` beyond the controller's (set once per model)."""
        strings = walker_model.string_ids(model)
        return {
            "timestep_s": model.opt.timestep,
            "nq": model.nq,
            "residual_per_action": np.zeros(model.nu),  # set_residual_scale
            "instability_warnings": walker_model.INSTABILITY_WARNINGS,
            "warning_stride": 0,  # set by _bind
            "string_count": len(strings),
            "string_tendons": strings,
            "actuator_joint": walker_model.actuator_joints(model),
            "string_kind": walker_model.string_kinds(),
        }

    def _pack_params(self, values: dict[str, object]) -> None:
        fields = self._layout["params"]
        if set(values) != set(fields):
            raise _mismatch("the parameters", set(fields), set(values))
        self._pack_some_params(values)

    def _pack_some_params(self, values: dict[str, object]) -> None:
        fields = self._layout["params"]
        for name, value in values.items():
            offset, size = fields[name]
            array = np.asarray(value, dtype=float).ravel()
            if array.size > size:
                raise NativeUnavailableError(
                    f"parameter {name} has {array.size} values; the compiled core holds {size}"
                )
            self._params[offset : offset + array.size] = array

    def _pack_state(self) -> None:
        """Copy the reference controller's state (after its construction or reset) in."""
        ref = self._reference
        state = ref.export_state()
        if set(state) != set(self._views):
            raise _mismatch("the state fields", set(self._views), set(state))
        for name, values in state.items():
            view = self._views[name]
            view[:] = values[: view.size]
        histories = ref.sensors.export_state()
        for name, buffer in self._histories.items():
            buffer[:] = histories[name]
        self._rng = ref.sensors.rng

    def _bind(self, data: mujoco.MjData) -> None:
        """Point the compiled core at ``data``'s arrays (once per MjData)."""
        reference.check_same_model(self.model, data)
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

    def set_speed_profile(self, gait_cfg: GaitConfig) -> None:
        """As ``NominalController.set_speed_profile``: the reference takes the profile, and
        the compiled core's profile parameters are copied from it."""
        ref = self._reference
        ref.set_speed_profile(gait_cfg)
        self.gait_cfg, self.gait = ref.gait_cfg, ref.gait
        parameters = ref.export_parameters()
        self._pack_some_params({name: parameters[name] for name in _PROFILE_PARAMETERS})

    def set_gait_command(
        self, duration_fraction: float, placement_rad: float, lean_rad: float
    ) -> None:
        """As ``NominalController.set_gait_command``."""
        views = self._views
        views["gait_duration_fraction"][0] = duration_fraction
        views["gait_placement_rad"][0] = placement_rad
        views["gait_lean_rad"][0] = lean_rad

    @property
    def result_fields(self) -> tuple[str, ...]:
        """Names of ``step_env``'s results, in order (``simulation.StepResult``'s fields)."""
        return self._layout["result"]

    def step_env(self, data: mujoco.MjData, ticks: int, substeps: int) -> list[float]:
        """One ``simulation.Simulation`` step in one compiled call.

        Reads the ``action`` buffer (write the step's action there first; length nu,
        unclipped): clips it to [-1, 1] and scales it by ``set_residual_scale`` into
        ``residual``; then ``ticks`` control ticks, each followed by ``substeps`` physics
        steps of ``data`` with ``ctrl = clip(command + residual, ctrlrange)``; then the
        divergence check and ``mj_subtreeVel``.  Returns the values ``result_fields`` names
        (``TW_RESULT`` in ``_native.c`` documents them).

        Raises:
            ValueError: if the action has a non-finite element (nothing is changed, no
                noise is drawn), or ``data`` is of another model.
        """
        if self._lib.tw_set_action(self._context_address, self._action_address):
            bad = np.flatnonzero(~np.isfinite(self.action))
            raise ValueError(f"action has non-finite elements at {bad}")
        if data is not self._data:
            self._bind(data)
        self._draw_noise(ticks)
        self._lib.tw_env_step(self._context_address, ticks, substeps, self._result_address)
        return self._result.tolist()

    @property
    def command_feedforward(self) -> np.ndarray:
        """The feedforward torques alone mapped to actuator commands (a new array)."""
        return np.array(self._reference.actuator_command(self.tau_feedforward_nm.tolist()))

    @property
    def state_buffer(self) -> np.ndarray:
        """The compiled core's whole state (a view; ``state_fields`` gives the layout)."""
        return self._state

    @property
    def state_fields(self) -> dict[str, tuple[int, int]]:
        """Name -> (offset, size) of every field of ``state_buffer``."""
        return dict(self._layout["state"])

    def export_state(self) -> dict[str, np.ndarray]:
        """Every state field of the compiled core (copies), as
        ``NominalController.export_state`` names them."""
        return {name: view.copy() for name, view in self._views.items()}


def _scalar_property(name: str, kind: type) -> property:
    def get(self: NativeController) -> Any:
        return kind(self._views[name][0])

    return property(get, doc=f"As ``NominalController.{name}``.")


def _array_property(name: str) -> property:
    def get(self: NativeController) -> np.ndarray:
        return self._views[name]

    return property(get, doc=f"As ``NominalController.{name}`` (a view, overwritten each tick).")


def _install_properties(layout: dict[str, Any]) -> None:
    """One property of ``NativeController`` per exposed state field of the layout."""
    scalars = {"F": float, "I": int, "B": bool}
    for name, kind in layout["state_kinds"].items():
        if kind in scalars:
            setattr(NativeController, name, _scalar_property(name, scalars[kind]))
        elif kind in ("A", "U"):
            setattr(NativeController, name, _array_property(name))
