"""Cost of transport of one nominal walk under variants of the sensors and of the swing
ankle's stiffness: how the stiff swing ankle's chatter through the sensing delay makes most
of the walker's cost of transport.

    python eval/chatter_table.py [--mass 30] [--speed 0.8] [--seconds 10] [--seed 0] \\
        [--out DIR]

Walks the nominal controller alone (compiled, zero residual, the ``"single"`` profile at
``--speed``) once per row: the sensors as configured by default, ideal, without latency,
without noise, with 2^24-count encoders and with the velocity filter at 50 Hz, each with the
swing ankle's committed stiffness (``ControllerConfig().ankle_kp``) and with a stiff 1.5 m g L/rad
(``STIFF_ANKLE_KP``).  Prints a markdown table (cost of transport as positive actuator work over
m g d, falls, flight) and with ``--out`` writes ``DIR/chatter_table.md``.
"""

from __future__ import annotations

import argparse
import math
import sys

from tendon_walker_env import cli
from tendon_walker_env.config import ControllerConfig, GaitConfig, SensorConfig, WalkerConfig
from tendon_walker_env.sim.rollout import run_nominal_walk

STIFF_ANKLE_KP = 1.5
"""A swing ankle stiff enough to chatter through the sensing delay [m g L / rad]."""

SENSOR_VARIANTS = (
    ("default sensors", {}),
    ("ideal sensors", {"ideal": True}),
    ("no latency", {"latency_s": 0.0}),
    (
        "no sensor noise",
        {"angle_noise_std_rad": 0.0, "position_noise_std_m": 0.0, "gyro_noise_std_radps": 0.0},
    ),
    ("2^24-count encoders", {"encoder_counts_per_rev": 2**24, "boom_counts_per_m": 10**8}),
    ("velocity filter at 50 Hz", {"velocity_filter_hz": 50.0}),
)
"""Rows: label and ``SensorConfig`` keywords."""


SECONDS = cli.finite_float(0.0, 120.0, low_inclusive=False)


def walk_row(
    walker: WalkerConfig,
    gait: GaitConfig,
    seconds: float,
    seed: int,
    sensors: dict,
    ankle_kp: float,
) -> tuple[float, bool, float]:
    """(cost of transport, fell, flight fraction) of one walk."""
    walk = run_nominal_walk(
        walker,
        gait,
        SensorConfig(**sensors),
        ControllerConfig(backend="native", ankle_kp=ankle_kp),
        seconds=seconds,
        seed=seed,
    )
    return walk.cost_of_transport(), walk.fell, walk.flight_fraction()


def table(walker: WalkerConfig, gait: GaitConfig, seconds: float, seed: int) -> str:
    """The markdown table of every sensor variant at both ankle stiffnesses."""
    committed = ControllerConfig().ankle_kp
    mass, speed = walker.mass_kg, gait.speed_mps
    lines = [
        f"Nominal controller alone, {mass:g} kg, target {speed:g} m/s, {seconds:g} s, seed "
        f"{seed} (`python eval/chatter_table.py --mass {mass:g} --speed {speed:g} --seconds "
        f"{seconds:g} --seed {seed}`); cost of transport = positive actuator work / (m g d).",
        "",
        f"| sensors | CoT, ankle_kp {committed:g} (committed) | CoT, ankle_kp {STIFF_ANKLE_KP:g} "
        "| falls | flight, committed / stiff |",
        "|---|---|---|---|---|",
    ]
    for label, sensors in SENSOR_VARIANTS:
        soft = walk_row(walker, gait, seconds, seed, sensors, committed)
        stiff = walk_row(walker, gait, seconds, seed, sensors, STIFF_ANKLE_KP)
        falls = sum(int(r[1]) for r in (soft, stiff))
        lines.append(
            f"| {label} | {_fmt(soft[0])} | {_fmt(stiff[0])} | {falls}/2 | "
            f"{100 * soft[2]:.1f} / {100 * stiff[2]:.1f} % |"
        )
    return "\n".join(lines) + "\n"


def _fmt(value: float) -> str:
    return f"{value:.2f}" if math.isfinite(value) else "n/a"


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="chatter_table.py", description=__doc__.splitlines()[0])
    cli.add_walk_flags(parser, accel=False)
    parser.add_argument(
        "--seconds",
        type=SECONDS,
        default=10.0,
        help=f"simulated time of each walk [s], {SECONDS.allowed} (default %(default)s)",
    )
    parser.add_argument(
        "--seed", type=cli.SEED, default=0, help=f"seed of all randomness, {cli.SEED.allowed}"
    )
    parser.add_argument("--out", type=cli.output_dir, default=None, help="write the table here")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    walker, gait = cli.walk_configs(parser, args)
    text = table(walker, gait, args.seconds, args.seed)
    print(text, end="")
    if args.out is not None:
        with cli.output_directory(args.out) as out:
            (out / "chatter_table.md").write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
