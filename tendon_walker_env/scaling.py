"""Dynamic similarity: how a walker's size, stiffness and speeds follow its mass.

Lengths scale as ``L ~ m^(1/3)`` (geometric similarity at constant density).
The dimensionless leg stiffness ``k L / (m g)`` and the damping ratio are held
constant, so ``k ~ m^(2/3)``; Farley et al. (1993) found ``k_leg ~ M^0.67``
across animals.  Two walkers at the same Froude number ``Fr = v^2 / (g L)``
and the same ``a / g`` then move alike.

The reference walker is an 80 kg adult with a 1.0 m leg; geometric scaling from
it gives 0.72 m at 30 kg and 0.18 m at 0.5 kg.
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
WALK_FROUDE_PREFERRED = 0.25
"""Froude number of the preferred walking speed [-]."""
WALK_FROUDE_MAX = 0.5
"""Froude number of the walk-run transition [-]."""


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
