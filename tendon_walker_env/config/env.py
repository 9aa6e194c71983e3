"""``EnvConfig``: what ``gymnasium.make("TendonWalker-v0", ...)`` builds, as frozen, checked
sections, and the one function that turns keywords into it (:func:`apply_overrides`).

The sections (each a frozen dataclass; its fields' ``metadata["doc"]`` is the spec):

- ``task`` (:class:`TaskConfig`): the command, the target-speed profile;
- ``walker`` (:class:`EnvWalkerConfig`): the robot (mass, strings, actuation);
- ``sensors`` (:class:`EnvSensorConfig`): the measurement system;
- ``controller`` (:class:`EnvControllerConfig`): the nominal controller and the residual
  action on top of it;
- ``reward`` (:class:`RewardConfig`): weights and scales keyed by term, and the windows;
- ``randomization`` (:class:`RandomizationConfig`): what varies from episode to episode;
- ``termination`` (:class:`TerminationConfig`): what ends an episode;
- ``render`` (:class:`RenderConfig`).

Every field is also a *flat keyword* (``mass_kg=30``, ``sensor_latency_s=0.01``), named by
the field's ``metadata["keyword"]`` (its own name unless that would be ambiguous); the flat
keywords are the env's public arguments and what run directories record.  Reward weights
and scales are keyed by term name: ``<term>_reward_weight`` and ``<term>_reward_scale``
set ``reward.weights[<term>]`` and ``reward.scales[<term>]``; the terms and their defaults
are registered in ``tasks.reward_terms`` (a term a weight or scale names is checked there,
when the env builds its reward).  Older spellings (:data:`KEYWORD_ALIASES`) are accepted
and mean the same.  A whole section can be given too, as an instance or as a mapping of
its fields (``reward={"speed_window_s": 1.0}``).

:func:`apply_overrides` is the only place an unknown keyword is refused; its error lists
the allowed ones.  :func:`env_arguments_table` renders the keywords for the env's
docstring; :func:`keyword_types` gives each keyword's annotated type.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tendon_walker_env._validate import (
    check_choice,
    check_finite,
    check_int_range,
    check_positive,
    check_range,
    short_repr,
)
from tendon_walker_env.analysis import scaling
from tendon_walker_env.config.walk import (
    ACTUATIONS,
    CONTROLLER_BACKENDS,
    HEALTHY_HEIGHT_FRACTION,
    HEALTHY_PITCH_RANGE_RAD,
    PRE_PUSH_OFF_GAINS,
    PRE_PUSH_OFF_GAIT,
    STRING_NAMES,
    ControllerConfig,
    GaitConfig,
    ResolvedGait,
    SensorConfig,
    WalkerConfig,
)

COMMAND_PROFILES = ("alternating", "levels", "random", "steady")
"""Allowed ``TaskConfig.command_profiles`` entries: the profiles a command drawn per episode
takes ('steady': one speed held, the 'single' profile at zero acceleration)."""

WALK_FLAGS: dict[str, str] = {
    "mass_kg": "--mass",
    "speed_mps": "--speed",
    "speed_min_mps": "--speed-min",
    "speed_max_mps": "--speed-max",
    "accel_mps2": "--accel",
    "steady_cycles": "--steady-cycles",
}
"""Env keyword -> the command-line flag that sets it, in every script that has one: the one
map between flags and keywords (error messages rename a keyword to its flag with it)."""

RENDER_MODES = ("human", "rgb_array", "depth_array", "rgbd_tuple")
"""Allowed ``render_mode`` values of the env (a keyword beside ``EnvConfig``'s fields)."""

_RENDER_MODE_DOC = (
    f"{', '.join(repr(m) for m in RENDER_MODES)} or None; 'rgb_array' renders headless with "
    "MUJOCO_GL=egl"
)
REWARD_TERM_DEFAULTS: dict[str, tuple[float, float]] = {}
"""Registered reward term -> its default (weight, scale), in registration order; filled by
``tasks.reward_terms.register_reward_term`` (importing ``tendon_walker_env.tasks``
registers the built-in terms).  :class:`RewardConfig` fills every term it does not name
from here, so that two configs of the same reward compare equal and a run directory records
every weight."""
REWARD_WEIGHT_MAX = 1e3
"""Largest reward weight a term accepts."""
_PITCH_LIMIT_RAD = math.pi / 2
_TERM_NAME = re.compile(r"[a-z][a-z0-9_]*")


def _field(default: object, doc: str, keyword: str | None = None) -> Any:
    metadata = {"doc": doc} if keyword is None else {"doc": doc, "keyword": keyword}
    return dataclasses.field(default=default, metadata=metadata)


def _dict_field(doc: str) -> Any:
    return dataclasses.field(default_factory=dict, metadata={"doc": doc})


def _check_bool(name: str, value: object) -> None:
    if not isinstance(value, bool):
        raise ValueError(f"{name}={value!r} is not allowed; expected True or False")


# --------------------------------------------------------------------------- sections
@dataclass(frozen=True, kw_only=True)
class TaskConfig:
    """The command: the target-speed profile the walker is asked to follow (speeds left
    None follow the mass by dynamic similarity, as ``GaitConfig`` describes)."""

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
    command_profiles: tuple[str, ...] = _field(
        (),
        "the command envelope: each reset draws the episode's command, its profile uniform "
        "among these (of 'alternating', 'levels', 'random', 'steady'), its initial speed in "
        "[speed_min_mps, speed_max_mps] and its ramps' accelerations up to abs(accel_mps2) "
        "(tasks.command.Command.draw); (): every episode walks the profile above",
    )

    def gait(self, pre_push_off: bool = False) -> GaitConfig:
        """The target-speed profile as a ``GaitConfig`` (speeds left None), with
        ``PRE_PUSH_OFF_GAIT`` (the trunk's target lean) when ``pre_push_off``."""
        gait: Mapping[str, Any] = PRE_PUSH_OFF_GAIT if pre_push_off else {}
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

    def __post_init__(self) -> None:
        self.gait()  # GaitConfig checks every field, naming it
        profiles = self.command_profiles
        if isinstance(profiles, str) or not isinstance(profiles, Sequence):
            raise ValueError(
                f"command_profiles={profiles!r} is not allowed; expected a list of "
                f"{', '.join(repr(p) for p in COMMAND_PROFILES)}, or () for none"
            )
        for name in profiles:
            check_choice("command_profiles", name, COMMAND_PROFILES)
        if len(set(profiles)) != len(profiles):
            raise ValueError(f"command_profiles={list(profiles)!r} names a profile twice")
        object.__setattr__(self, "command_profiles", tuple(profiles))


@dataclass(frozen=True, kw_only=True)
class EnvWalkerConfig:
    """The robot: its mass (it scales by dynamic similarity), its strings, its actuation."""

    mass_kg: float = _field(
        WalkerConfig.mass_kg,
        "total mass [kg], in [0.1, 500]; the robot scales by dynamic similarity",
    )
    strings: bool = _field(WalkerConfig.strings, "elastic strings on (True) or off (False)")
    string_stiffness_scale: float = _field(
        WalkerConfig.string_stiffness_scale,
        "multiplier on every string's stiffness [-], in [0, 10]",
    )
    achilles_stiffness_mg_per_l: float | None = _field(
        WalkerConfig.achilles_stiffness_mg_per_l,
        "the Achilles string's stiffness [m g / L], in [0, 1000]; None: the nominal 60",
    )
    knee_spring_stiffness_mg_per_l: float | None = _field(
        WalkerConfig.knee_spring_stiffness_mg_per_l,
        "the knee string's stiffness [m g / L], in [0, 1000]; None: the nominal 25",
    )
    hip_spring_stiffness_mg_per_l: float | None = _field(
        WalkerConfig.hip_spring_stiffness_mg_per_l,
        "the hip string's stiffness [m g / L], in [0, 1000]; None: the nominal 10",
    )
    achilles_slack_l: float | None = _field(
        WalkerConfig.achilles_slack_l,
        "the Achilles string's slack length minus its length in the neutral pose [L], in "
        "[-0.05, 0.2] (negative: pretensioned); None: the nominal 0",
    )
    knee_spring_slack_l: float | None = _field(
        WalkerConfig.knee_spring_slack_l,
        "the knee string's slack length minus its neutral length [L], in [-0.05, 0.2]; None: "
        "the nominal 0.004",
    )
    hip_spring_slack_l: float | None = _field(
        WalkerConfig.hip_spring_slack_l,
        "the hip string's slack length minus its neutral length [L], in [-0.05, 0.2]; None: "
        "the nominal 0",
    )
    actuation: str = _field(
        WalkerConfig.actuation,
        "'proximal' (cables from motors on the trunk) or 'direct' (joint motors)",
    )

    def __post_init__(self) -> None:
        check_choice("actuation", self.actuation, ACTUATIONS)
        _check_bool("strings", self.strings)
        self.walker_config()  # WalkerConfig checks every other field, naming it

    def walker_config(self) -> WalkerConfig:
        """The robot as the simulation builds it (its strings' design included)."""
        design = {
            f"{string}_{part}": getattr(self, f"{string}_{part}")
            for string in STRING_NAMES
            for part in ("stiffness_mg_per_l", "slack_l")
        }
        return WalkerConfig(
            mass_kg=self.mass_kg,
            strings=self.strings,
            string_stiffness_scale=self.string_stiffness_scale,
            actuation=self.actuation,
            **design,
        )


@dataclass(frozen=True, kw_only=True)
class EnvSensorConfig:
    """The measurement system the controller and the observation see."""

    ideal: bool = _field(
        SensorConfig.ideal,
        "the controller and the observation see the true state (True) or the sensors",
        keyword="ideal_sensors",
    )
    latency_s: float | None = _field(
        SensorConfig.latency_s,
        "sensor latency [s], in [0, 0.05]; None: one controller tick (2 ms at 30 kg)",
        keyword="sensor_latency_s",
    )
    compensated_latency_s: float | None = _field(
        SensorConfig.compensated_latency_s,
        "the latency delay_compensation predicts over [s], in [0, 0.05]; None: "
        "sensor_latency_s. On hardware (readings late already): sensor_latency_s=0 and the "
        "robot's measured latency here",
    )
    latency_jitter_ticks: int = _field(
        SensorConfig.latency_jitter_ticks,
        "how many control ticks each reading's latency varies by, drawn per reading uniform "
        "in [-n, n] around sensor_latency_s [ticks], in [0, 3]; 0: a fixed latency",
        keyword="sensor_latency_jitter_ticks",
    )
    noise_scale: float = _field(
        1.0, "multiplier on every sensor noise [-], in [0, 10]", keyword="sensor_noise_scale"
    )

    def __post_init__(self) -> None:
        _check_bool("ideal_sensors", self.ideal)
        if self.latency_s is not None:
            check_range("sensor_latency_s", self.latency_s, 0.0, 0.05)
        if self.compensated_latency_s is not None:
            check_range("compensated_latency_s", self.compensated_latency_s, 0.0, 0.05)
        check_int_range("sensor_latency_jitter_ticks", self.latency_jitter_ticks, 0, 3)
        if self.ideal and self.latency_jitter_ticks:
            raise ValueError(
                f"sensor_latency_jitter_ticks={self.latency_jitter_ticks} is not allowed with "
                "ideal_sensors=True: ideal sensors have no latency to vary; give 0"
            )
        check_range("sensor_noise_scale", self.noise_scale, 0.0, 10.0)

    def sensor_config(self) -> SensorConfig:
        """The sensors: ``SensorConfig``'s noise levels x ``noise_scale``."""
        base = SensorConfig()
        return SensorConfig(
            ideal=self.ideal,
            latency_s=self.latency_s,
            compensated_latency_s=self.compensated_latency_s,
            latency_jitter_ticks=self.latency_jitter_ticks,
            angle_noise_std_rad=base.angle_noise_std_rad * self.noise_scale,
            position_noise_std_m=base.position_noise_std_m * self.noise_scale,
            gyro_noise_std_radps=base.gyro_noise_std_radps * self.noise_scale,
        )


@dataclass(frozen=True, kw_only=True)
class EnvControllerConfig:
    """The nominal controller, and the residual action the policy adds to its commands."""

    backend: str = _field(
        ControllerConfig.backend,
        "'native' (compiled), 'python' (the reference, same numbers, about 5x slower env) "
        "or 'auto' (native if built, else python with a warning)",
        keyword="controller_backend",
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
    capture_step: bool = _field(
        ControllerConfig.capture_step,
        "the nominal controller keeps the swing foot near the capture point of the measured "
        "motion (a longer step after a shove forward, a shorter or backward one after a shove "
        "backward; ControllerConfig.capture_step) (True) or walks the gait's own steps",
    )
    nominal_speed_factor: float = _field(
        1.0,
        "the nominal controller is commanded this multiple of the task's target-speed "
        "profile (speeds and accelerations) [-], in [0.25, 1.5]; 1: the task itself. A "
        "diagnostic of the reward: the observation and the controller see the command, "
        "the reward the task",
    )
    residual_scale: float = _field(
        0.2, "residual range as a fraction of each actuator's limit [-], in [0, 2]"
    )
    gait_actions: bool = _field(
        False,
        "append the gait actions (step duration, foot placement, trunk lean; see Action "
        "Space) to the actuator residuals (True) or not",
    )
    policy_period_s: float | None = _field(
        None,
        "policy period [s], in (0, 0.2], rounded to whole controller ticks; None: 10 "
        "physics steps (20 ms at 30 kg)",
    )

    def __post_init__(self) -> None:
        check_choice("controller_backend", self.backend, CONTROLLER_BACKENDS)
        _check_bool("delay_compensation", self.delay_compensation)
        _check_bool("pre_push_off", self.pre_push_off)
        _check_bool("capture_step", self.capture_step)
        check_range("nominal_speed_factor", self.nominal_speed_factor, 0.25, 1.5)
        check_range("residual_scale", self.residual_scale, 0.0, 2.0)
        _check_bool("gait_actions", self.gait_actions)
        if self.policy_period_s is not None:
            check_range("policy_period_s", self.policy_period_s, 0.0, 0.2, low_inclusive=False)

    def controller_config(self) -> ControllerConfig:
        """The nominal controller: default gains (with ``PRE_PUSH_OFF_GAINS`` when
        ``pre_push_off``; its gait part is in :meth:`TaskConfig.gait`),
        ``delay_compensation``, ``capture_step``, ``backend``."""
        gains: Mapping[str, Any] = PRE_PUSH_OFF_GAINS if self.pre_push_off else {}
        return ControllerConfig(
            **gains,
            delay_compensation=self.delay_compensation,
            capture_step=self.capture_step,
            backend=self.backend,
        )


def _check_term_values(
    what: str, values: object, check: Callable[[str, float], float]
) -> dict[str, float]:
    if not isinstance(values, Mapping):
        raise ValueError(f"reward.{what}={short_repr(values)} is not a mapping of term: value")
    out = {}
    for term, value in values.items():
        if not isinstance(term, str) or not _TERM_NAME.fullmatch(term):
            raise ValueError(
                f"reward.{what}: {term!r} is not a term name (lowercase letters, digits, _)"
            )
        out[term] = check(f"{term}_reward_{what[:-1]}", value)
    return out


@dataclass(frozen=True, kw_only=True)
class RewardConfig:
    """The reward's weights and scales, keyed by term name, and the moving averages it sees.

    Construction fills every registered term (:data:`REWARD_TERM_DEFAULTS`) that
    ``weights`` or ``scales`` does not name with its default; a name that is not registered
    is refused where the env builds its reward (``tasks.reward.WalkReward``)."""

    weights: Mapping[str, float] = _dict_field(
        "weight of each term by name, a reward in [0, weight] [-], each in [0, 1000]; a term "
        "not named: its registered default",
    )
    scales: Mapping[str, float] = _dict_field(
        "scale of each term by name, > 0, in the term's own unit; a term not named: its "
        "registered default",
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

    def __post_init__(self) -> None:
        weights = _check_term_values(
            "weights", self.weights, lambda n, v: check_range(n, v, 0.0, REWARD_WEIGHT_MAX)
        )
        scales = _check_term_values("scales", self.scales, check_positive)
        defaults = REWARD_TERM_DEFAULTS
        weights = {**{t: w for t, (w, _) in defaults.items()}, **weights}
        scales = {**{t: s for t, (_, s) in defaults.items()}, **scales}
        object.__setattr__(self, "weights", weights)
        object.__setattr__(self, "scales", scales)
        if self.speed_window_s is not None:
            check_range("speed_window_s", self.speed_window_s, 0.0, 10.0, low_inclusive=False)
        check_range("cost_of_transport_window_s", self.cost_of_transport_window_s, 0.0, 10.0)


def _check_perturbations(value: object) -> tuple[tuple[str, float], ...]:
    if isinstance(value, Mapping):
        value = tuple(value.items())
    if isinstance(value, str | bytes) or not isinstance(value, Sequence):
        raise ValueError(
            f"perturbations={short_repr(value)} is not allowed; expected a mapping or a "
            "sequence of (name, magnitude) pairs"
        )
    pairs = []
    for item in value:
        if isinstance(item, str | bytes) or not isinstance(item, Sequence) or len(item) != 2:
            raise ValueError(f"perturbations: {short_repr(item)} is not a (name, magnitude) pair")
        name, magnitude = item
        if not isinstance(name, str):
            raise ValueError(f"perturbations: {name!r} is not a perturbation name")
        pairs.append((name, check_finite(f"perturbations[{name!r}]", magnitude)))
    return tuple(pairs)


@dataclass(frozen=True, kw_only=True)
class RandomizationConfig:
    """What differs from episode to episode or from the controller's model: each entry is a
    perturbation of the registry in ``tasks.perturbations``, checked there."""

    domain_randomization: float = _field(
        0.0,
        "fraction f [-], in [0, 0.5]: each reset scales floor friction, string stiffness "
        "and trunk mass by factors uniform in [1-f, 1+f]",
    )
    reset_noise_scale: float = _field(1.0, "multiplier on the initial-state noise [-], in [0, 10]")
    push_impulse_msqrtgl: float = _field(
        0.0,
        "largest impulse of the random horizontal pushes on the trunk [m sqrt(g L)], in [0, 1]: "
        "about one every 4 s, 20 ms long, forward or backward, impulse uniform in [0, "
        "push_impulse_msqrtgl] (the 'random_pushes' perturbation); 0: no pushes",
    )
    perturbations: tuple[tuple[str, float], ...] = _field(
        (),
        "further perturbations of the robot, (name, magnitude) pairs or a mapping, each a "
        "family of tasks.perturbations (the robustness families: payload, slope, pushes, ...) "
        "at that magnitude, applied after every reset; (): none",
    )

    def __post_init__(self) -> None:
        check_range("domain_randomization", self.domain_randomization, 0.0, 0.5)
        check_range("reset_noise_scale", self.reset_noise_scale, 0.0, 10.0)
        check_range("push_impulse_msqrtgl", self.push_impulse_msqrtgl, 0.0, 1.0)
        object.__setattr__(self, "perturbations", _check_perturbations(self.perturbations))


@dataclass(frozen=True, kw_only=True)
class TerminationConfig:
    """What ends an episode early: a fall (the simulation diverging always ends it)."""

    terminate_when_unhealthy: bool = _field(True, "end the episode at a fall")
    healthy_height_fraction: float = _field(
        HEALTHY_HEIGHT_FRACTION, "fall threshold on the hip height [leg lengths], in [0, 1]"
    )
    healthy_pitch_range_rad: tuple[float, float] = _field(
        HEALTHY_PITCH_RANGE_RAD,
        "fall thresholds (low, high) on the trunk pitch [rad], -pi/2 <= low < 0 < high <= pi/2",
    )

    def __post_init__(self) -> None:
        _check_bool("terminate_when_unhealthy", self.terminate_when_unhealthy)
        check_range("healthy_height_fraction", self.healthy_height_fraction, 0.0, 1.0)
        object.__setattr__(self, "healthy_pitch_range_rad", self._pitch_range())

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


@dataclass(frozen=True, kw_only=True)
class RenderConfig:
    """The rendered image's size (``render_mode`` is the env's own keyword)."""

    width: int = _field(480, "render width [px], an integer in [1, 4096]")
    height: int = _field(480, "render height [px], an integer in [1, 4096]")

    def __post_init__(self) -> None:
        check_int_range("width", self.width, 1, 4096)
        check_int_range("height", self.height, 1, 4096)


SECTIONS: dict[str, type] = {
    "task": TaskConfig,
    "walker": EnvWalkerConfig,
    "sensors": EnvSensorConfig,
    "controller": EnvControllerConfig,
    "reward": RewardConfig,
    "randomization": RandomizationConfig,
    "termination": TerminationConfig,
    "render": RenderConfig,
}
"""``EnvConfig``'s sections by name, in order."""


@dataclass(frozen=True, kw_only=True)
class EnvConfig:
    """Everything ``gymnasium.make("TendonWalker-v0", ...)`` builds but ``render_mode``, in
    sections (the module docstring lists them).

    Each default is written once: in a section, or (for a field that mirrors another
    config's) taken from that config's class.  Bad values (wrong types included:
    ``mass_kg="30"``, ``healthy_pitch_range_rad=None``) raise ``ValueError`` at
    construction naming the keyword.  Construction also checks what spans sections: delay
    compensation needs real sensors, and the resolved speeds must be a walk for the mass.
    Build one from keywords with :func:`apply_overrides` (or :meth:`from_kwargs`).
    """

    task: TaskConfig = dataclasses.field(default_factory=TaskConfig)
    walker: EnvWalkerConfig = dataclasses.field(default_factory=EnvWalkerConfig)
    sensors: EnvSensorConfig = dataclasses.field(default_factory=EnvSensorConfig)
    controller: EnvControllerConfig = dataclasses.field(default_factory=EnvControllerConfig)
    reward: RewardConfig = dataclasses.field(default_factory=RewardConfig)
    randomization: RandomizationConfig = dataclasses.field(default_factory=RandomizationConfig)
    termination: TerminationConfig = dataclasses.field(default_factory=TerminationConfig)
    render: RenderConfig = dataclasses.field(default_factory=RenderConfig)

    def __post_init__(self) -> None:
        for name, cls in SECTIONS.items():
            if not isinstance(getattr(self, name), cls):
                raise ValueError(
                    f"{name}={short_repr(getattr(self, name))} is not a {cls.__name__}"
                )
        if self.controller.delay_compensation and self.sensors.ideal:
            raise ValueError(
                "delay_compensation=True is not allowed with ideal_sensors=True: ideal sensors "
                "have no latency to compensate"
            )
        leg = scaling.leg_length_m(self.walker.mass_kg)
        self.commanded_gait(leg, scaling.STANDARD_GRAVITY_MPS2)

    @classmethod
    def from_kwargs(cls, kwargs: Mapping[str, Any]) -> EnvConfig:
        """The config of flat keywords and sections ``kwargs`` over the defaults
        (:func:`apply_overrides`)."""
        return apply_overrides(None, kwargs)

    @classmethod
    def from_strings(cls, pairs: Mapping[str, str]) -> EnvConfig:
        """The config of ``{"keyword": "text"}`` pairs, as typed on a command line.

        Each text is converted by its keyword's type: a float (``"0.7"``, ``"1e-3"``), an
        integer (``"2"``), a bool (``"true"``/``"false"``/``"1"``/``"0"``), a string,
        ``"none"`` for a keyword that may be None, ``"low,high"`` for
        ``healthy_pitch_range_rad`` and ``"name=magnitude,..."`` for ``perturbations``.
        Nothing is evaluated.  An unknown keyword or a text that does not convert raises
        ``ValueError`` naming the keyword and the expected type; the values are then
        checked as by the constructor.
        """
        return apply_overrides(None, parse_keyword_strings(pairs))

    def keywords(self) -> dict[str, Any]:
        """Every flat keyword with its value, in the order of :func:`keyword_fields`, then
        each term's ``<term>_reward_weight`` and ``<term>_reward_scale``;
        ``apply_overrides(None, config.keywords())`` gives ``config`` back."""
        out: dict[str, Any] = {}
        for keyword, (section, field) in _KEYWORD_FIELDS.items():
            out[keyword] = getattr(getattr(self, section), field)
        for kind in ("weights", "scales"):
            for term, value in getattr(self.reward, kind).items():
                out[f"{term}_reward_{kind[:-1]}"] = value
        return out

    # ------------------------------------------------------------------ derived configs
    def walker_config(self) -> WalkerConfig:
        """The robot these keywords describe."""
        return self.walker.walker_config()

    def gait_config(self) -> GaitConfig:
        """The task's target-speed profile (speeds left None, for the controller to derive),
        with ``PRE_PUSH_OFF_GAIT`` (the trunk's target lean) when ``pre_push_off``."""
        return self.task.gait(self.controller.pre_push_off)

    def commanded_gait(self, leg_length_m: float, gravity_mps2: float) -> ResolvedGait:
        """The profile the nominal controller is commanded: :meth:`gait_config` resolved for
        a leg of ``leg_length_m`` [m] under ``gravity_mps2`` [m/s^2], its speeds and
        acceleration times ``nominal_speed_factor`` (the same profile at 1).  ``ValueError``
        names the field a factor pushes out of its range."""
        task = self.gait_config().resolved(leg_length_m, gravity_mps2)
        factor = self.controller.nominal_speed_factor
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

    def sensor_config(self) -> SensorConfig:
        """The measurement system (:meth:`EnvSensorConfig.sensor_config`)."""
        return self.sensors.sensor_config()

    def controller_config(self) -> ControllerConfig:
        """The nominal controller (:meth:`EnvControllerConfig.controller_config`)."""
        return self.controller.controller_config()


# --------------------------------------------------------------------------- flat keywords
def _keyword_fields() -> dict[str, tuple[str, str]]:
    fields: dict[str, tuple[str, str]] = {}
    for section, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            if section == "reward" and f.name in ("weights", "scales"):
                continue  # keyed by term: <term>_reward_weight, <term>_reward_scale
            fields[f.metadata.get("keyword", f.name)] = (section, f.name)
    return fields


_KEYWORD_FIELDS = _keyword_fields()

KEYWORD_ALIASES: dict[str, str] = {
    "tendons": "strings",
    "tendon_stiffness_scale": "string_stiffness_scale",
    "control_period_s": "policy_period_s",
    "push_impulse": "push_impulse_msqrtgl",
    "healthy_reward": "alive_reward_weight",
    "tracking_scale_rad": "tracking_reward_scale",
    "speed_scale": "speed_reward_scale",
    "cost_of_transport_scale": "cost_of_transport_reward_scale",
}
"""Older spelling -> the keyword it means (old run directories and scripts use them)."""

_TERM_KEYWORD = re.compile(r"([a-z][a-z0-9_]*?)_reward_(weight|scale)")


def keyword_fields() -> dict[str, tuple[str, str]]:
    """Flat keyword -> (section, field) for every keyword but the reward's per-term ones
    (``<term>_reward_weight``, ``<term>_reward_scale``)."""
    return dict(_KEYWORD_FIELDS)


def canonical_keyword(keyword: str) -> str:
    """``keyword`` under its current spelling (:data:`KEYWORD_ALIASES`); unchanged if it is
    current or unknown."""
    return KEYWORD_ALIASES.get(keyword, keyword)


def _is_keyword(keyword: str) -> bool:
    return (
        keyword in _KEYWORD_FIELDS or keyword in SECTIONS or bool(_TERM_KEYWORD.fullmatch(keyword))
    )


def _allowed_text() -> str:
    return (
        f"{', '.join(sorted(_KEYWORD_FIELDS))}, <term>_reward_weight, <term>_reward_scale "
        f"(terms: tasks.reward_terms), the sections {', '.join(SECTIONS)}, and the older "
        f"spellings {', '.join(KEYWORD_ALIASES)}"
    )


def check_keywords(keywords: Sequence[str], what: str = "TendonWalker-v0") -> None:
    """``ValueError`` naming every keyword of ``keywords`` the env does not take (an older
    spelling counts as known), with the list of allowed ones."""
    unknown = sorted(k for k in keywords if not _is_keyword(canonical_keyword(k)))
    if unknown:
        raise ValueError(
            f"unknown keyword argument(s) {', '.join(unknown)} for {what}; allowed: "
            f"{_allowed_text()}, render_mode"
        )


def apply_overrides(config: EnvConfig | None, overrides: Mapping[str, Any]) -> EnvConfig:
    """``config`` (None: the defaults) with ``overrides`` applied: flat keywords (older
    spellings included), ``<term>_reward_weight`` / ``<term>_reward_scale``, and whole
    sections (an instance, or a mapping of its fields over ``config``'s section).

    The one place an unknown keyword is refused: ``ValueError`` naming it and listing the
    allowed ones.  A keyword given twice (``tendons`` and ``strings``) is an error too.
    Sections are applied first, then the flat keywords over them; the result is checked
    as a whole.
    """
    if not isinstance(overrides, Mapping):
        raise ValueError(f"{short_repr(overrides)} is not a mapping of keyword: value")
    check_keywords(list(overrides))
    base = EnvConfig() if config is None else config
    sections = {name: getattr(base, name) for name in SECTIONS}
    flat: dict[str, Any] = {}
    for key, value in overrides.items():
        if key in SECTIONS:
            sections[key] = _section(key, sections[key], value)
            continue
        name = canonical_keyword(key)
        if name in flat:
            raise ValueError(f"{key} and another spelling of {name} are both given; give one")
        flat[name] = value
    changes: dict[str, dict[str, Any]] = {}
    for name, value in flat.items():
        if name in _KEYWORD_FIELDS:
            section, field = _KEYWORD_FIELDS[name]
            changes.setdefault(section, {})[field] = value
            continue
        match = _TERM_KEYWORD.fullmatch(name)
        assert match is not None  # check_keywords let it through
        term, kind = match.group(1), f"{match.group(2)}s"
        reward = changes.setdefault("reward", {})
        table = reward.setdefault(kind, dict(getattr(sections["reward"], kind)))
        table[term] = value
    for section, fields in changes.items():
        sections[section] = dataclasses.replace(sections[section], **fields)
    return EnvConfig(**sections)


def _section(name: str, current: Any, value: Any) -> Any:
    cls = SECTIONS[name]
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        raise ValueError(
            f"{name}={short_repr(value)} is not allowed; expected a {cls.__name__} or a "
            "mapping of its fields"
        )
    known = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(value) - set(known))
    if unknown:
        raise ValueError(
            f"unknown field(s) {', '.join(map(str, unknown))} of {name}; allowed: "
            f"{', '.join(known)}"
        )
    return dataclasses.replace(current, **value)


def keyword_types() -> dict[str, Any]:
    """Flat keyword -> its annotated type (the per-term reward keywords: ``float``; older
    spellings: their keyword's type)."""
    return dict(_keyword_types())


@functools.cache
def _keyword_types() -> dict[str, Any]:
    hints = {name: typing.get_type_hints(cls) for name, cls in SECTIONS.items()}
    types_ = {k: hints[s][f] for k, (s, f) in _KEYWORD_FIELDS.items()}
    types_.update({old: types_.get(new, float) for old, new in KEYWORD_ALIASES.items()})
    return types_


def keyword_type(keyword: str) -> Any:
    """The annotated type of one flat keyword (``ValueError`` if unknown)."""
    check_keywords([keyword])
    return _keyword_types().get(canonical_keyword(keyword), float)


# --------------------------------------------------------------------------- text parsing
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


def _parse_named_values(text: str) -> tuple[tuple[str, float], ...]:
    if text.lower() in ("", "none"):
        return ()
    pairs = []
    for part in text.split(","):
        name, sep, value = part.partition("=")
        if not sep or not name.strip():
            raise ValueError(text)
        pairs.append((name.strip(), float(value)))
    return tuple(pairs)


def _parse_names(text: str) -> tuple[str, ...]:
    if text.lower() in ("", "none"):
        return ()
    return tuple(part.strip() for part in text.split(","))


_STRING_PARSERS: dict[object, tuple[Callable[[str], object], str]] = {
    float: (_parse_float, "a real number (e.g. 0.7 or 1e-3)"),
    float | None: (_parse_optional_float, "a real number or none"),
    int: (_parse_int, "an integer"),
    bool: (_parse_bool, "a bool (true, false, 1 or 0)"),
    str: (str, "a string"),
    tuple[float, float]: (_parse_pair, "a pair of real numbers 'low,high' (e.g. -0.8,0.8)"),
    tuple[tuple[str, float], ...]: (
        _parse_named_values,
        "name=magnitude pairs separated by commas (e.g. payload=1.3,slope=4) or none",
    ),
    tuple[str, ...]: (_parse_names, "names separated by commas (e.g. levels,steady) or none"),
}
"""Text-to-value conversion and its description, by keyword type."""


def parse_keyword_strings(pairs: Mapping[str, str]) -> dict[str, Any]:
    """Typed flat keywords from ``{"keyword": "text"}`` pairs (see
    :meth:`EnvConfig.from_strings`); unchecked beyond the conversion."""
    check_keywords(list(pairs))
    values: dict[str, Any] = {}
    for key, text in pairs.items():
        if key in SECTIONS:
            raise ValueError(f"{key}: a section cannot be given as text; give its keywords")
        parse, expected = _STRING_PARSERS[keyword_type(key)]
        try:
            values[key] = parse(text.strip())
        except (ValueError, AttributeError):
            raise ValueError(f"{key}={text!r} is not allowed; expected {expected}") from None
    return values


# --------------------------------------------------------------------------- documentation
def _default_text(value: object) -> str:
    return f'"{value}"' if isinstance(value, str) else repr(value)


def env_arguments_table(terms: Sequence[Mapping[str, Any]] = ()) -> str:
    """The env's keywords as a markdown table (keyword | section | default | meaning), from
    the sections' fields and their docs, then one row per reward term of ``terms`` (each
    with ``name``, ``weight``, ``scale`` and ``doc``), then ``render_mode``; for the env's
    docstring."""
    lines = ["| keyword | section | default | meaning |", "|---|---|---|---|"]
    for keyword, (section, field) in _KEYWORD_FIELDS.items():
        f = next(x for x in dataclasses.fields(SECTIONS[section]) if x.name == field)
        default = f.default
        lines.append(
            f"| ``{keyword}`` | {section} | {_default_text(default)} | {f.metadata['doc']} |"
        )
    for term in terms:
        lines.append(
            f"| ``{term['name']}_reward_weight`` | reward | {term['weight']!r} | weight of the "
            f"{term['name']} term [-], in [0, 1000] |"
        )
        lines.append(
            f"| ``{term['name']}_reward_scale`` | reward | {term['scale']!r} | {term['doc']} |"
        )
    lines.append(f"| ``render_mode`` | - | None | {_RENDER_MODE_DOC} |")
    aliases = ", ".join(f"``{old}`` (``{new}``)" for old, new in KEYWORD_ALIASES.items())
    lines += ["", f"Older spellings, accepted and meaning the same: {aliases}."]
    return "\n".join(lines)
