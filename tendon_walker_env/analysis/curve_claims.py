"""The paper's three claims about Fig. 5, judged on the rows of two masses
(:func:`check_claims`), and the least-squares slopes of the recovery ratio against
acceleration on either side of a = 0 that they rest on (:func:`side_slopes`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tendon_walker_env.analysis.curves import _curve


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
