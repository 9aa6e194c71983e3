"""Watching a walk: one held-out episode of each controller, side by side, as video frames.

:func:`record_walks` steps one env per controller (a trained policy, the nominal controller
alone: an ``Act`` or ``None`` for the zero residual) in lockstep from the same reset seed
and renders each headless (``render_mode="rgb_array"``; ``MUJOCO_GL=egl`` without a
display).  Every frame is the controllers' views side by side, each overlaid with its name,
the time, the target and the walker's speed (``info["target_velocity"]`` and the speed over
the last env step, ``info["x_velocity"]``), and the generalised and Cavagna recovery ratios
of its last completed walking cycle (eqs. 1-4; "-" before the first).  A controller whose
walk has ended (a fall) keeps its last view, marked so.  :func:`write_mp4` writes the frames
as H.264 (imageio with its ffmpeg plugin, the ``video`` extra); :func:`write_gif` a short,
smaller GIF with Pillow.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from tendon_walker_env.runs.layout import space_shape

if TYPE_CHECKING:
    from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv

Act = Callable[[np.ndarray], np.ndarray]
"""A controller: a batch of raw observations ``(1, obs_dim)`` -> a batch of actions."""

TEXT_COLOUR = (255, 255, 255)
FELL_COLOUR = (255, 80, 80)
OUTLINE_COLOUR = (0, 0, 0)


@dataclass(frozen=True)
class Walk:
    """The recorded frames and what each controller's walk did."""

    frames: list[np.ndarray]
    """(height, width x controllers, 3) uint8 frames, one per env step."""
    fps: float
    """Frames per second of real time (1 / the env's step)."""
    labels: tuple[str, ...]
    fell: tuple[bool, ...]
    distance_m: tuple[float, ...]
    cycles: tuple[int, ...]


def _text(value: float | None, digits: int = 2) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _overlay(frame: np.ndarray, lines: Sequence[str], fell: bool) -> np.ndarray:
    from PIL import Image, ImageDraw, ImageFont

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    size = max(10, frame.shape[0] // 24)
    try:
        font: Any = ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has one bitmap size
        font = ImageFont.load_default()
    y = 4
    for k, line in enumerate(lines):
        colour = FELL_COLOUR if fell and k == 0 else TEXT_COLOUR
        draw.text((6, y), line, fill=colour, font=font, stroke_width=2, stroke_fill=OUTLINE_COLOUR)
        y += int(size * 1.25)
    return np.asarray(image)


def record_walks(
    controllers: Mapping[str, Act | None],
    env_id: str,
    env_kwargs: Mapping[str, Any],
    *,
    seed: int,
    seconds: float,
    width: int = 480,
    height: int = 360,
) -> Walk:
    """Render ``seconds`` of each controller's walk from reset seed ``seed`` (see the module
    docstring); ``controllers`` maps a label to an ``Act`` or ``None`` (zero residual)."""
    import gymnasium

    import tendon_walker_env  # noqa: F401  (registers the env)

    if not controllers:
        raise ValueError("record_walks needs at least one controller")
    if not (math.isfinite(seconds) and seconds > 0.0):
        raise ValueError(f"seconds must be a positive number, not {seconds!r}")
    os.environ.setdefault("MUJOCO_GL", "egl")
    kwargs = {**env_kwargs, "render_mode": "rgb_array", "width": width, "height": height}
    envs = [gymnasium.make(env_id, **kwargs) for _ in controllers]
    acts = list(controllers.values())
    labels = tuple(controllers)
    walkers = [cast("TendonWalkerEnv", env.unwrapped) for env in envs]
    try:
        obs = [env.reset(seed=seed)[0] for env in envs]
        infos: list[dict[str, Any]] = [{} for _ in envs]
        start_x = [float(walker.data.qpos[0]) for walker in walkers]
        done = [False] * len(envs)
        fell = [False] * len(envs)
        views = [np.asarray(env.render()) for env in envs]
        dt_s = float(walkers[0].dt)
        steps = max(1, round(seconds / dt_s))
        frames = []
        for step in range(steps):
            panels = []
            for k, env in enumerate(envs):
                if not done[k]:
                    act = acts[k]
                    action = (
                        np.zeros(space_shape(env.action_space))
                        if act is None
                        else np.asarray(act(obs[k][None, :]))[0]
                    )
                    obs[k], _, terminated, truncated, infos[k] = env.step(action)
                    views[k] = np.asarray(env.render())
                    fell[k] = fell[k] or bool(terminated)
                    done[k] = bool(terminated or truncated)
                info = infos[k]
                lines = [
                    f"{labels[k]}" + ("  (fell)" if fell[k] else ""),
                    f"t {(step + 1) * dt_s:5.2f} s",
                    f"target {_text(info.get('target_velocity'))} m/s,"
                    f" walker {_text(info.get('x_velocity'))} m/s",
                    f"RR {_text(info.get('recovery_ratio'))},"
                    f" Cavagna {_text(info.get('recovery_ratio_cavagna'))}",
                ]
                panels.append(_overlay(views[k], lines, fell[k]))
            frames.append(np.concatenate(panels, axis=1))
            if all(done):
                break
        distance = tuple(
            float(walker.data.qpos[0]) - x0 for walker, x0 in zip(walkers, start_x, strict=True)
        )
        cycles = tuple(int(info.get("cycle_count", 0)) for info in infos)
    finally:
        for env in envs:
            env.close()
    return Walk(frames, 1.0 / dt_s, labels, tuple(fell), distance, cycles)


def write_mp4(walk: Walk, path: Path | str) -> Path:
    """The frames as an H.264 MP4 at real-time speed (``pip install -e ".[video]"``)."""
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (the ffmpeg binary imageio writes MP4 with)
    except ImportError as error:
        raise RuntimeError(
            f"writing an MP4 needs imageio with its ffmpeg plugin ({error}); "
            'pip install -e ".[video]"'
        ) from None
    path = Path(path)
    writer: Any = imageio.get_writer(path, fps=walk.fps, codec="libx264", quality=7)
    with writer:
        for frame in walk.frames:
            writer.append_data(_padded(frame))
    return path


def _padded(frame: np.ndarray, block: int = 16) -> np.ndarray:
    """The frame padded with black to whole ``block``-pixel macroblocks (what H.264 players
    expect), so that no frame is rescaled."""
    height, width = frame.shape[:2]
    pad_h, pad_w = -height % block, -width % block
    return np.pad(frame, ((0, pad_h), (0, pad_w), (0, 0))) if pad_h or pad_w else frame


def write_gif(
    walk: Walk, path: Path | str, *, seconds: float = 6.0, fps: float = 12.5, scale: float = 0.5
) -> Path:
    """The first ``seconds`` of the walk as a looping GIF at ``fps``, scaled by ``scale``."""
    from PIL import Image

    path = Path(path)
    stride = max(1, round(walk.fps / fps))
    count = max(1, round(seconds * walk.fps))
    chosen = walk.frames[:count:stride]
    height, width = chosen[0].shape[:2]
    size = (max(1, round(width * scale)), max(1, round(height * scale)))
    images = [Image.fromarray(frame).resize(size, Image.Resampling.LANCZOS) for frame in chosen]
    images[0].save(
        path,
        save_all=True,
        append_images=images[1:],
        duration=round(1000.0 * stride / walk.fps),
        loop=0,
        optimize=True,
    )
    return path
