"""A filmstrip of TendonWalker-v0 under the nominal controller (zero residual), as one PNG.

    python eval/filmstrip.py --out DIR [--mass 30] [--speed 0.8] [--accel 0.0]
        [--seconds 3.0] [--frames 8] [--seed 0]

Renders headless (``MUJOCO_GL=egl`` is set if unset) and writes ``DIR/filmstrip.png``:
``--frames`` snapshots evenly spaced over the last ``--seconds`` of a walk of
``2 x --seconds``, side by side, each labelled with its time and the walker's speed.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium
import numpy as np

import tendon_walker_env  # noqa: F401


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--mass", type=float, default=30.0, help="walker mass [kg]")
    parser.add_argument("--speed", type=float, default=0.8, help="initial target speed [m/s]")
    parser.add_argument("--accel", type=float, default=0.0, help="ramp acceleration [m/s^2]")
    parser.add_argument("--seconds", type=float, default=3.0, help="span of the strip [s]")
    parser.add_argument("--frames", type=int, default=8, help="snapshots in the strip")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.seconds <= 0.0 or not 2 <= args.frames <= 24:
        parser.error("--seconds must be > 0 and --frames in [2, 24]")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        env = gymnasium.make(
            "TendonWalker-v0",
            mass_kg=args.mass,
            speed_mps=args.speed,
            accel_mps2=args.accel,
            render_mode="rgb_array",
            width=320,
            height=320,
            terminate_when_unhealthy=False,
        )
    except ValueError as error:
        print(f"filmstrip.py: error: {error}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    inner = env.unwrapped
    steps = round(2.0 * args.seconds / inner.dt)
    shots = set(np.linspace(steps // 2, steps - 1, args.frames).round().astype(int))
    env.reset(seed=args.seed)
    frames, labels = [], []
    zero = np.zeros(env.action_space.shape)
    for k in range(steps):
        _, _, _, _, info = env.step(zero)
        if k in shots:
            frames.append(env.render())
            labels.append(f"t={(k + 1) * inner.dt:.2f} s  v={info['x_velocity']:.2f} m/s")
    env.close()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(frames), figsize=(2.0 * len(frames), 2.3))
    for ax, frame, label in zip(np.atleast_1d(axes), frames, labels, strict=True):
        ax.imshow(frame)
        ax.set_title(label, fontsize=7)
        ax.axis("off")
    fig.suptitle(
        f"TendonWalker-v0, nominal controller: {args.mass:g} kg, target {args.speed:g} m/s, "
        f"accel {args.accel:+g} m/s²",
        fontsize=9,
    )
    fig.tight_layout()
    path = args.out / "filmstrip.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"[filmstrip] wrote {path} ({len(frames)} frames over {args.seconds:g} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
