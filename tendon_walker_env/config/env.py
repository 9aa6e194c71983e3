"""``EnvConfig``: every keyword of ``gymnasium.make("TendonWalker-v0", ...)`` but
``render_mode``, frozen and checked, which builds the walker, gait, sensor and controller
configs; the keywords' text parsers and their markdown table (:func:`env_arguments_table`).
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tendon_walker_env._validate import (
    check_choice,
    check_int_range,
    check_positive,
    check_range,
)
from tendon_walker_env.analysis import scaling
from tendon_walker_env.config.walk import (
    ACTUATIONS,
    CONTROLLER_BACKENDS,
    HEALTHY_HEIGHT_FRACTION,
    HEALTHY_PITCH_RANGE_RAD,
    MASS_RANGE_KG,
    PRE_PUSH_OFF_GAINS,
    PRE_PUSH_OFF_GAIT,
    ControllerConfig,
    GaitConfig,
    ResolvedGait,
    SensorConfig,
    WalkerConfig,
)

RENDER_MODES = ("human", "rgb_array", "depth_array", "rgbd_tuple")
"""Allowed ``render_mode`` values of the env (a keyword beside ``EnvConfig``'s fields)."""

_RENDER_MODE_DOC = (
    f"{', '.join(repr(m) for m in RENDER_MODES)} or None; 'rgb_array' renders headless with "
    "MUJOCO_GL=egl"
)
_BOOL_FIELDS = (
    "tendons",
    "gait_actions",
    "ideal_sensors",
    "delay_compensation",
    "pre_push_off",
    "terminate_when_unhealthy",
)
_REWARD_WEIGHTS = (
    "tracking_reward_weight",
    "speed_reward_weight",
    "cost_of_transport_reward_weight",
    "recovery_reward_weight",
    "healthy_reward",
)
_REWARD_WEIGHT_MAX = 1e3
_PITCH_LIMIT_RAD = math.pi / 2


def _field(default: object, doc: str) -> Any:
    return dataclasses.field(default=default, metadata={"doc": doc})


@dataclass(frozen=True, kw_only=True)
class EnvConfig:
    """Every keyword of ``gymnasium.make("TendonWalker-v0", ...)`` but ``render_mode``.

    Each default is written once: here, or (for a keyword that is a field of another config)
    taken from that config's class; each field's meaning, unit and allowed range are its
    ``metadata["doc"]``, which :func:`env_arguments_table` renders for the env's docstring.
    Bad values (wrong types included: ``mass_kg="30"``, ``healthy_pitch_range_rad=None``)
    raise ``ValueError`` at construction naming the keyword.  The target speeds default to
    ``None``, derived from ``mass_kg`` as ``GaitConfig`` describes; construction checks the
    resolved speeds are a walk for that mass.
    """

    mass_kg: float = _field(
        WalkerConfig.mass_kg,
        "total mass [kg], in [0.1, 500]; the robot scales by dynamic similarity",
    )
    speed_mps: float | None = _field(
        GaitConfig.speed_mps,
        "initial target speed [m/s], > 0; None: the 30 kg walker's 0.8 m/s at the same "
        "Froude number (0.40 m/s at 0.5 kg), moved into given bounds",
    )
    accel_mps2: float = _field(
        GaitConfig.accel_mps2,
        "average acceleration of the ramp after the steady cycles [m/s^2], in [-1.2, 1.2]",
    )
    speed_min_mps: float | None = _field(
        GaitConfig.speed_min_mps,
        "lowest target speed [m/s], > 0; None: 0.5 m/s at 30 kg, same Froude number "
        "elsewhere, lowered to speed_mps if that is below",
    )
    speed_max_mps: float | None = _field(
        GaitConfig.speed_max_mps,
        "highest target speed [m/s], >= speed_min_mps; None: 1.0 m/s at 30 kg, same Froude "
        "number elsewhere, raised to speed_mps if that is above; every speed a walk "
        "(Froude <= 0.5)",
    )
    steady_cycles: int = _field(
        GaitConfig.steady_cycles,
        "walking cycles at speed_mps before the ramp, an integer in [0, 1000]",
    )
    speed_profile: str = _field(
        GaitConfig.speed_profile,
        "'alternating' (ramps at +-abs(accel_mps2) between speed_min_mps and speed_max_mps, "
        "hold_cycles steady cycles between, the first in accel_mps2's direction), 'random' "
        "(the same, each ramp's magnitude uniform in [0.25, 1] x abs(accel_mps2), drawn from "
        "the reset seed), 'levels' (ramps at such magnitudes between speeds drawn among "
        "speed_levels levels evenly over [speed_min_mps, speed_max_mps], each held "
        "hold_cycles cycles) or 'single' (one ramp to a bound, then hold)",
    )
    speed_levels: int = _field(
        GaitConfig.speed_levels,
        "speed levels of the 'levels' profile, an integer in [2, 100] (4 over 0.6-0.9 m/s: "
        "the paper's Fig. 5 speeds)",
    )
    hold_cycles: int = _field(
        GaitConfig.hold_cycles,
        "walking cycles held at a bound (or level) between ramps ('alternating', 'random', "
        "'levels'), an integer in [1, 1000]",
    )
    tendons: bool = _field(WalkerConfig.tendons, "elastic strings on (True) or off (False)")
    tendon_stiffness_scale: float = _field(
        WalkerConfig.tendon_stiffness_scale,
        "multiplier on every string's stiffness [-], in [0, 10]",
    )
    actuation: str = _field(
        WalkerConfig.actuation,
        "'proximal' (cables from motors on the trunk) or 'direct' (joint motors)",
    )
    residual_scale: float = _field(
        0.2, "residual range as a fraction of each actuator's limit [-], in [0, 2]"
    )
    gait_actions: bool = _field(
        False,
        "append the gait actions (step duration, foot placement, trunk lean; see Action "
        "Space) to the actuator residuals (True) or not",
    )
    tracking_reward_weight: float = _field(
        1.0, "weight of the joint-tracking term, a reward in [0, weight] [-], in [0, 1000]"
    )
    speed_reward_weight: float = _field(
        1.0, "weight of the speed-tracking term, a reward in [0, weight] [-], in [0, 1000]"
    )
    cost_of_transport_reward_weight: float = _field(
        1.0, "weight of the cost-of-transport term (eq. 5), in [0, weight] [-], in [0, 1000]"
    )
    recovery_reward_weight: float = _field(
        1.0,
        "weight of the last completed cycle's recovery ratio, credited every step [-], "
        "in [0, 1000]",
    )
    healthy_reward: float = _field(1.0, "alive reward per step [-], in [0, 1000]")
    tracking_scale_rad: float = _field(
        0.1, "joint tracking error at which its term falls to 1/e of its weight [rad], > 0"
    )
    speed_scale: float = _field(
        0.1,
        "windowed speed error at which the speed term falls to half its weight and the "
        "efficiency gate to 1/e [sqrt(g L)], > 0",
    )
    cost_of_transport_scale: float = _field(
        1.0, "cost of transport at which its term falls to 1/e of its gated weight [-], > 0"
    )
    speed_window_s: float | None = _field(
        None,
        "time constant of the moving averages of the speed error and of the distances walked "
        "and commanded that the reward sees [s], in (0, 10]; None: "
        "2 sqrt(L/g) (0.55 s at 30 kg, about one walking step)",
    )
    cost_of_transport_window_s: float = _field(
        0.0,
        "time constant of the moving average of the actuators' positive work in the "
        "rewarded cost of transport [s], in [0, 10]; 0: each step's own work",
    )
    nominal_speed_factor: float = _field(
        1.0,
        "the nominal controller is commanded this multiple of the task's target-speed "
        "profile (speeds and accelerations) [-], in [0.25, 1.5]; 1: the task itself. A "
        "diagnostic of the reward: the observation and the controller see the command, "
        "the reward the task",
    )
    control_period_s: float | None = _field(
        None,
        "policy period [s], in (0, 0.2], rounded to whole controller ticks; None: 10 "
        "physics steps (20 ms at 30 kg)",
    )
    ideal_sensors: bool = _field(
        SensorConfig.ideal,
        "the controller and the observation see the true state (True) or the sensors",
    )
    sensor_latency_s: float | None = _field(
        SensorConfig.latency_s,
        "sensor latency [s], in [0, 0.05]; None: one controller tick (2 ms at 30 kg)",
    )
    delay_compensation: bool = _field(
        ControllerConfig.delay_compensation,
        "the controller predicts the present state from its delayed readings through its own "
        "model of the robot and the commands it sent (True) or acts on the delayed readings; "
        "needs ideal_sensors=False",
    )
    pre_push_off: bool = _field(
        False,
        "the nominal controller pushes the body up and forward with the stance leg just "
        "before the swing heel strikes, with the gains and trunk lean that walk with it (True: "
        "config.PRE_PUSH_OFF_GAINS and PRE_PUSH_OFF_GAIT; a faster top speed, 1.31 against "
        "0.99 m/s at 30 kg, and +-1.2 m/s^2 ramps tracked) or not",
    )
    compensated_latency_s: float | None = _field(
        SensorConfig.compensated_latency_s,
        "the latency delay_compensation predicts over [s], in [0, 0.05]; None: "
        "sensor_latency_s. On hardware (readings late already): sensor_latency_s=0 and the "
        "robot's measured latency here",
    )
    sensor_noise_scale: float = _field(1.0, "multiplier on every sensor noise [-], in [0, 10]")
    domain_randomization: float = _field(
        0.0,
        "fraction f [-], in [0, 0.5]: each reset scales floor friction, string stiffness "
        "and trunk mass by factors uniform in [1-f, 1+f]",
    )
    reset_noise_scale: float = _field(1.0, "multiplier on the initial-state noise [-], in [0, 10]")
    push_impulse: float = _field(
        0.0,
        "largest impulse of the random horizontal pushes on the trunk [m sqrt(g L)], in [0, 1]: "
        "about one every 4 s, 20 ms long, forward or backward, impulse uniform in [0, "
        "push_impulse] (envs/pushes.py); 0: no pushes",
    )
    terminate_when_unhealthy: bool = _field(True, "end the episode at a fall")
    healthy_height_fraction: float = _field(
        HEALTHY_HEIGHT_FRACTION, "fall threshold on the hip height [leg lengths], in [0, 1]"
    )
    healthy_pitch_range_rad: tuple[float, float] = _field(
        HEALTHY_PITCH_RANGE_RAD,
        "fall thresholds (low, high) on the trunk pitch [rad], -pi/2 <= low < 0 < high <= pi/2",
    )
    width: int = _field(480, "render width [px], an integer in [1, 4096]")
    height: int = _field(480, "render height [px], an integer in [1, 4096]")
    controller_backend: str = _field(
        ControllerConfig.backend,
        "'native' (compiled), 'python' (the reference, same numbers, about 5x slower env) "
        "or 'auto' (native if built, else python with a warning)",
    )

    def __post_init__(self) -> None:
        check_range("mass_kg", self.mass_kg, *MASS_RANGE_KG)
        for name in _BOOL_FIELDS:
            value = getattr(self, name)
            if not isinstance(value, bool):
                raise ValueError(f"{name}={value!r} is not allowed; expected True or False")
        check_range("tendon_stiffness_scale", self.tendon_stiffness_scale, 0.0, 10.0)
        check_choice("actuation", self.actuation, ACTUATIONS)
        check_range("residual_scale", self.residual_scale, 0.0, 2.0)
        for name in _REWARD_WEIGHTS:
            check_range(name, getattr(self, name), 0.0, _REWARD_WEIGHT_MAX)
        check_positive("tracking_scale_rad", self.tracking_scale_rad)
        check_positive("speed_scale", self.speed_scale)
        check_positive("cost_of_transport_scale", self.cost_of_transport_scale)
        if self.speed_window_s is not None:
            check_range("speed_window_s", self.speed_window_s, 0.0, 10.0, low_inclusive=False)
        check_range("cost_of_transport_window_s", self.cost_of_transport_window_s, 0.0, 10.0)
        check_range("nominal_speed_factor", self.nominal_speed_factor, 0.25, 1.5)
        if self.control_period_s is not None:
            check_range("control_period_s", self.control_period_s, 0.0, 0.2, low_inclusive=False)
        if self.sensor_latency_s is not None:
            check_range("sensor_latency_s", self.sensor_latency_s, 0.0, 0.05)
        if self.compensated_latency_s is not None:
            check_range("compensated_latency_s", self.compensated_latency_s, 0.0, 0.05)
        if self.delay_compensation and self.ideal_sensors:
            raise ValueError(
                "delay_compensation=True is not allowed with ideal_sensors=True: ideal sensors "
                "have no latency to compensate"
            )
        check_range("sensor_noise_scale", self.sensor_noise_scale, 0.0, 10.0)
        check_range("domain_randomization", self.domain_randomization, 0.0, 0.5)
        check_range("push_impulse", self.push_impulse, 0.0, 1.0)
        check_range("reset_noise_scale", self.reset_noise_scale, 0.0, 10.0)
        check_range("healthy_height_fraction", self.healthy_height_fraction, 0.0, 1.0)
        object.__setattr__(self, "healthy_pitch_range_rad", self._pitch_range())
        check_int_range("width", self.width, 1, 4096)
        check_int_range("height", self.height, 1, 4096)
        check_choice("controller_backend", self.controller_backend, CONTROLLER_BACKENDS)
        leg = scaling.leg_length_m(self.mass_kg)
        self.commanded_gait(leg, scaling.STANDARD_GRAVITY_MPS2)

    def _pitch_range(self) -> tuple[float, float]:
        value = self.healthy_pitch_range_rad
        if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
            length = None
        else:
            length = len(value)
        if length != 2:
            raise ValueError(
                f"healthy_pitch_range_rad={value!r} is not allowed; expected a (low, high) "
                f"pair of finite reals [rad] with -pi/2 <= low < 0 < high <= pi/2"
            )
        low = check_range(
            "healthy_pitch_range_rad[0]", value[0], -_PITCH_LIMIT_RAD, 0.0, high_inclusive=False
        )
        high = check_range(
            "healthy_pitch_range_rad[1]", value[1], 0.0, _PITCH_LIMIT_RAD, low_inclusive=False
        )
        return (low, high)

    @classmethod
    def from_kwargs(cls, kwargs: dict[str, Any]) -> EnvConfig:
        """The config of ``kwargs``; an unknown keyword raises ``ValueError`` listing the known."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(kwargs) - known)
        if unknown:
            raise ValueError(
                f"unknown keyword argument(s) {', '.join(unknown)} for TendonWalker-v0; "
                f"allowed: {', '.join(sorted(known))}, render_mode"
            )
        return cls(**kwargs)

    @classmethod
    def from_strings(cls, pairs: dict[str, str]) -> EnvConfig:
        """The config of ``{"keyword": "text"}`` pairs, as typed on a command line.

        Each text is converted by its field's type: a float (``"0.7"``, ``"1e-3"``), an
        integer (``"2"``), a bool (``"true"``/``"false"``/``"1"``/``"0"``), a string, ``"none"``
        for a field that may be None, and ``"low,high"`` for ``healthy_pitch_range_rad``.
        Nothing is evaluated.  An unknown keyword or a text that does not convert raises
        ``ValueError`` naming the keyword and the expected type; the values are then
        checked as by the constructor.
        """
        hints = typing.get_type_hints(cls)
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(pairs) - known)
        if unknown:
            raise ValueError(
                f"unknown keyword(s) {', '.join(unknown)} for TendonWalker-v0; "
                f"allowed: {', '.join(sorted(known))}"
            )
        values: dict[str, Any] = {}  # each parsed by its field's type
        for key, text in pairs.items():
            parse, expected = _STRING_PARSERS[hints[key]]
            try:
                values[key] = parse(text.strip())
            except (ValueError, AttributeError):
                raise ValueError(f"{key}={text!r} is not allowed; expected {expected}") from None
        return cls(**values)

    def walker(self) -> WalkerConfig:
        """The robot these keywords describe."""
        return WalkerConfig(
            mass_kg=self.mass_kg,
            tendons=self.tendons,
            tendon_stiffness_scale=self.tendon_stiffness_scale,
            actuation=self.actuation,
        )

    def gait(self) -> GaitConfig:
        """The target-speed profile (speeds left None, for the controller to derive), with
        ``PRE_PUSH_OFF_GAIT`` (the trunk's target lean) when ``pre_push_off``."""
        gait: Mapping[str, Any] = PRE_PUSH_OFF_GAIT if self.pre_push_off else {}
        return GaitConfig(
            **gait,
            speed_mps=self.speed_mps,
            accel_mps2=self.accel_mps2,
            speed_min_mps=self.speed_min_mps,
            speed_max_mps=self.speed_max_mps,
            steady_cycles=self.steady_cycles,
            speed_profile=self.speed_profile,
            speed_levels=self.speed_levels,
            hold_cycles=self.hold_cycles,
        )

    def commanded_gait(self, leg_length_m: float, gravity_mps2: float) -> ResolvedGait:
        """The profile the nominal controller is commanded: :meth:`gait` resolved for a leg
        of ``leg_length_m`` [m] under ``gravity_mps2`` [m/s^2], its speeds and acceleration
        times ``nominal_speed_factor`` (the same profile at 1).  ``ValueError`` names the
        field a factor pushes out of its range."""
        task = self.gait().resolved(leg_length_m, gravity_mps2)
        factor = self.nominal_speed_factor
        if factor == 1.0:
            return task
        try:
            commanded = dataclasses.replace(
                task,
                speed_mps=task.speed_mps * factor,
                speed_min_mps=task.speed_min_mps * factor,
                speed_max_mps=task.speed_max_mps * factor,
                accel_mps2=task.accel_mps2 * factor,
            )
            return commanded.resolved(leg_length_m, gravity_mps2)
        except ValueError as error:
            raise ValueError(f"nominal_speed_factor={factor!r} is not allowed: {error}") from None

    def sensors(self) -> SensorConfig:
        """The measurement system: ``SensorConfig``'s noise levels x ``sensor_noise_scale``."""
        base = SensorConfig()
        return SensorConfig(
            ideal=self.ideal_sensors,
            latency_s=self.sensor_latency_s,
            compensated_latency_s=self.compensated_latency_s,
            angle_noise_std_rad=base.angle_noise_std_rad * self.sensor_noise_scale,
            position_noise_std_m=base.position_noise_std_m * self.sensor_noise_scale,
            gyro_noise_std_radps=base.gyro_noise_std_radps * self.sensor_noise_scale,
        )

    def controller(self) -> ControllerConfig:
        """The nominal controller: default gains (with ``PRE_PUSH_OFF_GAINS`` when
        ``pre_push_off``; its gait part is in :meth:`gait`), ``delay_compensation``,
        ``controller_backend``."""
        gains: Mapping[str, Any] = PRE_PUSH_OFF_GAINS if self.pre_push_off else {}
        return ControllerConfig(
            **gains, delay_compensation=self.delay_compensation, backend=self.controller_backend
        )


def _parse_float(text: str) -> float:
    return float(text)


def _parse_optional_float(text: str) -> float | None:
    return None if text.lower() == "none" else float(text)


def _parse_int(text: str) -> int:
    return int(text)


def _parse_bool(text: str) -> bool:
    words = {"true": True, "1": True, "false": False, "0": False}
    if text.lower() not in words:
        raise ValueError(text)
    return words[text.lower()]


def _parse_pair(text: str) -> tuple[float, float]:
    parts = text.split(",")
    if len(parts) != 2:
        raise ValueError(text)
    return (float(parts[0]), float(parts[1]))


_STRING_PARSERS: dict[object, tuple[Callable[[str], object], str]] = {
    float: (_parse_float, "a real number (e.g. 0.7 or 1e-3)"),
    float | None: (_parse_optional_float, "a real number or none"),
    int: (_parse_int, "an integer"),
    bool: (_parse_bool, "a bool (true, false, 1 or 0)"),
    str: (str, "a string"),
    tuple[float, float]: (_parse_pair, "a pair of real numbers 'low,high' (e.g. -0.8,0.8)"),
}
"""Text-to-value conversion and its description, by ``EnvConfig`` field type."""


def _default_text(value: object) -> str:
    return f'"{value}"' if isinstance(value, str) else repr(value)


def env_arguments_table() -> str:
    """The env's keywords as a markdown table (keyword | default | meaning), from
    ``EnvConfig``'s fields and their docs, then ``render_mode``; for the env's docstring."""
    lines = ["| keyword | default | meaning |", "|---|---|---|"]
    for f in dataclasses.fields(EnvConfig):
        lines.append(f"| ``{f.name}`` | {_default_text(f.default)} | {f.metadata['doc']} |")
    lines.append(f"| ``render_mode`` | None | {_RENDER_MODE_DOC} |")
    return "\n".join(lines)
