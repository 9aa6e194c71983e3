"""Dynamic similarity: how a walker's size, stiffness and speeds follow its mass.

Lengths scale as ``L ~ m^(1/3)`` (geometric similarity at constant density).
The dimensionless leg stiffness ``k L / (m g)`` and the damping ratio are held
constant, so ``k ~ m^(2/3)``; Farley et al. (1993) found ``k_leg ~ M^0.67``
across animals.  Two walkers at the same Froude number ``Fr = v^2 / (g L)``
and the same ``a / g`` then move alike.

The reference walker is an 80 kg adult with a 1.0 m leg; geometric scaling from
it gives 0.72 m at 30 kg and 0.18 m at 0.5 kg.

Default target speeds follow the same rule: the 30 kg walker's speeds (the ones its
controller was tuned and its results measured at) moved to another leg length at the
same Froude number, ``v = v_30 sqrt(g L / (g_30 L_30))`` (``default_speeds_mps``).
"""

from __future__ import annotations

import math

from tendon_walker_env._validate import check_positive

REFERENCE_MASS_KG = 80.0
"""Mass of the reference walker [kg]."""
REFERENCE_LEG_LENGTH_M = 1.0
"""Leg length (hip to ground, unloaded) of the reference walker [m]."""
STANDARD_GRAVITY_MPS2 = 9.81
"""Gravity used by the analytic model and the MuJoCo builder [m/s^2]."""
WALK_FROUDE_MAX = 0.5
"""Froude number of the walk-run transition [-]."""

SPEED_REFERENCE_MASS_KG = 30.0
"""Mass of the walker whose target speeds the defaults of every other mass derive from [kg]."""
SPEED_REFERENCE_MPS = 0.8
"""Default initial target speed of the 30 kg walker [m/s] (Froude 0.090)."""
SPEED_MIN_REFERENCE_MPS = 0.5
"""Default lowest target speed of the 30 kg walker [m/s] (Froude 0.035)."""
SPEED_MAX_REFERENCE_MPS = 1.0
"""Default highest target speed of the 30 kg walker [m/s] (Froude 0.141)."""


def length_scale(mass_kg: float) -> float:
    """Factor [-] by which every length of a walker of ``mass_kg`` differs from the reference."""
    mass_kg = check_positive("mass_kg", mass_kg)
    return (mass_kg / REFERENCE_MASS_KG) ** (1.0 / 3.0)


def leg_length_m(mass_kg: float) -> float:
    """Unloaded leg length [m] of a walker of ``mass_kg`` [kg]."""
    return REFERENCE_LEG_LENGTH_M * length_scale(mass_kg)


def leg_stiffness_npm(
    mass_kg: float, dimensionless_stiffness: float, gravity_mps2: float = STANDARD_GRAVITY_MPS2
) -> float:
    """Leg stiffness [N/m] that gives ``k L / (m g) = dimensionless_stiffness``."""
    return dimensionless_stiffness * mass_kg * gravity_mps2 / leg_length_m(mass_kg)


def froude_number(speed_mps: float, leg_length: float, gravity_mps2: float) -> float:
    """Froude number ``v^2 / (g L)`` [-]."""
    return speed_mps**2 / (gravity_mps2 * leg_length)


def speed_at_froude(froude: float, leg_length: float, gravity_mps2: float) -> float:
    """Speed [m/s] at which a leg of ``leg_length`` [m] walks at Froude number ``froude``."""
    return math.sqrt(froude * gravity_mps2 * leg_length)


def time_scale_s(leg_length: float, gravity_mps2: float) -> float:
    """Pendulum time unit ``sqrt(L / g)`` [s]: durations scale with it."""
    return math.sqrt(leg_length / gravity_mps2)


def speed_at_same_froude_mps(
    speed_mps: float,
    from_leg_length_m: float,
    to_leg_length_m: float,
    from_gravity_mps2: float = STANDARD_GRAVITY_MPS2,
    to_gravity_mps2: float = STANDARD_GRAVITY_MPS2,
) -> float:
    """Speed [m/s] of a leg of ``to_leg_length_m`` at the Froude number of ``speed_mps`` [m/s]
    on a leg of ``from_leg_length_m`` [m]: ``v sqrt(g' L' / (g L))``.  Exactly ``speed_mps``
    when the legs and gravities are equal."""
    check_positive("from_leg_length_m", from_leg_length_m)
    check_positive("to_leg_length_m", to_leg_length_m)
    ratio = (to_gravity_mps2 * to_leg_length_m) / (from_gravity_mps2 * from_leg_length_m)
    return speed_mps * math.sqrt(ratio)


def default_speeds_mps(
    leg_length: float, gravity_mps2: float = STANDARD_GRAVITY_MPS2
) -> tuple[float, float, float]:
    """(speed, speed_min, speed_max) [m/s]: the 30 kg walker's default target speeds
    (``SPEED_*REFERENCE_MPS``) at the same Froude numbers for a leg of ``leg_length`` [m]
    under ``gravity_mps2`` [m/s^2].  0.8, 0.5 and 1.0 m/s exactly at 30 kg; 0.40, 0.25,
    0.51 m/s at 0.5 kg; 0.94, 0.59, 1.18 m/s at 80 kg."""
    reference_leg_m = leg_length_m(SPEED_REFERENCE_MASS_KG)
    speed, low, high = (
        speed_at_same_froude_mps(
            reference, reference_leg_m, leg_length, STANDARD_GRAVITY_MPS2, gravity_mps2
        )
        for reference in (SPEED_REFERENCE_MPS, SPEED_MIN_REFERENCE_MPS, SPEED_MAX_REFERENCE_MPS)
    )
    return speed, low, high
