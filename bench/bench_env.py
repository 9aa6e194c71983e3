"""Benchmark: TendonWalker-v0 env.step against Gymnasium's Walker2d-v5 and raw mj_step.

    python bench/bench_env.py [--steps 3000] [--repeats 5]

All runs share this one process, interleaved over ``--repeats`` rounds; every ratio is
taken within a round (whose timings share the shared machine's load at that moment), and
the round with the median real-time-factor ratio is reported, with every round's ratios
after it.  Within a round every figure is a median over steps (each env.step timed on
its own, raw mj_step in blocks of 10), so a step the shared machine preempted does not
count.  Reported:

- steps per second of ``env.step`` (through ``gymnasium.make``'s wrappers) with uniform
  random residual actions, for TendonWalker-v0 (default keywords, compiled controller) and
  Walker2d-v5, and the real-time factor of each (simulated seconds per wall second =
  steps/s x env dt);
- raw ``mujoco.mj_step`` on TendonWalker's own model (from a walking state, with the
  nominal command held), and from it the env's physics time per env.step;
- the time env.step spends inside ``NativeController.step_env`` (the physics, the compiled
  nominal controller, which on the robot runs on its own processor, and the draw of the
  sensor noise); the rest of env.step is the env's Python overhead (action check,
  observation, reward, info, Gymnasium's wrappers);
- the same env with the Python reference controller (``controller_backend="python"``).

Targets: real-time factor >= 1.8x Walker2d-v5's; Python overhead < 30 % of the
env's own physics time.
"""

from __future__ import annotations

import argparse
import sys
import time

import gymnasium
import mujoco
import numpy as np

import tendon_walker_env  # noqa: F401
from tendon_walker_env import cli
from tendon_walker_env.sim.native import NativeController, NativeUnavailableError

STEPS = cli.bounded_int(30, 100_000)
"""env.steps per environment and round (a third of them for the Python-controller env);
about 0.5 ms of wall time per step for all the environments together."""
REPEATS = cli.bounded_int(1, 20)


class _Timed:
    """Wraps a callable and keeps the wall time of its last call in ``seconds``."""

    def __init__(self, function):
        self.function, self.seconds = function, 0.0

    def __call__(self, *args):
        start = time.perf_counter()
        result = self.function(*args)
        self.seconds = time.perf_counter() - start
        return result


def time_env(env: gymnasium.Env, steps: int, seed: int) -> tuple[float, float]:
    """Median wall seconds of one env.step with random actions (resets excluded), and the
    median of its seconds outside ``NativeController.step_env`` (the env's Python; 0 for
    other envs).  Medians, because on a shared machine a preempted step is an outlier."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (steps, *env.action_space.shape)).astype(np.float32)
    env.reset(seed=seed)
    controller = getattr(env.unwrapped, "controller", None)
    timed = None
    if isinstance(controller, NativeController):
        timed = controller.step_env = _Timed(controller.step_env)
    total, outside = np.zeros(steps), np.zeros(steps)
    for k in range(steps):
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(actions[k])
        total[k] = time.perf_counter() - start
        outside[k] = total[k] - (timed.seconds if timed else total[k])
        if terminated or truncated:
            env.reset()
    if timed is not None:
        del controller.step_env  # back to the method
    return float(np.median(total)), float(np.median(outside))


def time_mj_step(env, steps: int) -> float:
    """Median wall seconds per raw mj_step of the env's model (in blocks of 10 steps), from
    a state reached by walking."""
    env.reset(seed=0)
    for _ in range(25):
        env.step(np.zeros(env.action_space.shape))
    model, data = env.model, mujoco.MjData(env.model)
    start_state = (env.data.qpos.copy(), env.data.qvel.copy(), env.data.ctrl.copy())
    block = 50  # restart the walk-like state every block so the model stays in contact
    times = []
    for k in range(0, steps, 10):
        if k % block == 0:
            data.qpos[:], data.qvel[:], data.ctrl[:] = start_state
        start = time.perf_counter()
        for _ in range(10):
            mujoco.mj_step(model, data)
        times.append((time.perf_counter() - start) / 10)
    return float(np.median(times))


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="bench_env.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--steps",
        type=STEPS,
        default=3000,
        help=f"env.steps per environment and round, {STEPS.allowed} (default %(default)s)",
    )
    parser.add_argument(
        "--repeats",
        type=REPEATS,
        default=5,
        help=f"rounds, {REPEATS.allowed}; the median round is reported (default %(default)s)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    cli.require_native(parser, "this benchmark times the env with it")
    try:
        ours = gymnasium.make("TendonWalker-v0", controller_backend="native")
    except NativeUnavailableError as error:
        parser.error(f"the compiled controller cannot be used: {error}")
    python = gymnasium.make("TendonWalker-v0", controller_backend="python")
    walker2d = gymnasium.make("Walker2d-v5")
    inner = ours.unwrapped
    dt_ours, dt_w2d = inner.dt, walker2d.unwrapped.dt
    physics_steps = inner.ticks_per_step * inner.physics_substeps
    rounds = []
    for r in range(args.repeats):
        step_s, python_s = time_env(ours, args.steps, r)
        mj_step_s = time_mj_step(inner, physics_steps * args.steps // 3)
        rounds.append(
            {
                "ours": step_s,
                "compiled": step_s - python_s,
                "python": time_env(python, args.steps // 3, r)[0],
                "walker2d": time_env(walker2d, args.steps, r)[0],
                "mj_step": mj_step_s,
            }
        )
    for run in rounds:  # ratios within a round, whose timings share the machine's load
        physics = run["mj_step"] * physics_steps
        run["physics"] = physics
        run["rtf_ratio"] = (dt_ours / run["ours"]) / (dt_w2d / run["walker2d"])
        run["python_overhead"] = (run["ours"] - run["compiled"]) / physics
        run["controller"] = (run["compiled"] - physics) / physics
    # The round with the median real-time-factor ratio stands for the run.
    r = sorted(rounds, key=lambda run: run["rtf_ratio"])[len(rounds) // 2]
    print(
        f"TendonWalker-v0:          {1 / r['ours']:8.0f} steps/s, dt {dt_ours * 1e3:.1f} ms, "
        f"real-time factor {dt_ours / r['ours']:6.1f}"
    )
    print(
        f"  with Python controller: {1 / r['python']:8.0f} steps/s, "
        f"real-time factor {dt_ours / r['python']:6.1f}"
    )
    print(
        f"Walker2d-v5:              {1 / r['walker2d']:8.0f} steps/s, dt {dt_w2d * 1e3:.1f} ms, "
        f"real-time factor {dt_w2d / r['walker2d']:6.1f}"
    )
    print(
        f"per env.step: {r['ours'] * 1e6:.0f} us = physics {r['physics'] * 1e6:.0f} us "
        f"({physics_steps} x raw mj_step {r['mj_step'] * 1e6:.1f} us) + compiled nominal "
        f"controller {(r['compiled'] - r['physics']) * 1e6:.0f} us + Python "
        f"{(r['ours'] - r['compiled']) * 1e6:.0f} us"
    )
    print(
        f"ratio (median round of {len(rounds)}): real-time factor {r['rtf_ratio']:.2f}x "
        f"Walker2d-v5 (target >= 1.8); Python overhead {r['python_overhead'] * 100:.0f} % of "
        f"own physics time (target < 30 %); controller {r['controller'] * 100:.0f} %"
    )
    print(
        "every round: real-time factor ratio "
        + ", ".join(f"{run['rtf_ratio']:.2f}" for run in rounds)
        + "; Python overhead "
        + ", ".join(f"{run['python_overhead'] * 100:.0f} %" for run in rounds)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
