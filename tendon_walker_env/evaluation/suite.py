"""A checkpoint judged against its baselines: the policy, the nominal controller alone and the
analytic walker of eqs. (6)-(7), on the same held-out seeds and cases.

A *case* is one (mass, initial speed, commanded acceleration) of the run's task; every other
env keyword is the run's own (``config.yaml``).  For each case, one deterministic episode
per held-out seed (from ``evaluation.HELD_OUT_FIRST_SEED``) runs under the policy and under
the nominal controller (zero residual) in lockstep (``evaluation.Evaluator``), recording
every episode's metrics (``config.goals.METRIC_GOALS``) and every walking cycle's
(``evaluation.CYCLE_METRICS``).  The analytic walker then walks one cycle at each MuJoCo
cycle's mass, start speed and achieved acceleration (binned: :data:`SPEED_STEP_MPS`,
:data:`ACCEL_STEP_MPS2`), so each controller's cycles are compared with the model at the
same point of the (speed, a_aver) plane.

The matching to the analytic walker is :mod:`.matching`; the CSV, table and figure are
:mod:`.report`.  :func:`walk` runs jobs over processes (``workers``, default
:data:`DEFAULT_WORKERS`: on 2 cores two workers run ``eval/evaluate.py``'s defaults faster
than one; ``docs/results.md`` has the timings).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from tendon_walker_env import ENV_ID
from tendon_walker_env._validate import check_int_range, check_positive, check_range
from tendon_walker_env.config import ACCEL_RANGE_MPS2
from tendon_walker_env.evaluation import evaluator as evaluation

if TYPE_CHECKING:
    from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv

DEFAULT_WORKERS = 2
"""Processes for :func:`walk`: on a 2-core machine two run ``eval/evaluate.py``'s defaults
faster than one (``--workers 1`` / ``--workers 2``, timings in ``docs/results.md``)."""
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
  ``config.goals.METRIC_GOALS``;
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


NOMINAL_CURVE_KEYWORDS = (
    "mass_kg",
    "speed_mps",
    "accel_mps2",
    "speed_min_mps",
    "speed_max_mps",
    "speed_profile",
)
"""The env keywords each of :func:`nominal_curve_jobs`' walks sets itself."""


def nominal_curve_jobs(
    masses_kg: Sequence[float],
    speeds_mps: Sequence[float],
    seeds: Sequence[int],
    ramp_accels_mps2: Sequence[float] = CURVE_RAMP_ACCELS_MPS2,
    max_episode_steps: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
) -> list[Job]:
    """The nominal controller's Fig. 5 walks: per mass, one steady walk per speed and one
    ``"alternating"`` ramp walk per acceleration between :func:`curve_speed_bounds`,
    starting at the lower bound (from the band's middle the 0.5 kg walker falls within a
    few cycles); the env keywords ``env_kwargs`` (e.g. ``pre_push_off=True``)
    over the defaults otherwise (sensors, noise, episode).

    Raises:
        ValueError: if ``env_kwargs`` sets one of ``NOMINAL_CURVE_KEYWORDS``.
    """
    extra = dict(env_kwargs or {})
    taken = sorted(set(extra) & set(NOMINAL_CURVE_KEYWORDS))
    if taken:
        raise ValueError(
            f"--env-kwargs {', '.join(taken)}: the Fig. 5 walks set these themselves; "
            f"give any other env keyword (not {', '.join(NOMINAL_CURVE_KEYWORDS)})"
        )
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
                    {**extra, "mass_kg": float(mass), **kwargs},
                    tuple(seeds),
                    ("nominal",),
                    max_episode_steps=max_episode_steps,
                )
            )
    return jobs


def nominal_task_jobs(
    masses_kg: Sequence[float],
    seeds: Sequence[int],
    hyperparameters: str | Path,
    max_episode_steps: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
) -> list[Job]:
    """The nominal controller alone on a training task: per mass, one walk of the env
    keywords the hyperparameter file ``hyperparameters`` (a shipped name such as
    ``"fig5"``, or a path) gives a run at that mass (its mass overrides applied), with
    ``env_kwargs`` over them; the walks ``train/ppo.py --hyperparams`` trains a policy on,
    so the nominal and the policies can be drawn on one task.

    Raises:
        ValueError: naming the file or keyword of a bad hyperparameter file or
            ``env_kwargs`` (``env_kwargs`` may not set ``mass_kg``: ``masses_kg`` does).
    """
    from tendon_walker_env.config.hyperparameters import resolve_train_config

    extra = dict(env_kwargs or {})
    if "mass_kg" in extra:
        raise ValueError("--env-kwargs mass_kg: the walks' masses are --masses; drop mass_kg")
    jobs = []
    for mass in masses_kg:
        config = resolve_train_config(hyperparameters, env_kwargs={**extra, "mass_kg": mass})
        kwargs = dict(config.env_kwargs)
        speed = kwargs.get("speed_mps")  # None: the task's own (a drawn command's)
        jobs.append(
            Job(
                Case(
                    float(mass),
                    None if speed is None else float(speed),
                    float(kwargs.get("accel_mps2", 0.0)),
                ),
                kwargs,
                tuple(seeds),
                ("nominal",),
                max_episode_steps=max_episode_steps,
                env_id=config.env_id,
            )
        )
    return jobs


POLICY_TASKS = ("own", "nominal")
"""What a policy walks for the Fig. 5 curves: its run's own task, or the nominal
controller's Fig. 5 walks at its run's mass (:func:`nominal_curve_jobs`)."""


NOMINAL_WALK_RESETS: dict[str, Any] = {
    "speed_min_mps": None,
    "speed_max_mps": None,
    "command_profiles": (),
}
"""The run's env keywords a policy on the nominal's walks drops (``tasks="nominal"``):
its speed bounds (each walk sets its own, or takes the mass's) and a command envelope
(each walk is one command, not a draw)."""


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
    other env keywords but :data:`NOMINAL_WALK_RESETS` kept (a policy outside the
    accelerations it was trained on, or a command-envelope policy on chosen commands).
    ``layout.RunDirError`` naming the file of a bad run (checked here, before any walk)."""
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
                (job.case, {**base, **NOMINAL_WALK_RESETS, **job.env_kwargs})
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
