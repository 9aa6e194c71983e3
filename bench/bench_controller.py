"""Nominal-controller cost against the physics it drives, on the same model, per backend.

Prints, for the compiled controller (``backend="native"``) and the Python reference
(``backend="python"``) walking the same walk through ``simulation.Simulation.step`` (one
control tick per step, zero residual, as ``rollout.run_nominal_walk`` does): the
controller's time per tick (the step's time minus the raw ``mj_step`` time of the same
model, measured in the same run), the physics time per step, their ratio, and the
real-time factor of physics + controller; then the speed-up of native over python.  With
``--repeats N`` each backend walks N times (interleaved) and the run with the smallest
controller time per tick is reported (the machine's noise only ever adds time).  Example::

    python bench/bench_controller.py --mass 30 --seconds 10 --repeats 3
"""

from __future__ import annotations

import argparse
import sys
import time

import mujoco
import numpy as np

from tendon_walker_env import cli
from tendon_walker_env.config import ControllerConfig, GaitConfig, SensorConfig, WalkerConfig
from tendon_walker_env.sim.native import NativeUnavailableError
from tendon_walker_env.sim.simulation import Simulation

BACKENDS = ("native", "python")
SECONDS = cli.finite_float(1.0, 600.0)
"""Simulated time per walk [s] (about 0.05 s of wall time per simulated second for both
backends together, at 30 kg)."""
REPEATS = cli.bounded_int(1, 20)


def time_mj_step(sim: Simulation, steps: int) -> float:
    """Wall seconds per raw ``mj_step`` of ``sim``'s model, from its current (walking) state
    with its current command held, restarted every 50 steps so it stays in contact."""
    model, data = sim.model, mujoco.MjData(sim.model)
    start_state = (sim.data.qpos.copy(), sim.data.qvel.copy(), sim.data.ctrl.copy())
    start = time.perf_counter()
    for k in range(steps):
        if k % 50 == 0:
            data.qpos[:], data.qvel[:], data.ctrl[:] = start_state
        mujoco.mj_step(model, data)
    return (time.perf_counter() - start) / steps


def bench(mass_kg: float, seconds: float, ideal: bool, backend: str) -> dict[str, float]:
    """Walk ``seconds`` [s] of simulated time with ``backend``; the timings of the walk."""
    sim = Simulation(
        WalkerConfig(mass_kg=mass_kg),
        GaitConfig(),
        SensorConfig(ideal=ideal),
        ControllerConfig(backend=backend),
        ticks_per_step=1,
    )
    sim.reset(np.random.default_rng(0), noise_scale=1.0)
    ticks = round(seconds / sim.dt_s)
    zero = np.zeros(sim.model.nu)
    start = time.perf_counter()
    for _ in range(ticks):
        sim.step(zero)
    step_s = time.perf_counter() - start
    physics_steps = ticks * sim.physics_substeps
    physics_s = time_mj_step(sim, physics_steps) * physics_steps
    controller_s = step_s - physics_s
    return {
        "controller_us_per_tick": 1e6 * controller_s / ticks,
        "physics_us_per_step": 1e6 * physics_s / physics_steps,
        "controller_to_physics": controller_s / physics_s,
        "real_time_factor": seconds / step_s,
    }


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="bench_controller.py", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--mass",
        type=cli.MASS_KG,
        default=WalkerConfig.mass_kg,
        help=f"total mass [kg], {cli.MASS_KG.allowed} (default %(default)s)",
    )
    parser.add_argument(
        "--seconds",
        type=SECONDS,
        default=10.0,
        help=f"simulated time per walk [s], {SECONDS.allowed} (default %(default)s)",
    )
    parser.add_argument("--ideal-sensors", action="store_true")
    parser.add_argument(
        "--repeats",
        type=REPEATS,
        default=1,
        help=f"timed walks per backend, {REPEATS.allowed}; best is shown (default %(default)s)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    cli.require_native(parser, "this benchmark compares it with the Python reference")
    runs: dict[str, list[dict[str, float]]] = {b: [] for b in BACKENDS}
    try:
        for _ in range(args.repeats):
            for backend in BACKENDS:
                runs[backend].append(bench(args.mass, args.seconds, args.ideal_sensors, backend))
    except NativeUnavailableError as error:
        parser.error(f"the compiled controller cannot be used: {error}")
    best = {b: min(r, key=lambda run: run["controller_us_per_tick"]) for b, r in runs.items()}
    for backend, r in best.items():
        print(
            f"mass {args.mass:g} kg, {backend:>6}: controller {r['controller_us_per_tick']:.1f} "
            f"us/tick vs physics {r['physics_us_per_step']:.1f} us/step; controller/physics "
            f"time ratio {r['controller_to_physics']:.2f}; real-time factor of physics + "
            f"controller {r['real_time_factor']:.1f}x"
        )
    speedup = best["python"]["controller_us_per_tick"] / best["native"]["controller_us_per_tick"]
    print(f"native controller {speedup:.1f}x faster than the Python reference")
    return 0


if __name__ == "__main__":
    sys.exit(main())
