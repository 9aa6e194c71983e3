"""Train a residual policy on top of the nominal controller with Stable-Baselines3 PPO.

    python train/ppo.py --accel 0.7                  # good defaults; nothing else needed
    python train/ppo.py --mass 0.5 --seed 1 --run-dir runs/small
    python train/ppo.py --accel 0.7 --env-kwargs recovery_reward_weight=20 ideal_sensors=true
    python train/ppo.py --resume runs/small           # continue: same steps, statistics, curves
    tensorboard --logdir runs/small/tb                # watch it
    python train/plot.py runs/small                   # learning curves, policy vs nominal

Hyperparameters come from --hyperparams (a shipped file by name: ppo, the default, fig5 or
robust or strings; or a YAML path; keyed by env id; the mass picks a mass override and
--variant one of the file's named variants), then these flags.  The run
directory gets the resolved config, the command, the git commit, package versions,
TensorBoard logs, checkpoints with their VecNormalize statistics, best/ and final/ (layout:
tendon_walker_env/runs/layout.py).  Ctrl-C saves a checkpoint and exits (status 130); a
second Ctrl-C quits at once and the run stays loadable.  A bad flag
exits with status 2 before anything is written.
"""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path

from tendon_walker_env import ENV_ID, cli
from tendon_walker_env.config.hyperparameters import (
    DEFAULT_HYPERPARAMETERS,
    load_hyperparameters,
    resolve_train_config,
    shipped_hyperparameters,
)
from tendon_walker_env.config.train import (
    ENV_FLAG_KEYWORDS,
    MASS_KEYWORD,
    VEC_ENVS,
    EnvConfig,
    TrainConfig,
    env_kwargs_from_strings,
)
from tendon_walker_env.runs import config_file
from tendon_walker_env.training.trainer import train

TASK_FLAGS = {
    "accel": ("m/s^2", "average acceleration of the target-speed ramps"),
    "speed": ("m/s", "initial target speed"),
    "speed_min": ("m/s", "lowest target speed"),
    "speed_max": ("m/s", "highest target speed"),
    "mass": ("kg", "total mass of the walker (speeds not given follow it by dynamic similarity)"),
}
"""Flags that set an env keyword (``ENV_FLAG_KEYWORDS`` names it): unit and meaning."""

TRAIN_FLAGS = (
    "total_timesteps",
    "n_envs",
    "vec_env",
    "seed",
    "device",
    "torch_threads",
    "checkpoint_every_steps",
    "eval_every_steps",
    "eval_episodes",
)
"""Flags that set a TrainConfig field of the same name."""

ALLOWED_WITH_RESUME = ("total_timesteps",)


def _int_at_least(low: int, high: int = 10**12):
    """An argparse type: an integer in [``low``, ``high``] (underscores allowed: 1_000_000)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{cli.bounded_text(repr(text))} is not an integer"
            ) from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{value} is not allowed; it must be at least {low}")
        if value > high:
            raise argparse.ArgumentTypeError(
                f"{cli.bounded_text(text, 40)} is not allowed; it must be at most {high:,}"
            )
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


positive_int, non_negative_int = _int_at_least(1), _int_at_least(0)


def _file_defaults() -> dict:
    """The default hyperparameter file's values at the env's default mass (for --help)."""
    try:
        entry = load_hyperparameters(
            DEFAULT_HYPERPARAMETERS, ENV_ID, EnvConfig().keywords()[MASS_KEYWORD]
        )
    except ValueError:
        entry = {}
    return {**TrainConfig().to_dict(), **entry}


def build_parser() -> argparse.ArgumentParser:
    env = EnvConfig().keywords()
    file = _file_defaults()
    source = f"from {DEFAULT_HYPERPARAMETERS}"
    parser = cli.ArgumentParser(
        prog="ppo.py",
        description=__doc__.split("\n\n")[0],
        epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )

    task = parser.add_argument_group("task: env keywords (default: the env's, or the file's)")
    for flag, (unit, meaning) in TASK_FLAGS.items():
        default = env[ENV_FLAG_KEYWORDS[flag]]
        task.add_argument(
            "--" + flag.replace("_", "-"),
            type=float,
            help=f"{meaning} [{unit}] (default {default})",
        )
    task.add_argument(
        "--env-kwargs",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="any other env keyword, typed by the env's config: true/false, numbers, none, "
        "comma-separated tuples (see help(tendon_walker_env.envs.tendon_walker.TendonWalkerEnv))",
    )

    run = parser.add_argument_group(f"training (default: {source})")
    run.add_argument(
        "--total-timesteps",
        type=positive_int,
        metavar="N",
        help=f"env steps of the whole run [steps] (default {file['total_timesteps']:,})",
    )
    run.add_argument(
        "--n-envs",
        type=positive_int,
        metavar="N",
        help=f"envs stepped together (default {file['n_envs']})",
    )
    run.add_argument(
        "--vec-env",
        choices=VEC_ENVS,
        help="the suite's own VecEnv split over one process per core (parallel), all in "
        "this process (inline), these envs through SB3's DummyVecEnv (dummy), or one "
        f"process each (subproc); the same values from each (default {file['vec_env']})",
    )
    run.add_argument(
        "--seed",
        type=non_negative_int,
        metavar="N",
        help=f"seed of policy and envs (default {file['seed']})",
    )
    run.add_argument(
        "--device", help=f"torch device: cpu, cuda, cuda:N, auto (default {file['device']})"
    )
    run.add_argument(
        "--torch-threads",
        type=positive_int,
        metavar="N",
        help=f"torch threads in this process (default {file['torch_threads']})",
    )
    run.add_argument(
        "--checkpoint-every-steps",
        type=positive_int,
        metavar="N",
        help=f"checkpoint period [steps] (default {file['checkpoint_every_steps']:,})",
    )
    run.add_argument(
        "--eval-every-steps",
        type=positive_int,
        metavar="N",
        help=f"evaluation period [steps] (default {file['eval_every_steps']:,})",
    )
    run.add_argument(
        "--eval-episodes",
        type=positive_int,
        metavar="N",
        help=f"evaluation episodes (seeds) (default {file['eval_episodes']})",
    )
    run.add_argument(
        "--hyperparams",
        default=DEFAULT_HYPERPARAMETERS,
        metavar="NAME|FILE",
        help="hyperparameters keyed by env id: a shipped file by name "
        f"({', '.join(shipped_hyperparameters())}) or a YAML path (default "
        f"{DEFAULT_HYPERPARAMETERS})",
    )
    run.add_argument(
        "--variant",
        metavar="NAME",
        help="one of the --hyperparams file's named variants (strings: a string design)",
    )

    out = parser.add_argument_group("run directory")
    out.add_argument(
        "--run-dir",
        type=cli.output_dir,
        help="where the run goes (default runs/ppo/<env>_<mass>kg_accel<a>_seed<s>_<time>)",
    )
    out.add_argument(
        "--resume",
        type=cli.run_dir_in,
        metavar="RUN_DIR",
        help="continue this run with its own config (only --total-timesteps may be given)",
    )
    out.add_argument("--overwrite", action="store_true", help="replace an existing run directory")
    out.add_argument(
        "--progress-bar",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="show a progress bar with the time left (default on)",
    )
    return parser


def resolve(args: argparse.Namespace) -> tuple[TrainConfig, Path, bool]:
    """(config, run directory, resume?) from the flags; ValueError naming a bad flag."""
    given = [name for name in (*ENV_FLAG_KEYWORDS, *TRAIN_FLAGS) if getattr(args, name) is not None]
    if args.resume is not None:
        extra = [n for n in given if n not in ALLOWED_WITH_RESUME]
        extra += ["env_kwargs"] if args.env_kwargs else []
        extra += ["run_dir"] if args.run_dir is not None else []
        extra += ["overwrite"] if args.overwrite else []
        extra += ["hyperparams"] if args.hyperparams != DEFAULT_HYPERPARAMETERS else []
        extra += ["variant"] if args.variant is not None else []
        if extra:
            flags = ", ".join("--" + name.replace("_", "-") for name in extra)
            raise ValueError(
                f"--resume continues the run with its own config; {flags} cannot be given"
            )
        config = config_file.load_config(args.resume)
        if args.total_timesteps is not None:
            config = config.replace(total_timesteps=args.total_timesteps)
        return config, args.resume, True

    env_kwargs = env_kwargs_from_strings(cli.key_value_pairs(args.env_kwargs))
    for flag, keyword in ENV_FLAG_KEYWORDS.items():
        value = getattr(args, flag)
        if value is None:
            continue
        if keyword in env_kwargs:
            raise ValueError(
                f"--{flag.replace('_', '-')} and --env-kwargs {keyword}=... both set {keyword}"
            )
        env_kwargs[keyword] = value
    overrides = {
        name: getattr(args, name) for name in TRAIN_FLAGS if getattr(args, name) is not None
    }
    config = resolve_train_config(
        args.hyperparams,
        env_id=ENV_ID,
        env_kwargs=env_kwargs,
        overrides=overrides,
        variant=args.variant,
    )
    run_dir = args.run_dir if args.run_dir is not None else default_run_dir(config)
    return config, run_dir, False


def default_run_dir(config: TrainConfig) -> Path:
    env = config.env_kwargs
    mass, accel = env[ENV_FLAG_KEYWORDS["mass"]], env[ENV_FLAG_KEYWORDS["accel"]]
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return (
        Path("runs")
        / "ppo"
        / f"{config.env_id}_{mass:g}kg_accel{accel:g}_seed{config.seed}_{stamp}"
    )


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        config, run_dir, resume = resolve(args)
    except ValueError as err:
        parser.error(str(err))  # exits with status 2

    try:
        summary = train(
            config,
            run_dir,
            resume=resume,
            overwrite=args.overwrite,
            command=["python", str(Path(__file__).resolve()), *argv],
            progress_bar=args.progress_bar,
        )
    except ValueError as err:  # found before anything was written
        print(f"ppo.py: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ppo.py: interrupted; {run_dir} keeps its last complete checkpoint", file=sys.stderr)
        return 130
    except OSError as err:  # e.g. a full disk: layout.RunDirWriteError, one line
        line = str(err).splitlines()[0] if str(err) else repr(err)
        print(f"ppo.py: error: {line}", file=sys.stderr)
        return 1

    if summary.session_steps == 0 and summary.status == "finished":
        print(
            f"nothing to do: the run already has {summary.steps:,} steps (--total-timesteps "
            f"{config.total_timesteps:,}); pass a larger --total-timesteps to continue it"
        )
    print(summary.line())
    return 0 if summary.status == "finished" else 130


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:  # a second Ctrl-C after training had returned
        sys.exit(130)
