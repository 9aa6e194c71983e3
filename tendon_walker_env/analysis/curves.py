"""Recovery-ratio curves (the paper's Fig. 5): the walks of a figure (:class:`Grid`), the rows
every source produces (:data:`CSV_COLUMNS`), and the curve of one walker and speed in them.

A *source* produces rows of the same columns.  ``"analytic"`` is the spring-mass-damper
walker of eqs. (6)-(7) (:mod:`tendon_walker_env.analysis.analytic`), one row per (mass, speed,
acceleration) walk.  The MuJoCo walker under the nominal controller alone (``"nominal"``)
and under trained policies (``"policy"``) gives one row per walking cycle
(:mod:`.curve_bins`, from ``evaluation.suite``'s walks), binned by start speed and
*achieved* acceleration into rows that the claims (:mod:`.curve_claims`) and the plots
(:mod:`.curve_plots`) read like the analytic ones.  The rows' files are :mod:`.curve_csv`'s,
the reach and coverage of the panels :mod:`.curve_coverage`'s, and MuJoCo against the
analytic walker :mod:`.curve_comparison`'s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tendon_walker_env._validate import check_choice, check_int_range, check_positive, check_range
from tendon_walker_env.analysis import analytic

FIG5_MASSES_KG = (0.5, 30.0)
"""The paper's 'small' and 'larger' walkers of Fig. 5 [kg]."""


FIG5_SPEEDS_MPS = (0.6, 0.7, 0.8, 0.9)
"""Initial speeds [m/s]: the same for both sizes and within walking for both (Froude
0.20-0.45 at 0.5 kg, 0.05-0.11 at 30 kg; the walk-run transition is near 0.5)."""


FIG5_ACCEL_COUNT = 25
"""Accelerations per curve, evenly over [-1.2, 1.2] m/s^2."""


CSV_COLUMNS = (
    "source",
    "mass_kg",
    "speed_mps",
    "accel_mps2",
    "accel_achieved_mps2",
    "froude",
    "recovery_ratio",
    "recovery_ratio_cavagna",
    "k_v_j",
    "p_j",
    "k_f_j",
    "w_star_j",
    "cost_of_transport",
    "cost_of_transport_absolute",
    "cycle_duration_s",
    "valid",
    "status",
)


@dataclass(frozen=True)
class Grid:
    """The walks of one figure: every mass x speed x acceleration."""

    masses_kg: tuple[float, ...] = FIG5_MASSES_KG
    speeds_mps: tuple[float, ...] = FIG5_SPEEDS_MPS
    accels_mps2: tuple[float, ...] = tuple(
        np.linspace(-analytic.ACCEL_LIMIT_MPS2, analytic.ACCEL_LIMIT_MPS2, FIG5_ACCEL_COUNT)
    )

    def __post_init__(self) -> None:
        for name in ("masses_kg", "speeds_mps", "accels_mps2"):
            if len(getattr(self, name)) == 0:
                raise ValueError(f"{name} is empty; give at least one value")
        for mass in self.masses_kg:
            check_positive("mass_kg", mass)
        for speed in self.speeds_mps:
            check_positive("speed_mps", speed)
        for accel in self.accels_mps2:
            check_range("accel_mps2", accel, -analytic.ACCEL_LIMIT_MPS2, analytic.ACCEL_LIMIT_MPS2)

    @classmethod
    def with_accel_count(cls, masses_kg, speeds_mps, accel_count: int) -> Grid:
        """A grid with ``accel_count`` (>= 2) accelerations evenly over [-1.2, 1.2] m/s^2."""
        check_int_range("accel_count", accel_count, 2)
        limit = analytic.ACCEL_LIMIT_MPS2
        return cls(
            tuple(float(m) for m in masses_kg),
            tuple(float(v) for v in speeds_mps),
            tuple(float(a) for a in np.linspace(-limit, limit, accel_count)),
        )

    def walks(self) -> list[tuple[float, float, float]]:
        """(mass, speed, accel) of every walk, masses outermost."""
        return [
            (m, v, a) for m in self.masses_kg for v in self.speeds_mps for a in self.accels_mps2
        ]


def analytic_rows(grid: Grid) -> list[dict[str, object]]:
    """Simulate every walk of ``grid`` with the analytic walker, in one vectorised batch."""
    walks = grid.walks()
    params = {m: analytic.WalkerParams.for_mass(m) for m in grid.masses_kg}
    results = analytic.simulate_walks(
        [params[m] for m, _, _ in walks], [v for _, v, _ in walks], [a for _, _, a in walks]
    )
    return [walk_row("analytic", result) for result in results]


def walk_row(source: str, result: analytic.WalkResult) -> dict[str, object]:
    """One CSV row of a walk; the energy parts are NaN where the walk is not valid."""
    recovery, cavagna = result.recovery, result.cavagna
    nan = float("nan")
    return {
        "source": source,
        "mass_kg": result.params.mass_kg,
        "speed_mps": result.speed_mps,
        "accel_mps2": result.accel_mps2,
        "accel_achieved_mps2": result.accel_achieved_mps2,
        "froude": result.froude,
        "recovery_ratio": recovery.recovery_ratio if recovery else nan,
        "recovery_ratio_cavagna": cavagna.recovery_ratio if cavagna else nan,
        "k_v_j": recovery.k_v_j if recovery else nan,
        "p_j": recovery.p_j if recovery else nan,
        "k_f_j": recovery.k_f_j if recovery else nan,
        "w_star_j": recovery.w_star_j if recovery else nan,
        "cost_of_transport": result.cost_of_transport,
        "cost_of_transport_absolute": result.cost_of_transport_absolute,
        "cycle_duration_s": result.cycle_duration_s,
        "valid": result.valid,
        "status": result.status,
    }


SOURCES: dict[str, Callable[[Grid], list[dict[str, object]]]] = {"analytic": analytic_rows}
"""Row producers of a grid by source name (the MuJoCo sources walk episodes, not a grid:
``evaluation.suite.nominal_curve_jobs`` and ``policy_curve_jobs``)."""


def rows_for(source: str, grid: Grid) -> list[dict[str, object]]:
    """Rows of ``grid`` from the named source (see :data:`SOURCES`)."""
    check_choice("source", source, SOURCES)
    return SOURCES[source](grid)


def _valid_bins(binned, mass: float, speed: float, source: str | None = None) -> list:
    """The valid bins of one (mass, speed) curve (of one ``source``, if given), by
    acceleration."""
    return sorted(
        (
            r
            for r in binned
            if (source is None or r["source"] == source)
            and r["mass_kg"] == mass
            and r["speed_mps"] == speed
            and r["valid"]
        ),
        key=lambda r: r["accel_mps2"],
    )


def _curve(rows, mass: float, speed: float, column: str = "recovery_ratio"):
    chosen = [r for r in rows if r["mass_kg"] == mass and r["speed_mps"] == speed and r["valid"]]
    chosen.sort(key=lambda r: r["accel_mps2"])
    return (
        np.array([r["accel_mps2"] for r in chosen], dtype=float),
        np.array([r[column] for r in chosen], dtype=float),
    )
