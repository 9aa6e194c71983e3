"""Robustness curves: a policy and the nominal controller over a magnitude sweep of each
perturbation family, on the same held-out seeds.

A *family* (:data:`FAMILIES`) is one way the robot can differ from the model the controller
was tuned on, swept over magnitudes that include the unperturbed value:

- model families change the MuJoCo model of the unwrapped env after every reset
  (:class:`ModelPerturbation`; the env restores its own nominal values on reset, the
  wrapper restores the fields it changes), so the plant differs and the controller's
  internal model (its configs and the settings a run directory records) does not:
  ``payload`` (trunk body mass and inertia x: a payload spread like the trunk),
  ``string_stiffness`` (the strings' ``tendon_stiffness`` x), ``motor_strength`` (every
  ``actuator_gear`` x: torque and force per command),
  ``joint_damping`` (``dof_damping`` of the leg joints, plus this many m g L / sqrt(g/L):
  the torque at the walker's natural rate sqrt(g/L) in units of m g L), ``floor_friction``
  (sliding ``geom_friction`` x), ``slope`` (the floor tilted by rotating ``opt.gravity``
  about the lateral axis [deg]; positive is uphill);
- env-keyword families pass the env's own keywords: ``latency`` (``sensor_latency_s`` [s];
  the sensors round it to whole 2 ms ticks at 30 kg, so the sweep uses multiples of 2 ms;
  the unperturbed value is the default, one tick: 2 ms at 30 kg) and ``sensor_noise``
  (``sensor_noise_scale``, the multiplier on every sensor noise);
- ``pushes`` (:class:`Pushes`): three horizontal impulses on the trunk per episode, of the
  magnitude in units of m sqrt(g L) and a sign, at times drawn from the reset seed, each
  as a constant force through ``data.xfrc_applied`` over :data:`PUSH_DURATION_S`.

Every job walks the run's task (its env keywords) on the unperturbed robot
(:data:`NOMINAL_PLANT`: no domain randomisation or random pushes, the default latency and
noise) with one
perturbation.  Each (family, magnitude) is one job (:func:`run_job`): one deterministic
episode per seed for the policy and for the nominal controller (zero residual) in lockstep
(``evaluator.Evaluator``), the same perturbation for both.  The unperturbed walk is one job
shared by every family.  :func:`summarise` turns the episodes into one row per family,
magnitude and controller (survival rate; cost of transport and speed error RMS over the
episodes that did not fall); :func:`survived_range` gives the magnitudes each controller
survives on every seed; :func:`markdown`, :func:`write_csv` and :func:`plot` write the
table and the figure.  For ``payload`` the cost of transport is divided by the actual
weight (the env's metric divides by the nominal one).
"""

from __future__ import annotations

import csv
import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, SupportsFloat, cast

import gymnasium
import mujoco
import numpy as np

from tendon_walker_env.envs.pushes import PUSH_DURATION_S
from tendon_walker_env.evaluation import evaluator as evaluation
from tendon_walker_env.sim import model as walker_model

if TYPE_CHECKING:
    from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv


@dataclass(frozen=True)
class Family:
    """One perturbation family.

    Attributes:
        name: Key (``--families``).
        label: Panel title and table name.
        unit: What a magnitude means.
        magnitudes: The sweep, ascending, the unperturbed value included.
        unperturbed: The magnitude that changes nothing.
        kind: ``"model"``, ``"env"`` or ``"push"``.
    """

    name: str
    label: str
    unit: str
    magnitudes: tuple[float, ...]
    unperturbed: float
    kind: str

    def __post_init__(self) -> None:
        if self.unperturbed not in self.magnitudes:
            raise ValueError(f"{self.name}: the magnitudes must include {self.unperturbed}")
        if list(self.magnitudes) != sorted(set(self.magnitudes)):
            raise ValueError(f"{self.name}: magnitudes must be distinct and ascending")


FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family(
            "payload",
            "trunk payload",
            "x trunk mass",
            (0.5, 0.7, 1.0, 1.15, 1.3, 1.45, 1.6, 2.0, 2.5),
            1.0,
            "model",
        ),
        Family(
            "string_stiffness",
            "string stiffness",
            "x string stiffness",
            (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0),
            1.0,
            "model",
        ),
        Family(
            "motor_strength",
            "motor strength",
            "x actuator gear",
            (0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0),
            1.0,
            "model",
        ),
        Family(
            "joint_damping",
            "joint damping",
            "+ m g L / sqrt(g/L) per leg joint",
            (0.0, 0.01, 0.02, 0.05, 0.075, 0.1, 0.2),
            0.0,
            "model",
        ),
        Family(
            "floor_friction",
            "floor friction",
            "x sliding friction",
            (0.2, 0.3, 0.4, 0.5, 0.7, 0.85, 1.0),
            1.0,
            "model",
        ),
        Family(
            "latency",
            "sensing latency",
            "sensor_latency_s [s]",
            (0.0, 0.002, 0.004, 0.006, 0.008, 0.010, 0.015, 0.02),
            0.002,
            "env",
        ),
        Family(
            "sensor_noise",
            "sensor noise",
            "sensor_noise_scale",
            (1.0, 2.0, 3.0, 5.0, 8.0, 10.0),
            1.0,
            "env",
        ),
        Family(
            "pushes",
            "trunk pushes (3 per episode)",
            "impulse [m sqrt(g L)]",
            (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4),
            0.0,
            "push",
        ),
        Family(
            "slope",
            "floor slope",
            "slope [deg], + uphill",
            (-8.0, -6.0, -4.0, -2.0, 0.0, 2.0, 4.0, 6.0),
            0.0,
            "model",
        ),
    )
}
"""Every family, in the order of the table and the figure."""

LEG_JOINT_NAMES = tuple(f"{j}_{s}" for s in walker_model.SIDES for j in walker_model.LEG_JOINTS)
PUSHES_PER_EPISODE = 3
PUSH_MARGIN_S = 1.0
"""No push in the first or last second of an episode."""
PUSH_STREAM = 24_601
"""Mixed into the reset seed for the push times (the env's own streams stay untouched)."""
CONTROLLERS = ("policy", "nominal")


def check_family(name: str, magnitude: float) -> Family:
    if name not in FAMILIES:
        raise ValueError(f"unknown family {name!r}; expected one of {', '.join(FAMILIES)}")
    if not math.isfinite(magnitude):
        raise ValueError(f"{name}: magnitude {magnitude} is not finite")
    return FAMILIES[name]


LIMITS: dict[str, tuple[float, float]] = {
    "payload": (0.05, 20.0),
    "string_stiffness": (0.0, 20.0),
    "motor_strength": (0.0, 5.0),
    "joint_damping": (0.0, 10.0),
    "floor_friction": (0.0, 10.0),
    "latency": (0.0, 0.05),
    "sensor_noise": (0.0, 10.0),
    "pushes": (0.0, 10.0),
    "slope": (-30.0, 30.0),
}
"""The magnitudes each family accepts (latency: the env's own range; sensor noise: times the
run's scale, which the env keeps within [0, 10])."""


def check_magnitude(family: str | None, magnitude: float) -> None:
    """``ValueError`` naming the family unless ``magnitude`` is within its :data:`LIMITS`
    (``family`` None, the unperturbed walk: nothing to check)."""
    if family is None:
        return
    check_family(family, magnitude)
    low, high = LIMITS[family]
    if not low <= magnitude <= high:
        raise ValueError(f"{family}: magnitude {magnitude:g} is outside [{low:g}, {high:g}]")


class ModelPerturbation(gymnasium.Wrapper):
    """Changes the unwrapped env's MuJoCo model after every reset: ``family`` (a model
    family of :data:`FAMILIES`) at ``magnitude``.  Before each reset the fields it changes
    are restored to the values they had when it was made, so the env builds its initial
    state on the nominal model (and randomises it, with ``domain_randomization``); after
    the reset they are scaled (or added to) once.  The controller's configs are never
    touched."""

    def __init__(self, env: gymnasium.Env, family: str, magnitude: float) -> None:
        super().__init__(env)
        spec = check_family(family, magnitude)
        if spec.kind != "model":
            raise ValueError(f"{family} is not a model family")
        self.family, self.magnitude = family, float(magnitude)
        inner = cast("TendonWalkerEnv", env.unwrapped)
        m = inner.model
        self._model = m
        self._trunk = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "trunk")
        self._strings = walker_model.string_ids(m)
        self._leg_dofs = np.array([int(m.joint(n).dofadr[0]) for n in LEG_JOINT_NAMES])
        self._nominal = {
            "body_mass": m.body_mass.copy(),
            "body_inertia": m.body_inertia.copy(),
            "tendon_stiffness": m.tendon_stiffness.copy(),
            "actuator_gear": m.actuator_gear.copy(),
            "dof_damping": m.dof_damping.copy(),
            "geom_friction": m.geom_friction.copy(),
        }
        self._gravity = m.opt.gravity.copy()
        g, leg = float(inner.gravity_mps2), float(inner.leg_length_m)
        self.damping_unit = float(inner.mass_kg) * g * leg * math.sqrt(leg / g)
        """m g L / sqrt(g/L) [N m s/rad]: the unit of ``joint_damping``."""
        added = (self.magnitude - 1.0) * float(m.body_mass[self._trunk])
        total = float(inner.mass_kg)
        self.mass_ratio = (total + added) / total if family == "payload" else 1.0
        """The perturbed walker's total mass over the nominal one."""

    def _restore(self) -> None:
        m = self._model
        for field, values in self._nominal.items():
            getattr(m, field)[:] = values
        m.opt.gravity[:] = self._gravity

    def _apply(self) -> None:
        """Change the fields as the reset left them (after the env's own randomisation,
        with ``domain_randomization``), once per reset."""
        m, x = self._model, self.magnitude
        if self.family == "payload":
            m.body_mass[self._trunk] *= x
            m.body_inertia[self._trunk] *= x
        elif self.family == "string_stiffness":
            m.tendon_stiffness[self._strings] *= x
        elif self.family == "motor_strength":
            m.actuator_gear[:] *= x
        elif self.family == "joint_damping":
            m.dof_damping[self._leg_dofs] += x * self.damping_unit
        elif self.family == "floor_friction":
            m.geom_friction[:, 0] *= x
        elif self.family == "slope":
            g = float(np.linalg.norm(self._gravity))
            angle = math.radians(x)
            m.opt.gravity[:] = (-g * math.sin(angle), 0.0, -g * math.cos(angle))

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._restore()
        result = self.env.reset(**kwargs)
        self._apply()
        return result


def push_unit_ns(env: gymnasium.Env) -> float:
    """m sqrt(g L) of the env's walker [N s]: the unit of a push."""
    inner = cast("TendonWalkerEnv", env.unwrapped)
    return float(inner.mass_kg) * math.sqrt(float(inner.gravity_mps2) * float(inner.leg_length_m))


class Pushes(gymnasium.Wrapper):
    """:data:`PUSHES_PER_EPISODE` horizontal pushes on the trunk per episode, each an
    impulse of ``impulse`` m sqrt(g L) forward or backward, as a constant force over
    :data:`PUSH_DURATION_S` (whole env steps); start times and signs are drawn from the
    reset seed, one push in each third of [1 s, end - 1 s] (``horizon_steps``: the episode
    length).  ``schedule`` holds the current episode's (first step, sign) pairs."""

    def __init__(self, env: gymnasium.Env, impulse: float, horizon_steps: int) -> None:
        super().__init__(env)
        check_family("pushes", impulse)
        inner = cast("TendonWalkerEnv", env.unwrapped)
        self.dt_s = float(inner.dt)
        self.steps_per_push = max(1, round(PUSH_DURATION_S / self.dt_s))
        self.duration_s = self.steps_per_push * self.dt_s
        self.impulse_ns = float(impulse) * push_unit_ns(env)
        self.force_n = self.impulse_ns / self.duration_s
        self.horizon_steps = int(horizon_steps)
        self._data = inner.data
        self._trunk = mujoco.mj_name2id(inner.model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
        self._rng = np.random.default_rng(PUSH_STREAM)
        self.schedule: list[tuple[int, float]] = []

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        seed = kwargs.get("seed")
        if seed is not None:
            self._rng = np.random.default_rng([int(seed), PUSH_STREAM])
        margin = round(PUSH_MARGIN_S / self.dt_s)
        low, high = margin, max(margin + 1, self.horizon_steps - margin - self.steps_per_push)
        edges = np.linspace(low, high, PUSHES_PER_EPISODE + 1)
        self.schedule = [
            (
                int(self._rng.integers(int(a), max(int(a) + 1, int(b)))),
                float(self._rng.choice([-1, 1])),
            )
            for a, b in itertools.pairwise(edges)
        ]
        self._step = 0
        self._data.xfrc_applied[:] = 0.0
        return self.env.reset(**kwargs)

    def force_now(self) -> float:
        """The horizontal force on the trunk during the next step [N]."""
        for start, sign in self.schedule:
            if start <= self._step < start + self.steps_per_push:
                return sign * self.force_n
        return 0.0

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        self._data.xfrc_applied[self._trunk, 0] = self.force_now()
        try:
            return self.env.step(action)
        finally:
            self._data.xfrc_applied[self._trunk, 0] = 0.0
            self._step += 1


# --------------------------------------------------------------------------- jobs
@dataclass(frozen=True)
class Job:
    """One (family, magnitude): both controllers on ``seeds``; ``family`` None is the
    unperturbed walk."""

    family: str | None
    magnitude: float
    env_kwargs: dict[str, Any]
    seeds: tuple[int, ...]
    env_id: str
    max_episode_steps: int | None = None


NOMINAL_PLANT = {
    "domain_randomization": 0.0,
    "push_impulse": 0.0,
    "sensor_latency_s": None,
    "sensor_noise_scale": 1.0,
}
"""The env keywords of the unperturbed robot, over the run's: no randomisation, no random
pushes, the default latency (one control tick) and sensor noise, so that each job perturbs
one thing (a run trained with latency, noise, randomisation or pushes is judged on the same
plant as any other; the controller's settings, delay compensation among them, stay the
run's)."""


def env_kwargs_for(family: str | None, magnitude: float, base: Mapping[str, Any]) -> dict:
    """The env keywords of a job: the run's task on the :data:`NOMINAL_PLANT`, with an env
    family's keyword set."""
    kwargs = {**base, **NOMINAL_PLANT}
    if family == "latency":
        kwargs["sensor_latency_s"] = float(magnitude)
    elif family == "sensor_noise":
        kwargs["sensor_noise_scale"] = float(magnitude)
    return kwargs


def make_jobs(
    families: Sequence[str],
    base_kwargs: Mapping[str, Any],
    seeds: Sequence[int],
    env_id: str,
    max_episode_steps: int | None = None,
    magnitudes: Mapping[str, Sequence[float]] | None = None,
) -> list[Job]:
    """The unperturbed job, then every perturbed (family, magnitude) of ``families``
    (``magnitudes``: a family's sweep replacing :data:`FAMILIES`' own)."""
    seeds = tuple(int(s) for s in seeds)
    unperturbed = env_kwargs_for(None, math.nan, base_kwargs)
    jobs = [Job(None, math.nan, unperturbed, seeds, env_id, max_episode_steps)]
    for name in families:
        family = check_family(name, 0.0)
        for magnitude in (magnitudes or {}).get(name, family.magnitudes):
            if magnitude == family.unperturbed:
                continue
            kwargs = env_kwargs_for(name, magnitude, base_kwargs)
            jobs.append(Job(name, float(magnitude), kwargs, seeds, env_id, max_episode_steps))
    return jobs


def wrap(env: gymnasium.Env, family: str | None, magnitude: float, horizon: int) -> gymnasium.Env:
    """``env`` with the job's wrapper (model families and pushes), else itself."""
    if family is None:
        return env
    kind = check_family(family, magnitude).kind
    if kind == "model":
        return ModelPerturbation(env, family, magnitude)
    if kind == "push":
        return Pushes(env, magnitude, horizon)
    return env


def _evaluator(job: Job) -> evaluation.Evaluator:
    """An ``Evaluator`` whose envs carry the job's perturbation (inside the metrics wrapper,
    so its episodes are measured as the env reports them)."""
    evaluator = evaluation.Evaluator(
        job.env_id, job.env_kwargs, job.seeds, max_episode_steps=job.max_episode_steps
    )
    for env in evaluator.envs:
        horizon = job.max_episode_steps or int(getattr(env.spec, "max_episode_steps", 1000) or 1000)
        env.env = wrap(env.env, job.family, job.magnitude, horizon)
    return evaluator


_ACT: dict[str, Any] = {}  # the worker's policy: loaded once per process


def init_worker(run_dir: str | None, checkpoint: str | int) -> None:
    """Process initialiser: one torch thread, the checkpoint loaded once."""
    import torch

    torch.set_num_threads(1)
    if run_dir is not None:
        _, loaded = evaluation.load_run(run_dir, checkpoint)
        _ACT["policy"] = evaluation.checkpoint_act(loaded)


def run_job(job: Job) -> list[dict[str, Any]]:
    """One row per controller and seed: the job's key, the seed and the episode metrics
    (:data:`EPISODE_COLUMNS`); the policy's only when a worker loaded one."""
    evaluator = _evaluator(job)
    rows = []
    try:
        for controller in CONTROLLERS:
            if controller == "policy":
                if "policy" not in _ACT:
                    continue
                episodes = evaluator.run(_ACT["policy"])
            else:
                episodes = evaluator.nominal()
            perturbation = evaluator.envs[0].env
            mass_ratio = float(getattr(perturbation, "mass_ratio", 1.0))
            for seed, episode in zip(job.seeds, episodes, strict=True):
                row: dict[str, Any] = {
                    "family": job.family or "none",
                    "magnitude": job.magnitude,
                    "controller": controller,
                    "seed": seed,
                }
                row.update({k: float(episode[k]) for k in EPISODE_COLUMNS})
                row["cost_of_transport"] /= mass_ratio  # the actual weight
                rows.append(row)
    finally:
        evaluator.close()
    return rows


EPISODE_COLUMNS = (
    "fell",
    "length_steps",
    "cost_of_transport",
    "speed_error_rms_mps",
    "distance_m",
    "return",
)


def walk(
    jobs: Sequence[Job],
    run_dir: str | None,
    checkpoint: str | int = "best",
    workers: int = 2,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Every job's rows, in job order; ``workers`` processes (1: this one), each loading the
    checkpoint once (``run_dir`` None: the nominal controller only)."""
    from tqdm import tqdm

    results: list[list[dict[str, Any]] | None] = [None] * len(jobs)
    bar = tqdm(total=len(jobs), desc="robustness", unit="job", disable=not progress)
    try:
        if workers == 1:
            init_worker(run_dir, checkpoint)
            for i, job in enumerate(jobs):
                results[i] = run_job(job)
                bar.update()
        else:
            with ProcessPoolExecutor(
                max_workers=workers, initializer=init_worker, initargs=(run_dir, checkpoint)
            ) as pool:
                futures = {pool.submit(run_job, job): i for i, job in enumerate(jobs)}
                for future in as_completed(futures):
                    results[futures[future]] = future.result()
                    bar.update()
    finally:
        bar.close()
    return [row for rows in results for row in (rows or [])]


# --------------------------------------------------------------------------- summary
def expand(rows: Iterable[Mapping[str, Any]], families: Sequence[str]) -> list[dict[str, Any]]:
    """Episode rows with the unperturbed walk's copied into every family at its
    unperturbed magnitude, ordered by family (``families``' order) and magnitude."""
    rows = list(rows)
    out = []
    for name in families:
        unperturbed = FAMILIES[name].unperturbed
        mine = [dict(r) for r in rows if r["family"] == name]
        mine += [
            {**r, "family": name, "magnitude": unperturbed} for r in rows if r["family"] == "none"
        ]
        mine.sort(key=lambda r: (r["magnitude"], CONTROLLERS.index(r["controller"]), r["seed"]))
        out.extend(mine)
    return out


SUMMARY_COLUMNS = (
    "family",
    "magnitude",
    "controller",
    "episodes",
    "survival",
    "cost_of_transport",
    "speed_error_rms_mps",
    "distance_m",
)


def summarise(episodes: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per (family, magnitude, controller) of expanded episode rows
    (:data:`SUMMARY_COLUMNS`): the fraction of episodes that did not fall, and the cost of
    transport, speed error RMS and distance averaged over those (NaN when all fell)."""
    groups: dict[tuple[str, float, str], list[Mapping[str, Any]]] = {}
    for row in episodes:
        groups.setdefault((row["family"], row["magnitude"], row["controller"]), []).append(row)
    out = []
    for (family, magnitude, controller), group in groups.items():
        standing = [r for r in group if r["fell"] == 0.0]
        means = evaluation.mean_metrics(
            [
                {k: float(r[k]) for k in ("cost_of_transport", "speed_error_rms_mps", "distance_m")}
                for r in standing
            ]
        )
        out.append(
            {
                "family": family,
                "magnitude": magnitude,
                "controller": controller,
                "episodes": len(group),
                "survival": len(standing) / len(group),
                "cost_of_transport": means.get("cost_of_transport", math.nan),
                "speed_error_rms_mps": means.get("speed_error_rms_mps", math.nan),
                "distance_m": means.get("distance_m", math.nan),
            }
        )
    return out


def survived_range(
    summary: Iterable[Mapping[str, Any]], family: str, controller: str
) -> tuple[float, float] | None:
    """The magnitudes of ``family`` that ``controller`` survives on every seed, as the
    interval (low, high) around the unperturbed value: from there outward on each side, up
    to the last magnitude before the first with a fall (a larger magnitude survived after a
    fall does not count).  None when the unperturbed walk itself falls or is missing."""
    unperturbed = FAMILIES[family].unperturbed
    rows = sorted(
        (r for r in summary if r["family"] == family and r["controller"] == controller),
        key=lambda r: r["magnitude"],
    )
    magnitudes = [r["magnitude"] for r in rows]
    if unperturbed not in magnitudes:
        return None
    centre = magnitudes.index(unperturbed)
    if rows[centre]["survival"] < 1.0:
        return None
    low = high = centre
    while low > 0 and rows[low - 1]["survival"] == 1.0:
        low -= 1
    while high < len(rows) - 1 and rows[high + 1]["survival"] == 1.0:
        high += 1
    return magnitudes[low], magnitudes[high]


def range_text(family: str, interval: tuple[float, float] | None, swept: Sequence[float]) -> str:
    """The survived interval as the table says it: the extreme on the harmful side(s),
    ``+`` where it is the sweep's end (so more may be survived), ``none`` for None and
    ``X only`` where only the unperturbed value X is survived."""
    if interval is None:
        return "none"
    if interval[0] == interval[1]:
        return f"{interval[0]:g} only"  # survived unperturbed, at no other magnitude
    unperturbed = FAMILIES[family].unperturbed
    parts = []
    for value, end in ((interval[0], min(swept)), (interval[1], max(swept))):
        if end == unperturbed:
            continue  # a one-sided sweep: nothing on this side
        parts.append(f"{value:g}" + ("+" if value == end else ""))
    return " to ".join(parts) if parts else f"{interval[0]:g}"


def _cell(value: float, digits: str = ".3g") -> str:
    return "n/a" if not math.isfinite(value) else format(value, digits)


FORMATS = (
    ("survival", ".0%"),
    ("cost_of_transport", ".3g"),
    ("speed_error_rms_mps", ".3g"),
    ("distance_m", ".3g"),
)


def markdown(summary: Sequence[Mapping[str, Any]], families: Sequence[str], header: str) -> str:
    """The headline table (the survived magnitudes per family), then each family's rows."""
    lines = [
        header,
        "",
        "Largest magnitude survived on every seed (from the unperturbed value outward; "
        "`+`: the sweep's end, survived):",
        "",
        "| family | magnitude | policy | nominal |",
        "|---|---|---|---|",
    ]
    for name in families:
        family = FAMILIES[name]
        swept = sorted({r["magnitude"] for r in summary if r["family"] == name})
        cells = [range_text(name, survived_range(summary, name, c), swept) for c in CONTROLLERS]
        lines.append(f"| {family.label} | {family.unit} | {cells[0]} | {cells[1]} |")
    lines += [
        "",
        "Per magnitude: survival (episodes that did not fall), then cost of transport, speed "
        "error RMS [m/s] and distance walked [m] over the episodes that did not fall (cost of "
        "transport n/a: no forward progress); policy / nominal:",
        "",
        "| family | magnitude | survival | cost of transport | speed error RMS [m/s] "
        "| distance [m] |",
        "|---|---|---|---|---|---|",
    ]
    by_key = {(r["family"], r["magnitude"], r["controller"]): r for r in summary}
    for name in families:
        swept = sorted({r["magnitude"] for r in summary if r["family"] == name})
        for magnitude in swept:
            rows = [by_key.get((name, magnitude, c)) for c in CONTROLLERS]
            cells = []
            for key, fmt in FORMATS:
                cells.append(" / ".join("n/a" if r is None else _cell(r[key], fmt) for r in rows))
            mark = " (unperturbed)" if magnitude == FAMILIES[name].unperturbed else ""
            label = FAMILIES[name].label
            lines.append(f"| {label} | {magnitude:g}{mark} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_csv(rows: Sequence[Mapping[str, Any]], columns: Sequence[str], path: Path) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


STYLES = {"policy": ("tab:blue", "o"), "nominal": ("tab:orange", "s")}


def plot(
    summary: Sequence[Mapping[str, Any]], families: Sequence[str], path: Path, title: str
) -> None:
    """One panel per family: survival (solid, left axis) and cost of transport over the
    surviving episodes (dashed, right axis) against magnitude, policy vs nominal."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import ticker

    columns = min(3, len(families))
    rows_n = math.ceil(len(families) / columns)
    fig, axes = plt.subplots(rows_n, columns, figsize=(5.2 * columns, 3.9 * rows_n), squeeze=False)
    for ax, name in zip(axes.flat, families, strict=False):
        family = FAMILIES[name]
        right = ax.twinx()
        for controller in CONTROLLERS:
            mine = sorted(
                (r for r in summary if r["family"] == name and r["controller"] == controller),
                key=lambda r: r["magnitude"],
            )
            if not mine:
                continue
            colour, marker = STYLES[controller]
            x = [r["magnitude"] for r in mine]
            dodge = 1.5 if controller == "policy" else -1.5  # both visible where equal
            ax.plot(
                x,
                [100 * r["survival"] + dodge for r in mine],
                color=colour,
                marker=marker,
                lw=2,
                label=f"{controller}: survival",
            )
            right.plot(
                x,
                [r["cost_of_transport"] for r in mine],
                color=colour,
                marker=marker,
                ls="--",
                lw=1.2,
                mfc="none",
                label=f"{controller}: CoT",
            )
        ax.axvline(family.unperturbed, color="0.6", lw=0.8, ls=":")
        ax.set_ylim(-5, 105)
        cot = [r["cost_of_transport"] for r in summary if r["family"] == name]
        cot = [c for c in cot if math.isfinite(c) and c > 0]
        if cot:
            right.set_yscale("log")
            right.set_ylim(min(cot) / 1.3, max(cot) * 1.3)
            right.yaxis.set_major_locator(ticker.LogLocator(base=10, subs=(1.0, 2.0, 3.0, 5.0)))
            right.yaxis.set_major_formatter(ticker.FormatStrFormatter("%.3g"))
            right.yaxis.set_minor_formatter(ticker.NullFormatter())
            right.tick_params(axis="y", labelsize=8)
        ax.set_title(family.label, fontsize=11)
        ax.set_xlabel(family.unit, fontsize=9)
        ax.set_ylabel("survival [% of seeds]", fontsize=9)
        right.set_ylabel("cost of transport (dashed, log)", fontsize=9)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(families) :]:
        ax.set_visible(False)
    handles = [
        plt.Line2D([], [], color=STYLES[c][0], marker=STYLES[c][1], lw=2, label=f"{c}: survival")
        for c in CONTROLLERS
    ] + [
        plt.Line2D(
            [],
            [],
            color=STYLES[c][0],
            marker=STYLES[c][1],
            ls="--",
            mfc="none",
            label=f"{c}: cost of transport",
        )
        for c in CONTROLLERS
    ]
    fig.legend(handles=handles, loc="upper center", ncol=4, fontsize=10, bbox_to_anchor=(0.5, 1.0))
    fig.suptitle(title, fontsize=12, y=1.035)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
