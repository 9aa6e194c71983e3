"""Watch a walk: a held-out episode of a trained policy beside the nominal controller alone.

    python eval/video.py --run-dir RUN [--checkpoint best] --out DIR [--seed 2000000]
        [--seconds 10] [--gif-seconds 6] [--width 480] [--height 360]
    python eval/video.py --nominal --out DIR [--accel 0.7] ...

With ``--run-dir``, the checkpoint's policy and the nominal controller walk the run's own
task from the same held-out reset seed, side by side; with ``--nominal``, the nominal
controller alone walks the env's default task (``--accel``).  Each view is overlaid with the
time, the target and the walker's speed and the recovery ratios of its last completed cycle
(``tendon_walker_env.evaluation.video``).  Writes ``DIR/walk.mp4`` (H.264 at real-time
speed; the ``video`` extra: ``pip install -e ".[video]"``), ``DIR/walk.gif`` (the first
``--gif-seconds``, half size, for the README and the docs) and ``DIR/walk.png`` (the last
frame).  Renders headless (``MUJOCO_GL=egl`` unless set).  A bad flag, a missing or corrupt
run directory exits 2 naming it, before anything is written.
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

from tendon_walker_env import ENV_ID, cli
from tendon_walker_env.evaluation import (
    evaluator,
    video,
)
from tendon_walker_env.runs import layout

SECONDS = cli.finite_float(0.1, 120.0)
GIF_SECONDS = cli.finite_float(0.1, 30.0)
PIXELS = cli.bounded_int(16, 1920)
SEED = cli.bounded_int(0, 2**32 - 1)
ACCEL = cli.finite_float(-1.2, 1.2)


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="video.py", description=__doc__.splitlines()[0])
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument(
        "--run-dir", type=cli.run_dir_in, help="a run directory of train/ppo.py (policy vs nominal)"
    )
    which.add_argument("--nominal", action="store_true", help="the nominal controller alone")
    cli.add_checkpoint_flag(parser)
    parser.add_argument("--out", type=cli.output_dir, required=True, help="output directory")
    parser.add_argument(
        "--seed",
        type=SEED,
        default=evaluator.HELD_OUT_FIRST_SEED,
        help=f"reset seed, {SEED.allowed} (default the first held-out seed, %(default)s)",
    )
    parser.add_argument(
        "--seconds", type=SECONDS, default=10.0, help=f"{SECONDS.allowed} (default 10)"
    )
    parser.add_argument(
        "--gif-seconds",
        type=GIF_SECONDS,
        default=6.0,
        help=f"length of the GIF [s], {GIF_SECONDS.allowed} (default 6)",
    )
    parser.add_argument("--width", type=PIXELS, default=480, help=f"{PIXELS.allowed} px")
    parser.add_argument("--height", type=PIXELS, default=360, help=f"{PIXELS.allowed} px")
    parser.add_argument(
        "--accel",
        type=ACCEL,
        default=0.7,
        help=f"with --nominal: the task's acceleration [m/s^2], {ACCEL.allowed} (default 0.7)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.nominal:
        controllers: dict[str, video.Act | None] = {"nominal controller": None}
        env_id, env_kwargs = ENV_ID, {"accel_mps2": args.accel}
    else:
        try:
            config, checkpoint = evaluator.load_run(args.run_dir, args.checkpoint)
        except (layout.RunDirError, ValueError) as error:
            parser.error(str(error))
        steps = int(checkpoint.manifest["steps"])
        controllers = {
            f"policy ({steps:,} steps)": evaluator.checkpoint_act(checkpoint),
            "nominal controller": None,
        }
        env_id, env_kwargs = config.env_id, dict(config.env_kwargs)
    walk = video.record_walks(
        controllers,
        env_id,
        env_kwargs,
        seed=args.seed,
        seconds=args.seconds,
        width=args.width,
        height=args.height,
    )
    with cli.output_directory(args.out) as out:
        video.write_mp4(walk, out / "walk.mp4")
        video.write_gif(walk, out / "walk.gif", seconds=args.gif_seconds)
        from PIL import Image

        Image.fromarray(walk.frames[-1]).save(out / "walk.png")
    for label, fell, distance, cycles in zip(
        walk.labels, walk.fell, walk.distance_m, walk.cycles, strict=True
    ):
        state = "fell" if fell else "walked"
        print(
            f"{label}: {state} {distance:.2f} m in {len(walk.frames) / walk.fps:.1f} s, "
            f"{cycles} cycles"
        )
    print(f"wrote {out / 'walk.mp4'}, walk.gif, walk.png ({len(walk.frames)} frames)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
