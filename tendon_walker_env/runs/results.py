"""What a training records of its results: ``evaluations.csv``, one row per periodic
evaluation (steps, ``policy_*`` and ``nominal_*`` means), and ``summary.json``, the last
session's summary (status, steps, wall time, fps, best), each written atomically.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from tendon_walker_env.runs.files import atomic_write_text
from tendon_walker_env.runs.layout import EVALUATIONS_FILE, SUMMARY_FILE, RunDirError


def read_evaluations(run_dir: Path) -> list[dict[str, str]]:
    """The rows of ``evaluations.csv`` (empty if none yet)."""
    import csv

    path = Path(run_dir) / EVALUATIONS_FILE
    if not path.exists():
        return []
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            return list(csv.DictReader(handle))
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise RunDirError(f"{path} cannot be read: {err}") from None


def write_evaluations(run_dir: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    import csv
    import io

    columns = list(dict.fromkeys(key for row in rows for key in row))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(Path(run_dir) / EVALUATIONS_FILE, buffer.getvalue())


def write_summary(run_dir: Path, summary: Mapping[str, Any]) -> None:
    atomic_write_text(Path(run_dir) / SUMMARY_FILE, json.dumps(summary, indent=2) + "\n")
