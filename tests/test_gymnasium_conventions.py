"""``TendonWalker-v0`` against the conventions of Gymnasium's MuJoCo v5 envs, the ones its
own test suite checks (``tests/envs/test_envs.py``, ``test_action_dim_check.py`` and the
generic checks of ``tests/envs/mujoco/test_mujoco_v5.py``, which also pass when pointed at
this env).  The env API, the passive checker, determinism, pickling and mis-shaped or
out-of-bounds actions are tested in ``tests/test_env.py``; the differences that remain are
listed in the env's docstring ("Differences from Gymnasium's MuJoCo envs")."""

from __future__ import annotations

import os

import gymnasium
import numpy as np
import pytest

import tendon_walker_env  # noqa: F401
from tendon_walker_env import ENV_ID

os.environ.setdefault("MUJOCO_GL", "egl")


def test_info_x_position_and_x_velocity_as_the_v5_envs_define_them():
    env = gymnasium.make(ENV_ID).unwrapped
    _, reset_info = env.reset(seed=3)
    assert reset_info["x_position"] == env.data.qpos[0]
    rng = np.random.default_rng(0)
    for _ in range(25):
        before = float(env.data.qpos[0])
        _, _, _, _, info = env.step(rng.uniform(-1.0, 1.0, env.action_space.shape))
        after = float(env.data.qpos[0])
        assert info["x_position"] == after
        # exactly what Gymnasium's v5 envs report: displacement over dt
        assert info["x_velocity"] == (after - before) / env.dt
        # the root joint's velocity is kept under its own name
        assert info["root_x_velocity"] == env.data.qvel[0]
    # over a whole step, the two differ (a pendulum walk's speed swings within a step)
    assert info["x_velocity"] != info["root_x_velocity"]
    env.close()


def test_reset_and_step_infos_carry_the_same_keys():
    env = gymnasium.make(ENV_ID)
    _, reset_info = env.reset(seed=0)
    _, _, _, _, step_info = env.step(np.zeros(env.action_space.shape))
    assert len(reset_info) > 0 and set(reset_info) == set(step_info)
    env.close()


def test_every_v5_render_mode_and_any_positive_size():
    assert "rgbd_tuple" in gymnasium.spec(ENV_ID).make().metadata["render_modes"]
    for width, height in ((1, 1), (15, 7), (64, 48)):
        env = gymnasium.make(ENV_ID, render_mode="rgbd_tuple", width=width, height=height)
        env.reset(seed=0)
        rgb, depth = env.render()
        assert rgb.shape == (height, width, 3) and rgb.dtype == np.uint8
        assert depth.shape == (height, width) and np.isfinite(depth).all()
        env.close()
    for width in (0, -1, 4097):
        with pytest.raises(ValueError, match="width"):
            gymnasium.make(ENV_ID, render_mode="rgb_array", width=width)
