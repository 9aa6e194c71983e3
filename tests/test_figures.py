"""The Fig. 4 and Fig. 5 scripts, run as a user runs them."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tendon_walker_env.analysis import curve_csv, energetics

ROOT = Path(__file__).resolve().parents[1]


def _run(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "eval" / script), *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_recovery_curves_writes_the_table_and_figures(tmp_path):
    out = tmp_path / "fig5"
    done = _run(
        "recovery_curves.py", "--out", str(out), "--speeds", "0.7", "0.9", "--accel-count", "7"
    )
    assert done.returncode == 0, done.stderr
    assert "wrote" in done.stdout.splitlines()[-1]
    with (out / "recovery_curves.csv").open() as handle:
        header = next(csv.reader(handle))
    for column in (
        "source",
        "mass_kg",
        "speed_mps",
        "accel_mps2",
        "recovery_ratio",
        "recovery_ratio_cavagna",
        "cost_of_transport",
        "valid",
    ):
        assert column in header
    rows = curve_csv.read_csv(out / "recovery_curves.csv")
    assert len(rows) == 2 * 2 * 7
    assert {r["mass_kg"] for r in rows} == {0.5, 30.0}
    valid = [r for r in rows if r["valid"]]
    invalid = [r for r in rows if not r["valid"]]
    assert valid and all(0.0 < r["recovery_ratio"] <= 1.0 for r in valid)
    assert all(abs(r["accel_achieved_mps2"] - r["accel_mps2"]) < 1e-3 for r in valid)
    assert all(np.isnan(r["recovery_ratio"]) and r["status"] != "ok" for r in invalid)
    for name in ("recovery_curves.png", "recovery_curves_cavagna.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "(i)" in (out / "claims.md").read_text()


def test_energy_cycle_summary_is_computed_from_exactly_the_written_samples(tmp_path):
    done = _run("energy_cycle.py", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    samples = np.genfromtxt(tmp_path / "energy_cycle.csv", delimiter=",", names=True)
    summary = np.genfromtxt(tmp_path / "energy_cycle_summary.csv", delimiter=",", names=True)
    assert sorted(summary["accel_mps2"]) == [-0.71, 0.71]
    for row in summary:
        cycle = samples[samples["accel_mps2"] == row["accel_mps2"]]
        assert cycle.size > 100 and np.all(np.diff(cycle["t_s"]) > 0)
        rr = energetics.recovery_ratio(cycle["e_kv_j"], cycle["e_kf_j"], cycle["e_p_j"])
        rc = energetics.recovery_ratio_cavagna(cycle["e_kv_j"], cycle["e_kf_j"], cycle["e_p_j"])
        assert row["recovery_ratio"] == pytest.approx(rr.recovery_ratio, rel=1e-9)
        assert row["recovery_ratio_cavagna"] == pytest.approx(rc.recovery_ratio, rel=1e-9)
        # Fig. 4's cycle: the forward kinetic energy ends up where a_aver takes it.
        assert np.sign(cycle["e_kf_j"][-1] - cycle["e_kf_j"][0]) == np.sign(row["accel_mps2"])
    assert (tmp_path / "energy_cycle.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("script", "args", "message"),
    [
        ("recovery_curves.py", ["--accel-count", "1"], "argument --accel-count"),
        ("recovery_curves.py", ["--masses", "-1", "30"], "argument --masses"),
        ("recovery_curves.py", ["--source", "bogus"], "invalid choice"),
        ("energy_cycle.py", ["--accels", "2.0"], "argument --accels"),
        ("energy_cycle.py", ["--mass", "0"], "argument --mass"),
    ],
)
def test_bad_flags_fail_cleanly_and_write_nothing(tmp_path, script, args, message):
    out = tmp_path / "out"
    done = _run(script, "--out", str(out), *args)
    assert done.returncode == 2
    assert message in done.stderr
    assert not out.exists()


def test_filmstrip_renders_the_walk_headless(tmp_path):
    done = _run("filmstrip.py", "--out", str(tmp_path), "--seconds", "0.4", "--frames", "2")
    assert done.returncode == 0, done.stderr
    png = tmp_path / "filmstrip.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5_000
