"""Benchmark: TendonWalker-v0 env.step against Gymnasium's Walker2d-v5 and raw mj_step.

    python bench/bench_env.py [--steps 3000] [--repeats 3]

All runs share this one process, interleaved over ``--repeats`` rounds (best round kept),
so the shared machine's noise hits them alike.  Reported:

- steps per second of ``env.step`` (through ``gymnasium.make``'s wrappers) with uniform
  random residual actions, for TendonWalker-v0 (default keywords, compiled controller) and
  Walker2d-v5, and the real-time factor of each (simulated seconds per wall second =
  steps/s x env dt);
- raw ``mujoco.mj_step`` on TendonWalker's own model (from a walking state, with the
  nominal command held), and from it the env's physics time per env.step;
- the time env.step spends inside the compiled ``NativeController.step_env`` (physics +
  the nominal controller, which on the robot runs on its own processor); the rest of
  env.step is the env's Python overhead (action check, observation, reward, info,
  Gymnasium's wrappers);
- the same env with the Python reference controller (``controller_backend="python"``).

Targets (issue 4): real-time factor >= 0.8x Walker2d-v5's; Python overhead < 30 % of the
env's own physics time.
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import mujoco
import numpy as np

import tendon_walker_env  # noqa: F401
from tendon_walker_env.native import NativeController


class _Timed:
    """Wraps a callable and adds the wall time of its calls to ``seconds``."""

    def __init__(self, function):
        self.function, self.seconds = function, 0.0

    def __call__(self, *args):
        start = time.perf_counter()
        result = self.function(*args)
        self.seconds += time.perf_counter() - start
        return result


def time_env(env: gymnasium.Env, steps: int, seed: int) -> tuple[float, float]:
    """Wall seconds per env.step with random actions (resets excluded from the timing), and
    of it the seconds inside ``NativeController.step_env`` (0 for other envs)."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (steps, *env.action_space.shape)).astype(np.float32)
    env.reset(seed=seed)
    controller = getattr(env.unwrapped, "controller", None)
    timed = None
    if isinstance(controller, NativeController):
        timed = controller.step_env = _Timed(controller.step_env)
    elapsed = 0.0
    for k in range(steps):
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(actions[k])
        elapsed += time.perf_counter() - start
        if terminated or truncated:
            env.reset()
    if timed is not None:
        del controller.step_env  # back to the method
    return elapsed / steps, (timed.seconds / steps if timed else 0.0)


def time_mj_step(env, steps: int) -> float:
    """Wall seconds per raw mj_step of the env's model, from a state reached by walking."""
    env.reset(seed=0)
    for _ in range(25):
        env.step(np.zeros(env.action_space.shape))
    model, data = env.model, mujoco.MjData(env.model)
    start_state = (env.data.qpos.copy(), env.data.qvel.copy(), env.data.ctrl.copy())
    data.qpos[:], data.qvel[:], data.ctrl[:] = start_state
    block = 50  # restart the walk-like state every block so the model stays in contact
    start = time.perf_counter()
    for k in range(steps):
        if k % block == 0:
            data.qpos[:], data.qvel[:], data.ctrl[:] = start_state
        mujoco.mj_step(model, data)
    return (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    ours = gymnasium.make("TendonWalker-v0", controller_backend="native")
    python = gymnasium.make("TendonWalker-v0", controller_backend="python")
    walker2d = gymnasium.make("Walker2d-v5")
    inner = ours.unwrapped
    best = dict.fromkeys(("ours", "compiled", "python", "walker2d", "mj_step"), np.inf)
    for r in range(args.repeats):
        step_s, compiled_s = time_env(ours, args.steps, r)
        if step_s < best["ours"]:
            best["ours"], best["compiled"] = step_s, compiled_s
        best["python"] = min(best["python"], time_env(python, args.steps // 3, r)[0])
        best["walker2d"] = min(best["walker2d"], time_env(walker2d, args.steps, r)[0])
        best["mj_step"] = min(best["mj_step"], time_mj_step(inner, 10 * args.steps))
    dt_ours, dt_w2d = inner.dt, walker2d.unwrapped.dt
    rtf = {name: dt_ours / best[name] for name in ("ours", "python")}
    rtf_w2d = dt_w2d / best["walker2d"]
    physics = best["mj_step"] * inner.ticks_per_step * inner.physics_substeps
    controller = best["compiled"] - physics
    python_overhead = best["ours"] - best["compiled"]
    print(
        f"TendonWalker-v0:          {1 / best['ours']:8.0f} steps/s, dt {dt_ours * 1e3:.1f} ms, "
        f"real-time factor {rtf['ours']:6.1f}"
    )
    print(
        f"  with Python controller: {1 / best['python']:8.0f} steps/s, "
        f"real-time factor {rtf['python']:6.1f}"
    )
    print(
        f"Walker2d-v5:              {1 / best['walker2d']:8.0f} steps/s, dt {dt_w2d * 1e3:.1f} ms, "
        f"real-time factor {rtf_w2d:6.1f}"
    )
    print(
        f"per env.step: {best['ours'] * 1e6:.0f} us = physics {physics * 1e6:.0f} us "
        f"({inner.ticks_per_step * inner.physics_substeps} x raw mj_step "
        f"{best['mj_step'] * 1e6:.1f} us) + compiled nominal controller {controller * 1e6:.0f} us "
        f"+ Python {python_overhead * 1e6:.0f} us"
    )
    print(
        f"ratio: real-time factor {rtf['ours'] / rtf_w2d:.2f}x Walker2d-v5 (target >= 0.8); "
        f"Python overhead {python_overhead / physics * 100:.0f} % of own physics time "
        f"(target < 30 %); controller {controller / physics * 100:.0f} %, everything but "
        f"physics {(best['ours'] - physics) / physics * 100:.0f} %"
    )


if __name__ == "__main__":
    main()
