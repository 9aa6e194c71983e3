"""Export a trained checkpoint to the hardware controller.

    python policies/export.py --run-dir RUN_DIR [--checkpoint best|final|STEPS] --out DIR

Writes ``DIR/policy.onnx`` (raw observation in, residual in actuator units out, with the
run's VecNormalize statistics, the deterministic actor, the clip to [-1, 1] and the env's
scaling inside), ``DIR/policy.h`` and ``DIR/policy.c`` (the same in dependency-free C),
``DIR/manifest.json`` (layouts, units, timing, controller settings, source, hashes) and,
if the run has one, its held-out table ``DIR/heldout.md``.  Everything is read from
``RUN_DIR`` alone (``tendon_walker_env.export`` documents the files).  A missing or corrupt
run or checkpoint, or an ``--out`` that exists (without ``--overwrite``) or is not an export
directory, exits 2 naming it, with nothing written.
"""

from __future__ import annotations

import argparse
import sys

import torch

from tendon_walker_env import cli
from tendon_walker_env.export import ExportError, export_run, load_export
from tendon_walker_env.runs.layout import RunDirError


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="export.py", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--run-dir", type=cli.run_dir_in, required=True, help="a run directory of train/ppo.py"
    )
    parser.add_argument(
        "--checkpoint",
        type=cli.checkpoint_choice(("best", "final")),
        default="best",
        help="best, final or a step count of checkpoints/ (default %(default)s)",
    )
    parser.add_argument(
        "--out", type=cli.output_dir, required=True, help="the export directory to write"
    )
    parser.add_argument(
        "--overwrite", action="store_true", help="replace an export in --out (other files stay)"
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    try:
        out = export_run(args.run_dir, args.out, args.checkpoint, overwrite=args.overwrite)
        export = load_export(out)
    except (ExportError, RunDirError) as err:
        parser.error(str(err))
    source = export.manifest["source"]
    print(
        f"exported {source['run_dir']} {source['checkpoint']} ({source['steps']:,} steps) to "
        f"{out}: {', '.join(sorted(export.manifest['sha256']))}, manifest.json"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
