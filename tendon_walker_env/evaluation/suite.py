"""A checkpoint judged against its baselines: the policy, the nominal controller alone and the
analytic walker of eqs. (6)-(7), on the same held-out seeds and cases.

A *case* is one (mass, initial speed, commanded acceleration) of the run's task; every other
env keyword is the run's own (``config.yaml``).  For each case, one deterministic episode
per held-out seed (from ``evaluation.HELD_OUT_FIRST_SEED``) runs under the policy and under
the nominal controller (zero residual) in lockstep (``evaluation.Evaluator``), recording
every episode's metrics (``metrics.METRIC_GOALS``) and every walking cycle's
(``evaluation.CYCLE_METRICS``).  The analytic walker then walks one cycle at each MuJoCo
cycle's mass, start speed and achieved acceleration (binned: :data:`SPEED_STEP_MPS`,
:data:`ACCEL_STEP_MPS2`), so each controller's cycles are compared with the model at the
same point of the (speed, a_aver) plane.

:func:`walk` runs jobs over processes (``workers``).  Measured on this 2-core machine while
other jobs loaded it (load average 5.4-5.9), ``eval/evaluate.py`` on the committed 30 kg run
with its defaults (4 cases x 5 seeds x policy and nominal, 1000-step episodes): one worker
42.4 and 46.6 s, two workers 34.6 and 23.5 s (two runs each, alternating), so two is the
default.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from tendon_walker_env import ENV_ID
from tendon_walker_env._validate import check_int_range, check_positive, check_range
from tendon_walker_env.analysis import analytic
from tendon_walker_env.config import ACCEL_RANGE_MPS2
from tendon_walker_env.evaluation import evaluator as evaluation

if TYPE_CHECKING:
    from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv

DEFAULT_WORKERS = 2
"""Processes for :func:`walk` (measured faster than one on this 2-core machine: see above)."""
SPEED_STEP_MPS = 0.05
"""Bin of the start speed at which the analytic walker matches a MuJoCo cycle [m/s]."""
ACCEL_STEP_MPS2 = 0.1
"""Bin of the achieved acceleration at which it matches a cycle [m/s^2]."""

COLUMNS = (
    "level",
    "controller",
    "matched_to",
    "run",
    "mass_kg",
    "speed_mps",
    "accel_mps2",
    "seed",
    "cycle",
    "start_speed_mps",
    "cycle_duration_s",
    "achieved_accel_mps2",
    "target_accel_mps2",
    "achieved_up_accel_mps2",
    "achieved_down_accel_mps2",
    "recovery_ratio",
    "recovery_ratio_cavagna",
    "cost_of_transport",
    "tracking_rms_rad",
    "speed_error_mps",
    "distance_m",
    "fell",
    "flight_fraction",
    "return",
    "status",
)
"""Columns of ``evaluation.csv``, one row per controller x case x seed (``level`` episode)
and per controller x case x seed x cycle (``level`` cycle):

- ``controller``: ``policy``, ``nominal`` or ``analytic``; ``matched_to``: for analytic
  rows, the MuJoCo controller whose cycles the model walked (else empty); ``run``: the run
  directory of a policy (else empty).
- ``mass_kg``, ``speed_mps`` (the profile's initial speed), ``accel_mps2`` (the commanded
  ramp acceleration): the case; ``seed``: the reset seed; ``cycle``: the cycle's index.
- Episode rows: ``recovery_ratio``, ``recovery_ratio_cavagna``, ``cost_of_transport``,
  ``tracking_rms_rad``, ``distance_m``, ``fell``, ``flight_fraction``, ``return`` as
  ``metrics.METRIC_GOALS``;
  ``speed_error_mps`` is the episode's RMS speed error; ``achieved_accel_mps2`` and
  ``target_accel_mps2`` are ``ramp_accel_mps2`` and ``ramp_target_accel_mps2`` (mean
  acceleration over the complete ramps from cycle-averaged speeds, of the walker and of the
  target's own track, signed so the commanded direction is positive);
  ``achieved_up_accel_mps2`` and ``achieved_down_accel_mps2`` are ``ramp_up_accel_mps2`` and
  ``ramp_down_accel_mps2`` (the walker's, over the up and the down ramps alone, signed as
  measured; NaN in cycle and analytic rows).
- Cycle rows: :data:`evaluation.CYCLE_METRICS` (``speed_error_mps`` the cycle's mean speed
  minus its mean target; ``achieved_accel_mps2`` signed as measured); ``fell`` is the
  episode's, ``flight_fraction`` NaN.
- Analytic rows: the model's recovery ratios, cost of transport (positive torque work),
  cycle duration and achieved acceleration; NaN for what it has no counterpart of (tracking,
  speed error, return); its episode row is the mean over the episode's valid matched cycles
  (without an acceleration: the MuJoCo episodes' is over ramps only).
- ``status``: ``ok``; for cycles, why a cycle is left out of comparisons (``edge``: the
  episode's first or last cycle, without an acceleration; ``no_ratio``: the env had no
  recovery ratio for it); for analytic cycles the model's status (``fell``, ``stalled``,
  ... or ``out_of_range``: |a| > 1.2 m/s^2 or no start speed); for analytic episodes how
  many matched cycles were valid.
"""

METRICS = (
    ("recovery_ratio", "recovery ratio, generalised (eqs. 1-4) [-]"),
    ("recovery_ratio_cavagna", "recovery ratio, Cavagna's form [-]"),
    ("cost_of_transport", "cost of transport (positive work) [-]"),
    ("tracking_rms_rad", "joint tracking RMS [rad]"),
    ("speed_error_mps", "speed error RMS [m/s]"),
    ("achieved_accel_mps2", "acceleration over each ramp, cycle windows, commanded sign [m/s^2]"),
    ("achieved_up_accel_mps2", "the same over the up ramps [m/s^2]"),
    ("achieved_down_accel_mps2", "the same over the down ramps, signed as measured [m/s^2]"),
    ("distance_m", "distance [m]"),
    ("fell", "falls (fraction of episodes)"),
    ("return", "episode return"),
)
"""Episode metrics of ``evaluation.md``: column and label."""


@dataclass(frozen=True)
class Case:
    """One case of the grid: mass [kg], initial speed [m/s] (None: the run's) and commanded
    ramp acceleration [m/s^2]; every other env keyword is the run's."""

    mass_kg: float
    speed_mps: float | None
    accel_mps2: float

    def __post_init__(self) -> None:
        check_positive("mass_kg", self.mass_kg)
        if self.speed_mps is not None:
            check_positive("speed_mps", self.speed_mps)
        check_range("accel_mps2", self.accel_mps2, *ACCEL_RANGE_MPS2)

    def env_kwargs(self, base: Mapping[str, Any]) -> dict[str, Any]:
        """``base`` (the run's env keywords) with this case's mass, speed and acceleration."""
        return {
            **base,
            "mass_kg": self.mass_kg,
            "speed_mps": self.speed_mps,
            "accel_mps2": self.accel_mps2,
        }


@dataclass(frozen=True)
class Job:
    """One walk job: a case's episodes under some controllers, on ``seeds``.

    ``run_dir`` and ``checkpoint`` name the policy (None: no policy; then ``controllers``
    is only ``("nominal",)``); ``env_kwargs`` are complete (the case applied).
    """

    case: Case
    env_kwargs: dict[str, Any]
    seeds: tuple[int, ...]
    controllers: tuple[str, ...]
    run_dir: str | None = None
    checkpoint: str | int = "best"
    max_episode_steps: int | None = None
    env_id: str = ENV_ID

    def __post_init__(self) -> None:
        if not self.seeds:
            raise ValueError("seeds is empty; give at least one reset seed")
        unknown = set(self.controllers) - {"policy", "nominal"}
        if not self.controllers or unknown:
            raise ValueError(
                f"controllers={self.controllers!r}; expected some of 'policy', 'nominal'"
            )
        if "policy" in self.controllers and self.run_dir is None:
            raise ValueError("the policy controller needs run_dir")
        if self.max_episode_steps is not None:
            check_int_range("max_episode_steps", self.max_episode_steps, 1)


_LOADED: dict[tuple[str, str | int], Any] = {}  # checkpoints loaded in this process


def _checkpoint(run_dir: str, which: str | int) -> Any:
    key = (run_dir, which)
    if key not in _LOADED:
        _LOADED[key] = evaluation.load_run(run_dir, which)[1]
    return _LOADED[key]


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)


def run_job(job: Job) -> list[dict[str, Any]]:
    """The episode and cycle rows (:data:`COLUMNS`) of one job."""
    evaluator = evaluation.Evaluator(
        job.env_id,
        job.env_kwargs,
        job.seeds,
        record_cycles=True,
        max_episode_steps=job.max_episode_steps,
    )
    rows = []
    try:
        for controller in job.controllers:
            if controller == "policy":
                act = evaluation.checkpoint_act(_checkpoint(str(job.run_dir), job.checkpoint))
                episodes = evaluator.run(act)
            else:
                episodes = evaluator.nominal()
            for seed, episode, cycles in zip(job.seeds, episodes, evaluator.cycles(), strict=True):
                base = {
                    "controller": controller,
                    "matched_to": "",
                    "run": str(job.run_dir) if controller == "policy" else "",
                    "mass_kg": job.case.mass_kg,
                    "speed_mps": _speed(job),
                    "accel_mps2": job.case.accel_mps2,
                    "seed": seed,
                }
                rows.append({**base, **_episode_row(episode)})
                rows.extend({**base, **_cycle_row(c, episode["fell"])} for c in cycles)
    finally:
        evaluator.close()
    return rows


def _speed(job: Job) -> float:
    """The case's initial speed, the env's own when the case leaves it to the run."""
    if job.case.speed_mps is not None:
        return job.case.speed_mps
    env = evaluation.make_env(job.env_id, job.env_kwargs)
    try:
        return float(cast("TendonWalkerEnv", env.unwrapped).gait_config.speed_mps)
    finally:
        env.close()


def _episode_row(episode: Mapping[str, float]) -> dict[str, Any]:
    nan = math.nan
    return {
        "level": "episode",
        "cycle": nan,
        "start_speed_mps": nan,
        "cycle_duration_s": nan,
        "achieved_accel_mps2": episode["ramp_accel_mps2"],
        "target_accel_mps2": episode["ramp_target_accel_mps2"],
        "achieved_up_accel_mps2": episode["ramp_up_accel_mps2"],
        "achieved_down_accel_mps2": episode["ramp_down_accel_mps2"],
        "recovery_ratio": episode["recovery_ratio"],
        "recovery_ratio_cavagna": episode["recovery_ratio_cavagna"],
        "cost_of_transport": episode["cost_of_transport"],
        "tracking_rms_rad": episode["tracking_rms_rad"],
        "speed_error_mps": episode["speed_error_rms_mps"],
        "distance_m": episode["distance_m"],
        "fell": episode["fell"],
        "flight_fraction": episode["flight_fraction"],
        "return": episode["return"],
        "status": "ok",
    }


def _cycle_row(cycle: Mapping[str, float], fell: float) -> dict[str, Any]:
    if not math.isfinite(cycle["achieved_accel_mps2"]):
        status = "edge"
    elif not math.isfinite(cycle["recovery_ratio"]):
        status = "no_ratio"
    else:
        status = "ok"
    return {
        "level": "cycle",
        "cycle": cycle["cycle"],
        "start_speed_mps": cycle["start_speed_mps"],
        "cycle_duration_s": cycle["duration_s"],
        "achieved_accel_mps2": cycle["achieved_accel_mps2"],
        "target_accel_mps2": cycle["target_accel_mps2"],
        "achieved_up_accel_mps2": math.nan,
        "achieved_down_accel_mps2": math.nan,
        "recovery_ratio": cycle["recovery_ratio"],
        "recovery_ratio_cavagna": cycle["recovery_ratio_cavagna"],
        "cost_of_transport": cycle["cost_of_transport"],
        "tracking_rms_rad": cycle["tracking_rms_rad"],
        "speed_error_mps": cycle["speed_error_mps"],
        "distance_m": cycle["distance_m"],
        "fell": fell,
        "flight_fraction": math.nan,
        "return": math.nan,
        "status": status,
    }


def walk(jobs: Sequence[Job], workers: int = DEFAULT_WORKERS, progress: bool = True) -> list:
    """Every job's rows, in job order; ``workers`` processes (1: in this one), with a
    progress bar over jobs."""
    from tqdm import tqdm

    results: list[list[dict[str, Any]] | None] = [None] * len(jobs)
    bar = tqdm(total=len(jobs), desc="walks", unit="case", disable=not progress)
    try:
        if workers == 1:
            _init_worker()
            for i, job in enumerate(jobs):
                results[i] = run_job(job)
                bar.update()
        else:
            with ProcessPoolExecutor(max_workers=workers, initializer=_init_worker) as pool:
                futures = {pool.submit(run_job, job): i for i, job in enumerate(jobs)}
                for future in as_completed(futures):
                    results[futures[future]] = future.result()
                    bar.update()
    finally:
        bar.close()
    return [row for rows in results for row in (rows or [])]


# --------------------------------------------------------------------------- the analytic model
def _bin(value: float, step: float) -> float:
    return round(round(value / step) * step, 10)


def analytic_matches(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The analytic walker at every MuJoCo cycle of ``rows`` whose status is ``ok``: one
    cycle at the cycle's mass, start speed and achieved acceleration, binned to
    :data:`SPEED_STEP_MPS` and :data:`ACCEL_STEP_MPS2` (each distinct bin simulated once,
    in one vectorised batch), and one episode row per (controller, case, seed)."""
    cycles = [r for r in rows if r["level"] == "cycle" and r["status"] == "ok"]
    keys: dict[tuple[float, float, float], None] = {}
    for row in cycles:
        speed = _bin(row["start_speed_mps"], SPEED_STEP_MPS)
        accel = _bin(row["achieved_accel_mps2"], ACCEL_STEP_MPS2)
        if speed > 0.0 and abs(accel) <= analytic.ACCEL_LIMIT_MPS2:
            keys[(row["mass_kg"], speed, accel)] = None
    walks = list(keys)
    params = {m: analytic.WalkerParams.for_mass(m) for m in {m for m, _, _ in walks}}
    results = analytic.simulate_walks(
        [params[m] for m, _, _ in walks], [v for _, v, _ in walks], [a for _, _, a in walks]
    )
    model = dict(zip(walks, results, strict=True))
    out = []
    for row in cycles:
        bin_key = (
            row["mass_kg"],
            _bin(row["start_speed_mps"], SPEED_STEP_MPS),
            _bin(row["achieved_accel_mps2"], ACCEL_STEP_MPS2),
        )
        result = model.get(bin_key)
        out.append({**row, **_analytic_cycle(result), "matched_to": row["controller"]})
    episodes: dict[tuple, list[dict[str, Any]]] = {}
    for row in out:
        label = (row["matched_to"], row["run"], row["mass_kg"], row["speed_mps"])
        episodes.setdefault((*label, row["accel_mps2"], row["seed"]), []).append(row)
    for group in episodes.values():
        valid = [r for r in group if r["status"] == "ok"]
        first = group[0]
        summary = {**first, "level": "episode", "cycle": math.nan, "start_speed_mps": math.nan}
        # achieved_accel_mps2 stays NaN: the MuJoCo episode figure is over ramps only.
        summary["achieved_accel_mps2"] = math.nan
        for key in (
            "cycle_duration_s",
            "recovery_ratio",
            "recovery_ratio_cavagna",
            "cost_of_transport",
        ):
            summary[key] = float(np.mean([r[key] for r in valid])) if valid else math.nan
        summary["status"] = f"{len(valid)}/{len(group)} matched cycles valid"
        out.append(summary)
    return out


def _analytic_cycle(result: analytic.WalkResult | None) -> dict[str, Any]:
    nan = math.nan
    row = {
        "controller": "analytic",
        "target_accel_mps2": nan,
        "tracking_rms_rad": nan,
        "speed_error_mps": nan,
        "distance_m": nan,
        "fell": nan,
        "flight_fraction": nan,
        "return": nan,
    }
    if result is None:
        return {
            **row,
            "cycle_duration_s": nan,
            "achieved_accel_mps2": nan,
            "recovery_ratio": nan,
            "recovery_ratio_cavagna": nan,
            "cost_of_transport": nan,
            "status": "out_of_range",
        }
    return {
        **row,
        "start_speed_mps": result.speed_mps,
        "cycle_duration_s": result.cycle_duration_s,
        "achieved_accel_mps2": result.accel_achieved_mps2 if result.valid else nan,
        "recovery_ratio": result.recovery.recovery_ratio if result.recovery else nan,
        "recovery_ratio_cavagna": result.cavagna.recovery_ratio if result.cavagna else nan,
        "cost_of_transport": result.cost_of_transport if result.valid else nan,
        "distance_m": result.distance_m if result.valid else nan,
        "fell": float(result.status == analytic.STATUS_FELL),
        "status": result.status,
    }


# --------------------------------------------------------------------------- tables
def write_csv(rows: Sequence[Mapping[str, Any]], path: Path, columns=COLUMNS) -> None:
    """``rows`` with ``columns`` (floats at full precision, NaN as ``nan``)."""
    with Path(path).open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def _values(rows, column: str, **match) -> np.ndarray:
    """``column`` of the rows whose keys equal ``match``'s values."""
    chosen = [r[column] for r in rows if all(r[k] == v for k, v in match.items())]
    return np.array(chosen, dtype=float)


def _stat(values: np.ndarray) -> str:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return "n/a"
    if finite.size == 1:
        return f"{finite[0]:.3g}"
    return f"{finite.mean():.3g} ± {finite.std(ddof=1):.2g}"


def _mean(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else math.nan


def distances(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """For each MuJoCo controller and column: the mean and RMS over cycles of (MuJoCo -
    analytic at the same binned start speed and achieved acceleration), over the cycles
    where both are valid, and how many there were."""
    mujoco = {
        (
            r["controller"],
            r["run"],
            r["mass_kg"],
            r["speed_mps"],
            r["accel_mps2"],
            r["seed"],
            r["cycle"],
        ): r
        for r in rows
        if r["level"] == "cycle" and r["controller"] != "analytic" and r["status"] == "ok"
    }
    out = []
    for controller in ("policy", "nominal"):
        pairs = []
        for r in rows:
            if r["level"] != "cycle" or r["matched_to"] != controller or r["status"] != "ok":
                continue
            key = (
                controller,
                r["run"],
                r["mass_kg"],
                r["speed_mps"],
                r["accel_mps2"],
                r["seed"],
                r["cycle"],
            )
            if key in mujoco:
                pairs.append((mujoco[key], r))
        for column in ("recovery_ratio", "recovery_ratio_cavagna", "cost_of_transport"):
            diff = np.array([m[column] - a[column] for m, a in pairs], dtype=float)
            diff = diff[np.isfinite(diff)]
            out.append(
                {
                    "controller": controller,
                    "column": column,
                    "cycles": int(diff.size),
                    "mean": float(diff.mean()) if diff.size else math.nan,
                    "rms": float(np.sqrt(np.mean(diff**2))) if diff.size else math.nan,
                }
            )
    return out


def markdown(rows: Sequence[Mapping[str, Any]], header: str) -> str:
    """``evaluation.md``: per case, each metric's mean ± SD over seeds for the policy, the
    nominal and the analytic model matched to each, the policy's gain; then the distances
    of both MuJoCo controllers from the model."""
    episodes = [r for r in rows if r["level"] == "episode"]
    cases = sorted({(r["mass_kg"], r["speed_mps"], r["accel_mps2"]) for r in episodes})
    lines = [header, ""]
    for mass, speed, accel in cases:
        where = {"mass_kg": mass, "speed_mps": speed, "accel_mps2": accel}
        seeds = len(_values(episodes, controller="nominal", column="seed", **where))
        profile = f"accel_mps2 {accel:g} (the run's speed profile)" if accel else "steady"
        lines += [
            f"### {mass:g} kg, initial speed {speed:g} m/s, {profile} ({seeds} seeds)",
            "",
            "| metric | policy | nominal | policy - nominal | analytic at the policy's "
            "cycles | analytic at the nominal's cycles |",
            "|---|---|---|---|---|---|",
        ]
        for column, label in METRICS:
            policy = _values(episodes, controller="policy", column=column, **where)
            nominal = _values(episodes, controller="nominal", column=column, **where)
            gain = _mean(policy) - _mean(nominal)
            change = "n/a"
            if math.isfinite(gain):
                base = _mean(nominal)
                change = f"{gain:+.3g}" + (f" ({gain / abs(base):+.0%})" if base else "")
            model = []
            for matched in ("policy", "nominal"):
                values = _values(
                    episodes, controller="analytic", matched_to=matched, column=column, **where
                )
                model.append(_stat(values) if column in _MODEL_COLUMNS else "-")
            lines.append(
                f"| {label} | {_stat(policy)} | {_stat(nominal)} | {change} | "
                f"{model[0]} | {model[1]} |"
            )
        lines.append("")
    lines += [
        "### Distance from the analytic model",
        "",
        "Per cycle, MuJoCo minus the analytic walker at the same mass, start speed and "
        f"achieved acceleration (binned to {SPEED_STEP_MPS:g} m/s and {ACCEL_STEP_MPS2:g} "
        "m/s^2), over the cycles where both are valid (all cases):",
        "",
        "| controller | quantity | cycles | mean difference | RMS difference |",
        "|---|---|---|---|---|",
    ]
    for d in distances(rows):
        lines.append(
            f"| {d['controller']} | {d['column']} | {d['cycles']} | {d['mean']:+.3f} | "
            f"{d['rms']:.3f} |"
        )
    return "\n".join(lines) + "\n"


_MODEL_COLUMNS = ("recovery_ratio", "recovery_ratio_cavagna", "cost_of_transport")


# --------------------------------------------------------------------------- plots
def _case_means(episodes, column: str, controller: str, matched: str, mass, speed, sign=1.0):
    """(commanded accelerations, mean, SD over seeds of ``sign * column``) of one
    controller's episodes at one mass and start speed, one entry per commanded acceleration."""
    accels = sorted(
        {r["accel_mps2"] for r in episodes if (r["mass_kg"], r["speed_mps"]) == (mass, speed)}
    )
    means, sds = [], []
    for accel in accels:
        v = sign * _values(
            episodes,
            controller=controller,
            matched_to=matched,
            column=column,
            mass_kg=mass,
            speed_mps=speed,
            accel_mps2=accel,
        )
        v = v[np.isfinite(v)]
        means.append(v.mean() if v.size else np.nan)
        sds.append(v.std(ddof=1) if v.size > 1 else 0.0)
    return np.array(accels), means, sds


def _ramp_panel(ax, episodes, groups, styles) -> None:
    """The MuJoCo controllers' acceleration achieved over the up ramps (filled markers,
    solid) and the magnitude of that over the down ramps (open markers, dashed) against
    the commanded magnitude: one mean over directions would let over-braking pass for
    tracking."""
    for controller in ("policy", "nominal"):
        colour, marker, name = styles[(controller, "")]
        for mass, speed in groups:
            first = (mass, speed) == groups[0]
            for column, sign, style in (
                ("achieved_up_accel_mps2", 1.0, {"ls": "-", "mfc": colour}),
                ("achieved_down_accel_mps2", -1.0, {"ls": "--", "mfc": "none"}),
            ):
                accels, means, sds = _case_means(
                    episodes, column, controller, "", mass, speed, sign
                )
                direction = "up" if sign > 0 else "|down|"
                ax.errorbar(
                    accels + (-0.01 if controller == "policy" else 0.01),
                    means,
                    yerr=sds,
                    color=colour,
                    marker=marker,
                    ms=5,
                    capsize=2,
                    lw=1,
                    label=f"{name}, {direction}" if first else None,
                    **style,
                )
    grid = np.array(sorted({r["accel_mps2"] for r in episodes}))
    ax.plot(grid, np.abs(grid), color="0.6", lw=0.8, ls=":", label="commanded")
    ax.legend(fontsize=6)


def plot(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    """Two rows of panels: each episode metric against the commanded acceleration (mean ±
    SD over seeds; policy, nominal, and the analytic model at each one's cycles), then every
    ok cycle's recovery ratios and cost of transport against its achieved acceleration."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    episodes = [r for r in rows if r["level"] == "episode"]
    cycles = [r for r in rows if r["level"] == "cycle" and r["status"] == "ok"]
    groups = sorted({(r["mass_kg"], r["speed_mps"]) for r in episodes})
    top = [
        ("recovery_ratio", "recovery ratio (generalised)"),
        ("recovery_ratio_cavagna", "recovery ratio (Cavagna)"),
        ("cost_of_transport", "cost of transport"),
        ("tracking_rms_rad", "tracking RMS [rad]"),
        ("speed_error_mps", "speed error RMS [m/s]"),
        ("achieved_accel_mps2", "ramp accel. achieved, up and |down| [m/s²]"),
    ]
    styles = {
        ("policy", ""): ("tab:blue", "o", "policy"),
        ("nominal", ""): ("tab:orange", "s", "nominal"),
        ("analytic", "policy"): ("tab:blue", "x", "analytic at policy's cycles"),
        ("analytic", "nominal"): ("tab:orange", "+", "analytic at nominal's cycles"),
    }
    fig, axes = plt.subplots(2, 6, figsize=(19, 6.4))
    for ax, (column, label) in zip(axes[0], top, strict=True):
        # The ramp panel draws up and down ramps apart; the others one curve per controller.
        curves = () if column == "achieved_accel_mps2" else styles.items()
        if column == "achieved_accel_mps2":
            _ramp_panel(ax, episodes, groups, styles)
        for (controller, matched), (colour, marker, name) in curves:
            if controller == "analytic" and column not in _MODEL_COLUMNS:
                continue
            for mass, speed in groups:
                accels, means, sds = _case_means(episodes, column, controller, matched, mass, speed)
                shift = {"policy": -0.01, "nominal": 0.01}.get(matched or controller, 0.0)
                ax.errorbar(
                    accels + shift,
                    means,
                    yerr=sds,
                    color=colour,
                    marker=marker,
                    ls="-" if controller != "analytic" else ":",
                    ms=5,
                    capsize=2,
                    lw=1,
                    label=name if (mass, speed) == groups[0] else None,
                )
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("commanded ramp accel. [m/s²]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    # A cycle that barely moves has a huge cost of transport: clip the axis, not the data.
    cot = np.array([r["cost_of_transport"] for r in cycles], dtype=float)
    cot = cot[np.isfinite(cot)]
    cot_top = 1.1 * float(np.percentile(cot, 98)) if cot.size else 1.0
    bottom = [
        ("recovery_ratio", "generalised RR per cycle", (-0.2, 1.2)),
        ("recovery_ratio_cavagna", "Cavagna RR per cycle", (0.0, 1.0)),
        ("cost_of_transport", "CoT per cycle (to its 98th pct.)", (0.0, cot_top)),
    ]
    for k, (column, label, ylim) in enumerate(bottom):
        for j, controller in enumerate(("policy", "nominal")):
            ax = axes[1][2 * k + j]
            mine = [r for r in cycles if r["controller"] == controller]
            model = [r for r in cycles if r["matched_to"] == controller]
            colour = styles[(controller, "")][0]
            ax.scatter(
                [r["achieved_accel_mps2"] for r in mine],
                [r[column] for r in mine],
                s=6,
                color=colour,
                alpha=0.5,
                label=f"{controller} (MuJoCo)",
            )
            ax.scatter(
                [r["achieved_accel_mps2"] for r in model],
                [r[column] for r in model],
                s=6,
                color="k",
                marker="x",
                alpha=0.5,
                label="analytic, same bin",
            )
            ax.set_title(f"{label}: {controller}", fontsize=9)
            ax.set_xlabel("achieved accel. a_aver [m/s²]", fontsize=8)
            if ylim:
                ax.set_ylim(*ylim)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    masses = ", ".join(f"{m:g} kg at {v:g} m/s" for m, v in groups)
    fig.suptitle(f"Policy vs nominal vs analytic model ({masses}), held-out seeds", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def default_workers() -> int:
    """:data:`DEFAULT_WORKERS`, at most the machine's cores."""
    return max(1, min(DEFAULT_WORKERS, os.cpu_count() or 1))


# --------------------------------------------------------------------------- Fig. 5 walks
CURVE_SPEED_BOUNDS_MPS = {0.5: (0.3, 0.8), 30.0: (0.3, 1.4), 80.0: (0.4, 1.6)}
"""mass [kg] -> (speed_min, speed_max) of the nominal controller's ramp walks [m/s]: wide
enough that a ramp at 1.2 m/s^2 lasts about a cycle (a narrower band caps the per-cycle
acceleration below the commanded one), within the speeds each walker reaches (the
acceptance table of ``eval/speed_tracking.py``); other masses scale 30 kg's by dynamic
similarity."""
CURVE_RAMP_ACCELS_MPS2 = (0.3, 0.6, 0.9, 1.2)
"""Ramp accelerations of the nominal controller's Fig. 5 walks [m/s^2] (``"alternating"``
profile: both signs in every walk), beside one steady walk per speed."""


def curve_speed_bounds(mass_kg: float) -> tuple[float, float]:
    """:data:`CURVE_SPEED_BOUNDS_MPS` of ``mass_kg``, scaled from 30 kg's if absent."""
    if mass_kg in CURVE_SPEED_BOUNDS_MPS:
        return CURVE_SPEED_BOUNDS_MPS[mass_kg]
    from tendon_walker_env.analysis import scaling

    factor = math.sqrt(scaling.leg_length_m(mass_kg) / scaling.leg_length_m(30.0))
    low, high = CURVE_SPEED_BOUNDS_MPS[30.0]
    return (round(low * factor, 3), round(high * factor, 3))


def nominal_curve_jobs(
    masses_kg: Sequence[float],
    speeds_mps: Sequence[float],
    seeds: Sequence[int],
    ramp_accels_mps2: Sequence[float] = CURVE_RAMP_ACCELS_MPS2,
    max_episode_steps: int | None = None,
) -> list[Job]:
    """The nominal controller's Fig. 5 walks: per mass, one steady walk per speed and one
    ``"alternating"`` ramp walk per acceleration between :func:`curve_speed_bounds`,
    starting at the lower bound (a start in the band's middle made the 0.5 kg walker fall
    within a few cycles); default env keywords otherwise (sensors, noise, episode)."""
    jobs = []
    for mass in masses_kg:
        low, high = curve_speed_bounds(mass)
        walks: list[tuple[dict[str, object], float, float]] = [
            ({"speed_mps": v, "accel_mps2": 0.0}, v, 0.0) for v in speeds_mps
        ]
        for accel in ramp_accels_mps2:
            start = low if accel > 0 else high
            kwargs: dict[str, object] = {
                "speed_mps": start,
                "accel_mps2": accel,
                "speed_min_mps": low,
                "speed_max_mps": high,
                "speed_profile": "alternating",
            }
            walks.append((kwargs, start, accel))
        for kwargs, speed, accel in walks:
            jobs.append(
                Job(
                    Case(float(mass), float(speed), float(accel)),
                    {"mass_kg": float(mass), **kwargs},
                    tuple(seeds),
                    ("nominal",),
                    max_episode_steps=max_episode_steps,
                )
            )
    return jobs


POLICY_TASKS = ("own", "nominal")
"""What a policy walks for the Fig. 5 curves: its run's own task, or the nominal
controller's Fig. 5 walks at its run's mass (:func:`nominal_curve_jobs`)."""


def policy_curve_jobs(
    run_dirs: Sequence[Path],
    seeds: Sequence[int],
    which: str | int = "best",
    max_episode_steps: int | None = None,
    tasks: str = "own",
    speeds_mps: Sequence[float] = (),
    ramp_accels_mps2: Sequence[float] = CURVE_RAMP_ACCELS_MPS2,
) -> list[Job]:
    """Each run's policy, one episode per seed, on ``tasks`` (:data:`POLICY_TASKS`):
    ``"own"``, its ``config.yaml``'s task (mass, profile, acceleration: one policy per
    acceleration from a sweep, or one trained on random accelerations); ``"nominal"``, the
    nominal controller's walks at ``speeds_mps`` and ``ramp_accels_mps2`` at its mass, its
    other env keywords kept (a policy outside the accelerations it was trained on).
    ``run_dir.RunDirError`` naming the file of a bad run (checked here, before any walk)."""
    if tasks not in POLICY_TASKS:
        raise ValueError(f"tasks={tasks!r}; expected one of {POLICY_TASKS}")
    jobs = []
    for run in run_dirs:
        config, _ = evaluation.load_run(run, which)
        base = dict(config.env_kwargs)
        mass = float(base["mass_kg"])
        if tasks == "own":
            walks = [(Case(mass, base["speed_mps"], float(base["accel_mps2"])), base)]
        else:
            walks = [
                (job.case, {**base, "speed_min_mps": None, "speed_max_mps": None, **job.env_kwargs})
                for job in nominal_curve_jobs([mass], speeds_mps, seeds, ramp_accels_mps2)
            ]
        for case, kwargs in walks:
            jobs.append(
                Job(
                    case,
                    kwargs,
                    tuple(seeds),
                    ("policy",),
                    run_dir=str(run),
                    checkpoint=which,
                    max_episode_steps=max_episode_steps,
                    env_id=config.env_id,
                )
            )
    return jobs
