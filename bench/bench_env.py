"""Benchmark: TendonWalker-v0 env.step against Gymnasium's Walker2d-v5 and raw mj_step.

    python bench/bench_env.py [--steps 3000] [--repeats 3]

All three run in this one process, interleaved over ``--repeats`` rounds (best round
kept), so the shared machine's noise hits them alike.  Reported:

- steps per second of ``env.step`` with uniform random residual actions, for
  TendonWalker-v0 (default keywords) and Walker2d-v5, and the real-time factor of each
  (simulated seconds per wall second = steps/s x env dt);
- raw ``mujoco.mj_step`` on TendonWalker's own model (from a walking state, with the
  nominal command held), and from it the env's physics time per env.step; everything else
  in env.step (the nominal controller, the residual, the reward) is the env's overhead.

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


def time_env(env: gymnasium.Env, steps: int, seed: int) -> float:
    """Wall seconds per env.step with random actions (resets excluded from the timing)."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (steps, *env.action_space.shape)).astype(np.float32)
    env.reset(seed=seed)
    elapsed = 0.0
    for k in range(steps):
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(actions[k])
        elapsed += time.perf_counter() - start
        if terminated or truncated:
            env.reset()
    return elapsed / steps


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
    ours = gymnasium.make("TendonWalker-v0")
    walker2d = gymnasium.make("Walker2d-v5")
    inner = ours.unwrapped
    best = {"ours": np.inf, "walker2d": np.inf, "mj_step": np.inf}
    for r in range(args.repeats):
        best["ours"] = min(best["ours"], time_env(ours, args.steps, r))
        best["walker2d"] = min(best["walker2d"], time_env(walker2d, args.steps, r))
        best["mj_step"] = min(best["mj_step"], time_mj_step(inner, 10 * args.steps))
    dt_ours, dt_w2d = inner.dt, walker2d.unwrapped.dt
    rtf_ours, rtf_w2d = dt_ours / best["ours"], dt_w2d / best["walker2d"]
    physics_per_step = best["mj_step"] * inner.ticks_per_step * inner.physics_substeps
    overhead = best["ours"] - physics_per_step
    print(
        f"TendonWalker-v0: {1 / best['ours']:8.0f} steps/s, dt {dt_ours * 1e3:.1f} ms, "
        f"real-time factor {rtf_ours:6.1f}"
    )
    print(
        f"Walker2d-v5:     {1 / best['walker2d']:8.0f} steps/s, dt {dt_w2d * 1e3:.1f} ms, "
        f"real-time factor {rtf_w2d:6.1f}"
    )
    print(
        f"raw mj_step (TendonWalker model): {best['mj_step'] * 1e6:.1f} us, "
        f"physics per env.step {physics_per_step * 1e6:.0f} us, "
        f"env.step {best['ours'] * 1e6:.0f} us"
    )
    print(
        f"ratio: real-time factor {rtf_ours / rtf_w2d:.2f}x Walker2d-v5 (target >= 0.8); "
        f"overhead {overhead / physics_per_step * 100:.0f} % of own physics time "
        f"(target < 30 %)"
    )


if __name__ == "__main__":
    main()
