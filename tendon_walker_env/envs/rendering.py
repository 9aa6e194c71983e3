"""Rendering of ``TendonWalker-v0``: Gymnasium's MuJoCo renderer with a camera that tracks
the trunk from the side, at the config's ``width`` x ``height``."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

if TYPE_CHECKING:
    from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer


def make_renderer(env: Any, render_mode: str) -> MujocoRenderer:
    """A renderer of ``env``'s model and data (``env`` a ``TendonWalkerEnv``).

    ``render_mode="human"`` needs a display GLFW can open a window on: without one,
    ``RuntimeError`` says what to do instead (Gymnasium's viewer would abort the interpreter
    in a C assertion).
    """
    from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

    if render_mode == "human":
        import glfw

        if not glfw.init() or not glfw.get_primary_monitor():
            raise RuntimeError(
                'render_mode="human" needs a display GLFW can open a window on '
                f"(DISPLAY={os.environ.get('DISPLAY')!r}); headless, use "
                'render_mode="rgb_array" or run under `xvfb-run -a`'
            )
    leg_m = env.leg_length_m
    renderer = MujocoRenderer(
        env.model,
        env.data,
        default_cam_config={
            "type": int(mujoco.mjtCamera.mjCAMERA_TRACKING),
            "trackbodyid": int(env._trunk),
            "distance": 3.0 * leg_m,
            "lookat": np.array([0.0, 0.0, 0.6 * leg_m]),
            "elevation": -10.0,
            "azimuth": 90.0,
        },
        width=env.config.render.width,
        height=env.config.render.height,
    )
    # Gymnasium forces a free camera unless camera_id is None; keep the tracking one.
    renderer.camera_id = None
    return renderer
