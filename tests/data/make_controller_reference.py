"""Record the nominal controller's reference commands for the open-loop replay test.

For each case in ``CASES`` (default, non-ideal sensors) a walk like
``rollout.run_nominal_walk`` runs for ``SECONDS`` of simulated time.  On every control
tick the MuJoCo state (qpos, qvel, act, qacc_warmstart; rounded to float32 so that the
stored record is exactly the state the controller saw) and the time are recorded,
``mj_forward`` is run, and the controller's command from ``update`` is recorded too (the
controls in force on a tick are the previous tick's command, zero on the first).
``tests/test_controller.py`` replays the states open-loop into a fresh controller and
requires the same commands, so refactors of the controller and its measurement system
are held to the behaviour recorded here.

Re-run (only when the controller's behaviour is meant to change)::

    python tests/data/make_controller_reference.py
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from tendon_walker_env.config import GaitConfig, SensorConfig, WalkerConfig
from tendon_walker_env.sim.controller import NominalController
from tendon_walker_env.sim.model import build_model
from tendon_walker_env.sim.simulation import initial_state

PATH = Path(__file__).with_name("controller_reference.npz")
SECONDS = 3.0
SEED = 1
NOISE_SCALE = 1.0
CASES = (
    # mass [kg], speed [m/s], accel [m/s^2], speed min, speed max [m/s], steady cycles
    (30.0, 0.8, 0.0, 0.5, 1.0, 2),
    (80.0, 0.5, 0.7, 0.5, 1.0, 2),
    (0.5, 0.5, 0.0, 0.3, 0.6, 2),
)
"""The recorded walks (the 80 kg ramp starts after its two steady cycles, at about 2 s)."""


def setup(case: tuple, seed: int = SEED):
    """Model, data, controller and rng of ``case``, up to (not including) ``ctrl.reset``."""
    mass, speed, accel, low, high, steady = case
    steady = int(steady)
    walker = WalkerConfig(mass_kg=mass)
    gait = GaitConfig(
        speed_mps=speed,
        accel_mps2=accel,
        speed_min_mps=low,
        speed_max_mps=high,
        steady_cycles=steady,
        speed_profile="single",
    )
    model = build_model(walker)
    data = mujoco.MjData(model)
    ctrl = NominalController(model, walker, gait, SensorConfig())
    rng = np.random.default_rng(seed)
    initial_state(model, data, walker, gait, rng, NOISE_SCALE)
    return model, data, ctrl, rng


def record(case: tuple) -> dict[str, np.ndarray]:
    """One closed-loop walk of ``case``: per-tick states and commands."""
    model, data, ctrl, rng = setup(case)
    start_qpos, start_qvel = data.qpos.copy(), data.qvel.copy()
    ctrl.reset(data, rng)
    ticks = round(SECONDS / ctrl.control_period_s)
    out = {
        "case": np.array(case, dtype=float),
        "start_qpos": start_qpos,
        "start_qvel": start_qvel,
        "qpos": np.zeros((ticks, model.nq), np.float32),
        "qvel": np.zeros((ticks, model.nv), np.float32),
        "act": np.zeros((ticks, model.na), np.float32),
        "qacc_warmstart": np.zeros((ticks, model.nv), np.float32),
        "time": np.zeros(ticks),
        "command": np.zeros((ticks, model.nu)),
        "stance_side": np.zeros(ticks, np.int8),
        "step_count": np.zeros(ticks, np.int16),
    }
    for tick in range(ticks):
        for name in ("qpos", "qvel", "act", "qacc_warmstart"):
            out[name][tick] = getattr(data, name)
            getattr(data, name)[:] = out[name][tick]
        out["time"][tick] = data.time
        mujoco.mj_forward(model, data)
        data.ctrl[:] = ctrl.update(data)
        out["command"][tick] = data.ctrl
        out["stance_side"][tick] = ctrl.stance_side
        out["step_count"][tick] = ctrl.step_count
        for _ in range(ctrl.cfg.control_substeps):
            mujoco.mj_step(model, data)
        if not np.all(np.isfinite(data.qpos)):
            raise RuntimeError(f"case {case}: non-finite state at tick {tick}")
    return out


def main() -> None:
    arrays = {}
    for k, case in enumerate(CASES):
        walk = record(case)
        arrays.update({f"c{k}_{name}": value for name, value in walk.items()})
        print(f"case {case}: {walk['command'].shape[0]} ticks, {walk['step_count'][-1]} steps")
    np.savez_compressed(PATH, **arrays)
    print(f"wrote {PATH} ({PATH.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
