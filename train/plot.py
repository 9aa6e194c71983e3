"""Learning curves of a run: the periodic evaluation of the policy against the nominal
controller, per metric, from the run's TensorBoard event files.

    python train/plot.py RUN_DIR [--out FILE.png] [--metrics return cost_of_transport ...]

Reads ``RUN_DIR/tb`` (the policy's ``eval/<metric>``) and ``RUN_DIR/tb/nominal`` (the
nominal controller's) with TensorBoard's own event reader (``event_accumulator``), so it
sees exactly what TensorBoard shows (all sessions of a resumed run on one step axis); a run
whose event files hold both controllers' evaluations in one TensorBoard run, as
``eval_policy/`` and ``eval_nominal/`` (the shipped runs under ``docs/runs``), reads the
same.
Writes ``RUN_DIR/learning_curves.png`` unless ``--out`` says otherwise: one panel per
metric, the policy's curve and the nominal controller's on the same evaluation seeds (and, with
``--training-episodes``, the training episodes' mean ``episode/<metric>`` in grey).
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

from tensorboard.backend.event_processing import event_accumulator

from tendon_walker_env import cli
from tendon_walker_env.config.train import TrainConfig
from tendon_walker_env.runs import config_file, layout
from tendon_walker_env.training.callbacks import EPISODE, EVAL, NOMINAL_RUN

POLICY, NOMINAL = "policy", "nominal"
"""Prefixes of :func:`evaluation_series`'s keys."""

DEFAULT_METRICS = (
    "return",
    "fell",
    "cost_of_transport",
    "recovery_ratio",
    "recovery_ratio_cavagna",
    "tracking_rms_rad",
    "speed_error_rms_mps",
    "ramp_accel_mps2",
    "ramp_accel_error_rms_mps2",
    "residual_ratio",
)
LABELS = {
    "return": "episode return",
    "fell": "fraction of episodes that fell",
    "cost_of_transport": "cost of transport [-]",
    "recovery_ratio": "recovery ratio, generalised [-]",
    "recovery_ratio_cavagna": "recovery ratio, Cavagna [-]",
    "tracking_rms_rad": "joint tracking RMS [rad]",
    "speed_error_rms_mps": "speed error RMS [m/s]",
    "ramp_accel_mps2": "acceleration over each ramp [m/s^2]",
    "ramp_accel_error_rms_mps2": "ramp acceleration error RMS [m/s^2]",
    "residual_ratio": "residual / nominal command [-]",
}


def read_scalars(tb_dir: Path) -> dict[str, list[tuple[int, float]]]:
    """Every scalar series in ``tb_dir``: tag -> [(step, value), ...] in step order."""
    accumulator = event_accumulator.EventAccumulator(
        str(tb_dir), size_guidance={event_accumulator.SCALARS: 0}
    )
    accumulator.Reload()
    return {
        tag: [(event.step, event.value) for event in accumulator.Scalars(tag)]
        for tag in accumulator.Tags()["scalars"]
    }


def evaluation_series(
    scalars: dict[str, list[tuple[int, float]]], nominal: dict[str, list[tuple[int, float]]]
) -> dict[str, list[tuple[int, float]]]:
    """``policy/<metric>``, ``nominal/<metric>`` and ``episode/<metric>`` series from the
    run's event files (``scalars``) and the nominal run's (``nominal``)."""
    out = {}
    for tag, series in scalars.items():
        prefix, _, metric = tag.partition("/")
        if prefix in (EVAL, "eval_policy"):
            out[f"{POLICY}/{metric}"] = series
        elif prefix == "eval_nominal":
            out[f"{NOMINAL}/{metric}"] = series
        elif prefix == EPISODE:
            out[tag] = series
    for tag, series in nominal.items():
        prefix, _, metric = tag.partition("/")
        if prefix == EVAL:
            out[f"{NOMINAL}/{metric}"] = series
    return out


REFERENCES = {"ramp_accel_mps2": ("ramp_target_accel_mps2", "target speed's (same estimator)")}
"""Metric -> (metric drawn beside it as a reference, label)."""


def plot(
    scalars: dict[str, list[tuple[int, float]]],
    metrics: list[str],
    title: str,
    out: Path,
    *,
    training_episodes: bool = False,
) -> None:
    """One panel per metric: the policy's and the nominal controller's evaluations against
    steps (and the stochastic training episodes' mean if ``training_episodes``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    thousands = FuncFormatter(lambda x, _: f"{x / 1e3:g}k" if x else "0")

    curves = [
        (NOMINAL, "nominal controller", {"color": "tab:orange", "ls": "--", "lw": 1.5}),
        (POLICY, "policy (deterministic)", {"color": "tab:blue", "marker": "o", "ms": 3}),
    ]
    if training_episodes:
        curves.insert(0, (EPISODE, "training episodes", {"color": "0.7", "lw": 1.0}))
    columns = 3
    rows = -(-len(metrics) // columns)
    figure, axes = plt.subplots(rows, columns, figsize=(4.6 * columns, 3.2 * rows), squeeze=False)
    for axis, metric in zip(axes.flat, metrics, strict=False):
        for prefix, label, style in curves:
            series = scalars.get(f"{prefix}/{metric}", [])
            if series:
                steps, values = zip(*series, strict=True)
                axis.plot(steps, values, label=label, **style)
        if metric in REFERENCES:
            reference, label = REFERENCES[metric]
            series = scalars.get(f"{NOMINAL}/{reference}", [])
            if series:
                steps, values = zip(*series, strict=True)
                axis.plot(steps, values, color="k", ls=":", lw=1.0, label=label)
                axis.legend(fontsize=7)
        axis.set_title(LABELS.get(metric, metric), fontsize=10)
        axis.set_xlabel("env steps")
        axis.xaxis.set_major_locator(MaxNLocator(6))
        axis.xaxis.set_major_formatter(thousands)
        axis.grid(alpha=0.3)
    for axis in list(axes.flat)[len(metrics) :]:
        axis.axis("off")
    axes.flat[0].legend(fontsize=8)
    figure.suptitle(textwrap.fill(title, width=120), fontsize=11)
    figure.tight_layout()
    figure.savefig(out, dpi=90)
    plt.close(figure)


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="plot.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", type=cli.run_dir_in, help="a run directory of train/ppo.py")
    parser.add_argument(
        "--out",
        type=cli.output_file(".png"),
        help="PNG to write (default RUN_DIR/learning_curves.png)",
    )
    parser.add_argument(
        "--metrics",
        nargs="+",
        default=list(DEFAULT_METRICS),
        help=f"metrics to draw (default: {' '.join(DEFAULT_METRICS)})",
    )
    parser.add_argument(
        "--training-episodes",
        action="store_true",
        help="also draw the mean of the training episodes (stochastic policy, other scale)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        config = config_file.load_config(args.run_dir)
    except (layout.RunDirError, ValueError, OSError) as error:
        parser.error(str(error))
    out = args.out or args.run_dir / "learning_curves.png"
    problem = cli.output_file_problem(out, (".png",))
    if problem is not None:
        parser.error(f"{'argument --out: ' if args.out else ''}{problem}")
    if not (args.run_dir / layout.TB_DIR).is_dir():
        parser.error(
            f"{args.run_dir / layout.TB_DIR} does not exist: the run has no evaluation yet"
        )
    try:
        nominal_dir = args.run_dir / layout.TB_DIR / NOMINAL_RUN
        scalars = evaluation_series(
            read_scalars(args.run_dir / layout.TB_DIR),
            read_scalars(nominal_dir) if nominal_dir.is_dir() else {},
        )
    except Exception as error:  # TensorBoard's reader on damaged event files
        parser.error(f"{args.run_dir / layout.TB_DIR}: the event files cannot be read ({error})")
    known = sorted({tag.split("/", 1)[1] for tag in scalars if tag.startswith(POLICY + "/")})
    if not known:
        parser.error(f"{args.run_dir / layout.TB_DIR} has no evaluation yet")
    unknown = [m for m in args.metrics if m not in known]
    if unknown:
        parser.error(f"--metrics {' '.join(unknown)}: not in the run; known: {', '.join(known)}")
    env = config.env_kwargs
    defaults = TrainConfig().env_kwargs
    task = ", ".join(f"{k} {v}" for k, v in env.items() if v != defaults[k])
    title = f"{args.run_dir.name}: {config.env_id} ({task or 'default keywords'})"
    plot(scalars, args.metrics, title, out, training_episodes=args.training_episodes)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
