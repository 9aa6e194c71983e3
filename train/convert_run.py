"""Convert a run directory of the old checkpoint format to this one.

    python train/convert_run.py RUN_DIR --trust-pickles

A checkpoint of the old format keeps its VecNormalize statistics as ``vecnormalize.pkl``, a
pickle, which runs whatever code it carries when loaded; this format keeps them as
``statistics.npz`` (plain arrays), and every loader refuses the old files.  This command
UNPICKLES every ``vecnormalize.pkl`` of RUN_DIR (``best/``, ``final/``,
``checkpoints/step_*``), writes ``statistics.npz`` with the same numbers bit for bit,
updates each ``checkpoint.json``'s hashes and keeps ``model.zip`` as it is.  Convert only a
run you trust: without ``--trust-pickles`` it exits 2 and changes nothing.  Exit 2 also for
a path that is not a run directory or a checkpoint whose files do not match its manifest.
"""

from __future__ import annotations

import argparse
import sys

from tendon_walker_env import cli
from tendon_walker_env.runs import layout
from tendon_walker_env.runs.convert import convert_run, legacy_checkpoints


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(
        prog="convert_run.py",
        description=__doc__.split("\n\n")[0] if __doc__ else None,
        epilog="The conversion unpickles the run's vecnormalize.pkl files: trust the run first.",
    )
    parser.add_argument("run_dir", type=cli.run_dir_in, metavar="RUN_DIR", help="the run directory")
    parser.add_argument(
        "--trust-pickles",
        action="store_true",
        help="allow unpickling the run's vecnormalize.pkl files (they can run code)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    try:
        layout.check_run_dir(args.run_dir)
        old = legacy_checkpoints(args.run_dir)
        if not old:
            print(f"{args.run_dir}: no checkpoint of the old format; nothing to convert")
            return 0
        if not args.trust_pickles:
            print(
                f"convert_run.py: error: converting {args.run_dir} unpickles {len(old)} "
                f"{layout.LEGACY_STATISTICS_FILE} file(s), which runs any code they carry; pass "
                "--trust-pickles if you trust where the run came from",
                file=sys.stderr,
            )
            return 2
        done = convert_run(args.run_dir)
    except layout.RunDirError as err:
        print(f"convert_run.py: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"convert_run.py: error: {err}", file=sys.stderr)
        return 1
    for checkpoint in done:
        print(f"converted {checkpoint}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
