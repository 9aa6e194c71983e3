"""The capture step over a backward shove: foot placement against the capture point.

    python eval/capture_step.py --out docs/figures/capture_step [--mass 30] [--speed 0.75]
        [--impulse 0.5] [--at 1.0] [--seconds 4] [--seed 0] [--pre-push-off]

Walks the nominal controller alone at a steady ``--speed`` twice from the same start, once
with the capture step (``ControllerConfig.capture_step``) and once without, and shoves the
trunk backward at ``--at`` s with ``--impulse`` m sqrt(g L) over 20 ms.  Writes
``DIR/capture_step.png`` (per walk, against time: the centre of mass, the capture point the
controller measures, the touchdown point its swing aims at and both feet, forward position
on the floor; the shove a red band, each touchdown marked), ``DIR/capture_step.csv`` (every
control tick of both walks) and ``DIR/capture_step.md`` (per walk: the steps taken, those
that landed behind the stance foot, whether and when it fell).  A fall is the env's default
one (``Simulation.healthy``): the hip below ``HEALTHY_HEIGHT_FRACTION`` leg lengths or the
trunk's pitch outside ``HEALTHY_PITCH_RANGE_RAD``.  Bad flags exit 2 before
anything runs.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import mujoco
import numpy as np

from tendon_walker_env import cli
from tendon_walker_env.config import (
    HEALTHY_HEIGHT_FRACTION,
    HEALTHY_PITCH_RANGE_RAD,
    PRE_PUSH_OFF_GAINS,
    PRE_PUSH_OFF_GAIT,
    ControllerConfig,
    GaitConfig,
    SensorConfig,
    WalkerConfig,
)
from tendon_walker_env.sim.model import build_model
from tendon_walker_env.sim.simulation import initial_state, make_controller

SHOVE_S = 0.02
"""The shove's duration [s], the robustness pushes' (``tasks.perturbations``)."""
COLUMNS = (
    "capture_step",
    "time_s",
    "com_x_m",
    "hip_x_m",
    "capture_point_x_m",
    "foot_target_x_m",
    "left_foot_x_m",
    "right_foot_x_m",
    "stance_side",
    "step_completed",
    "backward_step",
    "capture_active",
)


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="capture_step.py", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=cli.output_dir, required=True, help="output directory")
    parser.add_argument(
        "--mass", type=cli.finite_float(0.1, 1000.0), default=30.0, help="walker mass [kg]"
    )
    parser.add_argument(
        "--speed",
        type=cli.finite_float(0.05, 3.0),
        default=0.75,
        help="steady target speed [m/s] (default %(default)s)",
    )
    parser.add_argument(
        "--impulse",
        type=cli.finite_float(0.0, 2.0),
        default=0.5,
        help="backward shove [m sqrt(g L)], in [0, 2] (default %(default)s: 40 N s at 30 kg)",
    )
    parser.add_argument(
        "--at", type=cli.finite_float(0.2, 100.0), default=1.0, help="shove time [s]"
    )
    parser.add_argument(
        "--seconds", type=cli.finite_float(1.0, 100.0), default=4.0, help="walk length [s]"
    )
    parser.add_argument("--seed", type=cli.SEED, default=0, help=f"seed, {cli.SEED.allowed}")
    parser.add_argument(
        "--pre-push-off", action="store_true", help="the push-off walk (env pre_push_off=True)"
    )
    return parser


def walk(args: argparse.Namespace, capture_step: bool) -> tuple[list[dict], float | None]:
    """One walk's ticks and the time it fell (None: it did not)."""
    walker = WalkerConfig(mass_kg=args.mass)
    gait = GaitConfig(
        **(PRE_PUSH_OFF_GAIT if args.pre_push_off else {}),
        speed_mps=args.speed,
        speed_profile="single",
    )
    gains = PRE_PUSH_OFF_GAINS if args.pre_push_off else {}
    cfg = ControllerConfig(**gains, capture_step=capture_step)
    model = build_model(walker)
    data = mujoco.MjData(model)
    controller = make_controller(model, walker, gait, SensorConfig(), cfg)
    initial_state(model, data, walker, gait, np.random.default_rng(args.seed), noise_scale=1.0)
    controller.reset(data, np.random.default_rng(args.seed + 1))
    trunk, feet = model.body("trunk").id, [model.body(f"foot_{s}").id for s in ("left", "right")]
    gravity = -float(model.opt.gravity[2])
    force_n = -args.impulse * args.mass * math.sqrt(gravity * walker.leg_length_m) / SHOVE_S
    hip_offset_m = float(model.body_pos[trunk, 2])  # the root's z is the hip's minus this
    low_m = HEALTHY_HEIGHT_FRACTION * walker.leg_length_m
    pitch_low, pitch_high = HEALTHY_PITCH_RANGE_RAD
    rows, fell_s = [], None
    for _ in range(round(args.seconds / controller.control_period_s)):
        shoving = args.at <= data.time < args.at + SHOVE_S
        data.xfrc_applied[trunk, 0] = force_n if shoving else 0.0
        data.ctrl[:] = controller.update(data)
        for _ in range(cfg.control_substeps):
            mujoco.mj_step(model, data)
        new = controller.stance_side
        hip = float(data.qpos[0])
        feet_x = (float(data.xpos[feet[0], 0]), float(data.xpos[feet[1], 0]))
        rows.append(
            {
                "capture_step": capture_step,
                "time_s": float(data.time),
                "com_x_m": float(data.subtree_com[trunk, 0]),
                "hip_x_m": hip,
                "capture_point_x_m": hip + controller.capture_point_m if capture_step else math.nan,
                "foot_target_x_m": hip + controller.capture_foot_m if capture_step else math.nan,
                "left_foot_x_m": feet_x[0],
                "right_foot_x_m": feet_x[1],
                "stance_side": new,
                "step_completed": controller.step_completed,
                "backward_step": controller.step_completed and feet_x[new] < feet_x[1 - new],
                "capture_active": controller.capture_active,
            }
        )
        low = float(data.qpos[1]) + hip_offset_m < low_m
        if low or not pitch_low <= float(data.qpos[2]) <= pitch_high:
            fell_s = float(data.time)
            break
    return rows, fell_s


def summary(rows: list[dict], fell_s: float | None, capture_step: bool, at_s: float) -> str:
    """One walk's line: steps, backward steps, the centre of mass's travel after the shove,
    and the fall."""
    steps = sum(r["step_completed"] for r in rows)
    back = sum(r["backward_step"] for r in rows)
    after = [r for r in rows if r["time_s"] >= at_s]
    travel_m = after[-1]["com_x_m"] - after[0]["com_x_m"] if after else math.nan
    travel_m = round(travel_m, 2) + 0.0  # no "-0.00"
    span_s = after[-1]["time_s"] - after[0]["time_s"] if after else math.nan
    outcome = "did not fall" if fell_s is None else f"fell at {fell_s:.2f} s"
    which = "with the capture step" if capture_step else "without it"
    return (
        f"- {which}: {steps} steps, {back} of them behind the stance foot; the centre of mass "
        f"travels {travel_m:.2f} m in the {span_s:.1f} s after the shove; {outcome}."
    )


def plot(walks: list[tuple[bool, list[dict], float | None]], args, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(walks), 1, figsize=(9.5, 3.6 * len(walks)), sharex=True)
    for ax, (capture_step, rows, fell_s) in zip(np.atleast_1d(axes), walks, strict=True):
        t = np.array([r["time_s"] for r in rows])

        def get(key: str, rows: list[dict] = rows) -> np.ndarray:
            return np.array([r[key] for r in rows], dtype=float)

        ax.axvline(args.at, color="tab:red", lw=3, alpha=0.35)
        ax.plot(t, get("left_foot_x_m"), color="0.35", lw=1.6, label="left foot")
        ax.plot(t, get("right_foot_x_m"), color="0.65", lw=1.6, label="right foot")
        ax.plot(t, get("com_x_m"), color="tab:blue", lw=2, label="centre of mass")
        if capture_step:
            ax.plot(t, get("capture_point_x_m"), color="tab:orange", lw=1.4, label="capture point")
            ax.plot(
                t,
                get("foot_target_x_m"),
                color="tab:green",
                lw=1.0,
                ls="--",
                label="swing aims at",
            )
        touch = [r for r in rows if r["step_completed"]]
        for r in touch:
            x = r["left_foot_x_m"] if r["stance_side"] == 0 else r["right_foot_x_m"]
            colour = "tab:red" if r["backward_step"] else "k"
            ax.plot(r["time_s"], x, marker="v" if r["backward_step"] else "^", color=colour, ms=7)
        if fell_s is not None:
            ax.axvline(fell_s, color="tab:red", lw=1.2)
            ax.text(fell_s, ax.get_ylim()[1], " fell", color="tab:red", va="top", fontsize=9)
        which = "with the capture step" if capture_step else "without the capture step"
        ax.set_title(which, fontsize=11)
        ax.set_ylabel("forward position [m]")
        ax.grid(alpha=0.3)
    first = np.atleast_1d(axes)[0]
    first.plot([], [], marker="^", color="k", ls="none", label="touchdown")
    first.plot([], [], marker="v", color="tab:red", ls="none", label="touchdown behind")
    first.legend(loc="upper left", fontsize=8, ncol=4)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.suptitle(
        f"{args.mass:g} kg walker at {args.speed:g} m/s, shoved backward by {args.impulse:g} "
        f"m sqrt(gL) at {args.at:g} s (red band)",
        fontsize=11,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.at >= args.seconds:
        parser.error(f"argument --at: {args.at:g} s is not before the walk's end (--seconds)")
    walks = []
    for capture_step in (True, False):
        try:
            rows, fell_s = walk(args, capture_step)
        except ValueError as error:  # a speed that is no walk for this mass, named
            parser.error(f"argument --speed: {error}")
        walks.append((capture_step, rows, fell_s))
    command = " ".join(sys.argv[1:] if argv is None else argv)
    lines = [
        f"The nominal controller alone, {args.mass:g} kg at {args.speed:g} m/s"
        f"{' (push-off walk)' if args.pre_push_off else ''}, shoved backward by "
        f"{args.impulse:g} m sqrt(g L) at {args.at:g} s, seed {args.seed}. Command: "
        f"`python eval/capture_step.py {command}`.",
        "",
        *(summary(rows, fell_s, capture, args.at) for capture, rows, fell_s in walks),
    ]
    text = "\n".join(lines) + "\n"
    with cli.output_directory(args.out) as out:
        with open(out / "capture_step.csv", "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(COLUMNS))
            writer.writeheader()
            for _, rows, _ in walks:
                writer.writerows(rows)
        (out / "capture_step.md").write_text(text)
        plot(walks, args, out / "capture_step.png")
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
