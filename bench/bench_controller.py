"""Nominal-controller cost against the physics it drives, on the same model.

Prints steps per second of (1) raw ``mj_step`` and (2) ``mj_step`` plus the nominal
controller at its control rate, while walking, the controller's own time per tick, and the
ratio of controller time to physics time.  With ``--repeats N`` the walk is timed N times
and the run with the smallest controller time per tick is reported (the machine's noise
only ever adds time).  Example::

    python bench/bench_controller.py --mass 30 --seconds 10 --repeats 3
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from tendon_walker_env.config import GaitConfig, SensorConfig, WalkerConfig
from tendon_walker_env.controller import NominalController, initial_state
from tendon_walker_env.model import build_model


def bench(mass_kg: float, seconds: float, ideal: bool) -> dict[str, float]:
    walker = WalkerConfig(mass_kg=mass_kg)
    gait = GaitConfig(speed_mps=0.5, speed_min_mps=0.3, speed_max_mps=0.6)
    model = build_model(walker)
    data = mujoco.MjData(model)
    ctrl = NominalController(model, walker, gait, SensorConfig(ideal=ideal))
    rng = np.random.default_rng(0)
    initial_state(model, data, walker, gait, rng)
    ctrl.reset(data, rng)
    steps = round(seconds / model.opt.timestep)
    substeps = ctrl.cfg.control_substeps
    controller_s = physics_s = 0.0
    states = []
    for i in range(steps):
        if i % substeps == 0:
            start = time.perf_counter()
            data.ctrl[:] = ctrl.update(data)
            controller_s += time.perf_counter() - start
        if i % 50 == 0:
            states.append((data.qpos.copy(), data.qvel.copy(), data.ctrl.copy()))
        start = time.perf_counter()
        mujoco.mj_step(model, data)
        physics_s += time.perf_counter() - start
    # Raw mj_step on the same walking states, without the controller.
    raw = mujoco.MjData(model)
    start = time.perf_counter()
    for qpos, qvel, ctrl_values in states:
        raw.qpos[:], raw.qvel[:], raw.ctrl[:] = qpos, qvel, ctrl_values
        for _ in range(50):
            mujoco.mj_step(model, raw)
    raw_s = time.perf_counter() - start
    ticks = steps / substeps
    return {
        "raw_steps_per_s": len(states) * 50 / raw_s,
        "controlled_steps_per_s": steps / (physics_s + controller_s),
        "controller_us_per_tick": 1e6 * controller_s / ticks,
        "physics_us_per_step": 1e6 * physics_s / steps,
        "controller_to_physics": controller_s / physics_s,
        "real_time_factor": seconds / (physics_s + controller_s),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mass", type=float, default=30.0, help="total mass [kg]")
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated time [s]")
    parser.add_argument("--ideal-sensors", action="store_true")
    parser.add_argument("--repeats", type=int, default=1, help="timed walks; best is shown")
    args = parser.parse_args()
    runs = [bench(args.mass, args.seconds, args.ideal_sensors) for _ in range(args.repeats)]
    r = min(runs, key=lambda run: run["controller_us_per_tick"])
    print(
        f"mass {args.mass:g} kg: raw mj_step {r['raw_steps_per_s']:.0f} steps/s; "
        f"mj_step + nominal controller {r['controlled_steps_per_s']:.0f} steps/s "
        f"(real-time factor {r['real_time_factor']:.1f}x); controller "
        f"{r['controller_us_per_tick']:.1f} us/tick vs physics {r['physics_us_per_step']:.1f} "
        f"us/step; controller/physics time ratio {r['controller_to_physics']:.2f}"
    )


if __name__ == "__main__":
    main()
