"""The controller-side loop of an exported policy, run against the simulated robot.

    python policies/runtime.py [--policy DIR] [--backend onnx|c] [--seconds S] [--seed N]
                               [--reading-delay-s D] [--profile P] [--speed V]
                               [--speed-range SLOW FAST] [--accel A] [--pushes T:J ...]

``tendon_walker_env.export.ControllerRuntime`` is the loop a hardware controller runs: every
control tick, sensor readings (the MJCF sensors' ``sensordata``, order in the manifest's
``sensors``) in, actuator commands out, composed of the nominal controller (its compiled
core) and the exported residual (onnxruntime, or the C code through ctypes).  It imports
neither stable_baselines3 nor torch.  This script drives it closed loop against the MuJoCo
robot (``run_closed_loop``), started as the env's ``reset(seed=N)``, and prints the walk and
the time per control tick.  With ``--reading-delay-s D`` the robot's readings reach the
runtime D late, as on hardware: the runtime then models no latency of its own
(``sensor_latency_s=0``) and a delay-compensated export predicts over D
(``compensated_latency_s``).  The command flags set the target-speed profile the
controller walks (``ControllerRuntime.set_speed_profile``; inside the speeds and
accelerations the export was trained on): alternating ramps, levels, random ramps or one
speed held; the script prints the distance against the target's travel and the cost of
transport.  ``--pushes T:J ...`` pushes the simulated robot's trunk (an impulse of J N s at
T s, + forward), which the runtime does not know of.  A missing or corrupt export, or a
manifest whose entries this package does not build (its ``env_kwargs``, layout or
settings), exits 2 in one line naming the file and the entry, before the walk.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from tendon_walker_env import cli
from tendon_walker_env.config.env import COMMAND_PROFILES
from tendon_walker_env.export import (
    BACKENDS,
    MANIFEST_FILE,
    ControllerRuntime,
    ExportError,
    run_closed_loop,
)
from tendon_walker_env.export.runtime import PUSH_IMPULSE_MAX_NS

DEFAULT_POLICY = Path(__file__).resolve().parent / "accel0.7_30kg"
SECONDS = cli.FiniteFloat(0.1, 600.0)
SEED = cli.bounded_int(0, 2**32 - 1)
DELAY = cli.FiniteFloat(0.0, 0.05)


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="runtime.py", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--policy",
        type=cli.export_dir_in,
        default=DEFAULT_POLICY,
        help="an export directory (default: the shipped one)",
    )
    parser.add_argument(
        "--backend", choices=BACKENDS, default="onnx", help="residual backend (default %(default)s)"
    )
    parser.add_argument(
        "--seconds",
        type=SECONDS,
        default=20.0,
        help=f"simulated time [s], {SECONDS.allowed} (default 20)",
    )
    parser.add_argument(
        "--seed", type=SEED, default=0, help=f"reset seed, {SEED.allowed} (default 0)"
    )
    parser.add_argument(
        "--reading-delay-s",
        type=DELAY,
        default=None,
        help=f"the robot's readings arrive this late [s], {DELAY.allowed}, rounded to ticks "
        "(default: none; the runtime models the manifest's latency)",
    )
    parser.add_argument(
        "--pushes",
        type=push_pair,
        nargs="+",
        default=[],
        metavar="T:J",
        help="pushes on the simulated robot's trunk: at T s an impulse of J N s (+ forward, "
        f"|J| <= {PUSH_IMPULSE_MAX_NS:g}), held 20 ms; e.g. --pushes 5:30 10:-30",
    )
    command = parser.add_argument_group(
        "command", "the target-speed profile to walk (default: the manifest's own)"
    )
    command.add_argument(
        "--profile",
        choices=COMMAND_PROFILES,
        default=None,
        help="ramps back and forth, between drawn levels, at drawn magnitudes, or one speed held",
    )
    command.add_argument(
        "--speed", type=cli.SPEED_MPS, default=None, help="initial (steady: held) speed [m/s]"
    )
    command.add_argument(
        "--speed-range",
        type=cli.SPEED_MPS,
        nargs=2,
        metavar=("SLOW", "FAST"),
        default=None,
        help="the ramps' bounds [m/s], inside the speeds the export was trained on",
    )
    command.add_argument(
        "--accel",
        type=cli.ACCEL_MPS2,
        default=None,
        help="the ramps' acceleration [m/s^2] (random, levels: the largest)",
    )
    return parser


def push_pair(text: str) -> tuple[float, float]:
    """argparse type of one push, ``T:J`` (start [s], impulse [N s])."""
    start, sep, impulse = text.partition(":")
    try:
        push = (float(start), float(impulse))
    except ValueError:
        push = None
    if not sep or push is None or not all(math.isfinite(x) for x in push) or push[0] < 0.0:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a push; expected T:J, a start T >= 0 [s] and an impulse J [N s]"
        )
    if abs(push[1]) > PUSH_IMPULSE_MAX_NS:
        raise argparse.ArgumentTypeError(
            f"{text!r}: the impulse must be within +-{PUSH_IMPULSE_MAX_NS:g} N s"
        )
    return push


def profile_fields(args: argparse.Namespace) -> dict[str, object]:
    """The ``ControllerRuntime.set_speed_profile`` fields the command flags give."""
    fields: dict[str, object] = {}
    if args.profile is not None:
        fields["speed_profile"] = "single" if args.profile == "steady" else args.profile
        if args.profile == "steady":
            fields["accel_mps2"] = 0.0
    if args.speed is not None:
        fields["speed_mps"] = args.speed
    if args.speed_range is not None:
        fields["speed_min_mps"], fields["speed_max_mps"] = args.speed_range
    if args.accel is not None:
        if args.profile == "steady":
            raise ValueError("--accel does not go with --profile steady")
        fields["accel_mps2"] = args.accel
    return fields


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    overrides = {}
    if args.reading_delay_s is not None:
        overrides = {"sensor_latency_s": 0.0, "compensated_latency_s": args.reading_delay_s}
    try:
        runtime = ControllerRuntime(args.policy, backend=args.backend, **overrides)
    except ExportError as err:
        parser.error(str(err))
    try:
        fields = profile_fields(args)
        if fields:
            runtime.set_speed_profile(**fields)
    except ValueError as err:
        runtime.close()
        parser.error(str(err))
    tick_s = runtime.export.manifest["timing"]["tick_period_s"]
    ticks = max(1, round(args.seconds / tick_s))
    delay_ticks = round((args.reading_delay_s or 0.0) / tick_s)
    start = time.perf_counter()
    try:
        walk = run_closed_loop(
            runtime, args.seed, ticks, reading_delay_ticks=delay_ticks, pushes=args.pushes
        )
    except ValueError as err:  # e.g. env_kwargs with domain_randomization: not the nominal robot
        runtime.close()
        parser.error(f"{args.policy / MANIFEST_FILE}: {err}")
    wall_s = time.perf_counter() - start
    runtime.close()
    outcome = "fell" if walk.fell else "no fall"
    gait = runtime.controller.gait_cfg
    pushed = ""
    if args.pushes:
        pushed = f", {len(args.pushes)} pushes ({walk.push_impulse_ns:+.1f} N s delivered)"
    print(
        f"{args.policy.name} ({args.backend}): {walk.ticks} ticks of {tick_s * 1e3:g} ms, "
        f"{outcome}, {walk.distance_m:.2f} m of the target's {walk.target_distance_m:.2f} m "
        f"({gait.speed_profile} from {gait.speed_mps:.2f} m/s, {gait.speed_min_mps:.2f}-"
        f"{gait.speed_max_mps:.2f} m/s at {abs(gait.accel_mps2):g} m/s^2), cost of transport "
        f"{walk.cost_of_transport:.3f}{pushed}; {wall_s / walk.ticks * 1e6:.1f} us per tick "
        "with the simulated robot"
    )
    return 1 if walk.fell else 0


if __name__ == "__main__":
    sys.exit(main())
