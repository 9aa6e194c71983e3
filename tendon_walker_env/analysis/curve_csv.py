"""The CSV files of curve rows: the analytic rows with :data:`curves.CSV_COLUMNS`
(:func:`write_csv`, :func:`read_csv`) and the MuJoCo cycle rows with
:data:`curve_bins.MUJOCO_COLUMNS` (:func:`write_mujoco_csv`, :func:`read_mujoco_csv`),
floats at full precision, read back with their types: text, ``valid`` a bool, seeds and
cycles ints, every other column a float.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

from tendon_walker_env.analysis.curve_bins import MUJOCO_COLUMNS
from tendon_walker_env.analysis.curves import CSV_COLUMNS

_TEXT_COLUMNS = ("source", "status", "run")
_INT_COLUMNS = ("seed", "cycle")


def _write_rows(rows: Sequence[dict[str, object]], path: Path, columns: Sequence[str]) -> None:
    with Path(path).open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns))
        writer.writeheader()
        for row in rows:
            writer.writerow({key: row[key] for key in columns})


def _read_rows(path: Path) -> list[dict[str, object]]:
    """CSV rows with their types restored: text, ``valid`` a bool, seeds and cycles ints,
    every other column a float."""
    rows = []
    with Path(path).open(newline="") as handle:
        for raw in csv.DictReader(handle):
            row: dict[str, object] = {}
            for key, value in raw.items():
                if key in _TEXT_COLUMNS:
                    row[key] = value
                elif key == "valid":
                    row[key] = value == "True"
                elif key in _INT_COLUMNS:
                    row[key] = int(value)
                else:
                    row[key] = float(value)
            rows.append(row)
    return rows


def write_csv(rows: Sequence[dict[str, object]], path: Path) -> None:
    """Write rows with :data:`curves.CSV_COLUMNS` (floats with full precision)."""
    _write_rows(rows, path, CSV_COLUMNS)


def read_csv(path: Path) -> list[dict[str, object]]:
    """Read rows written by :func:`write_csv`, with numbers and booleans restored."""
    return _read_rows(path)


def write_mujoco_csv(rows: Sequence[dict[str, object]], path: Path) -> None:
    """Write MuJoCo cycle rows with :data:`curve_bins.MUJOCO_COLUMNS`."""
    _write_rows(rows, path, MUJOCO_COLUMNS)


def read_mujoco_csv(path: Path) -> list[dict[str, object]]:
    """Rows written by :func:`write_mujoco_csv`, numbers and booleans restored."""
    return _read_rows(path)
