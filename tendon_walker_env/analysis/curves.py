"""Recovery-ratio curves (the paper's Fig. 5): the grid, its table, the paper's claims, the plot.

A *source* produces rows of the same columns.  ``"analytic"`` is the spring-mass-damper
walker of eqs. (6)-(7) (:mod:`tendon_walker_env.analysis.analytic`), one row per (mass, speed,
acceleration) walk.  The MuJoCo walker under the nominal controller alone (``"nominal"``)
and under trained policies (``"policy"``) gives one row per walking cycle
(:data:`MUJOCO_COLUMNS`, from ``evaluation.suite``'s walks); :func:`bin_cycles` bins them by
start speed and *achieved* acceleration into rows that :func:`check_claims` and the plots
read like the analytic ones.
"""

from __future__ import annotations

import csv
import textwrap
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tendon_walker_env._validate import check_choice, check_int_range, check_positive, check_range
from tendon_walker_env.analysis import analytic, scaling

if TYPE_CHECKING:
    from matplotlib.artist import Artist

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


_TEXT_COLUMNS = ("source", "status", "run")
_INT_COLUMNS = ("seed", "cycle")


def _write_rows(rows: Sequence[dict[str, object]], path: Path, columns: Sequence[str]) -> None:
    with Path(path).open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns))
        writer.writeheader()
        for row in rows:
            writer.writerow({key: row[key] for key in columns})


def _read_rows(path: Path) -> list[dict[str, object]]:
    """CSV rows with their types restored: text, ``valid`` a bool, seeds and cycles ints,
    every other column a float."""
    rows = []
    with Path(path).open(newline="") as handle:
        for raw in csv.DictReader(handle):
            row: dict[str, object] = {}
            for key, value in raw.items():
                if key in _TEXT_COLUMNS:
                    row[key] = value
                elif key == "valid":
                    row[key] = value == "True"
                elif key in _INT_COLUMNS:
                    row[key] = int(value)
                else:
                    row[key] = float(value)
            rows.append(row)
    return rows


def write_csv(rows: Sequence[dict[str, object]], path: Path) -> None:
    """Write rows with :data:`CSV_COLUMNS` (floats with full precision)."""
    _write_rows(rows, path, CSV_COLUMNS)


def read_csv(path: Path) -> list[dict[str, object]]:
    """Read rows written by :func:`write_csv`, with numbers and booleans restored."""
    return _read_rows(path)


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


# --------------------------------------------------------------------------- MuJoCo sources
MUJOCO_SOURCES = ("nominal", "policy")
"""The MuJoCo walker under the nominal controller alone and under trained policies
(``evaluation.suite``): one row per walking cycle, binned here into curves."""
MUJOCO_COLUMNS = (*CSV_COLUMNS, "seed", "cycle", "profile_accel_mps2", "run")
"""A MuJoCo cycle's row: :data:`CSV_COLUMNS` (``speed_mps`` the cycle's start speed,
``accel_mps2`` the same per-cycle estimator on the target speed, ``accel_achieved_mps2``
the walker's; ``k_v_j`` .. ``w_star_j`` and ``cost_of_transport_absolute`` NaN: the env does
not expose them), plus the reset seed, the cycle's index, the walk's commanded ramp
acceleration and the policy's run directory (empty for the nominal)."""
MUJOCO_ACCEL_COUNT = 13
"""Acceleration bins of a MuJoCo curve, centred evenly over [-1.2, 1.2] m/s^2 (0.2 wide)."""
MIN_CYCLES = 6
"""Fewest cycles a bin needs to be drawn or judged (the per-cycle acceleration's SD is
0.14-0.23 m/s^2 over steady cycles, so a bin of one or two says little)."""


def cycle_curve_rows(rows, source: str) -> list[dict[str, object]]:
    """``evaluation.suite`` cycle rows of ``source``'s controller as :data:`MUJOCO_COLUMNS`
    rows; ``valid`` when the cycle has an acceleration and a recovery ratio."""
    check_choice("source", source, MUJOCO_SOURCES)
    nan = float("nan")
    out = []
    for r in rows:
        if r["level"] != "cycle" or r["controller"] != source:
            continue
        speed = float(r["start_speed_mps"])
        leg = scaling.leg_length_m(float(r["mass_kg"]))
        froude = scaling.froude_number(speed, leg, scaling.STANDARD_GRAVITY_MPS2)
        out.append(
            {
                "source": source,
                "mass_kg": float(r["mass_kg"]),
                "speed_mps": speed,
                "accel_mps2": float(r["target_accel_mps2"]),
                "accel_achieved_mps2": float(r["achieved_accel_mps2"]),
                "froude": froude if np.isfinite(speed) else nan,
                "recovery_ratio": float(r["recovery_ratio"]),
                "recovery_ratio_cavagna": float(r["recovery_ratio_cavagna"]),
                "k_v_j": nan,
                "p_j": nan,
                "k_f_j": nan,
                "w_star_j": nan,
                "cost_of_transport": float(r["cost_of_transport"]),
                "cost_of_transport_absolute": nan,
                "cycle_duration_s": float(r["cycle_duration_s"]),
                "valid": r["status"] == "ok",
                "status": r["status"],
                "seed": int(r["seed"]),
                "cycle": int(r["cycle"]),
                "profile_accel_mps2": float(r["accel_mps2"]),
                "run": r["run"],
            }
        )
    return out


def write_mujoco_csv(rows: Sequence[dict[str, object]], path: Path) -> None:
    """Write MuJoCo cycle rows with :data:`MUJOCO_COLUMNS`."""
    _write_rows(rows, path, MUJOCO_COLUMNS)


def read_mujoco_csv(path: Path) -> list[dict[str, object]]:
    """Rows written by :func:`write_mujoco_csv`, numbers and booleans restored."""
    return _read_rows(path)


@dataclass(frozen=True)
class Bins:
    """How MuJoCo cycles are binned: by start speed around each of ``speeds_mps`` (within
    half the smallest spacing, 0.05 m/s if one speed) and by *achieved* acceleration around
    each of ``accels_mps2`` (within half their spacing); a bin with fewer than
    ``min_cycles`` valid cycles is not a point of the curve."""

    speeds_mps: tuple[float, ...]
    accels_mps2: tuple[float, ...]
    min_cycles: int = MIN_CYCLES

    def __post_init__(self) -> None:
        check_int_range("min_cycles", self.min_cycles, 1)
        if len(self.accels_mps2) < 2:
            raise ValueError("accels_mps2 needs at least two bin centres")

    @property
    def speed_half_width(self) -> float:
        speeds = np.sort(self.speeds_mps)
        return float(np.min(np.diff(speeds)) / 2) if speeds.size > 1 else 0.05

    @property
    def accel_half_width(self) -> float:
        return float(np.min(np.diff(np.sort(self.accels_mps2))) / 2)


def bin_cycles(rows, bins: Bins) -> list[dict[str, object]]:
    """One row per (source, mass, speed, acceleration bin) of the valid cycles in ``rows``:
    ``speed_mps`` and ``accel_mps2`` the bin's centres, the cycles' mean achieved
    acceleration, mean and SD of both recovery ratios and of the cost of transport,
    ``cycles`` the count, ``valid`` when ``cycles >= bins.min_cycles`` (only those feed
    :func:`check_claims` and the plots; the other bins keep NaN means)."""
    valid = [r for r in rows if r["valid"]]
    out = []
    for source in sorted({str(r["source"]) for r in valid}):
        for mass in sorted({r["mass_kg"] for r in valid if r["source"] == source}):
            mine = [r for r in valid if r["source"] == source and r["mass_kg"] == mass]
            speed = np.array([r["speed_mps"] for r in mine], dtype=float)
            accel = np.array([r["accel_achieved_mps2"] for r in mine], dtype=float)
            for v in bins.speeds_mps:
                for a in bins.accels_mps2:
                    inside = (np.abs(speed - v) <= bins.speed_half_width) & (
                        np.abs(accel - a) <= bins.accel_half_width
                    )
                    chosen = [r for r, k in zip(mine, inside, strict=True) if k]
                    enough = len(chosen) >= bins.min_cycles
                    row = {
                        "source": source,
                        "mass_kg": mass,
                        "speed_mps": float(v),
                        "accel_mps2": float(a),
                        "cycles": len(chosen),
                        "valid": enough,
                    }
                    for column in (
                        "accel_achieved_mps2",
                        "recovery_ratio",
                        "recovery_ratio_cavagna",
                        "cost_of_transport",
                    ):
                        values = np.array([r[column] for r in chosen], dtype=float)
                        row[column] = float(values.mean()) if enough else float("nan")
                        row[f"{column}_sd"] = float(values.std(ddof=1)) if enough else float("nan")
                    out.append(row)
    return out


def reached_range(binned, mass: float) -> tuple[float, float] | None:
    """The span of accelerations [m/s^2] of ``mass``'s drawn bins (any speed), or None."""
    accels = [r["accel_mps2"] for r in binned if r["mass_kg"] == mass and r["valid"]]
    return (min(accels), max(accels)) if accels else None


def panel_coverage(binned, mass: float, speed: float) -> tuple[float, float, bool] | None:
    """The gap-free span of accelerations of one Fig. 5 panel (``mass``, start ``speed``):
    (lowest, highest) drawn bin [m/s^2] of the longest unbroken run of drawn bins (of two
    equally long, the one nearer 0 m/s^2), and whether drawn bins lie outside it; None when
    the panel has no drawn bin."""
    rows = sorted(
        (r for r in binned if r["mass_kg"] == mass and r["speed_mps"] == speed),
        key=lambda r: r["accel_mps2"],
    )
    runs, start = [], None
    for k, row in enumerate([*rows, {"valid": False}]):
        if row["valid"] and start is None:
            start = k
        elif not row["valid"] and start is not None:
            runs.append((start, k - 1))
            start = None
    if not runs:
        return None

    def nearness(run: tuple[int, int]) -> float:
        low, high = rows[run[0]]["accel_mps2"], rows[run[1]]["accel_mps2"]
        return 0.0 if low <= 0.0 <= high else min(abs(low), abs(high))

    low, high = min(runs, key=lambda run: (-(run[1] - run[0]), nearness(run)))
    return float(rows[low]["accel_mps2"]), float(rows[high]["accel_mps2"]), len(runs) > 1


def panel_reach(
    cycle_rows, mass: float, speed: float, half_width_mps: float
) -> tuple[float, float, float] | None:
    """What one cycle can reach from a Fig. 5 panel's speed, given the walks' speed range:
    (lowest, highest) acceleration [m/s^2] and the cycle duration [s] they assume.

    A cycle's achieved acceleration is its change of cycle-averaged speed over its
    duration, so from the panel's start ``speed`` [m/s] a cycle of duration ``T`` can
    neither exceed ``(v_fastest - speed) / T`` nor fall below ``(v_slowest - speed) / T``:
    ``T`` the median duration of the valid cycles of ``mass`` starting within
    ``half_width_mps`` of ``speed``, ``v_fastest`` and ``v_slowest`` the extreme start
    speeds of all valid cycles of ``mass`` in ``cycle_rows`` (:func:`cycle_curve_rows`
    rows).  None when the panel has no valid cycle.  A span of the panel's acceleration
    axis beyond these is out of the walker's reach in these walks unless its cycles get
    shorter or its speeds wider, whatever the controller does within a cycle."""
    mine = [r for r in cycle_rows if r["valid"] and r["mass_kg"] == mass]
    panel = [r for r in mine if abs(float(r["speed_mps"]) - speed) <= half_width_mps]
    if not panel:
        return None
    duration_s = float(np.median([float(r["cycle_duration_s"]) for r in panel]))
    speeds = [float(r["speed_mps"]) for r in mine]
    return (min(speeds) - speed) / duration_s, (max(speeds) - speed) / duration_s, duration_s


def _panel_table(masses: Sequence[float], speeds: Sequence[float], cell) -> str:
    """A markdown table, a row per mass and a column per start speed, of ``cell(mass,
    speed)``."""
    lines = [
        "| walker | " + " | ".join(f"{v:g} m/s" for v in speeds) + " |",
        "|---|" + "---|" * len(speeds),
    ]
    for mass in masses:
        lines.append(f"| {mass:g} kg | " + " | ".join(cell(mass, v) for v in speeds) + " |")
    return "\n".join(lines) + "\n"


def reach_markdown(
    cycle_rows, masses: Sequence[float], speeds: Sequence[float], half_width_mps: float
) -> str:
    """A table of :func:`panel_reach`: a row per mass, a column per start speed, each cell
    ``low..high (T s)``."""

    def cell(mass: float, speed: float) -> str:
        reach = panel_reach(cycle_rows, mass, speed, half_width_mps)
        return "none" if reach is None else f"{reach[0]:+.2f}..{reach[1]:+.2f} ({reach[2]:.2f} s)"

    return _panel_table(masses, speeds, cell)


def coverage_markdown(binned, masses: Sequence[float]) -> str:
    """A table of :func:`panel_coverage`: a row per mass, a column per start speed; a
    span marked ``+`` has drawn bins beyond a gap as well."""

    def cell(mass: float, speed: float) -> str:
        span = panel_coverage(binned, mass, speed)
        if span is None:
            return "none"
        return f"{span[0]:+.1f}..{span[1]:+.1f}" + (" +" if span[2] else "")

    return _panel_table(masses, sorted({r["speed_mps"] for r in binned}), cell)


def plot_binned_curves(
    binned,
    path: Path,
    column: str = "recovery_ratio",
    masses: Sequence[float] | None = None,
    notes: Mapping[float, str] | None = None,
) -> None:
    """Fig. 5 from MuJoCo cycles: one panel per mass, mean ± SD of ``column`` per drawn bin
    (a curve per speed), the acceleration range no bin reaches shaded, never extrapolated;
    ``notes`` (mass -> text) is written into a panel (e.g. why it has no curve)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    masses = sorted(masses or {r["mass_kg"] for r in binned})
    speeds = sorted({r["speed_mps"] for r in binned})
    sources = sorted({str(r["source"]) for r in binned})
    fig, axes = plt.subplots(len(masses), 1, figsize=(6.4, 3.2 * len(masses)), sharex=True)
    axes = np.atleast_1d(axes)
    colours = plt.cm.viridis(np.linspace(0.05, 0.85, max(len(speeds), 1)))
    half = _half_width(binned)
    for ax, mass in zip(axes, masses, strict=True):
        for k, speed in enumerate(speeds):  # none when no cycle is complete (short episodes)
            colour = colours[k]
            pts = _valid_bins(binned, mass, speed)
            if not pts:
                continue
            a = np.array([r["accel_mps2"] for r in pts]) + (k - len(speeds) / 2) * 0.012
            ax.errorbar(
                a,
                [r[column] for r in pts],
                yerr=[r[f"{column}_sd"] for r in pts],
                fmt="o-",
                ms=3,
                lw=1,
                capsize=2,
                color=colour,
                label=f"{speed:g} m/s",
            )
        _shade_unreached(ax, binned, mass, half)
        ax.set_title(f"{mass:g} kg walker, MuJoCo ({', '.join(sources)})", fontsize=10)
        ax.set_ylabel(
            "recovery ratio" if column == "recovery_ratio" else "recovery ratio (Cavagna)"
        )
        ax.set_ylim(0.0, 1.0)
        ax.set_xlim(-1.3, 1.3)
        ax.axvline(0.0, color="0.8", lw=0.8, zorder=0)
        ax.grid(alpha=0.3)
        if notes and mass in notes:
            ax.text(
                0.5,
                0.5,
                textwrap.fill(notes[mass], 60),
                transform=ax.transAxes,
                ha="center",
                va="center",
                fontsize=8,
                wrap=True,
            )
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, title="start speed", title_fontsize=8, loc="lower right", ncol=2)
    axes[-1].set_xlabel("achieved average acceleration over the cycle a_aver [m/s²]")
    fig.text(
        0.01,
        0.005,
        "mean ± SD over cycles per bin; grey: no bin with enough cycles (not reached)",
        fontsize=7,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _half_width(binned) -> float:
    accels = np.unique([r["accel_mps2"] for r in binned])
    return float(np.min(np.diff(accels)) / 2) if accels.size > 1 else 0.1


def _shade_unreached(ax, binned, mass: float, half: float) -> None:
    """Grey over the accelerations where no bin of ``mass`` (any speed) has enough cycles."""
    drawn = {r["accel_mps2"] for r in binned if r["mass_kg"] == mass and r["valid"]}
    for a in sorted({r["accel_mps2"] for r in binned}):
        if a not in drawn:
            ax.axvspan(a - half, a + half, color="0.85", zorder=0, lw=0)


def plot_combined(
    analytic_rows,
    binned,
    path: Path,
    column: str = "recovery_ratio",
    notes: Mapping[float, str] | None = None,
    reach: Mapping[tuple[float, float], tuple[float, float]] | None = None,
) -> None:
    """Analytic curves, nominal and policy bins overlaid: a row of panels per mass, a
    panel per speed; the accelerations no MuJoCo bin of the panel reaches shaded, and
    ``reach`` ((mass, speed) -> (lowest, highest) acceleration, e.g. :func:`panel_reach`'s)
    as dashed lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    masses = sorted({r["mass_kg"] for r in binned} | {r["mass_kg"] for r in analytic_rows})
    speeds = sorted({r["speed_mps"] for r in binned})
    fig, axes = plt.subplots(
        len(masses),
        len(speeds),
        figsize=(3.2 * len(speeds), 2.7 * len(masses)),
        sharex=True,
        sharey=True,
        squeeze=False,
    )
    style = {"nominal": ("tab:orange", "s"), "policy": ("tab:blue", "o")}
    half = _half_width(binned)
    for i, mass in enumerate(masses):
        for j, speed in enumerate(speeds):
            ax = axes[i][j]
            a, y = _curve(analytic_rows, mass, speed, column)
            if a.size:
                ax.plot(a, y, "-", color="k", lw=1.2, label="analytic (eqs. 6-7)")
            for source, (colour, marker) in style.items():
                pts = _valid_bins(binned, mass, speed, source)
                if pts:
                    ax.errorbar(
                        [r["accel_mps2"] for r in pts],
                        [r[column] for r in pts],
                        yerr=[r[f"{column}_sd"] for r in pts],
                        fmt=marker,
                        ms=4,
                        lw=1,
                        capsize=2,
                        color=colour,
                        label=f"MuJoCo, {source}",
                    )
            mujoco = [r for r in binned if r["mass_kg"] == mass and r["speed_mps"] == speed]
            if mujoco:
                _shade_unreached(ax, mujoco, mass, half)
            for k, bound in enumerate((reach or {}).get((mass, speed), ())):
                label = "reach of one cycle (MuJoCo walks' speed range)" if k == 0 else None
                ax.axvline(bound, color="tab:red", ls="--", lw=0.9, label=label)
            if notes and mass in notes and j == 0:
                text = textwrap.fill(notes[mass], 40)
                ax.text(0.03, 0.04, text, transform=ax.transAxes, fontsize=6.5, va="bottom")
            ax.set_title(f"{mass:g} kg, {speed:g} m/s", fontsize=9)
            ax.set_ylim(0.0, 1.0)
            ax.set_xlim(-1.3, 1.3)
            ax.axvline(0.0, color="0.8", lw=0.8, zorder=0)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel("RR generalised" if column == "recovery_ratio" else "RR Cavagna")
            if i == len(masses) - 1:
                ax.set_xlabel("a_aver [m/s²]")
    handles: dict[str, Artist] = {}
    for ax in axes.flat:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, h)
    fig.legend(list(handles.values()), list(handles.keys()), loc="upper center", ncol=4, fontsize=8)
    fig.text(
        0.01,
        0.003,
        "MuJoCo: mean ± SD over cycles binned by achieved a_aver and start "
        "speed; grey: accelerations no MuJoCo bin of the panel reaches; dashed: what one "
        "cycle of the panel can reach within the speeds the MuJoCo walks covered",
        fontsize=7,
    )
    fig.tight_layout(rect=(0, 0.02, 1, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def compare_to_analytic(analytic_rows, binned, column: str = "recovery_ratio") -> list[dict]:
    """Per MuJoCo source, mass and speed: its drawn bins against the analytic curve at the
    same accelerations (the curve interpolated at the bin centres it spans; bins outside it
    are left out): how many bins, the mean difference MuJoCo - analytic, the difference at
    the a = 0 bin, and both least-squares slopes dRR/da over those bins [s^2/m]."""
    out = []
    for source in sorted({str(r["source"]) for r in binned}):
        for mass in sorted({r["mass_kg"] for r in binned}):
            for speed in sorted({r["speed_mps"] for r in binned}):
                pts = _valid_bins(binned, mass, speed, source)
                a_model, y_model = _curve(analytic_rows, mass, speed, column)
                if not pts or a_model.size < 2:
                    continue
                a = np.array([r["accel_mps2"] for r in pts])
                y = np.array([r[column] for r in pts])
                inside = (a >= a_model.min()) & (a <= a_model.max())
                if not inside.any():
                    continue
                a, y = a[inside], y[inside]
                model = np.interp(a, a_model, y_model)
                zero = np.flatnonzero(np.isclose(a, 0.0))
                out.append(
                    {
                        "source": source,
                        "mass_kg": mass,
                        "speed_mps": speed,
                        "column": column,
                        "bins": int(a.size),
                        "span": (float(a.min()), float(a.max())),
                        "mean_difference": float(np.mean(y - model)),
                        "difference_at_zero": float(y[zero[0]] - model[zero[0]])
                        if zero.size
                        else float("nan"),
                        "slope": _slope(a, y),
                        "slope_analytic": _slope(a, model),
                    }
                )
    return out


def comparison_markdown(comparisons) -> str:
    """The table of :func:`compare_to_analytic` rows."""
    lines = [
        "| source | mass | speed | RR form | bins (a range) | MuJoCo - analytic, mean | at a = 0 "
        "| slope MuJoCo / analytic [s^2/m] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in comparisons:
        form = "generalised" if c["column"] == "recovery_ratio" else "Cavagna"
        lo, hi = c["span"]
        lines.append(
            f"| {c['source']} | {c['mass_kg']:g} kg | {c['speed_mps']:g} m/s | {form} | "
            f"{c['bins']} ({lo:+.1f} to {hi:+.1f}) | {c['mean_difference']:+.3f} | "
            f"{c['difference_at_zero']:+.3f} | {c['slope']:+.3f} / {c['slope_analytic']:+.3f} |"
        )
    return "\n".join(lines) + "\n"


def bin_differences(binned, source: str, reference: str, column: str) -> np.ndarray:
    """``source``'s minus ``reference``'s ``column`` over the bins (mass, speed, acceleration)
    both drew."""
    drawn: dict[tuple[float, float, float], dict[str, Any]] = {}
    for r in binned:
        if r["valid"] and r["source"] in (source, reference):
            drawn.setdefault((r["mass_kg"], r["speed_mps"], r["accel_mps2"]), {})[r["source"]] = r
    pairs = [v for v in drawn.values() if len(v) == 2]
    return np.array([v[source][column] - v[reference][column] for v in pairs], dtype=float)
