"""Robustness curves: a policy and the nominal controller over a magnitude sweep of each
perturbation family, on the same held-out seeds.

The families are those of the registry in ``tasks.perturbations`` that have a sweep
(:func:`families`; the built-in ones and what each magnitude means are in
``tasks.families``): one way the robot can differ from the model the controller was tuned
on, swept over magnitudes that include the unperturbed value.  A family reaches the env
through its keywords (:func:`env_kwargs_for`): an env-setting family sets its own keywords,
any other is one entry of ``perturbations``; the plant differs and the controller's
internal model (its configs and the settings a run directory records) does not.

Every job walks the run's task (its env keywords) on the unperturbed robot
(:data:`NOMINAL_PLANT`: no domain randomisation, random pushes or other perturbations, the
default latency and noise) with one perturbation.  Each (family, magnitude) is one job
(:func:`run_job`): one deterministic episode per seed for the policy and for the nominal
controller (zero residual) in lockstep (``evaluator.Evaluator``), the same perturbation for
both.  The unperturbed walk is one job shared by every family.  :func:`summarise` turns the
episodes into one row per family, magnitude and controller (survival rate; cost of
transport and speed error RMS over the episodes that did not fall); :func:`survived_range`
gives the magnitudes each controller survives on every seed; :func:`markdown`,
:func:`write_csv` and :func:`plot` write the table and the figure.  The cost of transport is
divided by the actual weight (a payload adds weight; the env's metric divides by the
nominal one).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from tendon_walker_env.config.env import canonical_keyword
from tendon_walker_env.evaluation import evaluator as evaluation
from tendon_walker_env.tasks.perturbations import Perturbation, perturbation, swept

if TYPE_CHECKING:
    from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv

CONTROLLERS = ("policy", "nominal")


def families() -> dict[str, Perturbation]:
    """Every family with a sweep, by name, in the order of the table and the figure."""
    return swept()


def check_family(name: str, magnitude: float) -> Perturbation:
    """The family ``name``; ``ValueError`` unless it has a sweep and ``magnitude`` is finite."""
    family = perturbation(name)
    if not family.magnitudes:
        raise ValueError(f"{name!r} is not swept; expected one of {', '.join(families())}")
    if not math.isfinite(magnitude):
        raise ValueError(f"{name}: magnitude {magnitude} is not finite")
    return family


def check_magnitude(family: str | None, magnitude: float) -> None:
    """``ValueError`` naming the family unless ``magnitude`` is within its limits
    (``family`` None, the unperturbed walk: nothing to check)."""
    if family is None:
        return
    check_family(family, magnitude).check(magnitude)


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
    "push_impulse_msqrtgl": 0.0,
    "perturbations": (),
    "sensor_latency_s": None,
    "sensor_latency_jitter_ticks": 0,
    "sensor_noise_scale": 1.0,
}
"""The env keywords of the unperturbed robot, over the run's: no randomisation, no random
pushes or other perturbations, the default latency (one control tick) and sensor noise, so
that each job perturbs one thing (a run trained with latency, noise, randomisation or pushes
is judged on the same plant as any other; the controller's settings, delay compensation
among them, stay the run's)."""


def env_kwargs_for(family: str | None, magnitude: float, base: Mapping[str, Any]) -> dict:
    """The env keywords of a job: the run's task on the :data:`NOMINAL_PLANT`, with the
    family at ``magnitude``: its own keywords for an env-setting family, else the one entry
    of ``perturbations``."""
    kwargs = {canonical_keyword(k): v for k, v in base.items()}
    kwargs.update(NOMINAL_PLANT)
    if family is None:
        return kwargs
    spec = check_family(family, magnitude)
    if spec.keywords is not None:
        kwargs.update(spec.keywords(float(magnitude)))
    else:
        kwargs["perturbations"] = ((family, float(magnitude)),)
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
    (``magnitudes``: a family's sweep replacing its own)."""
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


def _evaluator(job: Job) -> evaluation.Evaluator:
    """An ``Evaluator`` on the job's env keywords (its perturbation among them)."""
    return evaluation.Evaluator(
        job.env_id, job.env_kwargs, job.seeds, max_episode_steps=job.max_episode_steps
    )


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
            inner = cast("TendonWalkerEnv", evaluator.envs[0].unwrapped)
            mass_ratio = inner.weight_factor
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
def expand(
    rows: Iterable[Mapping[str, Any]],
    families: Sequence[str],
    controllers: Sequence[str] = CONTROLLERS,
) -> list[dict[str, Any]]:
    """Episode rows with the unperturbed walk's copied into every family at its
    unperturbed magnitude, ordered by family (``families``' order), magnitude and
    controller (``controllers``' order)."""
    rows = list(rows)
    out = []
    for name in families:
        unperturbed = perturbation(name).unperturbed
        mine = [dict(r) for r in rows if r["family"] == name]
        mine += [
            {**r, "family": name, "magnitude": unperturbed} for r in rows if r["family"] == "none"
        ]
        mine.sort(key=lambda r: (r["magnitude"], controllers.index(r["controller"]), r["seed"]))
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
    unperturbed = perturbation(family).unperturbed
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
    unperturbed = perturbation(family).unperturbed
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


def markdown(
    summary: Sequence[Mapping[str, Any]],
    families: Sequence[str],
    header: str,
    controllers: Sequence[str] = CONTROLLERS,
) -> str:
    """The headline table (the survived magnitudes per family and controller), then each
    family's rows (one value per controller, in ``controllers``' order)."""
    lines = [
        header,
        "",
        "Largest magnitude survived on every seed (from the unperturbed value outward; "
        "`+`: the sweep's end, survived):",
        "",
        "| family | magnitude | " + " | ".join(controllers) + " |",
        "|---|---|" + "---|" * len(controllers),
    ]
    for name in families:
        family = perturbation(name)
        swept = sorted({r["magnitude"] for r in summary if r["family"] == name})
        cells = [range_text(name, survived_range(summary, name, c), swept) for c in controllers]
        lines.append(f"| {family.label} | {family.unit} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Per magnitude: survival (episodes that did not fall), then cost of transport, speed "
        "error RMS [m/s] and distance walked [m] over the episodes that did not fall (cost of "
        f"transport n/a: no forward progress); {' / '.join(controllers)}:",
        "",
        "| family | magnitude | survival | cost of transport | speed error RMS [m/s] "
        "| distance [m] |",
        "|---|---|---|---|---|---|",
    ]
    by_key = {(r["family"], r["magnitude"], r["controller"]): r for r in summary}
    for name in families:
        swept = sorted({r["magnitude"] for r in summary if r["family"] == name})
        for magnitude in swept:
            rows = [by_key.get((name, magnitude, c)) for c in controllers]
            cells = []
            for key, fmt in FORMATS:
                cells.append(" / ".join("n/a" if r is None else _cell(r[key], fmt) for r in rows))
            mark = " (unperturbed)" if magnitude == perturbation(name).unperturbed else ""
            label = perturbation(name).label
            lines.append(f"| {label} | {magnitude:g}{mark} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_csv(rows: Sequence[Mapping[str, Any]], columns: Sequence[str], path: Path) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def read_episodes(path: Path) -> list[dict[str, Any]]:
    """The episode rows a robustness evaluation wrote (``robustness_episodes.csv``), numbers
    as floats and the seed as an int; ``ValueError`` naming the file and what is missing."""
    columns = ("family", "magnitude", "controller", "seed", *EPISODE_COLUMNS)
    try:
        with open(path, newline="") as handle:
            reader = csv.DictReader(handle)
            missing = [c for c in columns if c not in (reader.fieldnames or ())]
            if missing:
                raise ValueError(f"{path}: no column {', '.join(missing)}")
            rows = []
            for row in reader:
                out: dict[str, Any] = {"family": row["family"], "controller": row["controller"]}
                out["magnitude"] = float(row["magnitude"])
                out["seed"] = int(row["seed"])
                out.update({k: float(row[k]) for k in EPISODE_COLUMNS})
                rows.append(out)
    except (OSError, csv.Error) as error:
        raise ValueError(f"{path}: cannot be read as robustness episodes ({error})") from None
    return rows


STYLES = {"policy": ("tab:blue", "o"), "nominal": ("tab:orange", "s")}
OTHER_STYLES = (("tab:green", "^"), ("tab:purple", "D"), ("tab:brown", "v"), ("tab:gray", "P"))
"""The styles of controllers beyond ``STYLES``' two, in order."""


def _styles(controllers: Sequence[str]) -> dict[str, tuple[str, str]]:
    others = iter(OTHER_STYLES)
    return {c: STYLES[c] if c in STYLES else next(others) for c in controllers}


def plot(
    summary: Sequence[Mapping[str, Any]],
    families: Sequence[str],
    path: Path,
    title: str,
    controllers: Sequence[str] = CONTROLLERS,
) -> None:
    """One panel per family: survival (solid, left axis) and cost of transport over the
    surviving episodes (dashed, right axis) against magnitude, one curve per controller
    (at most six)."""
    if len(controllers) > len(STYLES) + len(OTHER_STYLES):
        raise ValueError(f"plot: {len(controllers)} controllers; at most 6 are drawn")
    styles = _styles(controllers)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import ticker

    columns = min(3, len(families))
    rows_n = math.ceil(len(families) / columns)
    fig, axes = plt.subplots(rows_n, columns, figsize=(5.2 * columns, 3.9 * rows_n), squeeze=False)
    for ax, name in zip(axes.flat, families, strict=False):
        family = perturbation(name)
        right = ax.twinx()
        for k, controller in enumerate(controllers):
            mine = sorted(
                (r for r in summary if r["family"] == name and r["controller"] == controller),
                key=lambda r: r["magnitude"],
            )
            if not mine:
                continue
            colour, marker = styles[controller]
            x = [r["magnitude"] for r in mine]
            dodge = 1.5 * (len(controllers) - 1 - 2 * k) / max(len(controllers) - 1, 1)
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
        plt.Line2D([], [], color=styles[c][0], marker=styles[c][1], lw=2, label=f"{c}: survival")
        for c in controllers
    ] + [
        plt.Line2D(
            [],
            [],
            color=styles[c][0],
            marker=styles[c][1],
            ls="--",
            mfc="none",
            label=f"{c}: cost of transport",
        )
        for c in controllers
    ]
    fig.legend(
        handles=handles,
        loc="upper center",
        ncol=2 * len(controllers),
        fontsize=10,
        bbox_to_anchor=(0.5, 1.0),
    )
    fig.suptitle(title, fontsize=12, y=1.035)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
