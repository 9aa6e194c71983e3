"""Walker designs judged by their trained policies: a sweep's trials (a hyperparameter file's
variants, :mod:`tendon_walker_env.training.sweep_spec`) on held-out seeds, per design and
mass over the training seeds (``eval/string_designs.py`` is the command line).

Each finished trial's checkpoint (the caller's choice; ``eval/string_designs.py`` takes
``final/``, every design after the same training budget) walks its own task on the
held-out seeds, and the nominal controller of the same walker walks the same seeds
(``evaluator.evaluate_run``): every design is judged by what training made of it, beside
what the paper's controller does with it.  A design's value of a metric is the mean over
its training seeds of each trial's mean over the held-out seeds; the spread is the range
over training seeds.

The goal (:func:`verdicts`): a design's trained cost of transport at most
``1 - reduction`` times the baseline design's (``none``: no strings) on every training
seed (paired by seed) and at every mass, at equal task performance: no fall on any
held-out seed and at least :data:`MIN_DISTANCE_RATIO` of the target's travel.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tendon_walker_env.config.walk import STRING_NAMES
from tendon_walker_env.evaluation.envelope import nominal_steady_episodes, speed_at_mass_mps
from tendon_walker_env.evaluation.pool import run_jobs
from tendon_walker_env.runs import config_file

JOINTS = ("hip", "knee", "ankle")
"""The joints whose actuators' positive work is split out (both sides summed)."""

DESIGN_METRICS = (
    "fell",
    "distance_ratio",
    "cost_of_transport",
    "recovery_ratio",
    "recovery_ratio_cavagna",
    "speed_error_rms_mps",
    *(f"cost_of_transport_{joint}" for joint in JOINTS),
    "elastic_bound_share",
    *(f"{string}_{way}_j_per_cycle" for string in STRING_NAMES for way in ("stored", "returned")),
)
"""The episode metrics judged (``tasks.metrics.EpisodeMetrics``); a metric an older run's
evaluation lacks is NaN."""

CONTROLLERS = ("policy", "nominal")
MIN_DISTANCE_RATIO = 0.95
"""Equal task performance: the walk covers at least this share of the target's travel."""
BASELINE = "none"
"""The variant every design is judged against: the walker without strings."""


@dataclass(frozen=True)
class Trial:
    """One finished trial of a sweep (``training.sweep_dir.finished_trials``): its name,
    variant, mass [kg], training seed and run directory."""

    name: str
    variant: str
    mass_kg: float
    seed: int
    run_dir: Path


def trial_of_run(name: str, variant: str, run_dir: Path) -> Trial:
    """The trial whose run directory is ``run_dir`` (its mass and seed from its config)."""
    config = config_file.load_config(run_dir)
    return Trial(name, variant, config.mass_kg, config.seed, Path(run_dir))


def string_design(env_kwargs: Mapping[str, Any]) -> dict[str, float]:
    """Each string's stiffness k L / (m g) as built (0 without strings) and slack [L], by
    ``<string>_stiffness_mg_per_l`` / ``<string>_slack_l``, from a run's env keywords."""
    from tendon_walker_env.sim.model import STRINGS

    on = bool(env_kwargs.get("strings", True))
    scale = float(env_kwargs.get("string_stiffness_scale", 1.0)) if on else 0.0
    design = {}
    for spec in STRINGS:
        stiffness = env_kwargs.get(f"{spec.name}_stiffness_mg_per_l")
        slack = env_kwargs.get(f"{spec.name}_slack_l")
        stiffness = spec.dimensionless_stiffness if stiffness is None else float(stiffness)
        design[f"{spec.name}_stiffness_mg_per_l"] = scale * stiffness
        design[f"{spec.name}_slack_l"] = spec.slack_stretch if slack is None else float(slack)
    return design


def judge_trial(trial: Trial, which: str | int, seeds: Sequence[int]) -> list[dict[str, Any]]:
    """One row per controller and held-out seed: the trial, its walker's string design and
    the episode's :data:`DESIGN_METRICS`."""
    from tendon_walker_env.evaluation.evaluator import evaluate_run

    config = config_file.load_config(trial.run_dir)
    evaluation = evaluate_run(trial.run_dir, which, seeds)
    head = {
        "variant": trial.variant,
        "mass_kg": trial.mass_kg,
        "train_seed": trial.seed,
        "trial": trial.name,
        **string_design(config.env_kwargs),
    }
    rows = []
    for controller in CONTROLLERS:
        episodes = getattr(evaluation, f"{controller}_episodes")
        for seed, episode in zip(evaluation.seeds, episodes, strict=True):
            metrics = {m: float(episode.get(m, math.nan)) for m in DESIGN_METRICS}
            rows.append({**head, "controller": controller, "seed": seed, **metrics})
    return rows


def judge(
    trials: Sequence[Trial], which: str | int, seeds: Sequence[int], workers: int = 2
) -> list[dict[str, Any]]:
    """:func:`judge_trial` of every trial, in trial order, on ``workers`` processes."""
    jobs = [(trial, which, tuple(seeds)) for trial in trials]
    return [row for rows in run_jobs(judge_trial, jobs, workers) for row in rows]


PHASES = ("stance", "swing")
"""A string's phase: its own foot on the ground (a heel or toe touch sensor reads a force
after the env step) or in the air."""


def string_phases(trial: Trial, which: str | int, seeds: Sequence[int]) -> list[dict[str, Any]]:
    """Where each string's energy goes under the trial's policy, one row per string kind
    (both sides together) and phase of its own foot: the energy it stored and returned
    over the episodes, per complete walking cycle in them [J], and its largest stretch
    beyond its slack [L], on the
    held-out ``seeds``.  Sampled once per env step (the step result's flow is sampled
    after every physics step, so these sums are a little smaller): what a string returns
    in ``stance`` can drive the push-off, what it returns in ``swing`` moves a foot in
    the air."""
    import gymnasium

    from tendon_walker_env.evaluation.evaluator import checkpoint_act, load_run
    from tendon_walker_env.sim.model import SIDES

    config, checkpoint = load_run(trial.run_dir, which)
    act = checkpoint_act(checkpoint)
    totals = {
        (kind, phase): {"stored_j": 0.0, "returned_j": 0.0, "max_stretch_l": 0.0}
        for kind in STRING_NAMES
        for phase in PHASES
    }
    cycles = 0
    for seed in seeds:
        env = gymnasium.make(config.env_id, **config.env_kwargs)
        try:
            obs, info = env.reset(seed=int(seed))
            inner: Any = env.unwrapped
            model, data = inner.model, inner.data
            leg_m = inner.walker_config.leg_length_m
            touch = {
                side: [model.sensor(f"{part}_{side}_touch").adr[0] for part in ("heel", "toe")]
                for side in SIDES
            }
            tendons = {
                (k, side): model.tendon(f"{k}_{side}").id for k in STRING_NAMES for side in SIDES
            }
            before = dict.fromkeys(tendons, 0.0)
            first, last = int(info["cycle_count"]), None
            done = False
            while not done:
                obs, _, terminated, truncated, info = env.step(act(obs[None])[0])
                done = terminated or truncated
                for (kind, side), tendon in tendons.items():
                    phase = "stance" if max(data.sensordata[touch[side]]) > 0.0 else "swing"
                    stretch = float(data.ten_length[tendon] - model.tendon_lengthspring[tendon, 1])
                    stretch = max(stretch, 0.0)
                    energy = 0.5 * float(model.tendon_stiffness[tendon]) * stretch * stretch
                    change, before[kind, side] = energy - before[kind, side], energy
                    total = totals[kind, phase]
                    total["stored_j" if change > 0.0 else "returned_j"] += abs(change)
                    total["max_stretch_l"] = max(total["max_stretch_l"], stretch / leg_m)
                last = int(info["cycle_count"])
            cycles += max((last or first) - first - 1, 0)  # the whole cycles
        finally:
            env.close()
    rows = []
    for (kind, phase), total in totals.items():
        per_cycle = 1.0 / cycles if cycles else math.nan
        rows.append(
            {
                "variant": trial.variant,
                "mass_kg": trial.mass_kg,
                "train_seed": trial.seed,
                "string": kind,
                "phase": phase,
                "stored_j_per_cycle": total["stored_j"] * per_cycle,
                "returned_j_per_cycle": total["returned_j"] * per_cycle,
                "max_stretch_l": total["max_stretch_l"],
            }
        )
    return rows


def judge_phases(
    trials: Sequence[Trial], which: str | int, seeds: Sequence[int], workers: int = 2
) -> list[dict[str, Any]]:
    """:func:`string_phases` of every trial, in trial order, on ``workers`` processes."""
    jobs = [(trial, which, tuple(seeds)) for trial in trials]
    return [row for rows in run_jobs(string_phases, jobs, workers) for row in rows]


def phases_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The strings' energy by phase as markdown: per mass and design (means over training
    seeds), each string's energy stored and returned per cycle with its foot on the ground
    and in the air, and its largest stretch in each."""
    groups: dict[tuple[float, str, str], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["mass_kg"], row["variant"], row["string"]), []).append(row)
    lines = [
        "## Where each string's energy goes: foot on the ground (stance) or in the air (swing)",
        "",
        "Per walking cycle, both sides together, the policy's walk (means over training seeds; "
        "sampled once per env step): stored in stance / returned in stance (before the foot "
        "leaves the ground) / stored in swing / returned in swing [J], and the largest "
        "stretch beyond slack in stance and in swing [L].",
        "",
        "| mass [kg] | design | string | stance: stored / returned [J] | swing: stored / "
        "returned [J] | largest stretch, stance / swing [L] |",
        "|---|---|---|---|---|---|",
    ]
    for (mass, variant, string), group in sorted(groups.items()):
        if variant == BASELINE:
            continue

        def mean(phase: str, key: str, group: Sequence[Mapping[str, Any]] = group) -> float:
            return _nanmean(float(r[key]) for r in group if r["phase"] == phase)

        lines.append(
            f"| {mass:g} | {variant} | {string} "
            f"| {mean('stance', 'stored_j_per_cycle'):.2f} / "
            f"{mean('stance', 'returned_j_per_cycle'):.2f} "
            f"| {mean('swing', 'stored_j_per_cycle'):.2f} / "
            f"{mean('swing', 'returned_j_per_cycle'):.2f} "
            f"| {mean('stance', 'max_stretch_l'):.4f} / {mean('swing', 'max_stretch_l'):.4f} |"
        )
    return "\n".join(lines) + "\n"


STEADY_METRICS = ("fell", "cost_of_transport", "recovery_ratio", "recovery_ratio_cavagna")
"""What the nominal controller's steady walks report per design, mass and speed."""


def steady_walk(
    env_kwargs: Mapping[str, Any], speed_mps: float, seeds: Sequence[int]
) -> dict[str, float]:
    """The nominal controller of the walker ``env_kwargs`` builds walking steadily at
    ``speed_mps`` on ``seeds`` (``envelope.nominal_steady_episodes``): the means of
    :data:`STEADY_METRICS` (``fell``: the share of episodes that fell)."""
    episodes = nominal_steady_episodes(env_kwargs, speed_mps, seeds)
    return {m: _nanmean(float(e[m]) for e in episodes) for m in STEADY_METRICS}


def _steady_job(
    variant: str, mass: float, env_kwargs: dict[str, Any], speed: float, seeds: tuple[int, ...]
) -> dict[str, Any]:
    return {
        "variant": variant,
        "mass_kg": mass,
        "speed_mps": speed,
        **steady_walk(env_kwargs, speed, seeds),
    }


def steady_rows(
    trials: Sequence[Trial],
    speeds_30kg_mps: Sequence[float],
    seeds: Sequence[int],
    workers: int = 2,
) -> list[dict[str, Any]]:
    """:func:`steady_walk` for every design and mass of ``trials`` (their first training
    seed's walker: the walker does not depend on the seed) at each speed of
    ``speeds_30kg_mps`` moved to the walker's mass at the same Froude number
    (``envelope.speed_at_mass_mps``)."""
    jobs, seen = [], set()
    for trial in trials:
        if (trial.variant, trial.mass_kg) in seen:
            continue
        seen.add((trial.variant, trial.mass_kg))
        env_kwargs = dict(config_file.load_config(trial.run_dir).env_kwargs)
        for speed in speeds_30kg_mps:
            moved = speed_at_mass_mps(speed, trial.mass_kg)
            jobs.append((trial.variant, trial.mass_kg, env_kwargs, moved, tuple(seeds)))
    return run_jobs(_steady_job, jobs, workers)


def steady_markdown(rows: Sequence[Mapping[str, Any]], seeds: int) -> str:
    """The steady walks as markdown: per mass and speed, each design's recovery ratios
    (both forms) and cost of transport under the nominal controller."""
    lines = [
        f"## The nominal controller at steady speeds ({seeds} held-out seeds each)",
        "",
        "| mass [kg] | speed [m/s] | design | recovery ratio | Cavagna's | cost of transport "
        "| falls |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in sorted(rows, key=lambda r: (r["mass_kg"], r["speed_mps"], r["variant"])):
        lines.append(
            f"| {row['mass_kg']:g} | {row['speed_mps']:.2f} | {row['variant']} "
            f"| {_cell(row['recovery_ratio'])} | {_cell(row['recovery_ratio_cavagna'])} "
            f"| {_cell(row['cost_of_transport'])} | {row['fell']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def _nanmean(values: Iterable[float]) -> float:
    array = np.array([v for v in values if not math.isnan(v)], dtype=float)
    return float(array.mean()) if array.size else math.nan


def summarise(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per (variant, mass, controller): the design, the training seeds, and for each
    metric the mean over training seeds of the per-trial means (``<metric>``) with their
    range (``<metric>_min``, ``<metric>_max``); ``fell`` is the share of episodes that fell."""
    groups: dict[tuple[str, float, str], dict[int, list[Mapping[str, Any]]]] = {}
    for row in rows:
        key = (row["variant"], float(row["mass_kg"]), row["controller"])
        groups.setdefault(key, {}).setdefault(int(row["train_seed"]), []).append(row)
    out = []
    for (variant, mass, controller), by_seed in groups.items():
        first = next(iter(by_seed.values()))[0]
        summary: dict[str, Any] = {
            "variant": variant,
            "mass_kg": mass,
            "controller": controller,
            "train_seeds": len(by_seed),
            **{k: first[k] for k in first if k.endswith(("_stiffness_mg_per_l", "_slack_l"))},
        }
        for metric in DESIGN_METRICS:
            per_seed = [
                _nanmean(float(r[metric]) for r in episodes) for episodes in by_seed.values()
            ]
            finite = [v for v in per_seed if not math.isnan(v)]
            summary[metric] = _nanmean(per_seed)
            summary[f"{metric}_min"] = min(finite) if finite else math.nan
            summary[f"{metric}_max"] = max(finite) if finite else math.nan
        out.append(summary)
    return sorted(out, key=lambda r: (r["mass_kg"], r["controller"], r["variant"]))


def seed_results(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, float, int], dict]:
    """The policy's per-trial means by (variant, mass, training seed): cost of transport,
    falls (any held-out episode) and distance ratio."""
    trials: dict[tuple[str, float, int], list[Mapping[str, Any]]] = {}
    for row in rows:
        if row["controller"] == "policy":
            key = (row["variant"], float(row["mass_kg"]), int(row["train_seed"]))
            trials.setdefault(key, []).append(row)
    return {
        key: {
            "cost_of_transport": _nanmean(float(r["cost_of_transport"]) for r in episodes),
            "fell": any(float(r["fell"]) > 0.0 for r in episodes),
            "distance_ratio": _nanmean(float(r["distance_ratio"]) for r in episodes),
        }
        for key, episodes in trials.items()
    }


def verdicts(
    rows: Sequence[Mapping[str, Any]], reduction: float = 0.2, baseline: str = BASELINE
) -> list[dict[str, Any]]:
    """For each variant but ``baseline``, per mass and training seed that both have: the
    policy's cost of transport over the baseline's of the same seed, whether it walks at
    equal task performance (no fall, :data:`MIN_DISTANCE_RATIO`), and whether it meets the
    goal (ratio at most ``1 - reduction`` and equal performance)."""
    results = seed_results(rows)
    out = []
    for (variant, mass, seed), result in sorted(results.items()):
        base = results.get((baseline, mass, seed))
        if variant == baseline or base is None:
            continue
        ratio = result["cost_of_transport"] / base["cost_of_transport"]
        equal = not result["fell"] and result["distance_ratio"] >= MIN_DISTANCE_RATIO
        out.append(
            {
                "variant": variant,
                "mass_kg": mass,
                "train_seed": seed,
                "cost_of_transport": result["cost_of_transport"],
                "baseline_cost_of_transport": base["cost_of_transport"],
                "ratio": ratio,
                "equal_performance": equal,
                "meets_goal": equal and ratio <= 1.0 - reduction,
            }
        )
    return out


def best_variant(rows: Sequence[Mapping[str, Any]], baseline: str = BASELINE) -> str | None:
    """The variant with the lowest mean ratio to the baseline over masses and seeds, among
    those at equal task performance on every seed (None if there is none)."""
    by_variant: dict[str, list[Mapping[str, Any]]] = {}
    for verdict in verdicts(rows, baseline=baseline):
        by_variant.setdefault(verdict["variant"], []).append(verdict)
    good = {
        v: float(np.mean([r["ratio"] for r in rs]))
        for v, rs in by_variant.items()
        if all(r["equal_performance"] for r in rs)
    }
    return min(good, key=lambda v: good[v]) if good else None


def write_csv(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    columns = list(dict.fromkeys(key for row in rows for key in row))
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)


def _spread(row: Mapping[str, Any], metric: str, digits: int = 3) -> str:
    value = row[metric]
    if math.isnan(value):
        return ""
    low, high = row[f"{metric}_min"], row[f"{metric}_max"]
    if row["train_seeds"] < 2 or math.isclose(low, high):
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f} ({low:.{digits}f}-{high:.{digits}f})"


def _design_text(row: Mapping[str, Any]) -> str:
    parts = []
    for string in STRING_NAMES:
        k, slack = row[f"{string}_stiffness_mg_per_l"], row[f"{string}_slack_l"]
        parts.append(f"{k:g}" + (f"/{slack:+g}" if slack and k else ""))
    return " · ".join(parts)


def markdown(
    summary: Sequence[Mapping[str, Any]],
    verdict_rows: Sequence[Mapping[str, Any]],
    header: str,
    reduction: float = 0.2,
) -> str:
    """The judgement as markdown: per mass, every design's policy and nominal means with the
    training seeds' range; the energy flow by joint and string; the goal, seed by seed."""
    lines = [header, ""]
    masses = sorted({row["mass_kg"] for row in summary})
    for mass in masses:
        policy = [r for r in summary if r["mass_kg"] == mass and r["controller"] == "policy"]
        nominal = {
            r["variant"]: r
            for r in summary
            if r["mass_kg"] == mass and r["controller"] == "nominal"
        }
        seeds = max((r["train_seeds"] for r in policy), default=0)
        lines += [
            f"## {mass:g} kg ({seeds} training seeds; mean (range over training seeds))",
            "",
            "| design | k L/(m g): achilles · knee · hip (/slack [L]) | cost of transport, "
            "policy | nominal | recovery ratio, policy | nominal | Cavagna's, policy | nominal "
            "| speed error [m/s] | falls | distance / target |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for row in policy:
            nom = nominal.get(row["variant"], {})
            lines.append(
                f"| {row['variant']} | {_design_text(row)} | {_spread(row, 'cost_of_transport')} "
                f"| {_cell(nom.get('cost_of_transport'))} | {_spread(row, 'recovery_ratio')} "
                f"| {_cell(nom.get('recovery_ratio'))} | {_spread(row, 'recovery_ratio_cavagna')} "
                f"| {_cell(nom.get('recovery_ratio_cavagna'))} "
                f"| {_spread(row, 'speed_error_rms_mps')} | {row['fell']:.2f} "
                f"| {_spread(row, 'distance_ratio')} |"
            )
        lines += [
            "",
            "Where the positive work goes (the policy's cost of transport by joint), the "
            "share of it that ideal springs at the joints could at most supply (per cycle and "
            "joint the smaller of the joint's positive and negative work, "
            "`elastic_bound_share`) and what each string stores and returns per walking "
            "cycle [J]:",
            "",
            "| design | hip | knee | ankle | ideal-spring bound | "
            + " | ".join(f"{s} stored / returned" for s in STRING_NAMES)
            + " |",
            "|---|---|---|---|---|" + "---|" * len(STRING_NAMES),
        ]
        for row in policy:
            cells = [_spread(row, f"cost_of_transport_{j}") for j in JOINTS]
            cells.append(_spread(row, "elastic_bound_share", 2))
            energy = [
                f"{_cell(row[f'{s}_stored_j_per_cycle'], 2)} / "
                f"{_cell(row[f'{s}_returned_j_per_cycle'], 2)}"
                for s in STRING_NAMES
            ]
            lines.append(f"| {row['variant']} | " + " | ".join(cells + energy) + " |")
        lines.append("")
    if verdict_rows:
        lines += [
            f"## Goal: cost of transport at most {1 - reduction:.2f}x the `{BASELINE}` walker's, "
            "same training seed, no fall, "
            f"at least {MIN_DISTANCE_RATIO:.2f} of the target's travel",
            "",
            "| design | mass [kg] | training seed | cost of transport | no strings | ratio "
            "| equal performance | goal |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for v in verdict_rows:
            lines.append(
                f"| {v['variant']} | {v['mass_kg']:g} | {v['train_seed']} "
                f"| {v['cost_of_transport']:.3f} | {v['baseline_cost_of_transport']:.3f} "
                f"| {v['ratio']:.3f} | {'yes' if v['equal_performance'] else 'no'} "
                f"| {'met' if v['meets_goal'] else 'missed'} |"
            )
    return "\n".join(lines) + "\n"


def _cell(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return f"{float(value):.{digits}f}"


def plot_stiffness(summary: Sequence[Mapping[str, Any]], path: Path) -> None:
    """Cost of transport and both recovery ratios against each string's stiffness, per mass,
    the policy's with the training seeds' range and the nominal's: every design that differs
    from the default walker in that string alone, the default walker, and the walker without
    strings at stiffness 0 (open marker: it lacks the other strings too)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tendon_walker_env.sim.model import STRINGS

    defaults = {s.name: s.dimensionless_stiffness for s in STRINGS}
    slacks = {s.name: s.slack_stretch for s in STRINGS}
    metrics = (
        ("cost_of_transport", "cost of transport"),
        ("recovery_ratio", "recovery ratio (eqs. 1-4)"),
        ("recovery_ratio_cavagna", "recovery ratio (Cavagna)"),
    )
    masses = sorted({row["mass_kg"] for row in summary})
    colors = dict(zip(masses, ("tab:blue", "tab:red", "tab:green", "tab:purple"), strict=False))
    fig, axes = plt.subplots(len(metrics), len(STRING_NAMES), figsize=(12, 9), squeeze=False)
    for col, string in enumerate(STRING_NAMES):
        key = f"{string}_stiffness_mg_per_l"

        def only_this(row: Mapping[str, Any], string: str = string) -> bool:
            others = [s for s in STRING_NAMES if s != string]
            return all(
                math.isclose(row[f"{s}_stiffness_mg_per_l"], defaults[s]) for s in others
            ) and all(math.isclose(row[f"{s}_slack_l"], slacks[s]) for s in STRING_NAMES)

        for row_index, (metric, label) in enumerate(metrics):
            ax = axes[row_index, col]
            for mass in masses:
                for controller, style in (("policy", "o-"), ("nominal", "s--")):
                    rows = [
                        r
                        for r in summary
                        if r["mass_kg"] == mass
                        and r["controller"] == controller
                        and only_this(r)
                        and r["variant"] != BASELINE
                    ]
                    rows.sort(key=lambda r: r[key])
                    x = [r[key] for r in rows]
                    y = np.array([r[metric] for r in rows])
                    if controller == "policy":
                        low = y - np.array([r[f"{metric}_min"] for r in rows])
                        high = np.array([r[f"{metric}_max"] for r in rows]) - y
                        ax.errorbar(
                            x,
                            y,
                            yerr=[low, high],
                            fmt=style,
                            color=colors[mass],
                            capsize=3,
                            label=f"{mass:g} kg, policy",
                        )
                    else:
                        ax.plot(
                            x,
                            y,
                            style,
                            color=colors[mass],
                            alpha=0.5,
                            mfc="none",
                            label=f"{mass:g} kg, nominal",
                        )
                    base = [
                        r
                        for r in summary
                        if r["mass_kg"] == mass
                        and r["controller"] == controller
                        and r["variant"] == BASELINE
                    ]
                    for r in base:
                        policy = controller == "policy"
                        ax.plot(
                            [0.0],
                            [r[metric]],
                            "D",
                            color=colors[mass],
                            mfc=colors[mass] if policy else "none",
                            alpha=1.0 if policy else 0.5,
                        )
            ax.axvline(defaults[string], color="0.8", lw=0.8, zorder=0)
            ax.set_xlabel(f"{string} stiffness k L/(m g)")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(
        "String designs under trained policies (filled; bars: range over training seeds) and "
        "the nominal controller (open); diamonds at 0: no strings at all; grey line: the "
        "default walker's stiffness",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_work(summary: Sequence[Mapping[str, Any]], variants: Sequence[str], path: Path) -> None:
    """Where the positive work goes: the cost of transport split by joint, stacked, for
    ``variants`` at each mass, the policy's and the nominal's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    masses = sorted({row["mass_kg"] for row in summary})
    width = max(5.5, 1.1 * len(variants) * len(CONTROLLERS))
    fig, axes = plt.subplots(len(masses), 1, figsize=(width, 3.6 * len(masses)), squeeze=False)
    colors = {"hip": "tab:blue", "knee": "tab:orange", "ankle": "tab:green"}
    for ax, mass in zip(axes[:, 0], masses, strict=True):
        labels: list[tuple[float, str]] = []
        x = 0.0
        for variant in variants:
            for controller in CONTROLLERS:
                rows = [
                    r
                    for r in summary
                    if r["mass_kg"] == mass
                    and r["controller"] == controller
                    and r["variant"] == variant
                ]
                if not rows:
                    continue
                bottom = 0.0
                for joint in JOINTS:
                    value = rows[0][f"cost_of_transport_{joint}"]
                    value = 0.0 if math.isnan(value) else value
                    ax.bar(
                        x,
                        value,
                        bottom=bottom,
                        color=colors[joint],
                        alpha=1.0 if controller == "policy" else 0.45,
                        label=joint if not labels else None,
                    )
                    bottom += value
                labels.append((x, f"{variant}, {controller}"))
                x += 1.0
            x += 0.5
        ax.set_xticks(
            [p for p, _ in labels], [t for _, t in labels], fontsize=7, rotation=25, ha="right"
        )
        ax.set_ylabel("cost of transport (positive work) by joint")
        ax.set_title(f"{mass:g} kg: trained policy (dark) and nominal controller (light)")
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
