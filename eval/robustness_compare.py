"""Robustness curves of several controllers in one figure and table, from the episodes of
robustness evaluations that walked the same perturbations on the same held-out seeds.

    python eval/robustness_compare.py --source LABEL=DIR[:CONTROLLER] [--source ...] --out DIR
        [--families F ...]

Each ``--source`` takes the episodes of one controller (``policy``, the default, or
``nominal``) from ``DIR/robustness_episodes.csv`` of ``eval/robustness.py`` and names them
``LABEL``; two to six sources, in the order given.  ``--families`` (default: every family
all sources walked) picks the panels.  Every source must have walked the same magnitudes
of each family on the same seeds: the comparison is one perturbation and one seed at a time.
Writes ``DIR/robustness.md`` (the largest magnitude each controller survives on every seed,
then survival, cost of transport and speed error per magnitude), ``DIR/robustness.csv``,
``DIR/robustness_episodes.csv`` and ``DIR/robustness.png``.  A bad flag or source exits 2
naming it, before anything is written.
"""

from __future__ import annotations

import argparse
import re
import shlex
import sys
from pathlib import Path

from tendon_walker_env import cli
from tendon_walker_env.evaluation import robustness

SOURCE = re.compile(r"^(?P<label>[^=:]+)=(?P<dir>[^:]+)(?::(?P<controller>\w+))?$")
MAX_SOURCES = 6


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="robustness_compare.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--source",
        action="append",
        required=True,
        metavar="LABEL=DIR[:CONTROLLER]",
        help="a controller's episodes: LABEL=DIR (its policy) or LABEL=DIR:nominal, DIR an "
        f"output of eval/robustness.py; 2 to {MAX_SOURCES}",
    )
    parser.add_argument("--out", type=cli.output_dir, required=True, help="output directory")
    parser.add_argument(
        "--families",
        nargs="+",
        choices=list(robustness.families()),
        default=None,
        metavar="FAMILY",
        help="the panels, of the families every source walked (default all of those)",
    )
    return parser


def _source(parser: argparse.ArgumentParser, text: str) -> tuple[str, list[dict]]:
    """(label, the controller's episode rows relabelled) of one ``--source``."""
    match = SOURCE.match(text)
    if match is None:
        parser.error(f"argument --source: {text!r} is not LABEL=DIR or LABEL=DIR:CONTROLLER")
    label, folder = match["label"].strip(), Path(match["dir"])
    controller = match["controller"] or "policy"
    if controller not in robustness.CONTROLLERS:
        parser.error(
            f"argument --source: controller {controller!r} in {text!r} is not one of "
            f"{', '.join(robustness.CONTROLLERS)}"
        )
    try:
        rows = robustness.read_episodes(folder / "robustness_episodes.csv")
    except ValueError as error:
        parser.error(f"argument --source: {error}")
    mine = [{**r, "controller": label} for r in rows if r["controller"] == controller]
    if not mine:
        parser.error(f"argument --source: {folder} has no {controller} episodes")
    return label, mine


def parse_args(argv: list[str] | None = None):
    """The flags, the labels in order and the episode rows; bad input exits 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not 2 <= len(args.source) <= MAX_SOURCES:
        parser.error(f"argument --source: give 2 to {MAX_SOURCES} sources, not {len(args.source)}")
    labels, episodes, walked = [], [], []
    for text in args.source:
        label, rows = _source(parser, text)
        if label in labels:
            parser.error(f"argument --source: label {label!r} given twice")
        labels.append(label)
        episodes.extend(rows)
        walked.append({(r["family"], r["magnitude"], r["seed"]) for r in rows})
    families = {f for f, _, _ in walked[0]}
    for keys in walked[1:]:
        families &= {f for f, _, _ in keys}
    if args.families is None:
        args.families = [f for f in robustness.families() if f in families]
    missing = [f for f in args.families if f not in families]
    if missing or not args.families:
        parser.error(
            f"argument --families: {', '.join(missing) or 'none'} not walked by every source"
        )
    for family in args.families:
        first = {k for k in walked[0] if k[0] == family}
        for label, keys in zip(labels[1:], walked[1:], strict=True):
            if {k for k in keys if k[0] == family} != first:
                parser.error(
                    f"argument --source: {label} walked other magnitudes or seeds of {family} "
                    f"than {labels[0]}; run eval/robustness.py with the same --seeds and sweep"
                )
    episodes = [r for r in episodes if r["family"] in args.families]
    return args, labels, episodes


def main(argv: list[str] | None = None) -> int:
    args, labels, episodes = parse_args(argv)
    seeds = len({r["seed"] for r in episodes})
    summary = robustness.summarise(episodes)
    command = shlex.join(sys.argv[1:] if argv is None else argv)
    header = (
        f"Robustness of {', '.join(f'`{x}`' for x in labels)}, one perturbation at a time, on "
        f"{seeds} held-out seeds, from the episodes of `eval/robustness.py`. Command: "
        f"`python eval/robustness_compare.py {command}`."
    )
    text = robustness.markdown(summary, args.families, header, labels)
    with cli.output_directory(args.out) as out:
        robustness.write_csv(summary, robustness.SUMMARY_COLUMNS, out / "robustness.csv")
        columns = ("family", "magnitude", "controller", "seed", *robustness.EPISODE_COLUMNS)
        robustness.write_csv(episodes, columns, out / "robustness_episodes.csv")
        (out / "robustness.md").write_text(text)
        title = f"{' vs '.join(labels)}, {seeds} held-out seeds"
        robustness.plot(summary, args.families, out / "robustness.png", title, labels)
    print(text, end="")
    print(f"[robustness_compare] wrote {args.out}/robustness.md/.csv/_episodes.csv/.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
