"""Run the nominal controller alone on the walker and summarise the walk.

``run_nominal_walk`` is what ``eval/nominal_walk.py`` and the tests call.  It steps the
walker through the same loop as the environment (``simulation.Simulation.step``, one
control tick per step, zero residual: the env driven by a zero residual, with one record
per control tick), logs one sample per tick (uniform in time, so a walking cycle's samples
feed the recovery ratio of ``energetics`` directly) and stops early at a fall or a
divergence, by the env's rule (``Simulation.healthy`` with the env's default thresholds).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from tendon_walker_env.analysis import energetics
from tendon_walker_env.config import (
    ControllerConfig,
    GaitConfig,
    ResolvedGait,
    SensorConfig,
    WalkerConfig,
)
from tendon_walker_env.sim import sensors as sensors_module
from tendon_walker_env.sim.controller import LEG_JOINT_NAMES
from tendon_walker_env.sim.simulation import Simulation

DEFAULT_NOISE_SCALE = 1.0
"""Initial-state noise of the acceptance runs (see ``simulation.initial_state``)."""


@dataclass
class NominalWalk:
    """Time series (one row per control tick) and summary of one walk.

    ``series`` maps column name to array; columns: ``time_s``, ``x_m`` (trunk), ``com_x_m``,
    ``com_height_m``, ``com_vx_mps``, ``com_vz_mps``, ``forward_speed_mps`` (COM),
    ``target_speed_mps``, ``target_accel_mps2``, ``phase``, ``stance_side``,
    ``err_<joint>_rad`` per leg joint, ``actuator_power_w`` (mean over the tick of the sum
    over actuators of force x velocity), ``actuator_positive_power_w`` and
    ``actuator_absolute_power_w`` (the same of each actuator's positive part, of its
    magnitude, per physics step: the tick's ``StepResult`` work over its duration),
    ``tendon_energy_j`` (elastic strings), ``tendon_power_w`` (rate of the strings'
    energy), ``cycle_completed`` (1 on the tick a cycle ends), ``foot_contact`` (1 when a
    heel or toe touch sensor reads a force after the tick's physics step, 0 in flight).
    """

    walker: WalkerConfig
    gait: ResolvedGait
    seconds: float
    seed: int
    series: dict[str, np.ndarray]
    fell: bool
    fall_time_s: float | None
    cycle_ticks: list[int] = field(default_factory=list)
    control_period_s: float = 0.0
    mass_kg: float = 0.0
    gravity_mps2: float = 0.0

    @property
    def distance_m(self) -> float:
        """Forward distance of the COM [m] from start to end (or fall)."""
        x = self.series["com_x_m"]
        return float(x[-1] - x[0])

    @property
    def duration_s(self) -> float:
        """Simulated time walked [s]."""
        return float(self.series["time_s"][-1])

    def flight_fraction(self) -> float:
        """Fraction of the control ticks [-] after which no touch sensor (heel, toe, either
        foot) reads a contact force: the walker is in the air.  With the default
        ``control_substeps=1`` a tick is one physics step."""
        return float(1.0 - np.mean(self.series["foot_contact"]))

    def rms_tracking_error_rad(self) -> float:
        """RMS over time and leg joints of the joint tracking error [rad]."""
        errors = np.stack([self.series[f"err_{j}_rad"] for j in LEG_JOINT_NAMES])
        return float(np.sqrt(np.mean(errors**2)))

    def recovery_ratios(self, cavagna: bool = False) -> list[float]:
        """Recovery ratio of every complete cycle [-]: the generalised one (eqs. 1-4), or
        Cavagna's classic form with ``cavagna=True``; cycles without energy increments
        are left out."""
        out = []
        s = self.series
        for start, end in itertools.pairwise(self.cycle_ticks):
            window = slice(start, end + 1)
            try:
                general, classic = energetics.recovery_from_com(
                    s["time_s"][window],
                    s["com_height_m"][window],
                    s["com_vx_mps"][window],
                    s["com_vz_mps"][window],
                    self.mass_kg,
                    self.gravity_mps2,
                )
            except ValueError:
                continue
            out.append((classic if cavagna else general).recovery_ratio)
        return out

    def positive_work_j(self) -> float:
        """Actuators' positive mechanical work [J] (each actuator's positive part)."""
        return float(np.sum(self.series["actuator_positive_power_w"]) * self.control_period_s)

    def absolute_work_j(self) -> float:
        """Actuators' absolute mechanical work [J]."""
        return float(np.sum(self.series["actuator_absolute_power_w"]) * self.control_period_s)

    def cost_of_transport(self, absolute: bool = False) -> float:
        """Eq. (5): actuator work / (m g distance) [-]; positive work unless ``absolute``."""
        work = self.absolute_work_j() if absolute else self.positive_work_j()
        if self.distance_m <= 0.0:
            return math.nan
        return energetics.cost_of_transport(work, self.mass_kg, self.gravity_mps2, self.distance_m)

    def summary(self) -> dict[str, float | bool | int]:
        """The one-line summary's fields."""
        ratios = self.recovery_ratios()
        return {
            "mass_kg": self.walker.mass_kg,
            "speed_mps": self.gait.speed_mps,
            "accel_mps2": self.gait.accel_mps2,
            "seed": self.seed,
            "seconds": self.duration_s,
            "fell": self.fell,
            "distance_m": self.distance_m,
            "mean_speed_mps": self.distance_m / max(self.duration_s, 1e-9),
            "rms_tracking_error_rad": self.rms_tracking_error_rad(),
            "cycles": len(ratios),
            "recovery_ratio_mean": float(np.mean(ratios)) if ratios else math.nan,
            "cost_of_transport": self.cost_of_transport(),
            "cost_of_transport_abs": self.cost_of_transport(absolute=True),
            "flight_fraction": self.flight_fraction(),
        }


def summary_line(result: NominalWalk) -> str:
    """One line: distance, fall, RMS tracking error, recovery ratio, cost of transport."""
    s = result.summary()
    fell = f"FELL at {result.fall_time_s:.2f} s" if s["fell"] else "no fall"
    return (
        f"mass {s['mass_kg']:g} kg, speed {s['speed_mps']:g} m/s, accel {s['accel_mps2']:+g} "
        f"m/s^2, seed {s['seed']}: {s['seconds']:.1f} s, {fell}, distance {s['distance_m']:.2f} "
        f"m (mean {s['mean_speed_mps']:.2f} m/s), RMS tracking error "
        f"{s['rms_tracking_error_rad']:.4f} rad, recovery ratio {s['recovery_ratio_mean']:.3f} "
        f"(mean of {s['cycles']} cycles), cost of transport {s['cost_of_transport']:.3f} "
        f"(absolute work {s['cost_of_transport_abs']:.3f})"
    )


def run_nominal_walk(
    walker: WalkerConfig | None = None,
    gait: GaitConfig | None = None,
    sensors: SensorConfig | None = None,
    controller: ControllerConfig | None = None,
    *,
    seconds: float = 20.0,
    seed: int = 0,
    noise_scale: float = DEFAULT_NOISE_SCALE,
) -> NominalWalk:
    """Walk for ``seconds`` [s] (or until a fall) under the nominal controller alone.

    All randomness (initial-state noise, sensor noise) comes from
    ``np.random.default_rng(seed)``.  The controller's implementation follows
    ``controller.backend`` (``simulation.make_controller``); both give the same walk.
    """
    walker = WalkerConfig() if walker is None else walker
    sim = Simulation(walker, gait, sensors, controller, ticks_per_step=1)
    ctrl, data = sim.controller, sim.data
    sim.reset(np.random.default_rng(seed), noise_scale)
    touch = np.array(
        [sim.model.sensor(f"{name}_touch").adr[0] for name in sensors_module.CONTACT_SWITCHES]
    )
    period_s = sim.dt_s
    ticks = round(seconds / period_s)
    columns = _Columns(ticks)
    zero = np.zeros(sim.model.nu)
    fell, fall_time, cycle_ticks = False, None, []
    previous_energy = sim.string_energy_j()
    for tick in range(ticks):
        result = sim.step(zero)
        if result.cycle_completed:
            cycle_ticks.append(tick)
        columns.add(tick, data, ctrl, sim.trunk_body, result, period_s, previous_energy)
        columns.series["foot_contact"][tick] = bool(np.any(data.sensordata[touch] > 0.0))
        previous_energy = result.string_energy_j
        if not sim.healthy(result):
            fell, fall_time = True, float(data.time)
            columns.truncate(tick + 1)
            break
    return NominalWalk(
        walker=walker,
        gait=sim.gait_cfg,
        seconds=seconds,
        seed=seed,
        series=columns.series,
        fell=fell,
        fall_time_s=fall_time,
        cycle_ticks=cycle_ticks,
        control_period_s=period_s,
        mass_kg=sim.mass_kg,
        gravity_mps2=sim.gravity_mps2,
    )


class _Columns:
    """Preallocated columns of the time series."""

    def __init__(self, ticks: int) -> None:
        names = [
            "time_s",
            "x_m",
            "com_x_m",
            "com_height_m",
            "com_vx_mps",
            "com_vz_mps",
            "forward_speed_mps",
            "target_speed_mps",
            "target_accel_mps2",
            "phase",
            "stance_side",
            *(f"err_{j}_rad" for j in LEG_JOINT_NAMES),
            "actuator_power_w",
            "actuator_positive_power_w",
            "actuator_absolute_power_w",
            "tendon_energy_j",
            "tendon_power_w",
            "cycle_completed",
            "foot_contact",
        ]
        self.series = {name: np.zeros(ticks) for name in names}

    def add(self, tick, data, ctrl, trunk, result, period_s, previous_energy_j) -> None:
        """Record control tick ``tick`` from its ``StepResult`` and the controller's state."""
        s = self.series
        s["time_s"][tick] = data.time
        s["x_m"][tick] = data.xpos[trunk][0]
        s["com_x_m"][tick] = result.com_x_m
        s["com_height_m"][tick] = result.com_z_m
        s["com_vx_mps"][tick] = result.com_vx_mps
        s["com_vz_mps"][tick] = result.com_vz_mps
        s["forward_speed_mps"][tick] = result.com_vx_mps
        s["target_speed_mps"][tick] = ctrl.target_speed_mps
        s["target_accel_mps2"][tick] = ctrl.target_accel_mps2
        s["phase"][tick] = ctrl.phase
        s["stance_side"][tick] = ctrl.stance_side
        for i, joint in enumerate(LEG_JOINT_NAMES):
            s[f"err_{joint}_rad"][tick] = ctrl.tracking_error_rad[i]
        s["actuator_power_w"][tick] = result.net_work_j / period_s
        s["actuator_positive_power_w"][tick] = result.positive_work_j / period_s
        s["actuator_absolute_power_w"][tick] = result.absolute_work_j / period_s
        s["tendon_energy_j"][tick] = result.string_energy_j
        s["tendon_power_w"][tick] = (result.string_energy_j - previous_energy_j) / period_s
        s["cycle_completed"][tick] = result.cycle_completed

    def truncate(self, ticks: int) -> None:
        for name in self.series:
            self.series[name] = self.series[name][:ticks]


def write_csv(result: NominalWalk, path) -> None:
    """Write the time series of ``result`` to ``path`` (one row per control tick, SI units)."""
    names = list(result.series)
    table = np.column_stack([result.series[n] for n in names])
    np.savetxt(path, table, delimiter=",", header=",".join(names), comments="", fmt="%.6g")


@dataclass(frozen=True)
class TendonCycleStats:
    """Per walking cycle: the strings' peak elastic energy and the work they return [J]."""

    peak_energy_j: np.ndarray
    """Largest elastic energy stored in all strings together during each cycle [J]."""
    returned_work_j: np.ndarray
    """Work the strings do on the robot in each cycle (their energy's decreases) [J]."""
    stored_work_j: np.ndarray
    """Work done on the strings in each cycle (their energy's increases) [J]."""


def tendon_cycle_stats(result: NominalWalk) -> TendonCycleStats:
    """Split the strings' energy series of ``result`` into its complete walking cycles."""
    energy = result.series["tendon_energy_j"]
    peaks, returned, stored = [], [], []
    for start, end in zip(result.cycle_ticks[:-1], result.cycle_ticks[1:], strict=True):
        increments = np.diff(energy[start : end + 1])
        peaks.append(float(energy[start : end + 1].max()))
        returned.append(float(-increments[increments < 0.0].sum()))
        stored.append(float(increments[increments > 0.0].sum()))
    return TendonCycleStats(np.array(peaks), np.array(returned), np.array(stored))


@dataclass(frozen=True)
class SpeedTracking:
    """How well a walk followed its target-speed profile (COM speeds, SI units)."""

    cycle_mid_s: np.ndarray
    """Middle of each complete walking cycle [s]."""
    cycle_speed_mps: np.ndarray
    """Mean forward COM speed of each cycle (distance / duration) [m/s]."""
    cycle_target_mps: np.ndarray
    """Mean target speed over each cycle [m/s]."""
    mean_speed_last_mps: float
    """Mean forward COM speed over the last ``window_s`` of the walk [m/s]."""
    target_last_mps: float
    """Mean target speed over the same window [m/s]."""
    rms_cycle_error_mps: float
    """RMS over cycles of cycle speed minus cycle target [m/s]."""
    ramp_accel_mps2: float
    """Average acceleration achieved between the cycles where the per-cycle speed crosses
    10 % and 90 % of the ramp's speed change [m/s^2]; NaN without a ramp or a crossing."""
    lag_s: float
    """Time by which the per-cycle speed crosses the ramp's mid speed after the target does
    [s]; NaN without a ramp or a crossing."""


def _first_crossing_s(times: np.ndarray, values: np.ndarray, level: float, rising: bool):
    """First time [s] a piecewise-linear series crosses ``level`` (NaN if never)."""
    above = values >= level if rising else values <= level
    hits = np.flatnonzero(above)
    if hits.size == 0:
        return math.nan
    k = int(hits[0])
    if k == 0:
        return float(times[0])
    v0, v1 = values[k - 1], values[k]
    frac = (level - v0) / (v1 - v0) if v1 != v0 else 0.0
    return float(times[k - 1] + frac * (times[k] - times[k - 1]))


def speed_tracking(result: NominalWalk, window_s: float = 10.0) -> SpeedTracking:
    """Per-cycle speeds of ``result`` against its target profile, and ramp lag/acceleration."""
    s = result.series
    t, x, target = s["time_s"], s["com_x_m"], s["target_speed_mps"]
    mid_list, speed_list, target_list = [], [], []
    for start, end in zip(result.cycle_ticks[:-1], result.cycle_ticks[1:], strict=True):
        mid_list.append(0.5 * (t[start] + t[end]))
        speed_list.append((x[end] - x[start]) / (t[end] - t[start]))
        target_list.append(float(np.mean(target[start : end + 1])))
    mids, speeds, targets = np.array(mid_list), np.array(speed_list), np.array(target_list)
    k = int(np.searchsorted(t, t[-1] - window_s))
    k = min(k, t.size - 2)
    mean_last = float((x[-1] - x[k]) / (t[-1] - t[k]))
    target_last = float(np.mean(target[k:]))
    rms = float(np.sqrt(np.mean((speeds - targets) ** 2))) if speeds.size else math.nan
    accel, lag = math.nan, math.nan
    v0, v1 = float(target[0]), float(target[-1])
    if result.gait.accel_mps2 != 0.0 and v1 != v0 and speeds.size >= 2:
        rising = v1 > v0
        levels = [v0 + f * (v1 - v0) for f in (0.1, 0.5, 0.9)]
        t10, t50, t90 = (_first_crossing_s(mids, speeds, lv, rising) for lv in levels)
        if math.isfinite(t10) and math.isfinite(t90) and t90 > t10:
            accel = 0.8 * (v1 - v0) / (t90 - t10)
        lag = t50 - _first_crossing_s(t, target, levels[1], rising)
    return SpeedTracking(mids, speeds, targets, mean_last, target_last, rms, accel, lag)


@dataclass(frozen=True)
class RampResult:
    """One ramp of the target speed and what the walker did over it (SI units)."""

    start_s: float
    """When the target started to ramp [s]."""
    end_s: float
    """When it reached its bound [s]."""
    target_accel_mps2: float
    """The ramp's target acceleration [m/s^2]."""
    achieved_accel_mps2: float
    """Change of the cycle-averaged speed across the ramp over its duration [m/s^2]: the
    COM's mean speed over the one-cycle window that starts at the ramp's end minus that
    over the one-cycle window that ends at its start (a cycle: the walk's median cycle
    duration), over the ramp's duration.  Exact for a walker that follows a ramp held at
    both ends for at least a cycle, lag included; NaN if a window leaves the walk."""
    cycle_accels_mps2: np.ndarray
    """Change of the cycle speed from one cycle to the next over the time between their
    middles [m/s^2], for each pair of consecutive cycles whose later middle lies in the
    ramp."""


def cycle_speeds(result: NominalWalk) -> tuple[np.ndarray, np.ndarray]:
    """(middle of each complete cycle [s], its mean forward COM speed [m/s])."""
    s = result.series
    t, x = s["time_s"], s["com_x_m"]
    ticks = np.array(result.cycle_ticks, dtype=int)
    if ticks.size < 2:
        return np.zeros(0), np.zeros(0)
    start, end = ticks[:-1], ticks[1:]
    return 0.5 * (t[start] + t[end]), (x[end] - x[start]) / (t[end] - t[start])


def ramp_windows(
    time_s: np.ndarray, x_m: np.ndarray, target_accel_mps2: np.ndarray, cycle_s: float
) -> list[tuple[int, int, float]]:
    """The acceleration achieved over every complete ramp of a walk, the estimator of the
    acceptance table (``ramps``) and of the training metrics (``tasks.metrics``).

    Args:
        time_s: Sample times [s], increasing.
        x_m: Forward position at those times [m] (the COM, or the trunk: over whole-cycle
            windows they move alike).
        target_accel_mps2: The target speed's acceleration at those times [m/s^2]; a ramp
            is a maximal run of samples where it is not 0.  A ramp still running at the
            last sample is not complete and is left out.
        cycle_s: The averaging window [s]: the walk's median cycle duration.

    Returns:
        ``(first, stop, achieved)`` per complete ramp: the ramp runs from ``time_s[first]``
        to ``time_s[stop]`` at ``target_accel_mps2[first]``, and ``achieved`` [m/s^2] is
        the mean speed over the window ``[t1, t1 + cycle_s]`` after it minus that over
        ``[t0 - cycle_s, t0]`` before it, over its duration ``t1 - t0``; NaN if a window
        leaves the samples or ``cycle_s`` is not finite.  Exact for a walker that follows
        a ramp held at both ends for at least a window, lag included.
    """
    t, x = time_s, x_m
    out = []
    on = np.flatnonzero(np.diff(np.r_[0.0, target_accel_mps2 != 0.0, 0.0]))
    for first, stop in zip(on[::2], on[1::2], strict=True):
        if stop >= t.size:  # still ramping at the end
            continue
        t0, t1 = float(t[first]), float(t[stop])
        achieved = math.nan
        if math.isfinite(cycle_s) and t0 - cycle_s >= t[0] and t1 + cycle_s <= t[-1]:
            v_before = (np.interp(t0, t, x) - np.interp(t0 - cycle_s, t, x)) / cycle_s
            v_after = (np.interp(t1 + cycle_s, t, x) - np.interp(t1, t, x)) / cycle_s
            achieved = float(v_after - v_before) / (t1 - t0)
        out.append((int(first), int(stop), achieved))
    return out


def ramps(result: NominalWalk) -> list[RampResult]:
    """Every complete ramp of the target speed in ``result`` (a ramp still running when the
    walk ends is left out), with the acceleration achieved from cycle-averaged speeds
    (``ramp_windows`` on the COM's track)."""
    s = result.series
    t, x, accel = s["time_s"], s["com_x_m"], s["target_accel_mps2"]
    mids, speeds = cycle_speeds(result)
    cycle_s = float(np.median(np.diff(t[result.cycle_ticks]))) if mids.size else math.nan
    out = []
    for first, stop, achieved in ramp_windows(t, x, accel, cycle_s):
        t0, t1 = float(t[first]), float(t[stop])
        later = np.flatnonzero((mids[1:] >= t0) & (mids[1:] <= t1)) + 1
        per_cycle = (speeds[later] - speeds[later - 1]) / (mids[later] - mids[later - 1])
        out.append(RampResult(t0, t1, float(accel[first]), achieved, per_cycle))
    return out
