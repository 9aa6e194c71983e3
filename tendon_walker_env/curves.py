"""Recovery-ratio curves (the paper's Fig. 5): the grid, its table, the paper's claims, the plot.

A *source* produces one row per (mass, speed, acceleration) walk.  ``"analytic"`` is the
spring-mass-damper walker of eqs. (6)-(7) (:mod:`tendon_walker_env.analytic`); the MuJoCo
walker under the nominal controller and under a trained policy plug in beside it with the
same row format, so every figure and claim check below works for all of them.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tendon_walker_env import analytic
from tendon_walker_env._validate import check_choice, check_int_range, check_positive, check_range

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
"""Row producers by source name; the MuJoCo sources register here beside the analytic one."""


def rows_for(source: str, grid: Grid) -> list[dict[str, object]]:
    """Rows of ``grid`` from the named source (see :data:`SOURCES`)."""
    check_choice("source", source, SOURCES)
    return SOURCES[source](grid)


def write_csv(rows: Sequence[dict[str, object]], path: Path) -> None:
    """Write rows with :data:`CSV_COLUMNS` (floats with full precision)."""
    with Path(path).open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({key: row[key] for key in CSV_COLUMNS})


def read_csv(path: Path) -> list[dict[str, object]]:
    """Read rows written by :func:`write_csv`, with numbers and booleans restored."""
    rows = []
    with Path(path).open(newline="") as handle:
        for raw in csv.DictReader(handle):
            row: dict[str, object] = {}
            for key, value in raw.items():
                if key in ("source", "status"):
                    row[key] = value
                elif key == "valid":
                    row[key] = value == "True"
                else:
                    row[key] = float(value)
            rows.append(row)
    return rows


def _curve(rows, mass: float, speed: float, column: str = "recovery_ratio"):
    chosen = [r for r in rows if r["mass_kg"] == mass and r["speed_mps"] == speed and r["valid"]]
    chosen.sort(key=lambda r: r["accel_mps2"])
    return (
        np.array([r["accel_mps2"] for r in chosen], dtype=float),
        np.array([r[column] for r in chosen], dtype=float),
    )


def _slope(a: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope dy/da, NaN when fewer than 3 points span the side."""
    if a.size < 3 or np.ptp(a) == 0.0:
        return float("nan")
    return float(np.polyfit(a, y, 1)[0])


@dataclass(frozen=True)
class SideSlopes:
    """Least-squares slopes of a walker's recovery ratio against acceleration, per side."""

    mass_kg: float
    speed_mps: float
    accelerating: float
    """d RR / d a over a >= 0 [s^2/m]; negative when RR falls as the walker accelerates harder."""
    decelerating: float
    """d RR / d a over a <= 0 [s^2/m]; positive when RR falls as the walker brakes harder."""

    @property
    def magnitude(self) -> float:
        """Mean of the two slopes' magnitudes, the paper's tan(phi) [s^2/m]."""
        return float(np.nanmean([abs(self.accelerating), abs(self.decelerating)]))


def side_slopes(rows, column: str = "recovery_ratio") -> list[SideSlopes]:
    """:class:`SideSlopes` of every (mass, speed) curve in ``rows``."""
    masses = sorted({r["mass_kg"] for r in rows})
    speeds = sorted({r["speed_mps"] for r in rows})
    out = []
    for mass in masses:
        for speed in speeds:
            a, y = _curve(rows, mass, speed, column)
            out.append(
                SideSlopes(
                    mass, speed, _slope(a[a >= 0.0], y[a >= 0.0]), _slope(a[a <= 0.0], y[a <= 0.0])
                )
            )
    return out


@dataclass(frozen=True)
class ClaimCheck:
    """Whether one of the paper's Fig. 5 claims holds in the rows, and the numbers behind it."""

    claim: str
    holds: bool
    evidence: str


def check_claims(rows, column: str = "recovery_ratio") -> list[ClaimCheck]:
    """The paper's three claims about Fig. 5, judged on the rows of two masses.

    (i) the larger walker's recovery ratio falls as |a| grows: its slope is negative for
    a >= 0 and positive for a <= 0 at every speed; (ii) the small walker depends less on
    acceleration: its mean slope magnitude is smaller; (iii) the small walker's recovery
    ratio is generally lower: its mean over the accelerations both walkers complete is lower
    at most speeds.
    """
    masses = sorted({r["mass_kg"] for r in rows})
    if len(masses) != 2:
        raise ValueError(f"claims compare two masses, got {masses}")
    small, large = masses
    slopes = side_slopes(rows, column)
    large_slopes = [s for s in slopes if s.mass_kg == large]
    small_slopes = [s for s in slopes if s.mass_kg == small]
    falls_acc = [s.accelerating < 0.0 for s in large_slopes if np.isfinite(s.accelerating)]
    falls_dec = [s.decelerating > 0.0 for s in large_slopes if np.isfinite(s.decelerating)]
    claim_i = ClaimCheck(
        f"(i) the {large:g} kg walker's recovery ratio falls as |a| grows",
        bool(falls_acc) and bool(falls_dec) and all(falls_acc) and all(falls_dec),
        "slopes dRR/da [s^2/m] for a>=0 / a<=0 by speed: "
        + ", ".join(
            f"{s.speed_mps:g} m/s: {s.accelerating:+.3f} / {s.decelerating:+.3f}"
            for s in large_slopes
        ),
    )
    mag_small = float(np.nanmean([s.magnitude for s in small_slopes]))
    mag_large = float(np.nanmean([s.magnitude for s in large_slopes]))
    claim_ii = ClaimCheck(
        f"(ii) the {small:g} kg walker depends less on acceleration",
        bool(mag_small < mag_large),
        f"mean |dRR/da| {mag_small:.3f} s^2/m ({small:g} kg) "
        f"vs {mag_large:.3f} s^2/m ({large:g} kg)",
    )
    lower, parts = 0, []
    speeds = sorted({r["speed_mps"] for r in rows})
    for speed in speeds:
        a_s, y_s = _curve(rows, small, speed, column)
        a_l, y_l = _curve(rows, large, speed, column)
        common = np.intersect1d(a_s, a_l)
        if common.size == 0:
            continue
        mean_s = float(np.mean(y_s[np.isin(a_s, common)]))
        mean_l = float(np.mean(y_l[np.isin(a_l, common)]))
        lower += mean_s < mean_l
        parts.append(f"{speed:g} m/s: {mean_s:.3f} vs {mean_l:.3f} ({common.size} accels)")
    claim_iii = ClaimCheck(
        f"(iii) the {small:g} kg walker's recovery ratio is generally lower",
        bool(parts) and lower > len(parts) / 2,
        "mean RR small vs large over common valid accelerations: " + "; ".join(parts),
    )
    return [claim_i, claim_ii, claim_iii]


def plot_recovery_curves(rows, path: Path, column: str = "recovery_ratio") -> None:
    """Fig. 5: one panel per mass, recovery ratio against average acceleration, a curve per speed.

    Invalid walks are left out of the curves and marked with a cross on the axis, so a gap
    in a curve is visibly a walk that fell, stalled or ran, not a missing computation.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    masses = sorted({r["mass_kg"] for r in rows})
    speeds = sorted({r["speed_mps"] for r in rows})
    sources = sorted({str(r["source"]) for r in rows})
    fig, axes = plt.subplots(len(masses), 1, figsize=(6.4, 3.2 * len(masses)), sharex=True)
    axes = np.atleast_1d(axes)
    colours = plt.cm.viridis(np.linspace(0.05, 0.85, len(speeds)))
    for ax, mass in zip(axes, masses, strict=True):
        for colour, speed in zip(colours, speeds, strict=True):
            a, y = _curve(rows, mass, speed, column)
            ax.plot(a, y, "o-", ms=3, color=colour, label=f"{speed:g} m/s")
            failed = [
                r["accel_mps2"]
                for r in rows
                if r["mass_kg"] == mass and r["speed_mps"] == speed and not r["valid"]
            ]
            ax.plot(failed, np.zeros(len(failed)), "x", color=colour, ms=4)
        ax.set_title(f"{mass:g} kg walker ({', '.join(sources)})", fontsize=10)
        ax.set_ylabel("recovery ratio" if column == "recovery_ratio" else column)
        ax.set_ylim(0.0, 1.0)
        ax.axvline(0.0, color="0.8", lw=0.8, zorder=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, title="initial speed", title_fontsize=8, loc="lower right", ncol=2)
    axes[-1].set_xlabel("average acceleration over the cycle a_aver [m/s²]")
    fig.text(
        0.01, 0.005, "x on the axis: walk not valid (fell, stalled or left walking)", fontsize=7
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
