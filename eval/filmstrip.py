"""A filmstrip of TendonWalker-v0 under the nominal controller (zero residual), as one PNG.

    python eval/filmstrip.py --out DIR [--mass 30] [--speed S] [--speed-min S]
        [--speed-max S] [--accel 0.0] [--seconds 3.0] [--frames 8] [--seed 0]

Renders headless (``MUJOCO_GL=egl`` is set if unset) and writes ``DIR/filmstrip.png``:
``--frames`` snapshots evenly spaced over the last ``--seconds`` of a walk of
``2 x --seconds``, side by side, each labelled with its time and the walker's speed.
Speeds not given are derived from --mass by dynamic similarity.  Every flag is checked
before the walk; the output directory is created only when the strip is drawn.
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium
import numpy as np

import tendon_walker_env  # noqa: F401
from tendon_walker_env import cli
from tendon_walker_env.config import GaitConfig, WalkerConfig

SECONDS = cli.finite_float(0.2, 60.0)
"""Span of the strip [s]; the walk lasts twice as long."""
FRAMES = cli.bounded_int(2, 24)
"""Snapshots in the strip."""


def env_keywords(walker: WalkerConfig, gait: GaitConfig) -> dict[str, float]:
    """``gymnasium.make`` keywords of this walk, every speed resolved."""
    return {
        "mass_kg": walker.mass_kg,
        "speed_mps": gait.speed_mps,
        "speed_min_mps": gait.speed_min_mps,
        "speed_max_mps": gait.speed_max_mps,
        "accel_mps2": gait.accel_mps2,
    }


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="filmstrip.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=cli.output_dir, required=True, help="output directory")
    cli.add_walk_flags(parser)
    parser.add_argument(
        "--seconds",
        type=SECONDS,
        default=3.0,
        help=f"span of the strip [s], {SECONDS.allowed}, and at least --frames env steps "
        "(default %(default)s)",
    )
    parser.add_argument(
        "--frames",
        type=FRAMES,
        default=8,
        help=f"snapshots in the strip, {FRAMES.allowed} (default %(default)s)",
    )
    parser.add_argument("--seed", type=cli.SEED, default=0, help=f"seed, {cli.SEED.allowed}")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    walker, gait = cli.walk_configs(parser, args)
    with cli.flag_errors(parser, cli.WALK_FLAGS):
        env = gymnasium.make(
            "TendonWalker-v0",
            **env_keywords(walker, gait),
            render_mode="rgb_array",
            width=320,
            height=320,
            terminate_when_unhealthy=False,
        )
    inner = env.unwrapped
    steps = round(2.0 * args.seconds / inner.dt)
    if steps - steps // 2 < args.frames:
        env.close()
        parser.error(
            f"--seconds {args.seconds:g} spans {steps - steps // 2} env steps of "
            f"{inner.dt * 1e3:.3g} ms at {args.mass:g} kg, fewer than --frames {args.frames}; "
            f"give --seconds >= {args.frames * inner.dt:.3g} or fewer --frames"
        )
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
        f"TendonWalker-v0, nominal controller: {args.mass:g} kg, target {gait.speed_mps:.3g} "
        f"m/s, accel {gait.accel_mps2:+g} m/s²",
        fontsize=9,
    )
    fig.tight_layout()
    with cli.output_directory(args.out) as out:
        path = out / "filmstrip.png"
        fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"[filmstrip] wrote {path} ({len(frames)} frames over {args.seconds:g} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
