"""The paper's low-DOF walker, eqs. (6)-(7): a point mass on a spring-damper leg, with a torque.

State, in polar coordinates about the ground contact point GC: ``r`` [m], the distance from
GC to the centre of mass (the virtual leg's length), and ``theta`` [rad], the leg's angle
from the vertical, positive when the COM is ahead of GC.  With the leg's unloaded length
``l0``, stiffness ``k``, dashpot ``b``, rotational damping ``b_theta`` and contact torque
``tau`` (positive forward), the equations of motion are::

    r'' - r theta'^2 + g cos(theta) - (k / m)(l0 - r) + (b / m) r' = 0                 (6)
    r^2 theta'' + 2 r r' theta' - g r sin(theta) = tau / m - (b_theta / m) theta'      (7)

The virtual leg lumps both legs of the walker (its force is the total ground reaction), so
one *walking cycle* here is one stance of the virtual leg, from one ground contact to the
next; it sweeps from ``theta = -alpha`` to ``theta = +alpha`` with ``alpha`` the touchdown
angle.  At the transition the next contact point is placed ahead so that the new leg has
the same length ``r`` at ``theta = -alpha``; the COM velocity is continuous, so the new leg
meets the COM's downward-forward momentum as compression: the collision, whose energy the
spring stores and returns and the dashpot partly dissipates.  The total energy
(kinetic + potential + elastic) is continuous across the transition.

The torque law::

    tau = tau_a (1 + sin(theta) / sin(alpha)) - c m g r sin(theta)

The second term moves the centre of pressure with the COM across the support area (heel
to toe, and across both feet in double support; ``c`` = ``cp_tracking``), as the paper
motivates the contact torque.  ``tau_a`` is constant over each cycle and is solved for
(secant iteration, all walks of a batch at once) so that the cycle's average forward
acceleration ``(vx_end - vx_start) / T`` equals the requested ``a_aver``; its weight
``1 + sin(theta) / sin(alpha)`` (0 at contact, 2 at lift-off) puts the push or the braking
late in stance, where the trailing leg pushes off, so that braking does not stall the
walker before mid-stance.  A walk first settles on its periodic gait at the initial speed
(``tau_a`` solved for ``a_aver = 0``), then walks one measured cycle at the requested
acceleration.  The step length follows the speed by Alexander's law (see
:meth:`WalkerParams.touchdown_angle`).

A walk that falls (the leg collapses or the COM stalls and falls back), lifts off (the
leg would have to pull on the ground: running, not walking), or whose torque cannot be
found is flagged in :attr:`WalkResult.status` and never silently included in a curve.

All walks of a batch are integrated together with a vectorised fixed-step RK4 whose step
is a fixed fraction of each walker's pendulum time ``sqrt(l0 / g)``, so walkers of
different size take the same number of steps per cycle.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendon_walker_env._validate import (
    check_int_range,
    check_non_negative,
    check_positive,
    check_range,
)
from tendon_walker_env.analysis import energetics, scaling

DEFAULT_DIMENSIONLESS_STIFFNESS = 18.0
"""``k l0 / (m g)`` [-]; a human-like spring-mass walker uses about 18 (Geyer et al. 2006)."""
DEFAULT_DAMPING_RATIO = 0.30
"""``b / (2 sqrt(k m))`` [-] of the leg's dashpot, the collision losses of eq. (6)."""
DEFAULT_DIMENSIONLESS_ANGULAR_DAMPING = 0.01
"""``b_theta / (m sqrt(g l0^3))`` [-] of eq. (7)'s rotational damping."""
DEFAULT_CP_TRACKING = 0.5
"""``c`` [-]: the centre of pressure follows the COM by this fraction of its offset from GC."""
STEP_LENGTH_COEFFICIENT = 1.15
STEP_LENGTH_EXPONENT = 0.3
"""Alexander (1984): relative stride ``2.3 Fr^0.3``, so one step is ``1.15 Fr^0.3`` leg lengths."""
ACCEL_LIMIT_MPS2 = 1.2
"""Largest average acceleration magnitude a walk may request [m/s^2], the paper's Fig. 5 range."""

STATUS_OK = "ok"
STATUS_FELL = "fell"
STATUS_STALLED = "stalled"
STATUS_FLIGHT = "flight"
STATUS_NO_TORQUE = "torque_not_found"
STATUS_NOT_PERIODIC = "not_periodic"

_STEP_TIME_UNITS = 0.02  # RK4 step / sqrt(l0/g); a lossless stance keeps energy to 1e-8
_MAX_CYCLE_TIME_UNITS = 12.0  # a cycle this long (in sqrt(l0/g)) has stalled
_MIN_LEG_FRACTION = 0.5  # a leg compressed below this fraction of l0 has collapsed
_ACCEL_TOL_G = 1e-5  # torque solve tolerance on a_aver, as a fraction of g
_SECANT_ITERATIONS = 12
_WARMUP_CYCLES = 8
_PERIODIC_TOL = 2e-3  # relative change of the touchdown state between the last warm-up cycles
_SAMPLES_PER_CYCLE = 201


@dataclass(frozen=True, kw_only=True)
class WalkerParams:
    """Parameters of eqs. (6)-(7), in SI units.  Use :meth:`for_mass` for a scaled walker."""

    mass_kg: float
    """``m``: the lumped mass [kg]."""
    leg_length_m: float
    """``l0``: the spring's unloaded length [m]."""
    stiffness_npm: float
    """``k``: leg stiffness [N/m]."""
    damping_nspm: float
    """``b``: radial dashpot [N s/m]."""
    angular_damping_nms: float
    """``b_theta``: rotational damping [N m s]."""
    cp_tracking: float = DEFAULT_CP_TRACKING
    """``c`` in ``tau = tau_a - c m g r sin(theta)``, in [0, 1): the CP rolls from heel to toe."""
    touchdown_angle_rad: float | None = None
    """``alpha``: leg angle from vertical at contact and lift-off [rad], in (0, pi/3); ``None``
    chooses it from the speed by Alexander's step-length law (see :meth:`touchdown_angle`)."""
    gravity_mps2: float = scaling.STANDARD_GRAVITY_MPS2
    """``g`` [m/s^2]."""

    def __post_init__(self) -> None:
        check_positive("mass_kg", self.mass_kg)
        check_positive("leg_length_m", self.leg_length_m)
        check_positive("stiffness_npm", self.stiffness_npm)
        check_non_negative("damping_nspm", self.damping_nspm)
        check_non_negative("angular_damping_nms", self.angular_damping_nms)
        check_range("cp_tracking", self.cp_tracking, 0.0, 1.0, high_inclusive=False)
        if self.touchdown_angle_rad is not None:
            check_range(
                "touchdown_angle_rad",
                self.touchdown_angle_rad,
                0.0,
                np.pi / 3,
                low_inclusive=False,
                high_inclusive=False,
            )
        check_positive("gravity_mps2", self.gravity_mps2)

    @classmethod
    def for_mass(
        cls,
        mass_kg: float,
        *,
        dimensionless_stiffness: float = DEFAULT_DIMENSIONLESS_STIFFNESS,
        damping_ratio: float = DEFAULT_DAMPING_RATIO,
        dimensionless_angular_damping: float = DEFAULT_DIMENSIONLESS_ANGULAR_DAMPING,
        cp_tracking: float = DEFAULT_CP_TRACKING,
        touchdown_angle_rad: float | None = None,
        gravity_mps2: float = scaling.STANDARD_GRAVITY_MPS2,
    ) -> WalkerParams:
        """A walker of ``mass_kg`` by dynamic similarity (see :mod:`.scaling`).

        ``l0 ~ m^(1/3)``; ``k l0 / (m g)``, the damping ratio ``b / (2 sqrt(k m))`` and
        ``b_theta / (m sqrt(g l0^3))`` are held at the given dimensionless values.
        """
        check_positive("mass_kg", mass_kg)
        check_positive("dimensionless_stiffness", dimensionless_stiffness)
        check_non_negative("damping_ratio", damping_ratio)
        check_non_negative("dimensionless_angular_damping", dimensionless_angular_damping)
        leg = scaling.leg_length_m(mass_kg)
        stiffness = scaling.leg_stiffness_npm(mass_kg, dimensionless_stiffness, gravity_mps2)
        return cls(
            mass_kg=mass_kg,
            leg_length_m=leg,
            stiffness_npm=stiffness,
            damping_nspm=2.0 * damping_ratio * np.sqrt(stiffness * mass_kg),
            angular_damping_nms=dimensionless_angular_damping
            * mass_kg
            * np.sqrt(gravity_mps2 * leg**3),
            cp_tracking=cp_tracking,
            touchdown_angle_rad=touchdown_angle_rad,
            gravity_mps2=gravity_mps2,
        )

    @property
    def time_scale_s(self) -> float:
        """Pendulum time unit ``sqrt(l0 / g)`` [s]."""
        return scaling.time_scale_s(self.leg_length_m, self.gravity_mps2)

    def froude(self, speed_mps: float) -> float:
        """Froude number ``v^2 / (g l0)`` of walking at ``speed_mps`` [-]."""
        return scaling.froude_number(speed_mps, self.leg_length_m, self.gravity_mps2)

    def touchdown_angle(self, speed_mps: float) -> float:
        """``alpha`` [rad] at ``speed_mps``: the fixed value, or Alexander's law.

        Alexander's step length ``s = 1.15 Fr^0.3 l0`` with ``s = 2 l0 sin(alpha)`` gives
        ``sin(alpha) = 0.575 Fr^0.3``: slower walks take shorter steps, as animals do, and
        walkers at the same Froude number take the same angle (dynamic similarity).
        """
        if self.touchdown_angle_rad is not None:
            return self.touchdown_angle_rad
        sin_alpha = 0.5 * STEP_LENGTH_COEFFICIENT * self.froude(speed_mps) ** STEP_LENGTH_EXPONENT
        return float(np.arcsin(min(sin_alpha, np.sin(np.pi / 3))))


@dataclass(frozen=True)
class CycleTrajectory:
    """One walking cycle resampled at uniformly spaced instants (SI units, time from the start)."""

    t_s: np.ndarray
    r_m: np.ndarray
    theta_rad: np.ndarray
    x_m: np.ndarray
    """COM forward position from the cycle's ground contact point [m]."""
    z_m: np.ndarray
    """COM height above the ground [m]."""
    vx_mps: np.ndarray
    vz_mps: np.ndarray
    e_kv_j: np.ndarray
    e_kf_j: np.ndarray
    e_p_j: np.ndarray
    e_elastic_j: np.ndarray
    """Energy stored in the leg spring ``k (l0 - r)^2 / 2`` [J]."""


@dataclass(frozen=True)
class WalkResult:
    """One walk: the settled gait at ``speed_mps``, then one cycle at ``accel_mps2``."""

    params: WalkerParams
    speed_mps: float
    """Requested initial speed (forward COM velocity at the measured cycle's start) [m/s]."""
    accel_mps2: float
    """Requested average acceleration over the measured cycle [m/s^2]."""
    status: str
    """``"ok"``, or why the walk is not valid: ``fell``, ``stalled``, ``flight``,
    ``torque_not_found`` or ``not_periodic``."""
    accel_achieved_mps2: float = float("nan")
    """``(vx_end - vx_start) / T`` of the measured cycle [m/s^2]."""
    cycle_duration_s: float = float("nan")
    distance_m: float = float("nan")
    torque_nm: float = float("nan")
    """``tau_a`` of the measured cycle [N m] (see the torque law in the module docstring)."""
    recovery: energetics.RecoveryBreakdown | None = None
    cavagna: energetics.CavagnaBreakdown | None = None
    cost_of_transport: float = float("nan")
    """Positive contact-torque work / (m g distance) [-] (eq. 5); the spring is passive."""
    cost_of_transport_absolute: float = float("nan")
    """Absolute torque work / (m g distance) [-]."""
    trajectory: CycleTrajectory | None = field(default=None, repr=False)

    @property
    def valid(self) -> bool:
        """True when the walk stayed in the walking regime and met its requested acceleration."""
        return self.status == STATUS_OK

    @property
    def froude(self) -> float:
        """Froude number of the initial speed [-]."""
        return self.params.froude(self.speed_mps)


@dataclass(frozen=True)
class _Batch:
    """Per-walk parameters as arrays, so all walks integrate in one vectorised loop."""

    mass: np.ndarray
    l0: np.ndarray
    k_over_m: np.ndarray
    b_over_m: np.ndarray
    b_theta_over_m: np.ndarray
    cp_tracking: np.ndarray
    alpha: np.ndarray
    g: np.ndarray
    dt: np.ndarray

    @classmethod
    def of(cls, params: Sequence[WalkerParams], speeds_mps: Sequence[float] | np.ndarray) -> _Batch:
        def column(name: str) -> np.ndarray:
            return np.array([getattr(p, name) for p in params], dtype=float)

        mass = column("mass_kg")
        return cls(
            mass=mass,
            l0=column("leg_length_m"),
            k_over_m=column("stiffness_npm") / mass,
            b_over_m=column("damping_nspm") / mass,
            b_theta_over_m=column("angular_damping_nms") / mass,
            cp_tracking=column("cp_tracking"),
            alpha=np.array([p.touchdown_angle(v) for p, v in zip(params, speeds_mps, strict=True)]),
            g=column("gravity_mps2"),
            dt=_STEP_TIME_UNITS * np.array([p.time_scale_s for p in params]),
        )

    def take(self, index: np.ndarray) -> _Batch:
        return _Batch(*(getattr(self, name)[index] for name in self.__dataclass_fields__))


def _torque_over_m(state: np.ndarray, tau_over_m: np.ndarray, p: _Batch) -> np.ndarray:
    """Contact torque per unit mass [N m/kg]: the solved constant plus the CP roll-over term."""
    r, _, th, _ = state[:4]
    return tau_over_m * (1.0 + np.sin(th) / np.sin(p.alpha)) - p.cp_tracking * p.g * r * np.sin(th)


def _derivatives(state: np.ndarray, tau_over_m: np.ndarray, p: _Batch) -> np.ndarray:
    """``d/dt`` of the state rows ``(r, r', theta, theta', W+/m, |W|/m)``, eqs. (6)-(7).

    The last two rows integrate the contact torque's positive and absolute power per unit mass.
    """
    r, rd, th, thd = state[:4]
    torque = _torque_over_m(state, tau_over_m, p)
    rdd = r * thd**2 - p.g * np.cos(th) + p.k_over_m * (p.l0 - r) - p.b_over_m * rd
    thdd = (p.g * r * np.sin(th) - 2.0 * r * rd * thd + torque - p.b_theta_over_m * thd) / r**2
    power = torque * thd
    return np.array([rd, rdd, thd, thdd, np.maximum(power, 0.0), np.abs(power)])


def _rk4(state: np.ndarray, tau_over_m: np.ndarray, p: _Batch, dt: np.ndarray) -> np.ndarray:
    k1 = _derivatives(state, tau_over_m, p)
    k2 = _derivatives(state + 0.5 * dt * k1, tau_over_m, p)
    k3 = _derivatives(state + 0.5 * dt * k2, tau_over_m, p)
    k4 = _derivatives(state + dt * k3, tau_over_m, p)
    return state + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def cartesian_velocity(state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """COM forward and vertical velocity [m/s] from polar state rows ``(r, r', theta, theta')``."""
    r, rd, th, thd = state[:4]
    return rd * np.sin(th) + r * thd * np.cos(th), rd * np.cos(th) - r * thd * np.sin(th)


def touchdown_state(
    r_m: np.ndarray, vx_mps: np.ndarray, vz_mps: np.ndarray, alpha_rad: np.ndarray
) -> np.ndarray:
    """State rows at a new contact at ``theta = -alpha`` with leg length ``r`` and COM velocity.

    This is the step-to-step transition: the COM's position and velocity are continuous,
    only the contact point (the origin of the polar coordinates) moves ahead.  The work
    accumulators start at zero.
    """
    th = -alpha_rad
    rd = vx_mps * np.sin(th) + vz_mps * np.cos(th)
    thd = (vx_mps * np.cos(th) - vz_mps * np.sin(th)) / r_m
    zero = np.zeros_like(rd)
    return np.array([r_m, rd, th, thd, zero, zero], dtype=float)


@dataclass
class _StanceOutcome:
    end_state: np.ndarray
    duration_s: np.ndarray
    status: np.ndarray
    samples: list[np.ndarray] | None
    sample_times: list[np.ndarray] | None

    def recorded(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """(samples, sample_times) of a stance integrated with ``record``."""
        if self.samples is None or self.sample_times is None:
            raise ValueError("this stance was integrated without record=True")
        return self.samples, self.sample_times


def _integrate_stance(
    start: np.ndarray, tau_nm: np.ndarray, p: _Batch, record: bool
) -> _StanceOutcome:
    """Integrate one stance of every walk from ``theta = -alpha`` until ``theta = +alpha``.

    The last step of each walk is shortened so that it lands on ``theta = alpha`` (two secant
    corrections of the step length).  Walks that fall, stall or lift off stop where they fail.
    """
    walks = start.shape[1]
    tau_over_m = tau_nm / p.mass
    state = start.copy()
    time = np.zeros(walks)
    status = np.full(walks, STATUS_OK, dtype=object)
    active = np.ones(walks, dtype=bool)
    samples = [state.copy()] if record else None
    sample_times = [time.copy()] if record else None
    max_steps = int(np.ceil(_MAX_CYCLE_TIME_UNITS / _STEP_TIME_UNITS))
    for _ in range(max_steps):
        new = _rk4(state, tau_over_m, p, p.dt)
        step = p.dt.copy()
        crossed = active & (new[2] >= p.alpha)
        if crossed.any():
            step[crossed], new[:, crossed] = _land_on_alpha(state, new, tau_over_m, p, crossed)
        failed = active & _failure(new, p)
        status[failed] = [_failure_reason(new[:, i], p, i) for i in np.flatnonzero(failed)]
        moving = active & ~failed
        state[:, moving] = new[:, moving]
        time[moving] += step[moving]
        active &= ~crossed & ~failed
        if samples is not None and sample_times is not None:  # record
            samples.append(state.copy())
            sample_times.append(time.copy())
        if not active.any():
            break
    status[active] = STATUS_STALLED
    return _StanceOutcome(state, time, status, samples, sample_times)


def _land_on_alpha(
    state: np.ndarray, new: np.ndarray, tau_over_m: np.ndarray, p: _Batch, crossed: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    sub = p.take(crossed)
    s0, s1 = state[:, crossed], new[:, crossed]
    alpha, dt, tau = sub.alpha, sub.dt, tau_over_m[crossed]
    lo, hi = np.zeros_like(dt), dt.copy()
    th_lo, th_hi = s0[2] - alpha, s1[2] - alpha
    landed = s1
    for _ in range(3):
        frac_step = lo - th_lo * (hi - lo) / (th_hi - th_lo)
        landed = _rk4(s0, tau, sub, frac_step)
        miss = landed[2] - alpha
        below = miss < 0.0
        lo = np.where(below, frac_step, lo)
        th_lo = np.where(below, miss, th_lo)
        hi = np.where(below, hi, frac_step)
        th_hi = np.where(below, th_hi, miss)
    return frac_step, landed


def _failure(state: np.ndarray, p: _Batch) -> np.ndarray:
    r, rd, _, thd = state[:4]
    leg_force = p.k_over_m * (p.l0 - r) - p.b_over_m * rd  # per unit mass, along the leg
    return (r < _MIN_LEG_FRACTION * p.l0) | (thd <= 0.0) | (leg_force < 0.0) | ~np.isfinite(r)


def _failure_reason(state: np.ndarray, p: _Batch, i: int | np.integer[Any]) -> str:
    r, _, _, thd = state[:4]
    if not np.isfinite(r) or r < _MIN_LEG_FRACTION * p.l0[i]:
        return STATUS_FELL
    if thd <= 0.0:
        return STATUS_STALLED
    return STATUS_FLIGHT


def _accel_error(start: np.ndarray, outcome: _StanceOutcome, accel: np.ndarray) -> np.ndarray:
    vx0, _ = cartesian_velocity(start)
    vx1, _ = cartesian_velocity(outcome.end_state)
    achieved = (vx1 - vx0) / np.maximum(outcome.duration_s, 1e-12)
    return np.where(outcome.status == STATUS_OK, achieved - accel, np.nan)


def _solve_cycle(
    start: np.ndarray, accel: np.ndarray, tau_guess: np.ndarray, p: _Batch, record: bool = False
) -> tuple[np.ndarray, _StanceOutcome, np.ndarray]:
    """Find, for every walk at once, the constant torque that gives ``accel`` over one cycle.

    Returns the torques [N m], the stance integrated with them, and a mask of the walks
    whose torque met the tolerance.  The first secant step is the work a force ``m a``
    needs over one step length, ``m a 2 r sin(alpha)``, spread over the leg's sweep
    ``2 alpha``.
    """
    step_length = 2.0 * start[0] * np.sin(p.alpha)
    tau_a = tau_guess
    tau_b = tau_guess + p.mass * np.where(accel == 0.0, 0.01 * p.g, accel) * step_length / (
        2.0 * p.alpha
    )
    err_a = _accel_error(start, _integrate_stance(start, tau_a, p, False), accel)
    tolerance = _ACCEL_TOL_G * p.g
    for _ in range(_SECANT_ITERATIONS):
        outcome = _integrate_stance(start, tau_b, p, False)
        err_b = _accel_error(start, outcome, accel)
        if np.all(~np.isfinite(err_b) | (np.abs(err_b) < tolerance)):
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = (err_b - err_a) / (tau_b - tau_a)
        usable = np.isfinite(slope) & (slope != 0.0) & (np.abs(err_b) >= tolerance)
        tau_next = np.where(usable, tau_b - err_b / np.where(usable, slope, 1.0), tau_b)
        tau_a, err_a, tau_b = tau_b, err_b, tau_next
    outcome = _integrate_stance(start, tau_b, p, record)
    err = _accel_error(start, outcome, accel)
    return tau_b, outcome, np.isfinite(err) & (np.abs(err) < tolerance)


def _next_touchdown(outcome: _StanceOutcome, p: _Batch) -> np.ndarray:
    vx, vz = cartesian_velocity(outcome.end_state)
    return touchdown_state(outcome.end_state[0], vx, vz, p.alpha)


def _steady_start(params: Sequence[WalkerParams], speeds: np.ndarray) -> np.ndarray:
    """Touchdown state with a horizontal COM velocity and the leg at its static compression."""
    p = _Batch.of(params, speeds)
    r0 = p.l0 - p.g * np.cos(p.alpha) / p.k_over_m
    return touchdown_state(r0, speeds, np.zeros_like(speeds), p.alpha)


def simulate_walks(
    params: Sequence[WalkerParams],
    speeds_mps: Sequence[float],
    accels_mps2: Sequence[float],
    *,
    warmup_cycles: int = _WARMUP_CYCLES,
    keep_trajectory: bool = False,
) -> list[WalkResult]:
    """Simulate many walks at once: each settles at its speed, then walks one cycle at its accel.

    Args:
        params: one :class:`WalkerParams` per walk.
        speeds_mps: initial speed of each walk [m/s], > 0.
        accels_mps2: requested average acceleration of each walk's measured cycle [m/s^2],
            within [-1.2, 1.2].
        warmup_cycles: steady cycles before the measured one (>= 1), so the gait is periodic.
        keep_trajectory: attach the measured cycle's uniformly resampled trajectory.

    Returns:
        One :class:`WalkResult` per walk, in order; invalid walks say why in ``status``.
    """
    speeds = np.array([check_positive("speed_mps", v) for v in speeds_mps], dtype=float)
    accels = np.array(
        [check_range("accel_mps2", a, -ACCEL_LIMIT_MPS2, ACCEL_LIMIT_MPS2) for a in accels_mps2],
        dtype=float,
    )
    if not (len(params) == speeds.size == accels.size) or speeds.size == 0:
        raise ValueError(
            f"params, speeds_mps and accels_mps2 need one entry per walk, got "
            f"{len(params)}, {speeds.size} and {accels.size}"
        )
    check_int_range("warmup_cycles", warmup_cycles, 1)
    p = _Batch.of(params, speeds)
    state = _steady_start(params, speeds)
    tau = np.zeros(speeds.size)
    status = np.full(speeds.size, STATUS_OK, dtype=object)
    drift = np.zeros(speeds.size)
    for _ in range(warmup_cycles):
        live = np.flatnonzero(status == STATUS_OK)
        sub = p.take(live)
        tau[live], outcome, converged = _solve_cycle(
            state[:, live], np.zeros(live.size), tau[live], sub
        )
        status[live] = _merge_status(status[live], outcome.status, converged)
        settled = _next_touchdown(outcome, sub)
        drift[live] = np.max(
            np.abs(settled[:4] - state[:4, live]) / np.maximum(np.abs(state[:4, live]), 1e-9),
            axis=0,
        )
        state[:, live] = settled
    status[(status == STATUS_OK) & (drift > _PERIODIC_TOL)] = STATUS_NOT_PERIODIC
    live = np.flatnonzero(status == STATUS_OK)
    tau[live], outcome, converged = _solve_cycle(
        state[:, live], accels[live], tau[live], p.take(live), record=True
    )
    status[live] = _merge_status(status[live], outcome.status, converged)
    column = {int(walk): j for j, walk in enumerate(live)}
    return [
        _result(
            params[i],
            speeds[i],
            accels[i],
            status[i],
            tau[i],
            outcome,
            column.get(i),
            keep_trajectory,
        )
        for i in range(speeds.size)
    ]


def simulate_walk(
    params: WalkerParams,
    speed_mps: float,
    accel_mps2: float,
    *,
    warmup_cycles: int = _WARMUP_CYCLES,
    keep_trajectory: bool = False,
) -> WalkResult:
    """One walk; see :func:`simulate_walks` for the arguments."""
    return simulate_walks(
        [params],
        [speed_mps],
        [accel_mps2],
        warmup_cycles=warmup_cycles,
        keep_trajectory=keep_trajectory,
    )[0]


def _merge_status(status: np.ndarray, stance: np.ndarray, converged: np.ndarray) -> np.ndarray:
    merged = status.copy()
    fresh = merged == STATUS_OK
    merged[fresh & (stance != STATUS_OK)] = stance[fresh & (stance != STATUS_OK)]
    merged[(merged == STATUS_OK) & ~converged] = STATUS_NO_TORQUE
    return merged


def _result(
    params: WalkerParams,
    speed_mps: float,
    accel_mps2: float,
    status: str,
    tau_nm: float,
    outcome: _StanceOutcome,
    column: int | None,
    keep_trajectory: bool,
) -> WalkResult:
    """The result of one walk; ``column`` is its place in the measured cycle's ``outcome``."""
    if status != STATUS_OK or column is None:
        return WalkResult(params, float(speed_mps), float(accel_mps2), status)
    i = column
    trajectory = _resample(i, params, outcome)
    breakdown = energetics.recovery_ratio(trajectory.e_kv_j, trajectory.e_kf_j, trajectory.e_p_j)
    cavagna = energetics.recovery_ratio_cavagna(
        trajectory.e_kv_j, trajectory.e_kf_j, trajectory.e_p_j
    )
    distance = float(trajectory.x_m[-1] - trajectory.x_m[0])
    positive_work_j, absolute_work_j = params.mass_kg * outcome.end_state[4:6, i]
    return WalkResult(
        params,
        float(speed_mps),
        float(accel_mps2),
        status,
        accel_achieved_mps2=float(
            (trajectory.vx_mps[-1] - trajectory.vx_mps[0]) / trajectory.t_s[-1]
        ),
        cycle_duration_s=float(trajectory.t_s[-1]),
        distance_m=distance,
        torque_nm=float(tau_nm),
        recovery=breakdown,
        cavagna=cavagna,
        cost_of_transport=energetics.cost_of_transport(
            positive_work_j, params.mass_kg, params.gravity_mps2, distance
        ),
        cost_of_transport_absolute=energetics.cost_of_transport(
            absolute_work_j, params.mass_kg, params.gravity_mps2, distance
        ),
        trajectory=trajectory if keep_trajectory else None,
    )


def _resample(i: int, params: WalkerParams, outcome: _StanceOutcome) -> CycleTrajectory:
    """The recorded stance of walk ``i`` at ``_SAMPLES_PER_CYCLE`` uniform instants.

    The RK4 samples (50 per pendulum time unit ``sqrt(l0 / g)``) are interpolated linearly.
    """
    samples, sample_times = outcome.recorded()
    times = np.array([t[i] for t in sample_times])
    states = np.array([s[:, i] for s in samples])
    keep = np.concatenate([[True], np.diff(times) > 0.0])
    times, states = times[keep], states[keep]
    t = np.linspace(0.0, times[-1], _SAMPLES_PER_CYCLE)
    r, rd, th, thd = (np.interp(t, times, states[:, j]) for j in range(4))
    vx, vz = cartesian_velocity(np.array([r, rd, th, thd]))
    m, g = params.mass_kg, params.gravity_mps2
    z = r * np.cos(th)
    return CycleTrajectory(
        t_s=t,
        r_m=r,
        theta_rad=th,
        x_m=r * np.sin(th),
        z_m=z,
        vx_mps=vx,
        vz_mps=vz,
        e_kv_j=0.5 * m * vz**2,
        e_kf_j=0.5 * m * vx**2,
        e_p_j=m * g * z,
        e_elastic_j=0.5 * params.stiffness_npm * (params.leg_length_m - r) ** 2,
    )


def stance_energy_j(params: WalkerParams, state: np.ndarray) -> np.ndarray:
    """Total mechanical energy [J] (kinetic + potential + elastic) of polar states (4, samples)."""
    r, rd, th, thd = state[:4]
    m = params.mass_kg
    kinetic = 0.5 * m * (rd**2 + (r * thd) ** 2)
    potential = m * params.gravity_mps2 * r * np.cos(th)
    elastic = 0.5 * params.stiffness_npm * (params.leg_length_m - r) ** 2
    return kinetic + potential + elastic


def integrate_stance(
    params: WalkerParams, speed_mps: float, start: np.ndarray, torque_nm: float = 0.0
) -> tuple[np.ndarray, np.ndarray, str]:
    """Integrate one stance of one walker from polar ``start`` (r, r', theta, theta').

    ``speed_mps`` sets the touchdown angle (see :meth:`WalkerParams.touchdown_angle`).
    Returns the sample times [s], the states (6, samples) at those times (the RK4 steps, the
    last one landing on ``theta = alpha``; rows 4-5 are the torque's positive and absolute
    work per unit mass [J/kg]) and the status.  For tests and plots.
    """
    p = _Batch.of([params], [speed_mps])
    begin = np.zeros((6, 1))
    begin[:4, 0] = np.asarray(start, dtype=float)
    outcome = _integrate_stance(begin, np.array([float(torque_nm)]), p, True)
    samples, sample_times = outcome.recorded()
    times = np.array([t[0] for t in sample_times])
    states = np.array([s[:, 0] for s in samples]).T
    keep = np.concatenate([[True], np.diff(times) > 0.0])
    return times[keep], states[:, keep], str(outcome.status[0])
