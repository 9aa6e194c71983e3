"""Frozen, keyword-only configuration of the walker, its gait, its sensors and its
controller (``WalkerConfig``, ``GaitConfig``, ``SensorConfig``, ``ControllerConfig``).

Every field is in SI units (the name says which) or is a documented dimensionless ratio.
Fields left at ``None`` take a default that follows the walker's mass by dynamic similarity
(:mod:`tendon_walker_env.analysis.scaling`); the ``resolved*`` methods turn them into
numbers, so the model builder, the controller and the CLI agree on one value.  Bad values
raise ``ValueError`` at construction, naming the field, the value and the allowed range.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from tendon_walker_env._validate import (
    check_choice,
    check_int_range,
    check_non_negative,
    check_positive,
    check_range,
)
from tendon_walker_env.analysis import scaling

ACTUATIONS = ("proximal", "direct")
"""Allowed ``WalkerConfig.actuation`` values."""

SPEED_PROFILES = ("single", "alternating", "random", "levels")
"""Allowed ``GaitConfig.speed_profile`` values (``gait.PROFILE_MODES``)."""

PROFILE_FIELDS = (
    "speed_mps",
    "accel_mps2",
    "speed_min_mps",
    "speed_max_mps",
    "steady_cycles",
    "speed_profile",
    "speed_levels",
    "hold_cycles",
)
"""The ``GaitConfig`` fields of the target-speed profile (the command), as against the
step's shape: the ones a command drawn per episode may change
(``NominalController.set_speed_profile``)."""

CONTROLLER_BACKENDS = ("auto", "native", "python")
"""Allowed ``ControllerConfig.backend`` values."""

MASS_RANGE_KG = (0.1, 500.0)
"""Masses the builder accepts [kg]: small animals to large humans."""

ACCEL_RANGE_MPS2 = (-1.2, 1.2)
"""Average accelerations over a walking cycle covered by the paper's Fig. 5 [m/s^2]."""

HEALTHY_HEIGHT_FRACTION = 0.6
"""Hip height [leg lengths] below which the walker has fallen (env and rollouts)."""

HEALTHY_PITCH_RANGE_RAD = (-0.8, 0.8)
"""Trunk pitch range [rad] outside which the walker has fallen (env and rollouts)."""

REFERENCE_TIMESTEP_S = 0.002
"""Physics timestep of the 30 kg walker [s]; other masses scale it with sqrt(L/g)."""

_TIMESTEP_REFERENCE_MASS_KG = 30.0


def _optional_positive(name: str, value: float | None) -> None:
    if value is not None:
        check_positive(name, value)


STRING_NAMES = ("achilles", "knee_spring", "hip_spring")
"""The elastic strings of each leg, as ``WalkerConfig`` names their design fields."""


@dataclass(frozen=True, kw_only=True)
class WalkerConfig:
    """The robot: size, elastic strings and actuation.

    Attributes:
        mass_kg: Total mass [kg], in [0.1, 500]; default 30 kg (the paper's large walker).
            All lengths scale as ``(m / 80 kg)^(1/3)`` from a 1.0 m leg.
        strings: Whether the elastic strings (Achilles, knee and hip springs) exist.
            ``False`` builds the same robot with zero string stiffness.
        string_stiffness_scale: Multiplier [-] on every string's stiffness, in [0, 10];
            0 is the same as ``strings=False``.  Default 1.
        achilles_stiffness_mg_per_l, knee_spring_stiffness_mg_per_l,
        hip_spring_stiffness_mg_per_l: Each string's stiffness at
            ``string_stiffness_scale`` 1, in units of m g / L (so that it scales with the
            walker), in [0, 1000]; ``None`` gives the nominal design
            (``model.STRINGS``: 60, 25 and 10).
        achilles_slack_l, knee_spring_slack_l, hip_spring_slack_l: Each string's slack
            length minus its length in the neutral pose, in leg lengths, in [-0.05, 0.2]
            (negative: stretched, so pulling, in the neutral pose); ``None`` gives the
            nominal design (0, 0.004 and 0).
        actuation: ``"proximal"`` (default; the paper's choice): all motors on the trunk, the
            knees and ankles driven by antagonistic cables that only pull.  ``"direct"``: a
            motor on each joint, its mass carried by the segment it sits on.
        hip_torque_limit_nm: Hip motor torque limit [N m]; ``None`` gives 1.0 m g L.
        knee_torque_limit_nm: Knee torque limit [N m]; ``None`` gives 1.0 m g L.
        ankle_torque_limit_nm: Ankle torque limit [N m]; ``None`` gives 0.5 m g L.
        motor_mass_kg: Mass of each knee and ankle motor [kg] (four motors); ``None`` gives
            2 % of ``mass_kg`` each.  The total mass stays ``mass_kg`` in both actuations;
            only where the motor mass sits changes.
        timestep_s: Physics timestep [s]; ``None`` gives 2 ms at 30 kg, scaled with sqrt(L/g)
            (1.0 ms at 0.5 kg, 2.4 ms at 80 kg).
        friction: Foot-ground sliding friction coefficient [-]; default 1.0 (rubber on floor).
    """

    mass_kg: float = 30.0
    strings: bool = True
    string_stiffness_scale: float = 1.0
    achilles_stiffness_mg_per_l: float | None = None
    knee_spring_stiffness_mg_per_l: float | None = None
    hip_spring_stiffness_mg_per_l: float | None = None
    achilles_slack_l: float | None = None
    knee_spring_slack_l: float | None = None
    hip_spring_slack_l: float | None = None
    actuation: str = "proximal"
    hip_torque_limit_nm: float | None = None
    knee_torque_limit_nm: float | None = None
    ankle_torque_limit_nm: float | None = None
    motor_mass_kg: float | None = None
    timestep_s: float | None = None
    friction: float = 1.0

    def __post_init__(self) -> None:
        check_range("mass_kg", self.mass_kg, *MASS_RANGE_KG)
        if not isinstance(self.strings, bool):
            raise ValueError(f"strings={self.strings!r} is not allowed; expected True or False")
        check_range("string_stiffness_scale", self.string_stiffness_scale, 0.0, 10.0)
        for string in STRING_NAMES:
            stiffness = getattr(self, f"{string}_stiffness_mg_per_l")
            if stiffness is not None:
                check_range(f"{string}_stiffness_mg_per_l", stiffness, 0.0, 1000.0)
            slack = getattr(self, f"{string}_slack_l")
            if slack is not None:
                check_range(f"{string}_slack_l", slack, -0.05, 0.2)
        check_choice("actuation", self.actuation, ACTUATIONS)
        for name in ("hip_torque_limit_nm", "knee_torque_limit_nm", "ankle_torque_limit_nm"):
            _optional_positive(name, getattr(self, name))
        if self.motor_mass_kg is not None:
            check_range("motor_mass_kg", self.motor_mass_kg, 0.0, 0.05 * self.mass_kg)
        if self.timestep_s is not None:
            check_range("timestep_s", self.timestep_s, 1e-5, 0.01)
        check_range("friction", self.friction, 0.05, 5.0)

    @property
    def leg_length_m(self) -> float:
        """Unloaded leg length, hip joint to sole [m]."""
        return scaling.leg_length_m(self.mass_kg)

    @property
    def string_stiffness_factor(self) -> float:
        """Factor [-] applied to every string's nominal stiffness (0 without strings)."""
        return self.string_stiffness_scale if self.strings else 0.0

    def torque_limit_nm(self, joint: str) -> float:
        """Torque limit [N m] of ``joint`` in {"hip", "knee", "ankle"}, defaults resolved."""
        check_choice("joint", joint, ("hip", "knee", "ankle"))
        value = getattr(self, f"{joint}_torque_limit_nm")
        if value is not None:
            return float(value)
        fraction = 0.5 if joint == "ankle" else 1.0
        return fraction * self.mass_kg * scaling.STANDARD_GRAVITY_MPS2 * self.leg_length_m

    def resolved_motor_mass_kg(self) -> float:
        """Mass of one knee or ankle motor [kg], default resolved."""
        return 0.02 * self.mass_kg if self.motor_mass_kg is None else float(self.motor_mass_kg)

    def resolved_timestep_s(self) -> float:
        """Physics timestep [s], default resolved (2 ms x sqrt(L / L_30kg))."""
        if self.timestep_s is not None:
            return float(self.timestep_s)
        ratio = self.leg_length_m / scaling.leg_length_m(_TIMESTEP_REFERENCE_MASS_KG)
        return REFERENCE_TIMESTEP_S * math.sqrt(ratio)


@dataclass(frozen=True, kw_only=True)
class GaitConfig:
    """The target forward-speed profile and the shape of the nominal steps.

    Schedule of the target speed v*(t): ``steady_cycles`` walking cycles (two steps each)
    at ``speed_mps``, then a ramp at ``accel_mps2`` (the paper's a_aver, the average
    acceleration over each cycle) until ``speed_max_mps`` (accel > 0) or ``speed_min_mps``
    (accel < 0) is reached, then, by ``speed_profile``: ``hold_cycles`` steady cycles and a
    ramp back to the other bound, for ever, at ``|accel_mps2|`` (``"alternating"``) or at a
    magnitude drawn per ramp, uniform in
    [0.25, 1] x ``|accel_mps2|`` from the controller's reset rng (``"random"``); or, with
    ``"levels"``, ramps at such drawn magnitudes to speeds drawn among ``speed_levels``
    levels evenly over [``speed_min_mps``, ``speed_max_mps``], each level held for
    ``hold_cycles`` cycles; or steady for ever (``"single"``; see ``gait.SpeedProfile``).  A
    ramp is counted in time from the touchdown that starts it.

    ``speed_profile`` and ``hold_cycles`` default to the env's task (``EnvConfig`` takes
    its defaults from here): ``"alternating"``, holding each bound for 1 cycle completion.
    A nominal walk that ramps once and holds passes ``speed_profile="single"``
    (``cli.WALK_SPEED_PROFILE``).

    The three speeds default to ``None``: derived from the walker by dynamic similarity,
    the 30 kg walker's 0.8, 0.5 and 1.0 m/s at the same Froude number
    (``scaling.default_speeds_mps``; exactly those at 30 kg, 0.40, 0.25 and 0.51 m/s at
    0.5 kg).  A derived bound widens to include a given speed (``speed_min_mps =
    min(derived, speed_mps)``, ``speed_max_mps = max(derived, speed_mps)``), and a derived
    speed is moved into given bounds.  :meth:`resolved` fills them in for a leg length and
    returns a :class:`ResolvedGait` (the same fields, its speeds typed ``float``); the
    controller resolves its config, so ``NominalController.gait_cfg`` is always numeric.
    A ``GaitConfig`` and a ``ResolvedGait`` with the same field values are equal.

    Attributes:
        speed_mps: Initial target speed [m/s], > 0, in [speed_min_mps, speed_max_mps];
            default None (derived, see above).
        accel_mps2: Average acceleration over a cycle [m/s^2], in [-1.2, 1.2]; default 0.
        speed_min_mps: Lowest target speed [m/s], > 0; default None (derived).
        speed_max_mps: Highest target speed [m/s], >= speed_min_mps; default None
            (derived).  Every speed must stay a walk: below the walk-run transition
            sqrt(0.5 g L) of the walker (``check_walkable``; :meth:`resolved` checks it, since
            the limit depends on the leg length).
        steady_cycles: Walking cycles at ``speed_mps`` before the ramp starts, in
            [0, 1000]; default 2.
        speed_profile: ``"alternating"`` (default) or ``"random"`` (ramps back and forth
            between the bounds), ``"levels"`` (ramps between drawn speed levels), or
            ``"single"`` (one ramp, then hold), see above.
        speed_levels: Number of speed levels of the ``"levels"`` profile, in [2, 100];
            default 4 (with bounds 0.6 and 0.9 m/s: the paper's Fig. 5 speeds, 0.6, 0.7,
            0.8, 0.9).  The bounds must differ when the profile is ``"levels"``.
        hold_cycles: Cycle completions at a bound (or a level) before the next ramp of the
            ``"alternating"``, ``"random"`` and ``"levels"`` profiles, in [1, 1000]; default
            1 (the next ramp starts at the ``hold_cycles``-th touchdown that completes a
            cycle after the bound was reached: a hold of between ``hold_cycles - 1`` and
            ``hold_cycles`` cycles).
        swing_knee_flexion_rad: Peak swing-knee flexion [rad]; default 0.9.
        stance_knee_flexion_rad: Stance-knee flexion [rad]; default 0.107 (keeps the
            stance leg away from its singular straight pose; searched, see
            ``ControllerConfig``).
        push_off_rad: Stance-ankle plantar-flexion at the end of stance [rad]; default 0 (a
            plantar-flexed ankle moves the centre of pressure to the toe, which brakes: the
            controller's centre-of-pressure shift is what propels the walker).
        trunk_lean_rad: Target trunk pitch, forward positive [rad], in [-0.5, 0.5]; default
            0.10 (searched).
        swing_foot_pitch_rad: World pitch the swing foot is held at, toe up negative [rad],
            in [-0.3, 0.1], for toe clearance and a heel-first strike; default -0.02
            (searched, at the search box's edge: a nearly flat foot lands without the
            rebound that launches flight phases; with the other searched defaults and
            this pitch at -0.1 mean steady flight at 30 kg is 4.7 % instead of 1.7 %).
    """

    speed_mps: float | None = None
    accel_mps2: float = 0.0
    speed_min_mps: float | None = None
    speed_max_mps: float | None = None
    steady_cycles: int = 2
    speed_profile: str = "alternating"
    speed_levels: int = 4
    hold_cycles: int = 1
    swing_knee_flexion_rad: float = 0.9
    stance_knee_flexion_rad: float = 0.107
    push_off_rad: float = 0.0
    trunk_lean_rad: float = 0.10
    swing_foot_pitch_rad: float = -0.02

    def __post_init__(self) -> None:
        check_range("accel_mps2", self.accel_mps2, *ACCEL_RANGE_MPS2)
        low, high = self.speed_min_mps, self.speed_max_mps
        _optional_positive("speed_min_mps", low)
        if high is not None:
            check_range("speed_max_mps", high, 0.0 if low is None else low, math.inf)
            _optional_positive("speed_max_mps", high)
        if self.speed_mps is not None:
            check_range(
                "speed_mps",
                self.speed_mps,
                0.0 if low is None else low,
                math.inf if high is None else high,
            )
            check_positive("speed_mps", self.speed_mps)
        check_int_range("steady_cycles", self.steady_cycles, 0, 1000)
        check_choice("speed_profile", self.speed_profile, SPEED_PROFILES)
        check_int_range("speed_levels", self.speed_levels, 2, 100)
        check_int_range("hold_cycles", self.hold_cycles, 1, 1000)
        check_range("swing_knee_flexion_rad", self.swing_knee_flexion_rad, 0.2, 1.6)
        check_range("stance_knee_flexion_rad", self.stance_knee_flexion_rad, 0.0, 0.6)
        check_range("push_off_rad", self.push_off_rad, 0.0, 0.6)
        check_range("trunk_lean_rad", self.trunk_lean_rad, -0.5, 0.5)
        check_range("swing_foot_pitch_rad", self.swing_foot_pitch_rad, -0.3, 0.1)

    def __eq__(self, other: object) -> bool:
        # Field by field, as the generated __eq__ compares two GaitConfigs; a ResolvedGait
        # is the same gait as the GaitConfig with the same values.  (Defining __eq__ keeps
        # the generated __hash__ of the fields: frozen, eq.)
        if not isinstance(other, GaitConfig):
            return NotImplemented
        return _gait_values(self) == _gait_values(other)

    def resolved(self, leg_length_m: float, gravity_mps2: float) -> ResolvedGait:
        """A copy with every ``None`` speed derived for a leg of ``leg_length_m`` [m] under
        ``gravity_mps2`` [m/s^2] (see the class docstring), checked: ``speed_min_mps <=
        speed_mps <= speed_max_mps`` and all a walk.  ``ValueError`` names the field."""
        speed, low, high = scaling.default_speeds_mps(leg_length_m, gravity_mps2)
        if self.speed_mps is not None:
            speed = float(self.speed_mps)
        else:
            if self.speed_min_mps is not None:
                speed = max(speed, float(self.speed_min_mps))
            if self.speed_max_mps is not None:
                speed = min(speed, float(self.speed_max_mps))
        low = min(low, speed) if self.speed_min_mps is None else float(self.speed_min_mps)
        high = max(high, speed) if self.speed_max_mps is None else float(self.speed_max_mps)
        values: dict[str, Any] = {f.name: getattr(self, f.name) for f in _GAIT_FIELDS}
        values.update(speed_mps=speed, speed_min_mps=low, speed_max_mps=high)
        gait = ResolvedGait(**values)
        gait.check_walkable(leg_length_m, gravity_mps2)
        if gait.speed_profile == "levels" and not high > low:
            raise ValueError(
                f"speed_profile='levels' needs speed_max_mps > speed_min_mps; got "
                f"speed_min_mps={low!r} and speed_max_mps={high!r}"
            )
        return gait

    def check_walkable(self, leg_length_m: float, gravity_mps2: float) -> None:
        """Raise ``ValueError`` if a given target speed is above the walk-run transition
        sqrt(0.5 g L) of a leg of ``leg_length_m`` [m] (``None`` speeds are not checked)."""
        top = scaling.speed_at_froude(scaling.WALK_FROUDE_MAX, leg_length_m, gravity_mps2)
        for name in ("speed_min_mps", "speed_mps", "speed_max_mps"):
            value = getattr(self, name)
            if value is None:
                continue
            try:
                check_range(name, value, 0.0, round(top, 4), low_inclusive=False)
            except ValueError as error:
                raise ValueError(
                    f"{error}: the walk-run transition sqrt({scaling.WALK_FROUDE_MAX:g} g L) "
                    f"of this walker's {leg_length_m:.3g} m leg is {top:.4g} m/s"
                ) from None


_GAIT_FIELDS = dataclasses.fields(GaitConfig)


def _gait_values(gait: GaitConfig) -> tuple[object, ...]:
    return tuple(getattr(gait, f.name) for f in _GAIT_FIELDS)


@dataclass(frozen=True, kw_only=True, eq=False)
class ResolvedGait(GaitConfig):
    """A :class:`GaitConfig` whose speeds are resolved (what :meth:`GaitConfig.resolved`
    returns): ``speed_mps``, ``speed_min_mps`` and ``speed_max_mps`` are numbers [m/s],
    never ``None``.  The same fields in the same order (``dataclasses.asdict`` gives the
    same dict as of a ``GaitConfig`` with these values, and the two compare equal); made by
    ``resolved``, which also checks that the speeds are a walk for the leg.
    """

    speed_mps: float
    speed_min_mps: float
    speed_max_mps: float

    def __post_init__(self) -> None:
        for name in ("speed_mps", "speed_min_mps", "speed_max_mps"):
            if getattr(self, name) is None:
                raise ValueError(f"a ResolvedGait needs {name}; resolve a GaitConfig instead")
        super().__post_init__()


@dataclass(frozen=True, kw_only=True)
class SensorConfig:
    """The measurement system (block d): what the controller sees.

    Joint angles come from absolute magnetic encoders on the joints, the trunk's x, z and
    pitch from the boom's encoders (a planar lab robot runs on a boom), the pitch rate from
    a MEMS gyro, and foot contact from switches under heel and toe.  Velocities are not
    measured: they are estimated by differencing successive encoder readings and passing
    the result through a first-order low-pass filter.  Readings reach the controller
    ``latency_s`` late (rounded to whole control periods).

    Attributes:
        ideal: If True the controller sees the true state, unfiltered and without delay.
        encoder_counts_per_rev: Joint and boom-pitch encoder resolution [counts/rev]; default
            16384 (14-bit magnetic encoders such as the AS5048, step 0.38 mrad).
        boom_counts_per_m: Boom linear-encoder resolution [counts/m]; default 100000 (10 um).
        angle_noise_std_rad: Gaussian noise on each angle reading [rad]; default 2e-4.
        position_noise_std_m: Gaussian noise on boom x and z [m]; default 2e-5.
        gyro_noise_std_radps: Gaussian noise on the pitch-rate gyro [rad/s]; default 0.01
            (MEMS gyro, about 0.01 rad/s rms at 250 Hz bandwidth).
        latency_s: Sensor-to-controller delay [s], in [0, 0.05]; ``None`` (default) gives
            one control period (one bus cycle): 2 ms at 30 kg, 1 ms at 0.5 kg.  A small
            walker's faster dynamics need proportionally faster electronics.
        compensated_latency_s: The latency the controller's delay compensation predicts over
            [s], in [0, 0.05] (``ControllerConfig.delay_compensation``; rounded to whole
            control periods); ``None`` (default): ``latency_s``, the modelled one.  On
            hardware the readings arrive late already: model no latency (``latency_s=0``)
            and give the robot's measured latency here.
        latency_jitter_ticks: How many control ticks the latency varies by, in [0, 3]:
            each reading arrives ``latency_s`` plus a whole number of ticks late, drawn
            uniform in [-latency_jitter_ticks, latency_jitter_ticks] per reading (a bus
            that delivers a sample a tick early or late; never earlier than no latency),
            from the sensor noise's generator (one more standard normal draw per tick,
            binned at its quantiles); default 0 (a fixed latency).  The delay compensation
            predicts over the fixed latency: the jitter is not known to it.
        velocity_filter_hz: Cut-off of the velocity estimators' low-pass filter [Hz];
            ``None`` (default) gives 0.2 x the control rate (100 Hz at 30 kg).
        contact_threshold_n_per_kg: Force per kg of walker that closes a foot switch
            [N/kg]; default 0.5 (5 % of body weight).
    """

    ideal: bool = False
    encoder_counts_per_rev: int = 16384
    boom_counts_per_m: int = 100_000
    angle_noise_std_rad: float = 2e-4
    position_noise_std_m: float = 2e-5
    gyro_noise_std_radps: float = 0.01
    latency_s: float | None = None
    compensated_latency_s: float | None = None
    latency_jitter_ticks: int = 0
    velocity_filter_hz: float | None = None
    contact_threshold_n_per_kg: float = 0.5

    def __post_init__(self) -> None:
        if not isinstance(self.ideal, bool):
            raise ValueError(f"ideal={self.ideal!r} is not allowed; expected True or False")
        check_int_range("encoder_counts_per_rev", self.encoder_counts_per_rev, 16, 2**24)
        check_int_range("boom_counts_per_m", self.boom_counts_per_m, 100, 10**9)
        check_range("angle_noise_std_rad", self.angle_noise_std_rad, 0.0, 0.05)
        check_range("position_noise_std_m", self.position_noise_std_m, 0.0, 0.01)
        check_range("gyro_noise_std_radps", self.gyro_noise_std_radps, 0.0, 1.0)
        if self.latency_s is not None:
            check_range("latency_s", self.latency_s, 0.0, 0.05)
        if self.compensated_latency_s is not None:
            check_range("compensated_latency_s", self.compensated_latency_s, 0.0, 0.05)
        check_int_range("latency_jitter_ticks", self.latency_jitter_ticks, 0, 3)
        if self.velocity_filter_hz is not None:
            check_range("velocity_filter_hz", self.velocity_filter_hz, 1.0, 5000.0)
        check_non_negative("contact_threshold_n_per_kg", self.contact_threshold_n_per_kg)

    def resolved_latency_s(self, control_period_s: float) -> float:
        """Latency [s], default resolved to one control period of ``control_period_s`` [s]."""
        return control_period_s if self.latency_s is None else float(self.latency_s)

    def resolved_compensated_latency_s(self, control_period_s: float) -> float:
        """Latency the delay compensation predicts over [s], default the modelled one."""
        if self.compensated_latency_s is None:
            return self.resolved_latency_s(control_period_s)
        return float(self.compensated_latency_s)

    def resolved_velocity_filter_hz(self, control_period_s: float) -> float:
        """Velocity-filter cut-off [Hz], default resolved to 0.2 x the control rate."""
        if self.velocity_filter_hz is None:
            return 0.2 / control_period_s
        return float(self.velocity_filter_hz)

    @property
    def angle_step_rad(self) -> float:
        """Quantisation step of an angle reading [rad]."""
        return 2.0 * math.pi / self.encoder_counts_per_rev

    @property
    def position_step_m(self) -> float:
        """Quantisation step of a boom position reading [m]."""
        return 1.0 / self.boom_counts_per_m


@dataclass(frozen=True, kw_only=True)
class ControllerConfig:
    """Blocks (b) and (c): inverse-dynamics feedforward and the tracking regulator.

    Gains are dimensionless so they scale with the walker by dynamic similarity: a
    stiffness ``kp`` in units of m g L per rad, a damping ``kd = kp * td * sqrt(L / g)``.

    The speed-loop, placement, stance and timing defaults (and ``GaitConfig``'s stance-knee
    flexion, trunk lean and swing-foot pitch) are the mean, rounded, of a CMA-ES search over
    the compiled controller, ``eval/tune_controller.py --objective ramps`` (provenance in
    ``eval/data/ramp_search_parameters.json``).  With them, on the held-out acceptance
    table (``eval/speed_tracking.py``, seeds 0-4, 20 s), no walk of 205 falls, mean flight
    is 0.5-1.9 % steady and 1.7-3.4 % on ramps, and the +-0.7 m/s^2 ramps between wide
    bounds reach +0.50 / -0.61 m/s^2 at 30 kg.  The swing ankle's stiffness is not searched:
    the stiffer light foot chatters through the sensing delay, and the positive work of the
    chatter is most of the walker's cost of transport (see ``ankle_kp``;
    ``eval/chatter_table.py``).

    Attributes:
        control_substeps: Physics steps per control tick (command held in between);
            default 1, i.e. 500 Hz at 30 kg (2 ms), 990 Hz at 0.5 kg, 425 Hz at 80 kg.  The
            loop tolerates about 5 ms of total sensing delay; 250 Hz with a 4 ms latency
            makes the light distal joints chatter.
        inverse_dynamics: Whether to add the mj_inverse feedforward (block b); default True.
        feedforward_substeps: Control ticks per inverse-dynamics update (the feedforward is
            held in between); default 2, i.e. 250 Hz at 30 kg.  The feedforward varies
            slowly and ``mj_inverse`` is the controller's costliest call.
        hip_kp: Swing-hip stiffness [m g L / rad]; default 1.5.
        knee_kp: Swing-knee stiffness [m g L / rad]; default 1.5.
        ankle_kp: Swing-ankle stiffness [m g L / rad]; default 0.5 (at 1.5 the light foot
            chatters through the sensing delay: a cost of transport of 1.06-1.09 at Froude
            0.2 against 0.44, 0.60 with 1.5 and no latency; 0.4 and 0.6 walk as 0.5 does).
        joint_damping_ts: Joint damping time [sqrt(L/g)], kd = kp td sqrt(L/g); default 0.12.
        trunk_kp: Trunk-pitch stiffness applied by the stance hip [m g L / rad]; default
            2.31.
        trunk_damping_ts: Trunk-pitch damping time [sqrt(L/g)]; default 0.12.
        stance_knee_kp: Stance-knee stiffness [m g L / rad]; default 1.33 (3.0 chatters
            through the sensing delay and doubles the cost of transport).
        stance_ankle_kp: Stance-ankle stiffness [m g L / rad]; default 0.38 (a softer ankle
            lets the foot stay flat and the centre of pressure move).
        placement_cd: Foot-placement gain on the COM's distance ahead of the stance foot
            [rad per L]; default 0 (SIMBICON's c_d; applied continuously during swing a
            positive c_d lengthens a late step further, which stalls the walk).
        placement_cv: Foot-placement gain on the forward-speed error [rad per sqrt(g L)];
            default 0.74 (SIMBICON's c_v, here on v - v*).  Of the acceptance table's 120
            ramp walks (``eval/speed_tracking.py --params`` of ``{"controller":
            {"placement_cv": c}}``, 5 seeds x 20 s) 92 fall at c = 0, 20 at 0.3 and none at
            0.6 (which loses 1 of the 15 top-speed walks); at 0.74 none of the table's 205
            walks falls.
        placement_ca: Foot-placement gain on the target acceleration [rad per g], in [-5, 5]:
            the swing thigh's touchdown angle moves back by ``placement_ca a* / g``, so a
            walker told to speed up lands closer under its centre of mass and tips forward,
            and one told to slow down lands further ahead; default 0.  On +-0.7 m/s^2 ramps
            (seeds 0-2, 12 s) 3.0 raises the ramp-averaged acceleration at 30 kg from
            +0.33 / -0.35 to +0.95 / -0.62 m/s^2, but 13 of 18 ramp walks fall (none at 0)
            and flight doubles; 1.0-2.0 fall too.  With the searched defaults (acceptance
            table, 5 seeds x 20 s): 0.2 raises the env's default episode's ramps from +0.27
            / -0.41 to +0.48 / -0.55 m/s^2 but lowers the wide ramps' +0.50 to +0.40 and
            doubles ramp flight; 0.4 tracks the default episode (+0.62 / -0.70) but 18 of
            120 ramp walks fall (none at 0).
        swing_time_ts: Nominal swing duration in units of the pendulum time sqrt(L/g) (not
            seconds) [-]; default 1.69 (0.46 s at 30 kg, 0.23 s at 0.5 kg).
        speed_lean_gain: Extra trunk lean per unit of speed error, (v* - v_mean) / sqrt(g L)
            [rad]; default 1.0 (v_mean: the measured speed averaged over about a swing).
        max_lean_rad: Largest trunk lean the speed regulator may ask for [rad], in [0, 1];
            default 0.25.
        speed_push_gain: Extra stance-ankle push-off per unit of the same speed error [rad];
            default 0 (with larger values the 1 m/s walks fall).
        cop_speed_gain: Horizontal acceleration asked of the stance foot's centre of
            pressure per unit of speed error, a = a* + c (v* - v_mean) / sqrt(L/g)
            [1 / sqrt(L/g)]; default 2.66.  The feedforward shifts the centre of pressure by
            -a h / g from under the ankle (h: COM height over the sole), within the foot.
        cop_margin_per_l: How far the shifted centre of pressure stays inside the heel and
            toe contacts [L]; default 0.01.
        speed_ki: Once-per-step integral gain of the outer speed loop [-]: at each touchdown
            the extra acceleration demand grows by ``speed_ki (v* - v_step) / sqrt(L/g)``
            (v_step: the boom's x travel over the step / its duration); default 0.48.
        speed_integral_max_g: Bound of that integral [g]; default 0.062 (about what the
            heel side of the foot can give).
        step_speed_ki: Once-per-step integral gain on the speed the step length is planned
            for [-]: at each touchdown it grows by ``step_speed_ki (v* - v_step)``; default
            0 (off: the search drives it and its bounds to 0).  At the gait's near-constant
            cadence the speed follows the step length.  The integral stays in
            [-step_speed_min_fraction v*, step_speed_max_fraction v*].
        step_speed_max_fraction: Upper bound of that integral as a fraction of v* [-];
            default 0 (0.3 makes too long steps that fall when the target drops).
        step_speed_min_fraction: How far that integral may go below zero, as a fraction of
            v* [-], in [0, 0.9]: a walker that is too fast plans shorter (and, with the
            cadence law, quicker) steps; default 0.09 (moot while ``step_speed_ki`` is 0).
        cadence_exponent: Exponent c [-] of the cadence law: each step lasts
            ``swing_time_ts sqrt(L/g) x clip((v_plan / v_ref)^(-c), 0.6, 1.6)``, v_plan the
            speed the step is planned for, v_ref the speed at Froude 0.2
            (``gait.NominalGait.step_duration_s``), set at each touchdown; in [0, 2];
            default 0 (a fixed cadence).
        pre_push_accel_g: Upward trunk acceleration the feedforward demands during a
            pre-emptive push-off [g], in [0, 2]; default 0 (off).  The push-off is on while
            the swing foot is lifted, its swing clock is past
            ``controller.PRE_PUSH_MIN_TAU`` of the step's duration and its heel point (on
            the controller's internal model at the measured state) is predicted to touch
            the floor within ``pre_push_lead_ts sqrt(L/g)`` (its height / its downward speed); then
            ``mj_inverse`` is asked for ``qacc[root z] = pre_push_accel_g g`` and the
            stance centre of pressure sits at ``pre_push_cop`` of the heel-toe support
            instead of the acceleration-shifted point.  The stance leg pushes the body up
            and forward just before the heel strikes.  With ``PRE_PUSH_OFF_GAINS`` and
            ``PRE_PUSH_OFF_GAIT`` (the acceptance table, ``eval/speed_tracking.py --params
            eval/data/pre_push_off_params.json``, 5 seeds x 20 s) the nominal walk's top
            steady speed rises at 30 kg from 0.99 to 1.31-1.32 m/s, at 80 kg from 1.17 to
            1.53-1.54 m/s and at 0.5 kg from 0.49 to 0.70 m/s (told to walk at 0.93 m/s, it
            walks at the speed governor's cap, ``speed_max_froude``).
        pre_push_lead_ts: How long before the predicted heel strike the push-off starts, in
            units of the pendulum time sqrt(L/g) [-], in [0, 1]; default 0.07 (19 ms at
            30 kg).
        pre_push_cop: Where along the stance foot's heel-toe support (``cop_range_m``)
            the centre of pressure sits during the push-off [-], in [0, 1]: 0 the heel
            bound, 1 the toe bound; default 1.0.
        brake_guard: Whether the centre-of-pressure speed feedback is kept from braking a
            walker whose measured forward speed is below its target: while it is, the
            acceleration demand is at least the target speed's own acceleration (the
            feedback acts on a step-long mean that lags the walk: without the guard, at the
            end of a steep down-ramp it goes on braking a walker already slowed to a stop
            over its stance foot, which then tips backwards); default False (the feedback
            as is).
        speed_max_froude: The speed governor: the most Froude number v^2 / (g L) the
            controller walks at, in (0, 2]; a target speed above sqrt(speed_max_froude g L)
            is walked at that speed, with no target acceleration (the speed profile runs on
            unchanged underneath), and the walker starts at most at it
            (``simulation.initial_state``); default None (no cap).  The push-off preset's 0.35 binds
            only on a walker told to walk beyond its walking range: 0.80 m/s at 0.5 kg
            (1.57 m/s at 30 kg, 1.85 m/s at 80 kg, above their top speeds).
        capture_step: Whether the swing foot is kept near the capture point of the
            measured motion (``controller.NominalController``, "capture step"): the
            foot's touchdown point ahead of the hip, ``0.95 L tan(placement)``, is held in
            the window ``[x_c - capture_behind_l L, x_c + capture_ahead_l L]`` around the
            instantaneous capture point ``x_c = x_com + v_com sqrt(0.95 L / g)`` ahead of
            the hip (the whole walker's centre of mass and its forward velocity, from the
            controller's internal model at the measured state) and within
            ``controller.CAPTURE_REACH_L`` L of the hip; and a touchdown behind the stance
            foot, inside the window, ends the step when the centre of mass moves backward
            faster than ``controller.CAPTURE_BACKWARD_SPEED`` and the capture point is more
            than ``controller.CAPTURE_BACKWARD_L`` behind the stance foot (a backward step),
            where without it only a foot ahead of the stance foot does.  Inside the window
            the gait's own step is unchanged, so a walk that never leaves it is the walk
            without the capture step.  Default False.
        capture_behind_l: How far behind the capture point the foot may land [L], in
            [0, 1]: a step that would fall shorter is lengthened to it (the body then
            passes over the foot with that much of its momentum left); default 0.25.
        capture_ahead_l: How far ahead of the capture point the foot may land [L], in
            [0, 1]: a step that would land further is shortened (or turned backward) to it
            (the body then stops short of the foot and falls back); default 0.25.
        delay_compensation: Whether the measurement system carries its delayed estimate
            forward to the present (``predictor.DelayPredictor``, a Smith predictor): from
            the delayed reading it steps the controller's own model of the robot, with
            contacts, through the commands it sent since, ``latency_s`` plus one physics
            step; default False (the controller acts on the delayed estimate).  The
            controller's model is the nominal robot (a payload or softer strings make the
            prediction wrong), and the latency it predicts over is
            ``SensorConfig.compensated_latency_s`` (by default the modelled latency).
            Without it the walk falls from 6 ms of latency at 30 kg; with it the nominal
            walk at 10 ms is the walk at 2 ms (``tests/test_predictor.py``).  Costs
            ``compensated latency / timestep + 1`` extra physics steps per tick.  Needs
            non-ideal sensors.
        backend: Implementation of the per-tick code: ``"native"`` (compiled, see
            ``native.py``), ``"python"`` (the reference in ``controller.py``; the same walk,
            the env about 5x slower) or ``"auto"`` (default: native when it is built, else
            python with a warning).
    """

    control_substeps: int = 1
    inverse_dynamics: bool = True
    feedforward_substeps: int = 2
    hip_kp: float = 1.5
    knee_kp: float = 1.5
    ankle_kp: float = 0.5
    joint_damping_ts: float = 0.12
    trunk_kp: float = 2.31
    trunk_damping_ts: float = 0.12
    stance_knee_kp: float = 1.33
    stance_ankle_kp: float = 0.38
    placement_cd: float = 0.0
    placement_cv: float = 0.74
    placement_ca: float = 0.0
    swing_time_ts: float = 1.69
    speed_lean_gain: float = 1.0
    max_lean_rad: float = 0.25
    speed_push_gain: float = 0.0
    cop_speed_gain: float = 2.66
    cop_margin_per_l: float = 0.01
    speed_ki: float = 0.48
    speed_integral_max_g: float = 0.062
    step_speed_ki: float = 0.0
    step_speed_max_fraction: float = 0.0
    step_speed_min_fraction: float = 0.09
    cadence_exponent: float = 0.0
    pre_push_accel_g: float = 0.0
    pre_push_lead_ts: float = 0.07
    pre_push_cop: float = 1.0
    brake_guard: bool = False
    speed_max_froude: float | None = None
    capture_step: bool = False
    capture_behind_l: float = 0.25
    capture_ahead_l: float = 0.25
    delay_compensation: bool = False
    backend: str = "auto"

    def __post_init__(self) -> None:
        check_int_range("control_substeps", self.control_substeps, 1, 50)
        check_int_range("feedforward_substeps", self.feedforward_substeps, 1, 50)
        if not isinstance(self.inverse_dynamics, bool):
            raise ValueError(
                f"inverse_dynamics={self.inverse_dynamics!r} is not allowed; expected True or False"
            )
        check_range("hip_kp", self.hip_kp, 0.0, 100.0)
        check_range("knee_kp", self.knee_kp, 0.0, 100.0)
        check_range("ankle_kp", self.ankle_kp, 0.0, 100.0)
        check_range("joint_damping_ts", self.joint_damping_ts, 0.0, 10.0)
        check_range("trunk_kp", self.trunk_kp, 0.0, 100.0)
        check_range("trunk_damping_ts", self.trunk_damping_ts, 0.0, 10.0)
        check_range("stance_knee_kp", self.stance_knee_kp, 0.0, 100.0)
        check_range("stance_ankle_kp", self.stance_ankle_kp, 0.0, 100.0)
        check_range("placement_cd", self.placement_cd, -5.0, 5.0)
        check_range("placement_cv", self.placement_cv, -5.0, 5.0)
        check_range("placement_ca", self.placement_ca, -5.0, 5.0)
        check_range("speed_lean_gain", self.speed_lean_gain, -5.0, 5.0)
        check_range("max_lean_rad", self.max_lean_rad, 0.0, 1.0)
        check_range("speed_push_gain", self.speed_push_gain, -5.0, 5.0)
        check_range("swing_time_ts", self.swing_time_ts, 0.2, 5.0)
        check_range("cop_speed_gain", self.cop_speed_gain, 0.0, 20.0)
        check_range("cop_margin_per_l", self.cop_margin_per_l, 0.0, 0.1)
        check_range("speed_ki", self.speed_ki, 0.0, 20.0)
        check_range("speed_integral_max_g", self.speed_integral_max_g, 0.0, 1.0)
        check_range("step_speed_ki", self.step_speed_ki, 0.0, 5.0)
        check_range("step_speed_max_fraction", self.step_speed_max_fraction, 0.0, 1.0)
        check_range("step_speed_min_fraction", self.step_speed_min_fraction, 0.0, 0.9)
        check_range("cadence_exponent", self.cadence_exponent, 0.0, 2.0)
        check_range("pre_push_accel_g", self.pre_push_accel_g, 0.0, 2.0)
        check_range("pre_push_lead_ts", self.pre_push_lead_ts, 0.0, 1.0)
        check_range("pre_push_cop", self.pre_push_cop, 0.0, 1.0)
        if not isinstance(self.brake_guard, bool):
            raise ValueError(
                f"brake_guard={self.brake_guard!r} is not allowed; expected True or False"
            )
        if self.speed_max_froude is not None:
            check_range("speed_max_froude", self.speed_max_froude, 0.0, 2.0, low_inclusive=False)
        if not isinstance(self.capture_step, bool):
            raise ValueError(
                f"capture_step={self.capture_step!r} is not allowed; expected True or False"
            )
        check_range("capture_behind_l", self.capture_behind_l, 0.0, 1.0)
        check_range("capture_ahead_l", self.capture_ahead_l, 0.0, 1.0)
        if not isinstance(self.delay_compensation, bool):
            raise ValueError(
                f"delay_compensation={self.delay_compensation!r} is not allowed; expected True "
                "or False"
            )
        check_choice("backend", self.backend, CONTROLLER_BACKENDS)


PRE_PUSH_OFF_GAINS: Mapping[str, Any] = MappingProxyType(
    {
        "pre_push_accel_g": 1.21,
        "pre_push_lead_ts": 0.08,
        "pre_push_cop": 0.99,
        "max_lean_rad": 0.46,
        "speed_lean_gain": 1.45,
        "speed_push_gain": 0.3,
        "cop_speed_gain": 2.78,
        "speed_ki": 0.29,
        "speed_integral_max_g": 0.104,
        "placement_cv": 0.48,
        "placement_ca": 0.01,
        "swing_time_ts": 1.64,
        "cadence_exponent": 0.2,
        "step_speed_min_fraction": 0.01,
        "brake_guard": True,
        "speed_max_froude": 0.35,
    }
)
"""The pre-emptive push-off walk's ``ControllerConfig`` settings, read-only
(``ControllerConfig(**PRE_PUSH_OFF_GAINS)``; with :data:`PRE_PUSH_OFF_GAIT`, the env
keyword ``pre_push_off=True``): a push of 1.21 g from 0.08 sqrt(L/g) before the predicted
heel strike with the centre of pressure near the toe bound, the speed-loop, placement and
cadence gains that walk with it and the brake guard, the rounded best of ``eval/tune_controller.py
--objective push_off_guarded`` (the last of four stages, see that script), and the speed
governor at Froude 0.35, set by hand with the trunk lean of :data:`PRE_PUSH_OFF_GAIT`."""

PRE_PUSH_OFF_GAIT: Mapping[str, Any] = MappingProxyType({"trunk_lean_rad": 0.4})
"""The pre-emptive push-off walk's ``GaitConfig`` settings, read-only: the trunk's target
lean, four times the default's, set by hand above the search's bound of 0.3 rad (the
search's best lies on that bound): 0.4 rad is faster at 30 and 80 kg, and with the speed governor of
:data:`PRE_PUSH_OFF_GAINS` the 0.5 kg walker told to walk beyond its walking range walks
at the cap instead of hopping."""
