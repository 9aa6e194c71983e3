"""The nominal walk's speed envelope (evaluation.envelope, eval/envelope.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tendon_walker_env.evaluation import envelope

ROOT = Path(__file__).resolve().parents[1]


def test_a_walk_in_the_envelope_is_held_and_one_beyond_it_is_not():
    slow, fast = envelope.envelope_rows([30.0], ["default"], [0.6, 1.5], (2_000_000,), 1)
    assert slow["held"] and slow["falls"] == 0
    assert 0.9 <= slow["distance_ratio_min"] <= 1.1
    assert not fast["held"] and fast["distance_ratio_max"] < envelope.MIN_DISTANCE_RATIO
    assert envelope.envelopes([slow, fast]) == {(30.0, "default"): (0.6, 0.6)}
    text = envelope.markdown([slow, fast], "# e")
    assert "| 30 | default | <= 0.60 | 0.60 |" in text  # the grid's lowest speed held


def test_speeds_move_to_another_mass_at_the_same_froude_number():
    (row,) = envelope.envelope_rows([80.0], ["default"], [1.0], (2_000_000,), 1)
    assert row["speed_mps"] == pytest.approx(1.178, abs=1e-3)


def test_an_unknown_walk_is_an_error_listing_the_walks():
    with pytest.raises(ValueError, match="expected one of default, push_off"):
        envelope.envelope_rows([30.0], ["hop"], [0.6], (2_000_000,), 1)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--speeds", "0.05"], "--speeds"),
        (["--masses", "30", "30"], "repeats"),
        (["--walks", "hop"], "--walks"),
    ],
)
def test_bad_flags_exit_2_and_write_nothing(tmp_path, argv, message):
    done = subprocess.run(
        [sys.executable, str(ROOT / "eval" / "envelope.py"), "--out", str(tmp_path / "o"), *argv],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and message in done.stderr
    assert not (tmp_path / "o").exists()
