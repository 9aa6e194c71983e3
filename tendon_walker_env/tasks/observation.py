"""The observation of ``TendonWalker-v0``: its layout, its bounds, and how it is read from the
controller (the env's docstring, "Observation Space", is the spec).

:func:`observation_structure` names each block and its slice; :func:`observation_bounds`
gives the physical bounds the observation is clipped to; :class:`Observer` reads the
observation from a simulation's controller, through one gather from the compiled
controller's state buffer where there is one (the same numbers as the Python path, bit for
bit, at a third of the cost).  Only what the robot's sensors and controller know is read,
never the true state.
"""

from __future__ import annotations

import math

import numpy as np

from tendon_walker_env.sim.sensors import CONTACT_SWITCHES
from tendon_walker_env.sim.simulation import Simulation

MAX_RATE_RADPS = 100.0
"""Bound of the angular-rate observations [rad/s]; a walking joint stays far below it."""
MAX_SPEED_SQRTGL = 5.0
"""Bound of the forward-speed observation [sqrt(g L)]: ten times the walk-run transition."""
MAX_TARGET_ACCEL_MPS2 = 1.2
"""Bound of the target-acceleration observation [m/s^2]: the task's largest."""

BLOCKS = (
    ("joint_angles", 6),
    ("joint_velocities", 6),
    ("trunk_pitch", 1),
    ("trunk_pitch_rate", 1),
    ("forward_speed", 1),
    ("hip_height", 1),
    ("phase_sin_cos", 2),
    ("stance_side", 1),
    ("target_speed", 1),
    ("target_accel", 1),
    ("joint_references", 6),
    ("tracking_errors", 6),
    ("foot_switches", len(CONTACT_SWITCHES)),
    ("nominal_command", None),  # one per actuator
)
"""(block, size) in order; the nominal command has one element per actuator."""

_STATE_SOURCES = {
    "joint_angles": "q_meas",
    "joint_velocities": "qd_meas",
    "trunk_pitch": "trunk_pitch_rad",
    "trunk_pitch_rate": "trunk_pitch_rate_radps",
    "forward_speed": "forward_speed_mps",
    "phase_sin_cos": "phase",  # overwritten by sin, cos after the gather
    "stance_side": "stance_side",
    "target_speed": "target_speed_mps",
    "target_accel": "target_accel_mps2",
    "joint_references": "q_ref",
    "tracking_errors": "tracking_error_rad",
    "foot_switches": "sensor_contact",
    "nominal_command": "command",
}
"""Observation block -> the compiled controller's state field it is read from (the hip
height is the boom's z reading, from the sensors' position)."""


def observation_structure(n_actuators: int) -> dict[str, slice]:
    """Each block's slice of the observation (:data:`BLOCKS`) for ``n_actuators``."""
    structure, start = {}, 0
    for name, size in BLOCKS:
        width = n_actuators if size is None else size
        structure[name] = slice(start, start + width)
        start += width
    return structure


def observation_bounds(
    structure: dict[str, slice],
    *,
    leg_length_m: float,
    speed_unit_mps: float,
    speed_max_mps: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Physical (low, high) bounds of every block: angles within +-pi, rates within
    :data:`MAX_RATE_RADPS`, the speed within :data:`MAX_SPEED_SQRTGL` sqrt(g L), the hip
    height in [0, 2 L], the target speed in [0, ``speed_max_mps``], the command in [-1, 1]."""
    bounds: dict[str, float | tuple[float, float]] = {
        "joint_angles": math.pi,
        "joint_velocities": MAX_RATE_RADPS,
        "trunk_pitch": math.pi,
        "trunk_pitch_rate": MAX_RATE_RADPS,
        "forward_speed": MAX_SPEED_SQRTGL * speed_unit_mps,
        "hip_height": (0.0, 2.0 * leg_length_m),
        "phase_sin_cos": 1.0,
        "stance_side": 1.0,
        "target_speed": (0.0, speed_max_mps),
        "target_accel": MAX_TARGET_ACCEL_MPS2,
        "joint_references": math.pi,
        "tracking_errors": 2.0 * math.pi,
        "foot_switches": (0.0, 1.0),
        "nominal_command": 1.0,
    }
    size = max(s.stop for s in structure.values())
    low, high = np.empty(size), np.empty(size)
    for name, block in structure.items():
        bound = bounds[name]
        low[block], high[block] = bound if isinstance(bound, tuple) else (-bound, bound)
    return low, high


class Observer:
    """Reads the observation of ``simulation``'s controller (a new array each call).

    Args:
        simulation: The env's simulation.
        structure: :func:`observation_structure` of its actuators.
        low, high: :func:`observation_bounds`.
    """

    def __init__(
        self,
        simulation: Simulation,
        structure: dict[str, slice],
        low: np.ndarray,
        high: np.ndarray,
    ) -> None:
        self._simulation = simulation
        self.structure = structure
        self._low, self._high = low, high
        self._actuator_limit = simulation.actuator_limit
        self._root_z_offset_m = simulation.root_z_offset_m
        self._phase_sin = structure["phase_sin_cos"].start
        self._gather = self._gather_plan()

    def _gather_plan(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """For the compiled controller: observation = state[index] / divisor + offset, as
        (state, index, divisor, offset), ``state`` the controller's ``state_buffer``.

        Every observation element but the phase's sine and cosine is an affine function of
        one entry of the controller's state buffer.  ``None`` for the Python controller.
        """
        native = self._simulation.native_controller
        if native is None:
            return None
        fields = native.state_fields
        size = self._low.shape[0]
        index, divisor, offset = np.zeros(size, dtype=np.intp), np.ones(size), np.zeros(size)
        for name, block in self.structure.items():
            if name == "hip_height":  # the boom's z reading, from the trunk's body position
                index[block] = fields["sensor_q"][0] + 1
                offset[block] = self._root_z_offset_m
                continue
            start = fields[_STATE_SOURCES[name]][0]
            index[block] = np.arange(start, start + block.stop - block.start)
        block = self.structure["stance_side"]
        divisor[block], offset[block] = 0.5, -1.0  # side 0 (left) -> -1, 1 (right) -> +1
        divisor[self.structure["nominal_command"]] = self._actuator_limit
        return native.state_buffer, index, divisor, offset

    def observe(self) -> np.ndarray:
        """The observation now, clipped to the bounds."""
        if self._gather is None:
            return self.observe_python()
        state, index, divisor, offset = self._gather
        obs = state.take(index)
        np.divide(obs, divisor, out=obs)
        np.add(obs, offset, out=obs)
        phase = 2.0 * math.pi * obs[self._phase_sin]  # the gather put the phase in both
        obs[self._phase_sin] = math.sin(phase)
        obs[self._phase_sin + 1] = math.cos(phase)
        np.maximum(obs, self._low, out=obs)
        return np.minimum(obs, self._high, out=obs)

    def observe_python(self) -> np.ndarray:
        """The observation read attribute by attribute (any controller)."""
        ctrl = self._simulation.controller
        s = ctrl.sensors
        phase = 2.0 * math.pi * float(ctrl.phase)
        obs = np.empty(self._low.shape[0])
        block = self.structure
        obs[block["joint_angles"]] = ctrl.q_meas
        obs[block["joint_velocities"]] = ctrl.qd_meas
        obs[block["trunk_pitch"].start : block["target_accel"].stop] = (
            ctrl.trunk_pitch_rad,
            ctrl.trunk_pitch_rate_radps,
            ctrl.forward_speed_mps,
            float(s.q[1]) + self._root_z_offset_m,
            math.sin(phase),
            math.cos(phase),
            1.0 if ctrl.stance_side == 1 else -1.0,
            ctrl.target_speed_mps,
            ctrl.target_accel_mps2,
        )
        obs[block["joint_references"]] = ctrl.q_ref
        obs[block["tracking_errors"]] = ctrl.tracking_error_rad
        obs[block["foot_switches"]] = s.contact
        np.divide(ctrl.command, self._actuator_limit, out=obs[block["nominal_command"]])
        return np.clip(obs, self._low, self._high, out=obs)
