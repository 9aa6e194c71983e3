"""CMA-ES search of the nominal controller's gains over the compiled controller.

Reproduces the committed ``ControllerConfig`` / ``GaitConfig`` defaults in stages: the first
starts from ``PREVIOUS_DEFAULTS`` (hand-tuned gains), walks every candidate on the TRAINING
cases (fixed seeds) and
minimises a cost made of falls, steady-speed error, ramp-acceleration error (cycle-averaged
speeds, ``rollout.ramps``), flight (steps with no foot contact) and cost of transport.
The held-out check is ``eval/speed_tracking.py`` (other seeds, speeds and
accelerations).  Needs the ``tune`` extra (``pip install -e ".[tune]"``)::

    python eval/tune_controller.py --generations 60 --popsize 12 --cases 10 --out runs/tune1.json
    python eval/tune_controller.py --generations 25 --popsize 10 --sigma 0.08 \
        --start runs/tune1.json --out runs/tune2.json

``--objective ramps`` (the search that gives the committed defaults) starts from the
committed defaults (``--start defaults``), adds the acceleration-placement gain and the
swing-foot pitch to the searched box, walks ``RAMP_CASES`` at ``--seeds`` seeds each (100,
101, ...) and weighs a fall far above everything else, then ramp tracking (error over the
0.15 m/s^2 tolerance), flight, steady speed error and cost of transport::

    python eval/tune_controller.py --objective ramps --start defaults --seeds 2 \
        --generations 24 --popsize 12 --sigma 0.12 --out runs/tune_ramps.json

``--objective push_off`` searches the push-off's settings with the speed-loop, placement
and cadence gains and the trunk lean (``SEARCHED_PUSH_OFF``) on ``PUSH_OFF_CASES`` (the
top-speed walks, the Fig. 5 task's speed levels, ramps to +-1.2 m/s^2, all three
walkers); ``--objective push_off_guarded`` is the same search with the brake guard on
(``FIXED_BY_OBJECTIVE``).  ``PRE_PUSH_OFF_GAINS`` and ``PRE_PUSH_OFF_GAIT`` (the env
keyword ``pre_push_off=True``) come from four stages (the fourth's rounded best is
``eval/data/pre_push_off_stage4_params.json``) and two settings set by hand after them, the
trunk lean raised to 0.4 rad and the speed governor at Froude 0.35::

    python eval/tune_controller.py --objective push_off --start preset --seeds 2 \
        --generations 40 --popsize 12 --sigma 0.1 --out runs/tune/push_off.json
    python eval/tune_controller.py --objective push_off --start runs/tune/push_off.json \
        --seeds 2 --generations 30 --popsize 12 --sigma 0.08 --seed 2 --steady-weight 3 \
        --out runs/tune/push_off2.json
    python eval/tune_controller.py --objective push_off \
        --start eval/data/pre_push_off_stage2_params.json --seeds 2 --generations 30 \
        --popsize 12 --sigma 0.08 --seed 3 --steady-weight 3 --out runs/tune/push_off3.json
    python eval/tune_controller.py --objective push_off_guarded \
        --start runs/tune/push_off3.json --seeds 2 --generations 30 --popsize 12 \
        --sigma 0.08 --seed 4 --steady-weight 3 --out runs/tune/push_off4.json

(the second stage on weighs the top-speed walks' speed error 3x, so that the ramps'
tracking does not trade the top speed away; the third starts from the second's rounded
best, ``eval/data/pre_push_off_stage2_params.json``, and takes the trunk lean to the
box's bound, 0.3 rad; the fourth adds the brake guard).

The walk is chaotic in its parameters (a change of 1e-9 in one of them moves a walk's cost
by several per cent), so the best sample of a generation is partly luck; ``--out`` holds
the best sample and, under ``"mean"``, the search distribution's mean, the estimate to
check on the held-out table (``eval/speed_tracking.py --params`` reads either: a file
with a ``"mean"`` entry is read as that).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Mapping
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from tendon_walker_env import cli
from tendon_walker_env.config import ControllerConfig, GaitConfig, SensorConfig, WalkerConfig
from tendon_walker_env.sim import rollout

SEARCHED = {
    # name: (config, low, high)
    "swing_time_ts": ("controller", 1.1, 2.0),
    "cadence_exponent": ("controller", 0.0, 0.8),
    "placement_cv": ("controller", 0.0, 0.8),
    "speed_lean_gain": ("controller", 0.0, 3.0),
    "speed_push_gain": ("controller", 0.0, 1.5),
    "cop_speed_gain": ("controller", 0.0, 8.0),
    "speed_ki": ("controller", 0.0, 1.5),
    "speed_integral_max_g": ("controller", 0.0, 0.2),
    "step_speed_ki": ("controller", 0.0, 1.0),
    "step_speed_max_fraction": ("controller", 0.0, 0.6),
    "step_speed_min_fraction": ("controller", 0.0, 0.5),
    "stance_knee_kp": ("controller", 0.8, 3.0),
    "stance_ankle_kp": ("controller", 0.3, 1.5),
    "trunk_kp": ("controller", 1.5, 4.0),
    "stance_knee_flexion_rad": ("gait", 0.05, 0.35),
    "trunk_lean_rad": ("gait", 0.0, 0.15),
}
"""The searched parameters of ``--objective speeds``, their config and box [low, high]."""

SEARCHED_RAMPS = {
    **SEARCHED,
    "placement_cv": ("controller", 0.2, 1.0),
    "placement_ca": ("controller", 0.0, 3.0),
    "swing_foot_pitch_rad": ("gait", -0.2, -0.02),
}
"""``--objective ramps``: the same box with the acceleration placement gain and the swing
foot's pitch added, and ``placement_cv`` in [0.2, 1.0]."""

SEARCHED_GAINS = {
    **SEARCHED_RAMPS,
    "hip_kp": ("controller", 0.8, 2.5),
    "knee_kp": ("controller", 0.4, 2.0),
    "ankle_kp": ("controller", 0.2, 1.5),
    "joint_damping_ts": ("controller", 0.06, 0.2),
}
"""``--objective gains``: the ramps box with the swing gains added, which the other
objectives leave at their defaults (a swing ankle at 1.5 chatters: ``eval/chatter_table.py``)."""

SEARCHED_PUSH_OFF = {
    "pre_push_accel_g": ("controller", 0.3, 1.6),
    "pre_push_lead_ts": ("controller", 0.0, 0.2),
    "pre_push_cop": ("controller", 0.5, 1.0),
    "max_lean_rad": ("controller", 0.2, 0.6),
    "speed_lean_gain": ("controller", 0.0, 4.0),
    "speed_push_gain": ("controller", 0.0, 1.5),
    "cop_speed_gain": ("controller", 0.0, 8.0),
    "speed_ki": ("controller", 0.0, 1.5),
    "speed_integral_max_g": ("controller", 0.0, 0.2),
    "placement_cv": ("controller", 0.2, 1.2),
    "placement_ca": ("controller", 0.0, 3.0),
    "swing_time_ts": ("controller", 1.1, 2.0),
    "cadence_exponent": ("controller", 0.0, 0.8),
    "step_speed_min_fraction": ("controller", 0.0, 0.5),
    "trunk_lean_rad": ("gait", 0.0, 0.3),
}
"""``--objective push_off``: the pre-emptive push-off's settings (``PRE_PUSH_OFF_GAINS``)
with the speed-control gains that act with it (lean, centre of pressure, placement,
cadence)."""

BOXES = {
    "speeds": SEARCHED,
    "ramps": SEARCHED_RAMPS,
    "gains": SEARCHED_GAINS,
    "push_off": SEARCHED_PUSH_OFF,
    "push_off_guarded": SEARCHED_PUSH_OFF,
}
"""Each objective's searched box."""

FIXED_BY_OBJECTIVE: dict[str, dict[str, Any]] = {"push_off_guarded": {"brake_guard": True}}
"""``ControllerConfig`` settings an objective's walks hold fixed (not searched):
``push_off_guarded`` is ``push_off`` with the brake guard on."""

TRAINING_CASES = (
    # (mass [kg], speed [m/s], accel [m/s^2], speed min, speed max [m/s], seconds)
    (30.0, 0.6, 0.0, 0.5, 1.5, 8.0),
    (30.0, 1.2, 0.0, 0.5, 1.5, 8.0),
    (30.0, 1.5, 0.0, 0.5, 1.5, 8.0),
    (80.0, 0.8, 0.0, 0.6, 1.7, 8.0),
    (80.0, 1.6, 0.0, 0.6, 1.7, 8.0),
    (0.5, 0.4, 0.0, 0.3, 0.9, 6.0),
    (0.5, 0.8, 0.0, 0.3, 0.9, 6.0),
    (30.0, 0.5, 0.7, 0.5, 1.3, 10.0),
    (80.0, 1.5, -1.0, 0.6, 1.5, 10.0),
    (0.5, 0.3, 0.7, 0.3, 0.8, 8.0),
    (30.0, 1.3, -0.7, 0.5, 1.3, 10.0),
    (80.0, 0.6, 1.0, 0.6, 1.5, 10.0),
    (30.0, 0.5, 1.2, 0.5, 1.3, 10.0),
)
"""Training walks (alternating profile, hold 2 cycles; seed 100).  The first stage walks
the first 10 (``--cases 10``); the second, started from the first's result, all 13."""
TRAINING_SEED = 100

RAMP_CASES = (
    # (mass [kg], speed [m/s], accel [m/s^2], speed min, speed max [m/s], seconds)
    (30.0, 0.5, 0.7, 0.5, 1.0, 12.0),  # the env's default bounds and rate (it holds 1 cycle)
    (30.0, 0.6, 0.0, 0.5, 1.5, 8.0),
    (30.0, 1.2, 0.0, 0.5, 1.5, 8.0),
    (30.0, 1.5, 0.0, 0.5, 1.5, 8.0),
    (30.0, 0.5, 0.7, 0.5, 1.3, 12.0),
    (30.0, 1.3, -1.0, 0.5, 1.3, 10.0),
    (30.0, 0.5, 1.2, 0.5, 1.3, 10.0),
    (80.0, 0.8, 0.0, 0.6, 1.7, 8.0),
    (80.0, 1.5, 0.0, 0.6, 1.7, 8.0),
    (80.0, 1.7, 0.0, 0.6, 1.7, 8.0),
    (80.0, 0.6, 0.7, 0.6, 1.5, 12.0),
    (80.0, 1.5, -1.2, 0.6, 1.5, 10.0),
    (0.5, 0.4, 0.0, 0.3, 0.9, 6.0),
    (0.5, 0.7, 0.0, 0.3, 0.9, 6.0),
    (0.5, 0.3, 0.7, 0.3, 0.8, 8.0),
    (0.5, 0.8, -1.0, 0.3, 0.8, 8.0),
)
"""Training walks of ``--objective ramps`` (alternating profile, hold 2 cycles), each at
``--seeds`` seeds from 100; the held-out table (seeds 0-4, 20 s, other speeds and
accelerations) is ``eval/speed_tracking.py``."""
RAMP_TOLERANCE_MPS2 = 0.15

PUSH_OFF_CASES = (
    # (mass [kg], speed [m/s], accel [m/s^2], speed min, speed max [m/s], seconds[, levels])
    (30.0, 1.5, 0.0, 0.5, 1.5, 10.0),  # the top-speed walks: a target above the goal
    (80.0, 1.77, 0.0, 0.6, 1.77, 10.0),
    (0.5, 0.76, 0.0, 0.3, 0.76, 10.0),
    (30.0, 0.6, 1.2, 0.3, 1.2, 20.0, 10),  # the Fig. 5 task's speed levels (file fig5)
    (80.0, 0.6, 1.2, 0.3, 1.5, 20.0, 13),
    (0.5, 0.6, 1.2, 0.2, 0.9, 20.0, 8),
    (30.0, 0.5, 0.7, 0.5, 1.0, 12.0),  # the env's default bounds and rate
    (30.0, 0.5, 1.2, 0.5, 1.3, 10.0),
    (30.0, 1.3, -1.2, 0.5, 1.3, 10.0),
    (80.0, 0.6, 1.2, 0.6, 1.5, 10.0),
    (80.0, 1.5, -1.2, 0.6, 1.5, 10.0),
    (0.5, 0.3, 0.7, 0.3, 0.8, 8.0),
    (0.5, 0.8, -1.0, 0.3, 0.8, 8.0),
)
"""Walks of ``--objective push_off``, each at ``--seeds`` seeds from 100: the top-speed
walks, the Fig. 5 task's ``"levels"`` profile (a seventh element: the number of levels;
accelerations drawn up to 1.2 m/s^2) and ramps (alternating profile, hold 2 cycles); the
cost is ``ramp_case_cost``'s.  The held-out check is ``eval/speed_tracking.py --params``
(seeds 0-4, 20 s)."""

CASES_BY_OBJECTIVE = {
    "speeds": TRAINING_CASES,
    "ramps": RAMP_CASES,
    "gains": RAMP_CASES,
    "push_off": PUSH_OFF_CASES,
    "push_off_guarded": PUSH_OFF_CASES,
}
"""Each objective's walks."""


def configs(x: np.ndarray, box: dict = SEARCHED) -> tuple[dict, dict]:
    """(controller keywords, gait keywords) of a point of the unit ``box``."""
    controller, gait = {}, {}
    for value, (name, (kind, low, high)) in zip(x, box.items(), strict=True):
        v = low + (high - low) * float(np.clip(value, 0.0, 1.0))
        (controller if kind == "controller" else gait)[name] = v
    return controller, gait


def _walk(
    x, box: dict, case: tuple, seed: int, fixed: Mapping[str, Any] | None = None
) -> rollout.NominalWalk:
    """One training walk of ``case`` (alternating profile, hold 2 cycles; with a seventh
    element the ``"levels"`` profile with that many levels) at point ``x`` of the unit
    ``box`` with the ``ControllerConfig`` settings ``fixed``, compiled controller, default
    sensors."""
    mass, speed, accel, low, high, seconds, *levels = case
    controller, gait_kw = configs(np.asarray(x), box)
    profile = (
        {"speed_profile": "levels", "speed_levels": levels[0]}
        if levels
        else {"speed_profile": "alternating", "hold_cycles": 2}
    )
    gait = GaitConfig(
        speed_mps=speed,
        accel_mps2=accel,
        speed_min_mps=low,
        speed_max_mps=high,
        **profile,
        **gait_kw,
    )
    return rollout.run_nominal_walk(
        WalkerConfig(mass_kg=mass),
        gait,
        SensorConfig(),
        ControllerConfig(backend="native", **controller, **(fixed or {})),
        seconds=seconds,
        seed=seed,
    )


def ramp_case_cost(args: tuple) -> float:
    """Cost of one ``--objective ramps`` walk (lower is better): a fall 30 + 20 x the time
    it did not walk; else 10 x flight fraction + 8 x |d / d* - 1| (d the COM's travel,
    d* the target speed's: a walker that stalls instead of falling pays too), and on a
    ramp walk 1.5 x the mean over its ramps of min(|achieved - target| / 0.15 m/s^2, 4) +
    0.1 x CoT, on a steady walk ``steady_weight`` (``--steady-weight``, default 1) x 5 x the
    relative speed error of the last half + 0.3 x CoT (CoT capped at 5).  ``args`` is
    ``(x, case, seed[, objective[, steady_weight]])``, ``objective`` the one whose box ``x``
    is in (default ramps)."""
    x, case, seed, *tail = args
    name = tail[0] if tail else "ramps"
    steady_weight = float(tail[1]) if len(tail) > 1 else 1.0
    seconds, accel = case[5], case[2]
    walk = _walk(x, BOXES[name], case, seed, FIXED_BY_OBJECTIVE.get(name))
    if walk.fell:
        return 30.0 + 20.0 * (1.0 - walk.duration_s / seconds)
    s = walk.series
    target_m = float(np.sum(s["target_speed_mps"][1:] * np.diff(s["time_s"])))
    travel_m = float(s["com_x_m"][-1] - s["com_x_m"][0])
    cost = 10.0 * walk.flight_fraction() + 8.0 * abs(travel_m / target_m - 1.0)
    cot = walk.cost_of_transport()
    cot = min(cot, 5.0) if math.isfinite(cot) else 5.0
    if accel == 0.0:
        track = rollout.speed_tracking(walk, window_s=seconds / 2)
        error = abs(track.mean_speed_last_mps / track.target_last_mps - 1.0)
        cost += steady_weight * 5.0 * error + 0.3 * cot
    else:
        errors = [
            min(abs(r.achieved_accel_mps2 - r.target_accel_mps2) / RAMP_TOLERANCE_MPS2, 4.0)
            for r in rollout.ramps(walk)
            if math.isfinite(r.achieved_accel_mps2)
        ]
        cost += 1.5 * (float(np.mean(errors)) if errors else 4.0) + 0.1 * cot
    return cost


def case_cost(args: tuple) -> float:
    """Cost of one ``--objective speeds`` walk with the given parameters (lower is
    better)."""
    x, case, seed = args
    seconds, accel = case[5], case[2]
    walk = _walk(x, SEARCHED, case, seed)
    cost = 10.0 * walk.flight_fraction()
    if walk.fell:
        return cost + 10.0 + 10.0 * (1.0 - walk.duration_s / seconds)
    if accel == 0.0:
        track = rollout.speed_tracking(walk, window_s=seconds / 2)
        cost += 5.0 * abs(track.mean_speed_last_mps / track.target_last_mps - 1.0)
        cost += 0.2 * min(walk.cost_of_transport(), 5.0)
    else:
        errors = [
            abs(r.achieved_accel_mps2 - r.target_accel_mps2) / abs(r.target_accel_mps2)
            for r in rollout.ramps(walk)
        ]
        errors = [e for e in errors if math.isfinite(e)]
        cost += 2.0 * (float(np.mean(errors)) if errors else 2.0)
    return cost


def total_costs(
    points: list[np.ndarray],
    pool: ProcessPoolExecutor,
    seed: int,
    cases: tuple,
    seeds: int = 1,
    cost=case_cost,
    objective: str | None = None,
    steady_weight: float = 1.0,
) -> list[float]:
    """Cost of each point: the sum over the training ``cases``, each at ``seeds`` seeds
    from ``seed`` (``objective`` and ``steady_weight`` are passed on to ``cost``)."""
    tail: tuple = () if objective is None else (objective,)
    tail += (steady_weight,) if steady_weight != 1.0 else ()
    jobs = [
        (np.asarray(p).tolist(), case, seed + k, *tail)
        for p in points
        for case in cases
        for k in range(seeds)
    ]
    costs = list(pool.map(cost, jobs, chunksize=2))
    n = len(cases) * seeds
    return [float(sum(costs[i * n : (i + 1) * n])) for i in range(len(points))]


PREVIOUS_DEFAULTS = {
    "swing_time_ts": 1.5,
    "cadence_exponent": 0.0,
    "placement_cv": 0.3,
    "speed_lean_gain": 1.5,
    "speed_push_gain": 0.0,
    "cop_speed_gain": 3.0,
    "speed_ki": 0.3,
    "speed_integral_max_g": 0.05,
    "step_speed_ki": 0.3,
    "step_speed_max_fraction": 0.15,
    "step_speed_min_fraction": 0.0,
    "stance_knee_kp": 1.5,
    "stance_ankle_kp": 0.6,
    "trunk_kp": 2.5,
    "stance_knee_flexion_rad": 0.15,
    "trunk_lean_rad": 0.05,
}
"""Hand-tuned gains, the first stage's start (no ``--start``): the defaults the search
replaced."""


HAND_SET_PUSH_OFF = {
    "pre_push_accel_g": 1.0,
    "pre_push_lead_ts": 0.07,
    "pre_push_cop": 1.0,
    "max_lean_rad": 0.5,
    "speed_lean_gain": 3.0,
}
"""The hand-set push-off the ``push_off`` search starts from (``--start preset``): a push of
1 g from 0.07 sqrt(L/g) with the centre of pressure at the toe bound, a lean bound of 0.5
rad and three times the default lean per unit of speed error."""


def committed_defaults(box: dict, preset: Mapping[str, Any] | None = None) -> dict[str, float]:
    """The ``ControllerConfig`` / ``GaitConfig`` defaults of this version for ``box``, with
    the ``ControllerConfig`` keywords ``preset`` over them."""
    objects = {"controller": ControllerConfig(**(preset or {})), "gait": GaitConfig()}
    return {name: float(getattr(objects[kind], name)) for name, (kind, _, _) in box.items()}


def start_point(values: dict[str, float] | None = None, box: dict = SEARCHED) -> np.ndarray:
    """``values`` (default: ``PREVIOUS_DEFAULTS``) in the unit ``box``."""
    values = PREVIOUS_DEFAULTS if values is None else values
    out = [(values[name] - low) / (high - low) for name, (_, low, high) in box.items()]
    return np.clip(np.array(out), 0.0, 1.0)


GENERATIONS = cli.bounded_int(1, 10_000)
POPSIZE = cli.bounded_int(4, 1000)
SIGMA = cli.finite_float(0.0, 1.0, low_inclusive=False)
WORKERS = cli.bounded_int(1, 64)
SEEDS = cli.bounded_int(1, 100)
CASES = cli.bounded_int(1, 1000)
STEADY_WEIGHT = cli.finite_float(0.0, 100.0)


def start_source(text: str) -> str | dict:
    """argparse type of ``--start``: ``defaults``, ``preset`` (the defaults with
    ``HAND_SET_PUSH_OFF``), or a JSON file of an earlier ``--out`` (its ``controller`` and
    ``gait`` mappings, merged)."""
    if text in ("defaults", "preset"):
        return text
    path = cli.input_file(text)
    try:
        earlier = json.loads(path.read_text())
        start = {**earlier["controller"], **earlier["gait"]}
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise argparse.ArgumentTypeError(
            f"{path}: not an --out of this script (a JSON object with controller and gait "
            f"mappings): {cli.bounded_text(repr(error))}"
        ) from None
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in start.values()):
        raise argparse.ArgumentTypeError(f"{path}: every parameter must be a finite number")
    return start


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="tune_controller.py", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--generations",
        type=GENERATIONS,
        default=30,
        help=f"CMA-ES generations, {GENERATIONS.allowed}",
    )
    parser.add_argument(
        "--popsize", type=POPSIZE, default=12, help=f"candidates per generation, {POPSIZE.allowed}"
    )
    parser.add_argument(
        "--sigma", type=SIGMA, default=0.15, help=f"initial step (unit box), {SIGMA.allowed}"
    )
    parser.add_argument("--workers", type=WORKERS, default=2, help=f"processes, {WORKERS.allowed}")
    parser.add_argument("--seed", type=cli.SEED, default=1, help=f"CMA-ES seed, {cli.SEED.allowed}")
    parser.add_argument(
        "--out",
        type=cli.output_file(".json"),
        default=None,
        help="write the best parameters (JSON) here",
    )
    parser.add_argument(
        "--start",
        type=start_source,
        default=None,
        help="start from this JSON (an --out of an earlier stage), 'defaults' (this "
        "version's config defaults) or 'preset' (the defaults with HAND_SET_PUSH_OFF, the "
        "hand-set push-off); default: PREVIOUS_DEFAULTS",
    )
    parser.add_argument(
        "--objective",
        choices=tuple(BOXES),
        default="speeds",
        help="'speeds': TRAINING_CASES and case_cost (the first search); 'ramps': "
        "RAMP_CASES, ramp_case_cost, SEARCHED_RAMPS; 'gains': the same with SEARCHED_GAINS "
        "(the swing gains too); 'push_off': PUSH_OFF_CASES, ramp_case_cost, "
        "SEARCHED_PUSH_OFF; 'push_off_guarded': the same with the brake guard on (the "
        "push-off preset); default speeds",
    )
    parser.add_argument(
        "--seeds",
        type=SEEDS,
        default=1,
        help=f"seeds per training case (100, 101, ...), {SEEDS.allowed}",
    )
    parser.add_argument(
        "--steady-weight",
        type=STEADY_WEIGHT,
        default=1.0,
        help="weight of the steady walks' speed error (--objective ramps, gains, push_off, "
        f"push_off_guarded), {STEADY_WEIGHT.allowed}; the push-off's stages from the second "
        "weigh its top-speed walks 3 (default 1)",
    )
    parser.add_argument(
        "--cases",
        type=CASES,
        default=None,
        help=f"use the first N of the objective's walks, {CASES.allowed}; default all",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.generations < 1 or args.popsize < 4 or args.workers < 1:
        parser.error("need --generations >= 1, --popsize >= 4, --workers >= 1")
    ramp_objectives = [name for name in BOXES if name != "speeds"]  # all but the first
    ramps = args.objective in ramp_objectives
    all_cases = CASES_BY_OBJECTIVE[args.objective]
    if args.steady_weight != 1.0 and not ramps:
        listed = f"{', '.join(ramp_objectives[:-1])} or {ramp_objectives[-1]}"
        parser.error(f"--steady-weight is for --objective {listed}")
    box = BOXES[args.objective]
    cost = ramp_case_cost if ramps else case_cost
    if args.cases is None:
        args.cases = len(all_cases)
    if not 1 <= args.cases <= len(all_cases) or args.seeds < 1:
        parser.error(f"--cases must be in [1, {len(all_cases)}] and --seeds >= 1")
    try:
        import cma  # the optional [tune] extra
    except ImportError:
        parser.error('CMA-ES (cma) is not installed; install it with pip install -e ".[tune]"')

    start = None
    if args.start == "defaults":
        start = committed_defaults(box)
    elif args.start == "preset":
        start = committed_defaults(box, HAND_SET_PUSH_OFF)
    elif args.start:
        start = args.start
        missing = [name for name in box if name not in start]
        if missing:
            parser.error(
                f"argument --start: the file has no {cli.bounded_text(', '.join(missing))} "
                f"(needed by --objective {args.objective})"
            )
    x0 = start_point(start, box)
    cases = all_cases[: args.cases]
    es = cma.CMAEvolutionStrategy(
        x0,
        args.sigma,
        {"bounds": [0.0, 1.0], "popsize": args.popsize, "seed": args.seed, "verbose": -9},
    )
    started = time.monotonic()

    def record(cost_of_best: float, x_best: np.ndarray) -> dict:
        controller, gait = configs(x_best, box)
        mean_controller, mean_gait = configs(np.asarray(es.mean), box)
        return {
            "cost": cost_of_best,
            "controller": controller,
            "gait": gait,
            "mean": {"controller": mean_controller, "gait": mean_gait},
        }

    with ProcessPoolExecutor(args.workers) as pool:
        weight = args.steady_weight
        # ramp_case_cost reads the box, the fixed settings (and the weight) from the
        # objective it is given.
        tag = args.objective if ramps else None
        best = total_costs([x0], pool, TRAINING_SEED, cases, args.seeds, cost, tag, weight)[0]
        best_x = x0
        print(f"start: cost {best:.3f}", flush=True)
        for generation in range(args.generations):
            points = es.ask()
            costs = total_costs(points, pool, TRAINING_SEED, cases, args.seeds, cost, tag, weight)
            es.tell(points, costs)
            k = int(np.argmin(costs))
            if costs[k] < best:
                best, best_x = costs[k], np.array(points[k])
            print(
                f"generation {generation + 1}: best {min(costs):.3f} (so far {best:.3f}), "
                f"{time.monotonic() - started:.0f} s",
                flush=True,
            )
            if args.out:  # an interrupted search keeps what it had found
                with open(args.out, "w") as f:
                    json.dump(record(best, best_x), f, indent=1)
    result = record(best, best_x)
    print(json.dumps(result, indent=1))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
