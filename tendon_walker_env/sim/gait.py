"""Block (a): the nominal joint-angle generator.

The gait is indexed by contact events, not by one global clock: each step starts at the
touchdown of the new stance foot, and the references are functions of the normalised time
in the step ``tau = t_step / T`` (``T`` the step's duration: the nominal swing time, a fixed
multiple of sqrt(L/g), times the cadence law's factor at the step's Froude number, so gaits
of different masses are dynamically similar; ``NominalGait.step_duration_s``).  Swing-leg
references are smooth minimum-jerk segments, so their velocities and accelerations are
analytic and feed the inverse dynamics.

Angles that matter for balance are set in the world frame (the swing thigh's angle to the
vertical, the swing foot's pitch) and converted to joint angles with the measured trunk
pitch, as SIMBICON (Yin et al. 2007) does; the swing thigh's final angle comes from the
target speed (a symmetric step of length v* T) plus foot-placement feedback, see
``NominalController``.

The target speed follows ``SpeedProfile``: ``steady_cycles`` cycles at the initial speed,
then a ramp at ``accel_mps2`` until a speed bound, then (by ``speed_profile``) steady for
ever, or ramps back and forth between the bounds with ``hold_cycles`` steady cycles
between them, at ``|accel_mps2|`` or at magnitudes drawn at random per ramp, or ramps at
drawn magnitudes between speed levels drawn at random, with holds between them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tendon_walker_env.config import GaitConfig, ResolvedGait

SWING_KNEE_PEAK_TAU = 0.3
"""Normalised swing time of peak knee flexion [-]."""
SWING_KNEE_EXTENDED_TAU = 0.85
"""Normalised swing time by which the knee has re-extended for touchdown [-]."""
SWING_KNEE_TOUCHDOWN_RAD = 0.08
"""Swing-knee flexion at touchdown [rad]: nearly straight, as in human heel strike."""
SWING_ANKLE_MAX_RAD = 0.5
"""Largest swing-ankle dorsiflexion the swing-foot target may ask for [rad]."""
SWING_THIGH_TAU = 0.55
"""Normalised swing time by which the swing thigh reaches its placement angle [-]."""
PUSH_OFF_START_TAU = 0.55
"""Normalised step time at which the stance ankle starts to push off [-]."""
STANCE_KNEE_SETTLE_TAU = 0.15
"""Normalised step time by which the stance knee has moved from its touchdown flexion to
the stance flexion [-].  Settling within the loading response keeps the leg from
rebounding off the ground in mid-stance: with 0.3 (the knee still moving at tau 0.2-0.6)
no foot touches the floor in 16 % of the physics steps (30 kg 0.8 and 1.0 m/s, 80 kg 0.6
and 0.8 m/s, 0.5 kg 0.5 m/s; zero residual, 10 s, 12 seeds), with 0.15 in 8 % (one of the 60
walks, 30 kg at 1 m/s, falls either way); 0.1 and 0.05 bounce more again (the knee's fast
acceleration through the feedforward)."""
CADENCE_REFERENCE_FROUDE = 0.2
"""Froude number v^2 / (g L) at which a step lasts the nominal ``swing_time_s`` [-]."""
CADENCE_FACTOR_RANGE = (0.6, 1.6)
"""Bounds of a step's duration over the nominal swing time [-] (the cadence law's clip)."""
TOUCHDOWN_LEG_FRACTION = 0.95
"""Hip height at touchdown over the leg length [-], for the nominal step geometry."""


def blend(start: float, end: float, tau: float, duration_s: float) -> tuple[float, float, float]:
    """Angle, rate and acceleration of a minimum-jerk move from ``start`` to ``end``.

    ``tau`` is the normalised time of the move and ``duration_s`` [s] its length, so the
    returned rate [unit/s] and acceleration [unit/s^2] are time derivatives.
    """
    # s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and its derivatives; held at the ends.
    if tau <= 0.0:
        s, ds, dds = 0.0, 0.0, 0.0
    elif tau >= 1.0:
        s, ds, dds = 1.0, 0.0, 0.0
    else:
        t2 = tau * tau
        s = t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2)
        ds = 30.0 * t2 * (1.0 - tau) ** 2
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    delta = end - start
    return start + delta * s, delta * ds / duration_s, delta * dds / duration_s**2


PROFILE_MODES = ("single", "alternating", "random", "levels")
"""Allowed ``GaitConfig.speed_profile`` values (index = the compiled core's mode code)."""
PROFILE_DRAWS = 32
"""Ramp accelerations (and, in the ``"levels"`` profile, ramp end speeds) pre-drawn at
reset in the ``"random"`` and ``"levels"`` profiles; ramp k uses draw k mod
``PROFILE_DRAWS`` [-]."""
RANDOM_ACCEL_MIN_FRACTION = 0.25
"""Lower end of the ``"random"`` and ``"levels"`` profiles' ramp accelerations as a
fraction of ``|accel_mps2|`` [-]: each ramp's magnitude is uniform in [0.25, 1] x
|accel_mps2|."""

LEVEL_TOLERANCE_MPS = 1e-9
"""Speeds closer than this are the same level [m/s] (an initial speed given as 0.7 is the
level linspace puts at 0.7000000000000001)."""


@dataclass
class SpeedProfile:
    """Target forward speed v*(t) [m/s] and target acceleration [m/s^2].

    The first ramp begins when the controller reports ``steady_cycles`` completed cycles
    (``cycle_completed``, or ``start_ramp``); it starts from ``speed_mps`` in the direction of
    ``accel_mps2`` and runs until it reaches ``speed_max_mps`` or ``speed_min_mps``.  Then,
    by ``speed_profile``:

    - ``"single"``: the bound is held for ever.
    - ``"alternating"``: the bound is held for ``hold_cycles`` completed cycles, then a ramp
      at the same ``|accel_mps2|`` runs to the other bound, and so on for ever.
    - ``"random"``: as alternating, but ramp k's magnitude is ``accel_draws[k mod
      PROFILE_DRAWS]``, uniform in [``RANDOM_ACCEL_MIN_FRACTION``, 1] x ``|accel_mps2|``,
      drawn at ``reset`` from the rng the controller is reset with (so a seed gives the
      same walk with either controller backend).
    - ``"levels"``: ramp k runs from the speed held to ``level_draws[k mod PROFILE_DRAWS]``,
      one of ``speed_levels`` speeds evenly spaced over [``speed_min_mps``,
      ``speed_max_mps``] (uniform among those other than the speed it starts from, so
      the first ramp's direction is the draw's, not ``accel_mps2``'s), at the
      ``"random"`` profile's magnitudes; the level is held for ``hold_cycles`` completed
      cycles before the next ramp.  Every cycle of a hold starts at a level, so with
      levels at the paper's speeds the walk visits each Fig. 5 panel at accelerations
      of both signs up to ``|accel_mps2|``.

    State (exported by the controller): ``ramp_start_s`` (None while no ramp runs),
    ``ramp_start_speed_mps``, ``ramp_end_speed_mps`` and ``ramp_accel_mps2`` (the running or
    last ramp's start speed, the speed it ends at and its signed acceleration),
    ``hold_speed_mps`` (the target while no ramp runs), ``segment`` (ramps started),
    ``hold_cycles_done``, ``accel_draws`` and ``level_draws``.

    ``gait`` is resolved (``GaitConfig.resolved``): the profile reads its speeds.
    """

    gait: ResolvedGait
    ramp_start_s: float | None = None

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """A new walk: steady at ``speed_mps``; the ``"random"`` and ``"levels"`` profiles
        draw their ramp accelerations (then, ``"levels"``, their end speeds) from ``rng``
        (nothing is drawn in the other modes; without an rng the draws are 0: ramps of
        zero acceleration, i.e. steady, until a reset with one)."""
        g = self.gait
        self.ramp_start_s = None
        self.ramp_start_speed_mps = g.speed_mps
        self.ramp_end_speed_mps = g.speed_max_mps if g.accel_mps2 >= 0.0 else g.speed_min_mps
        self.ramp_accel_mps2 = g.accel_mps2
        self.hold_speed_mps = g.speed_mps
        self.segment = 0
        self.hold_cycles_done = 0
        self.accel_draws = np.zeros(PROFILE_DRAWS)
        self.level_draws = np.full(PROFILE_DRAWS, float(g.speed_mps))
        if g.speed_profile in ("random", "levels") and rng is not None:
            fractions = rng.uniform(RANDOM_ACCEL_MIN_FRACTION, 1.0, PROFILE_DRAWS)
            self.accel_draws = abs(g.accel_mps2) * fractions
        if g.speed_profile == "levels" and rng is not None:
            self.level_draws = self._draw_levels(rng)
        if g.steady_cycles == 0:
            self._start_ramp(0.0)

    def speed_levels_mps(self) -> np.ndarray:
        """The ``"levels"`` profile's speeds [m/s]: ``speed_levels`` evenly over the bounds."""
        g = self.gait
        return np.linspace(g.speed_min_mps, g.speed_max_mps, g.speed_levels)

    def _draw_levels(self, rng: np.random.Generator) -> np.ndarray:
        """Each ramp's end speed [m/s]: a level other than the one the ramp starts from."""
        levels = self.speed_levels_mps()
        fractions = rng.uniform(0.0, 1.0, PROFILE_DRAWS)
        draws, previous = np.empty(PROFILE_DRAWS), float(self.gait.speed_mps)
        for k, fraction in enumerate(fractions.tolist()):
            others = levels[np.abs(levels - previous) > LEVEL_TOLERANCE_MPS]
            pick = min(int(fraction * len(others)), len(others) - 1)
            previous = draws[k] = float(others[pick])
        return draws

    def start_ramp(self, time_s: float) -> None:
        """Start the first ramp at ``time_s`` [s] if it has not started yet."""
        if self.segment == 0:
            self._start_ramp(time_s)

    def cycle_completed(self, time_s: float, cycle_count: int) -> None:
        """The controller completed its ``cycle_count``-th cycle at ``time_s`` [s]."""
        if self.segment == 0:
            if cycle_count >= self.gait.steady_cycles:
                self._start_ramp(time_s)
        elif self.ramp_start_s is None:
            self.hold_cycles_done += 1
            if self.hold_cycles_done >= self.gait.hold_cycles:
                self._start_ramp(time_s)

    def _start_ramp(self, time_s: float) -> None:
        g = self.gait
        k = self.segment % PROFILE_DRAWS
        if g.speed_profile == "levels":
            end = float(self.level_draws[k])
            direction = 1.0 if end > self.hold_speed_mps else -1.0
        else:
            if self.segment == 0:
                direction = 1.0 if g.accel_mps2 >= 0.0 else -1.0
            else:  # back towards the other bound
                direction = -1.0 if self.ramp_accel_mps2 > 0.0 else 1.0
            end = g.speed_max_mps if direction > 0.0 else g.speed_min_mps
        if g.speed_profile in ("random", "levels"):
            magnitude = float(self.accel_draws[k])
        else:
            magnitude = abs(g.accel_mps2)
        self.ramp_end_speed_mps = end
        self.ramp_accel_mps2 = direction * magnitude
        self.ramp_start_speed_mps = self.hold_speed_mps
        self.ramp_start_s = time_s
        self.segment += 1

    def _end_ramp(self, end_mps: float) -> None:
        if self.gait.speed_profile != "single":  # "single" holds the bound for ever
            self.ramp_start_s = None
            self.hold_speed_mps = end_mps
            self.hold_cycles_done = 0

    def target(self, time_s: float) -> tuple[float, float]:
        """(target speed [m/s], target acceleration [m/s^2]) at ``time_s`` [s]; a ramp that
        reaches the speed it runs towards (``ramp_end_speed_mps``: a bound, or the drawn
        level) ends there."""
        if self.ramp_start_s is None or self.ramp_accel_mps2 == 0.0:
            return self.hold_speed_mps, 0.0
        accel, end = self.ramp_accel_mps2, self.ramp_end_speed_mps
        speed = self.ramp_start_speed_mps + accel * max(time_s - self.ramp_start_s, 0.0)
        if (accel > 0.0 and speed >= end) or (accel < 0.0 and speed <= end):
            self._end_ramp(end)
            return end, 0.0
        return speed, accel


@dataclass(frozen=True)
class NominalGait:
    """Joint-space references of one step, given the normalised step time ``tau``.

    Every segment takes the step's duration ``duration_s`` [s] (the cadence law's
    ``step_duration_s``); ``None`` means the nominal ``swing_time_s``.

    Attributes:
        gait: The gait configuration.
        leg_length_m: Unloaded leg length L [m].
        swing_time_s: Nominal swing duration T_swing [s], at ``CADENCE_REFERENCE_FROUDE``.
        cadence_exponent: Exponent c of the cadence law (see ``step_duration_s``) [-].
        gravity_mps2: Gravity [m/s^2], for the Froude number.
    """

    gait: GaitConfig
    leg_length_m: float
    swing_time_s: float
    cadence_exponent: float = 0.0
    gravity_mps2: float = 9.81

    @property
    def cadence_reference_speed_mps(self) -> float:
        """Speed at ``CADENCE_REFERENCE_FROUDE`` for this leg [m/s]."""
        return math.sqrt(CADENCE_REFERENCE_FROUDE * self.gravity_mps2 * self.leg_length_m)

    def step_duration_s(self, speed_mps: float) -> float:
        """Duration of a step planned at ``speed_mps`` [s]: the cadence law.

        ``T = swing_time_s x clip((v / v_ref)^(-c), CADENCE_FACTOR_RANGE)``, with v_ref the
        speed at ``CADENCE_REFERENCE_FROUDE``: by dynamic similarity a step lasts a fixed
        multiple of sqrt(L/g) at a given Froude number, and walkers raise their cadence with
        speed (Alexander's step length 1.15 Fr^0.3 L over the speed gives
        T ~ Fr^-0.2 ~ v^-0.4, i.e. c = 0.4).  c = 0 keeps the nominal swing time.
        """
        ratio = max(speed_mps, 1e-9) / self.cadence_reference_speed_mps
        factor = ratio**-self.cadence_exponent
        low, high = CADENCE_FACTOR_RANGE
        return self.swing_time_s * min(max(factor, low), high)

    def _duration(self, duration_s: float | None) -> float:
        return self.swing_time_s if duration_s is None else duration_s

    def touchdown_thigh_angle_rad(self, speed_mps: float, duration_s: float | None = None) -> float:
        """Nominal swing-thigh angle ahead of vertical at touchdown [rad] for ``speed_mps``.

        A symmetric step puts the foot half a step ahead of the hip; the step lasts
        ``duration_s``, so half a step is v* T / 2 over a hip ``TOUCHDOWN_LEG_FRACTION`` L
        high.
        """
        half_step_m = 0.5 * speed_mps * self._duration(duration_s)
        return math.atan2(half_step_m, TOUCHDOWN_LEG_FRACTION * self.leg_length_m)

    def swing_thigh(self, tau: float, start_rad: float, end_rad: float, duration_s=None):
        """World angle of the swing thigh ahead of vertical [rad], rate, acceleration."""
        duration = self._duration(duration_s)
        return blend(start_rad, end_rad, tau / SWING_THIGH_TAU, SWING_THIGH_TAU * duration)

    def swing_knee(self, tau: float, liftoff_rad: float, duration_s=None):
        """Swing-knee flexion [rad], rate [rad/s], acceleration [rad/s^2]."""
        duration = self._duration(duration_s)
        peak = self.gait.swing_knee_flexion_rad
        if tau < SWING_KNEE_PEAK_TAU:
            return blend(
                liftoff_rad, peak, tau / SWING_KNEE_PEAK_TAU, SWING_KNEE_PEAK_TAU * duration
            )
        span = SWING_KNEE_EXTENDED_TAU - SWING_KNEE_PEAK_TAU
        local = (tau - SWING_KNEE_PEAK_TAU) / span
        return blend(peak, SWING_KNEE_TOUCHDOWN_RAD, local, span * duration)

    def swing_ankle(self, shank_rotation_rad: float, shank_rate_radps: float):
        """Swing-ankle dorsiflexion [rad], rate, acceleration that hold the foot at the world
        pitch ``GaitConfig.swing_foot_pitch_rad`` (toe up).

        ``shank_rotation_rad`` is the shank's measured world rotation about +y (positive
        with the foot behind the knee); the foot's world pitch is that minus the ankle angle.
        """
        angle = shank_rotation_rad - self.gait.swing_foot_pitch_rad
        if angle > SWING_ANKLE_MAX_RAD:
            return SWING_ANKLE_MAX_RAD, 0.0, 0.0
        return angle, shank_rate_radps, 0.0

    def stance_knee(self, tau: float, touchdown_rad: float, duration_s=None):
        """Stance-knee flexion [rad], rate, acceleration: from touchdown to the stance value.

        The blend takes ``STANCE_KNEE_SETTLE_TAU`` of the step's duration.
        """
        span = STANCE_KNEE_SETTLE_TAU
        return blend(
            touchdown_rad,
            self.gait.stance_knee_flexion_rad,
            tau / span,
            span * self._duration(duration_s),
        )

    def push_off(self, tau: float, amplitude_rad: float, duration_s=None):
        """Extra stance-ankle plantar-flexion [rad], rate, acceleration (late stance)."""
        span = 1.0 - PUSH_OFF_START_TAU
        local = (tau - PUSH_OFF_START_TAU) / span
        return blend(0.0, amplitude_rad, local, span * self._duration(duration_s))
