"""Walker designs judged by trained policies (evaluation.designs): the design each run's
keywords build, the summary over training seeds, the goal, and the command line."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tendon_walker_env.analysis import scaling
from tendon_walker_env.config import WalkerConfig
from tendon_walker_env.evaluation import designs
from tendon_walker_env.sim.model import build_model

ROOT = Path(__file__).resolve().parents[1]


def test_the_design_of_a_runs_keywords_is_the_one_the_model_builds():
    for kwargs in (
        {},
        {"strings": False},
        {"hip_spring_stiffness_mg_per_l": 60.0, "string_stiffness_scale": 0.5},
        {"achilles_slack_l": 0.01},
    ):
        design = designs.string_design(kwargs)
        walker = WalkerConfig(**kwargs)
        model = build_model(walker)
        weight_n = walker.mass_kg * scaling.STANDARD_GRAVITY_MPS2
        for name in ("achilles", "knee_spring", "hip_spring"):
            stiffness = model.tendon_stiffness[model.tendon(f"{name}_left").id]
            built = stiffness * walker.leg_length_m / weight_n
            assert built == pytest.approx(design[f"{name}_stiffness_mg_per_l"], rel=1e-9)


def _rows(variant, mass, seed, cot, fell=0.0, distance=0.98, controller="policy", n=3):
    return [
        {
            "variant": variant,
            "mass_kg": mass,
            "train_seed": seed,
            "controller": controller,
            "seed": 2_000_000 + k,
            **{m: math.nan for m in designs.DESIGN_METRICS},
            **designs.string_design({"strings": variant != "none"}),
            "cost_of_transport": cot + 0.01 * (k - 1),
            "fell": fell if k == 0 else 0.0,
            "distance_ratio": distance,
        }
        for k in range(n)
    ]


def test_the_summary_is_the_mean_over_training_seeds_of_each_trials_mean_with_its_range():
    rows = _rows("today", 30.0, 0, 0.30) + _rows("today", 30.0, 1, 0.40)
    rows += _rows("today", 30.0, 0, 0.80, controller="nominal")
    (nominal,) = [r for r in designs.summarise(rows) if r["controller"] == "nominal"]
    (policy,) = [r for r in designs.summarise(rows) if r["controller"] == "policy"]
    assert policy["train_seeds"] == 2
    assert policy["cost_of_transport"] == pytest.approx(0.35)
    assert (policy["cost_of_transport_min"], policy["cost_of_transport_max"]) == pytest.approx(
        (0.30, 0.40)
    )
    assert nominal["cost_of_transport"] == pytest.approx(0.80)
    assert math.isnan(policy["recovery_ratio"])  # absent everywhere: NaN, not an error


def test_the_goal_pairs_seeds_and_needs_equal_task_performance_on_each():
    rows = []
    for seed, (base, design) in enumerate(((0.40, 0.30), (0.35, 0.30))):
        rows += _rows("none", 30.0, seed, base) + _rows("stiff", 30.0, seed, design)
    rows += _rows("falls", 30.0, 0, 0.10, fell=1.0) + _rows("short", 30.0, 0, 0.10, distance=0.9)
    verdicts = {(v["variant"], v["train_seed"]): v for v in designs.verdicts(rows, 0.2)}
    assert (
        verdicts["stiff", 0]["ratio"] == pytest.approx(0.75) and verdicts["stiff", 0]["meets_goal"]
    )
    assert verdicts["stiff", 1]["ratio"] == pytest.approx(0.30 / 0.35)
    assert not verdicts["stiff", 1]["meets_goal"]  # 14 % below: short of 20 %
    assert not verdicts["falls", 0]["equal_performance"] and not verdicts["falls", 0]["meets_goal"]
    assert not verdicts["short", 0]["meets_goal"]
    # The best design is the cheapest one that walks the task on every seed.
    assert designs.best_variant(rows) == "stiff"
    text = designs.markdown(designs.summarise(rows), list(verdicts.values()), "# t")
    assert "| stiff | 30 | 0 | 0.300 | 0.400 | 0.750 | yes | met |" in text


def test_a_steady_walk_of_the_nominal_holds_its_speed():
    result = designs.steady_walk({"mass_kg": 30.0}, 0.8, (2_000_000,))
    assert result["fell"] == 0.0
    assert 0.2 < result["recovery_ratio"] < 1.0 and 0.1 < result["cost_of_transport"] < 2.0


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["{tmp}", "--out", "{tmp}/o"], "is not a sweep directory of train/sweep.py"),
        (["{tmp}/missing", "--out", "{tmp}/o"], "does not exist"),
        (["{sweep}", "--out", "{tmp}/o", "--seeds", "0"], "--seeds"),
        (["{sweep}", "--out", "{tmp}/o"], "no finished trial"),
    ],
)
def test_bad_input_exits_2_naming_it_and_writes_nothing(tmp_path, argv, message):
    sweep = tmp_path / "sweep"
    (sweep / "runs").mkdir(parents=True)
    (sweep / "sweep.json").write_text('{"mode": "grid", "hyperparams": "ppo"}')
    args = [a.format(tmp=tmp_path, sweep=sweep) for a in argv]
    done = subprocess.run(
        [sys.executable, str(ROOT / "eval" / "string_designs.py"), *args],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2, done.stdout + done.stderr
    assert message in done.stderr
    assert not (tmp_path / "o").exists()


def test_summary_means_ignore_nan_episodes():
    assert designs._nanmean([1.0, math.nan, 3.0]) == 2.0
    assert math.isnan(designs._nanmean([math.nan]))
    assert np.isfinite(designs._nanmean([0.5]))
