"""TendonWalker-v0 with ``render_mode="human"``: a real GLFW window, so only where a display is.

Skipped unless ``DISPLAY`` is set and GLFW can open a window there.  Run it headless under a
virtual X server: ``xvfb-run -a env MUJOCO_GL=glfw python -m pytest -q tests/test_render_human.py``.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys

import gymnasium
import numpy as np
import pytest

import tendon_walker_env

ENV_ID = tendon_walker_env.ENV_ID
SIZE = {"width": 96, "height": 64}  # small: the window is software-rendered under Xvfb
STEPS = 5

# What Gymnasium's WindowViewer needs: glfw.init(), a primary monitor and a window with a GL
# context.  Without a display glfw.init() fails and the viewer then aborts the interpreter in
# a C assertion (glfwGetVideoMode on a NULL monitor), so the probe runs in a subprocess.
_PROBE = """
import sys
import glfw
if not glfw.init():
    sys.exit("glfw.init() failed")
if not glfw.get_primary_monitor():
    sys.exit("GLFW sees no monitor")
glfw.window_hint(glfw.VISIBLE, 0)
window = glfw.create_window(64, 64, "probe", None, None)
if not window:
    sys.exit("glfw.create_window() failed")
glfw.make_context_current(window)
glfw.destroy_window(window)
glfw.terminate()
"""


@functools.cache
def _no_display_reason() -> str | None:
    """Why a GLFW window cannot be opened here, or None if it can."""
    if not os.environ.get("DISPLAY"):
        return "no display (DISPLAY is unset); run under `xvfb-run -a` to test human rendering"
    try:
        probe = subprocess.run(
            [sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=60
        )
    except subprocess.TimeoutExpired:
        return f"GLFW window probe timed out on DISPLAY={os.environ['DISPLAY']}"
    if probe.returncode != 0:
        detail = (probe.stderr.strip().splitlines() or [f"exit code {probe.returncode}"])[-1]
        return f"GLFW cannot open a window on DISPLAY={os.environ['DISPLAY']}: {detail}"
    return None


@pytest.fixture
def display():
    reason = _no_display_reason()
    if reason is not None:
        pytest.skip(reason)


def _zero_action(env):
    return np.zeros(env.action_space.shape, dtype=env.action_space.dtype)


@pytest.mark.usefixtures("display")
def test_human_render_opens_a_window_and_closes_cleanly():
    env = gymnasium.make(ENV_ID, render_mode="human", **SIZE)
    assert env.render_mode == "human"
    obs, _ = env.reset(seed=0)  # reset renders the first frame: the window opens here
    observations = [obs]
    for _ in range(STEPS):
        obs, _, terminated, truncated, _ = env.step(_zero_action(env))
        observations.append(obs)
        assert not (terminated or truncated)
    assert env.render() is None
    env.close()
    env.close()  # closing twice is harmless

    # Rendering is a side effect only: the walk is the one without a window.
    plain = gymnasium.make(ENV_ID, **SIZE)
    expected = [plain.reset(seed=0)[0]]
    expected += [plain.step(_zero_action(plain))[0] for _ in range(STEPS)]
    plain.close()
    np.testing.assert_array_equal(np.array(observations), np.array(expected))


@pytest.mark.usefixtures("display")
def test_human_window_reopens_and_rgb_array_still_renders_after_it():
    for _ in range(2):  # each close() terminates GLFW; the next env must init it again
        env = gymnasium.make(ENV_ID, render_mode="human", **SIZE)
        env.reset(seed=1)
        env.step(_zero_action(env))
        assert env.render() is None
        env.close()

    env = gymnasium.make(ENV_ID, render_mode="rgb_array", **SIZE)
    env.reset(seed=1)
    frame = env.render()
    env.close()
    assert frame.shape == (SIZE["height"], SIZE["width"], 3) and frame.dtype == np.uint8
    assert frame.std() > 5.0


def test_human_render_without_a_display_raises_instead_of_aborting():
    """No display: a RuntimeError that says what to do, not a C assertion killing Python."""
    script = (
        "import gymnasium, tendon_walker_env\n"
        "env = gymnasium.make(tendon_walker_env.ENV_ID, render_mode='human')\n"
        "try:\n"
        "    env.reset(seed=0)\n"
        "except RuntimeError as error:\n"
        "    print(error)\n"
    )
    environment = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    run = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, env=environment
    )
    assert run.returncode == 0, run.stderr
    assert 'render_mode="human" needs a display' in run.stdout
    assert "rgb_array" in run.stdout
