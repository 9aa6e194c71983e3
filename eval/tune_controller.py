"""CMA-ES search of the nominal controller's gains over the compiled controller.

Reproduces the committed ``ControllerConfig`` / ``GaitConfig`` defaults: the search starts
from the previous defaults, walks every candidate on the TRAINING cases (fixed seeds) and
minimises a cost made of falls, steady-speed error, ramp-acceleration error (cycle-averaged
speeds, ``rollout.ramps``), flight (steps with no foot contact) and cost of transport.
The held-out check is ``eval/speed_tracking.py`` (other seeds, speeds and
accelerations).  Needs the ``tune`` extra (``pip install -e ".[tune]"``)::

    python eval/tune_controller.py --generations 60 --popsize 12 --cases 10 --out runs/tune1.json
    python eval/tune_controller.py --generations 25 --popsize 10 --sigma 0.08 \
        --start runs/tune1.json --out runs/tune2.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from tendon_walker_env import rollout
from tendon_walker_env.config import ControllerConfig, GaitConfig, SensorConfig, WalkerConfig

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
"""The searched parameters, their config and box [low, high]."""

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
"""Training walks (alternating profile, hold 2 cycles; seed 100).  The first stage used
the first 10 (``--cases 10``); the second, started from the first's result, all 13."""
TRAINING_SEED = 100


def configs(x: np.ndarray) -> tuple[dict, dict]:
    """(controller keywords, gait keywords) of a point of the unit box."""
    controller, gait = {}, {}
    for value, (name, (kind, low, high)) in zip(x, SEARCHED.items(), strict=True):
        v = low + (high - low) * float(np.clip(value, 0.0, 1.0))
        (controller if kind == "controller" else gait)[name] = v
    return controller, gait


def case_cost(args: tuple) -> float:
    """Cost of one training walk with the given parameters (lower is better)."""
    x, (mass, speed, accel, low, high, seconds), seed = args
    controller, gait_kw = configs(np.asarray(x))
    gait = GaitConfig(
        speed_mps=speed,
        accel_mps2=accel,
        speed_min_mps=low,
        speed_max_mps=high,
        speed_profile="alternating",
        hold_cycles=2,
        **gait_kw,
    )
    walk = rollout.run_nominal_walk(
        WalkerConfig(mass_kg=mass),
        gait,
        SensorConfig(),
        ControllerConfig(backend="native", **controller),
        seconds=seconds,
        seed=seed,
    )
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
    points: list[np.ndarray], pool: ProcessPoolExecutor, seed: int, cases: tuple
) -> list[float]:
    """Cost of each point: the sum over the training ``cases``."""
    jobs = [(np.asarray(p).tolist(), case, seed) for p in points for case in cases]
    costs = list(pool.map(case_cost, jobs, chunksize=2))
    n = len(cases)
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
"""The hand-tuned defaults before the search: the first stage's start."""


def start_point(values: dict[str, float] | None = None) -> np.ndarray:
    """``values`` (default: ``PREVIOUS_DEFAULTS``) in the unit box."""
    values = PREVIOUS_DEFAULTS if values is None else values
    out = [(values[name] - low) / (high - low) for name, (_, low, high) in SEARCHED.items()]
    return np.clip(np.array(out), 0.0, 1.0)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=30, help="CMA-ES generations")
    parser.add_argument("--popsize", type=int, default=12, help="candidates per generation")
    parser.add_argument("--sigma", type=float, default=0.15, help="initial step (unit box)")
    parser.add_argument("--workers", type=int, default=2, help="processes")
    parser.add_argument("--seed", type=int, default=1, help="CMA-ES seed")
    parser.add_argument("--out", default=None, help="write the best parameters (JSON) here")
    parser.add_argument(
        "--start", default=None, help="start from this JSON (an --out of an earlier stage)"
    )
    parser.add_argument(
        "--cases", type=int, default=len(TRAINING_CASES), help="use the first N training cases"
    )
    args = parser.parse_args(argv)
    if args.generations < 1 or args.popsize < 4 or args.workers < 1:
        parser.error("need --generations >= 1, --popsize >= 4, --workers >= 1")
    if not 1 <= args.cases <= len(TRAINING_CASES):
        parser.error(f"--cases must be in [1, {len(TRAINING_CASES)}]")
    import cma  # the optional [tune] extra

    start = None
    if args.start:
        with open(args.start) as f:
            earlier = json.load(f)
        start = {**earlier["controller"], **earlier["gait"]}
    x0 = start_point(start)
    cases = TRAINING_CASES[: args.cases]
    es = cma.CMAEvolutionStrategy(
        x0,
        args.sigma,
        {"bounds": [0.0, 1.0], "popsize": args.popsize, "seed": args.seed, "verbose": -9},
    )
    started = time.monotonic()
    with ProcessPoolExecutor(args.workers) as pool:
        best = total_costs([x0], pool, TRAINING_SEED, cases)[0]
        best_x = x0
        print(f"start: cost {best:.3f}", flush=True)
        for generation in range(args.generations):
            points = es.ask()
            costs = total_costs(points, pool, TRAINING_SEED, cases)
            es.tell(points, costs)
            k = int(np.argmin(costs))
            if costs[k] < best:
                best, best_x = costs[k], np.asarray(points[k])
            print(
                f"generation {generation + 1}: best {min(costs):.3f} (so far {best:.3f}), "
                f"{time.monotonic() - started:.0f} s",
                flush=True,
            )
    controller, gait = configs(best_x)
    result = {"cost": best, "controller": controller, "gait": gait}
    print(json.dumps(result, indent=1))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
