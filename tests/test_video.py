"""The walk video: frames of each controller side by side with the overlay, the MP4 and the
GIF readable back with the right size and length, and the command line's refusals."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from tendon_walker_env import ENV_ID
from tendon_walker_env.evaluation import video

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def walk() -> video.Walk:
    def kick(obs: np.ndarray) -> np.ndarray:  # a constant residual: another walk
        return np.full((obs.shape[0], 10), 0.5)

    return video.record_walks(
        {"kicked": kick, "nominal": None},
        ENV_ID,
        {"accel_mps2": 0.7},
        seed=2_000_000,
        seconds=0.4,
        width=64,
        height=48,
    )


def test_frames_are_the_controllers_side_by_side_one_per_env_step(walk):
    assert walk.labels == ("kicked", "nominal") and walk.fps == pytest.approx(50.0)
    assert len(walk.frames) == 20
    assert all(f.shape == (48, 128, 3) and f.dtype == np.uint8 for f in walk.frames)
    last = walk.frames[-1]
    # two different walks, and the overlay drew white text on each view
    assert not np.array_equal(last[:, :64], last[:, 64:])
    assert last[:12, :64].max() > 200 and last[:12, 64:].max() > 200
    assert not any(walk.fell) and all(d > 0.0 for d in walk.distance_m)


def test_the_mp4_and_the_gif_read_back(walk, tmp_path):
    from PIL import Image

    gif = video.write_gif(walk, tmp_path / "walk.gif", seconds=0.4, fps=25.0, scale=0.5)
    with Image.open(gif) as image:
        assert image.size == (64, 24) and image.n_frames == 10
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    mp4 = video.write_mp4(walk, tmp_path / "walk.mp4")
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(mp4))
    assert frames == 20 and seconds == pytest.approx(0.4, abs=0.05)
    reader = imageio_ffmpeg.read_frames(str(mp4))
    meta = next(reader)
    assert tuple(meta["size"]) == (128, 48)  # already whole 16-pixel macroblocks


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="at least one controller"):
        video.record_walks({}, ENV_ID, {}, seed=0, seconds=1.0)
    with pytest.raises(ValueError, match="seconds"):
        video.record_walks({"nominal": None}, ENV_ID, {}, seed=0, seconds=float("nan"))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--nominal", "--seconds", "inf"], "--seconds"),
        (["--run-dir", "no/such/run"], "does not exist"),
        (["--nominal", "--run-dir", str(ROOT / "docs/runs/bench_accel0.7_seed0")], "not allowed"),
    ],
)
def test_the_command_line_refuses_bad_flags_before_writing(tmp_path, argv, message):
    out = tmp_path / "video"
    done = subprocess.run(
        [sys.executable, str(ROOT / "eval" / "video.py"), *argv, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and not out.exists()
