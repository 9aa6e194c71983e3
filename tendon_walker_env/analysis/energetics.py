"""Mechanical energetics of walking: COM energies, recovery ratio, cost of transport.

The recovery ratio is the paper's eqs. (1)-(4), generalised to accelerating and
decelerating walks, as this package reads them (below).  Over one analysis window
(one walking cycle, sampled at ``n + 1`` uniformly spaced instants) with COM
height ``z``, forward velocity ``vx``, vertical velocity ``vz``, mass ``m`` and
gravity ``g``::

    E_kv = m vz^2 / 2,  E_kf = m vx^2 / 2,  E_p = m g z,  E_ext = E_kv + E_kf + E_p
    d(.)_i = (.)_i - (.)_{i-1},  i = 1..n;   D = E_kf,n - E_kf,0   (the cycle's change)
    pos(x) = (1 + sign x) x / 2 = max(x, 0)
    K_V = sum pos(dE_kv_i),  P = sum pos(dE_p_i),  K_F = sum pos(dE_kf_i - D / n)
    W*  = sum pos(dE_ext_i) - D
    RR  = (K_V + P + K_F - W*) / (K_V + P + K_F)

``D / n`` spreads the cycle's net change of forward kinetic energy uniformly
over its increments, so the acceleration itself is not counted as a fluctuation,
and ``W*`` discounts the external work that went into that change.  At zero
acceleration (``D = 0``) this is Cavagna's recovery with the vertical kinetic and
potential terms counted separately.  Cavagna's classic form,
``(W_v + W_f - W_ext) / (W_v + W_f)`` with ``W_v`` the positive increments of
``E_p + E_kv``, ``W_f`` those of ``E_kf`` and ``W_ext`` those of ``E_ext``, is
:func:`recovery_ratio_cavagna` (Cavagna, Thys and Zamboni 1976: humans reach
about 65 % at intermediate walking speed).

Cost of transport (eq. 5): energy consumed / (weight x distance), here the
actuators' mechanical work over the distance walked, weight ``m g``.

Every function checks its input and raises ``ValueError`` saying what is wrong.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tendon_walker_env._validate import check_positive

MIN_SAMPLES = 3
"""Fewest samples of a window: two increments are the least that can exchange energy."""
_UNIFORM_RTOL = 1e-6


@dataclass(frozen=True)
class ComEnergies:
    """Mechanical energies of the centre of mass over a window [J], one value per sample."""

    e_kv_j: np.ndarray
    """Kinetic energy of vertical motion ``m vz^2 / 2`` [J]."""
    e_kf_j: np.ndarray
    """Kinetic energy of forward motion ``m vx^2 / 2`` [J]."""
    e_p_j: np.ndarray
    """Gravitational potential energy ``m g z`` [J]."""

    @property
    def e_ext_j(self) -> np.ndarray:
        """External (total COM) mechanical energy ``E_kv + E_kf + E_p`` [J]."""
        return self.e_kv_j + self.e_kf_j + self.e_p_j


@dataclass(frozen=True)
class RecoveryBreakdown:
    """The generalised recovery ratio of eqs. (1)-(4) and the parts it is made of."""

    recovery_ratio: float
    """``(K_V + P + K_F - W*) / (K_V + P + K_F)`` [-]."""
    k_v_j: float
    """Positive increments of vertical kinetic energy, eq. (2) [J]."""
    p_j: float
    """Positive increments of potential energy, eq. (3) [J]."""
    k_f_j: float
    """Positive increments of forward kinetic energy less the share ``D / n``, eq. (4) [J]."""
    w_star_j: float
    """Positive external work less the cycle's forward kinetic energy change ``D`` [J]."""
    delta_e_kf_cycle_j: float
    """``D``: forward kinetic energy at the window's end minus at its start [J]."""


@dataclass(frozen=True)
class CavagnaBreakdown:
    """Cavagna's classic recovery ``(W_v + W_f - W_ext) / (W_v + W_f)`` and its parts."""

    recovery_ratio: float
    """``(W_v + W_f - W_ext) / (W_v + W_f)`` [-]."""
    w_v_j: float
    """Positive increments of ``E_p + E_kv`` [J]."""
    w_f_j: float
    """Positive increments of ``E_kf`` [J]."""
    w_ext_j: float
    """Positive increments of ``E_ext`` [J]."""


def _series(name: str, values: object, min_samples: int = MIN_SAMPLES) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise ValueError(f"{name} must be a 1-D series, got shape {array.shape}")
    if array.size < min_samples:
        raise ValueError(f"{name} has {array.size} samples; at least {min_samples} are needed")
    if not np.all(np.isfinite(array)):
        bad = int(np.flatnonzero(~np.isfinite(array))[0])
        raise ValueError(f"{name} has a non-finite value {array[bad]!r} at index {bad}")
    return array


def _same_length(**series: np.ndarray) -> None:
    lengths = {name: array.size for name, array in series.items()}
    if len(set(lengths.values())) > 1:
        listed = ", ".join(f"{name}={size}" for name, size in lengths.items())
        raise ValueError(f"series must have equal lengths, got {listed}")


def check_uniform_time(t_s: object) -> np.ndarray:
    """Return ``t_s`` as an array, or raise unless it increases in equal steps."""
    t = _series("t_s", t_s)
    dt = np.diff(t)
    if np.any(dt <= 0.0):
        bad = int(np.flatnonzero(dt <= 0.0)[0])
        raise ValueError(f"t_s must increase strictly; t_s[{bad + 1}]={t[bad + 1]!r} <= {t[bad]!r}")
    if np.max(np.abs(dt - dt.mean())) > _UNIFORM_RTOL * max(dt.mean(), abs(t).max()):
        raise ValueError(
            f"t_s must be uniformly spaced; steps range from {dt.min()!r} to {dt.max()!r} s"
        )
    return t


def com_energies(
    height_m: object, vx_mps: object, vz_mps: object, mass_kg: float, gravity_mps2: float
) -> ComEnergies:
    """COM energies [J] from height [m], forward and vertical velocity [m/s], mass, gravity.

    The potential energy is measured from ``z = 0``; only its increments matter.
    """
    mass_kg = check_positive("mass_kg", mass_kg)
    gravity_mps2 = check_positive("gravity_mps2", gravity_mps2)
    z = _series("height_m", height_m)
    vx = _series("vx_mps", vx_mps)
    vz = _series("vz_mps", vz_mps)
    _same_length(height_m=z, vx_mps=vx, vz_mps=vz)
    return ComEnergies(
        e_kv_j=0.5 * mass_kg * vz**2,
        e_kf_j=0.5 * mass_kg * vx**2,
        e_p_j=mass_kg * gravity_mps2 * z,
    )


def _energy_triplet(
    e_kv_j: object, e_kf_j: object, e_p_j: object
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    kv = _series("e_kv_j", e_kv_j)
    kf = _series("e_kf_j", e_kf_j)
    p = _series("e_p_j", e_p_j)
    _same_length(e_kv_j=kv, e_kf_j=kf, e_p_j=p)
    return kv, kf, p


def _positive_sum(increments: np.ndarray) -> float:
    return float(np.sum(np.maximum(increments, 0.0)))


def _ratio(numerator: float, denominator: float, what: str) -> float:
    # A window with no energy fluctuation has no recovery to speak of; 0/0 is not 1.
    if denominator <= 0.0:
        raise ValueError(
            f"the window has no positive {what} increments (denominator {denominator!r} J); "
            "the recovery ratio is undefined for a window without energy fluctuation"
        )
    return numerator / denominator


def recovery_ratio(e_kv_j: object, e_kf_j: object, e_p_j: object) -> RecoveryBreakdown:
    """The generalised recovery ratio, eqs. (1)-(4), of one window of uniformly sampled energies.

    Args:
        e_kv_j, e_kf_j, e_p_j: vertical kinetic, forward kinetic and potential energy [J] at
            ``n + 1 >= 3`` uniformly spaced instants spanning one walking cycle.

    Returns:
        The ratio and its parts; see :class:`RecoveryBreakdown`.
    """
    kv, kf, p = _energy_triplet(e_kv_j, e_kf_j, e_p_j)
    n = kv.size - 1
    cycle_change = float(kf[-1] - kf[0])
    k_v = _positive_sum(np.diff(kv))
    pot = _positive_sum(np.diff(p))
    k_f = _positive_sum(np.diff(kf) - cycle_change / n)
    w_star = _positive_sum(np.diff(kv + kf + p)) - cycle_change
    denominator = k_v + pot + k_f
    ratio = _ratio(denominator - w_star, denominator, "K_V + P + K_F")
    return RecoveryBreakdown(
        recovery_ratio=ratio,
        k_v_j=k_v,
        p_j=pot,
        k_f_j=k_f,
        w_star_j=w_star,
        delta_e_kf_cycle_j=cycle_change,
    )


def recovery_ratio_cavagna(e_kv_j: object, e_kf_j: object, e_p_j: object) -> CavagnaBreakdown:
    """Cavagna's classic recovery ``(W_v + W_f - W_ext) / (W_v + W_f)`` of one window [-]."""
    kv, kf, p = _energy_triplet(e_kv_j, e_kf_j, e_p_j)
    w_v = _positive_sum(np.diff(p + kv))
    w_f = _positive_sum(np.diff(kf))
    w_ext = _positive_sum(np.diff(p + kv + kf))
    ratio = _ratio(w_v + w_f - w_ext, w_v + w_f, "W_v + W_f")
    return CavagnaBreakdown(recovery_ratio=ratio, w_v_j=w_v, w_f_j=w_f, w_ext_j=w_ext)


def recovery_from_com(
    t_s: object,
    height_m: object,
    vx_mps: object,
    vz_mps: object,
    mass_kg: float,
    gravity_mps2: float,
) -> tuple[RecoveryBreakdown, CavagnaBreakdown]:
    """Both recovery ratios of one walking cycle from its COM trajectory.

    ``t_s`` [s] must be uniformly spaced (eq. 4 spreads the cycle's kinetic energy change
    evenly over the increments), and every series must have its length.
    """
    t = check_uniform_time(t_s)
    energies = com_energies(height_m, vx_mps, vz_mps, mass_kg, gravity_mps2)
    _same_length(t_s=t, height_m=energies.e_p_j)
    return (
        recovery_ratio(energies.e_kv_j, energies.e_kf_j, energies.e_p_j),
        recovery_ratio_cavagna(energies.e_kv_j, energies.e_kf_j, energies.e_p_j),
    )


def positive_work_j(power_w: object, dt_s: float) -> float:
    """Positive mechanical work [J] of a power series [W] sampled every ``dt_s`` [s].

    ``power_w`` may be 1-D (one actuator) or 2-D ``(samples, actuators)``; each actuator's
    positive power is counted separately, since one motor cannot be paid by another's braking.
    """
    return float(np.sum(np.maximum(_power(power_w), 0.0)) * check_positive("dt_s", dt_s))


def absolute_work_j(power_w: object, dt_s: float) -> float:
    """Absolute mechanical work [J] (positive plus negative, both counted) of a power series."""
    return float(np.sum(np.abs(_power(power_w))) * check_positive("dt_s", dt_s))


def _power(power_w: object) -> np.ndarray:
    power = np.asarray(power_w, dtype=float)
    if power.ndim not in (1, 2) or power.shape[0] < 1:
        raise ValueError(f"power_w must be 1-D or 2-D (samples, actuators), got {power.shape}")
    if not np.all(np.isfinite(power)):
        raise ValueError("power_w has non-finite values")
    return power


def cost_of_transport(
    work_j: float, mass_kg: float, gravity_mps2: float, distance_m: float
) -> float:
    """Eq. (5): energy consumed / (weight x distance walked) [-].

    Args:
        work_j: energy the actuators spent [J], e.g. :func:`positive_work_j` (the default
            reading) or :func:`absolute_work_j` (the stricter variant); must be >= 0.
        mass_kg: total mass [kg]; gravity_mps2: gravitational acceleration [m/s^2].
        distance_m: forward distance walked [m]; must be > 0 (a walker going nowhere
            has no cost of transport).
    """
    work = float(work_j)
    if not math.isfinite(work) or work < 0.0:
        raise ValueError(f"work_j={work_j!r} must be finite and >= 0")
    try:
        mass, gravity = float(mass_kg), float(gravity_mps2)
    except (TypeError, ValueError):
        mass = gravity = math.nan  # check_positive below names the bad one
    if not (0.0 < mass < math.inf and 0.0 < gravity < math.inf):  # fast path: once per env step
        check_positive("mass_kg", mass_kg)
        check_positive("gravity_mps2", gravity_mps2)
    weight_n = mass * gravity
    distance = float(distance_m)
    if not math.isfinite(distance) or distance <= 0.0:
        raise ValueError(f"distance_m={distance_m!r} must be finite and > 0")
    return work / (weight_n * distance)
