"""Every input a user can type into the CLIs: a bad one exits 2 naming the flag, before any
simulation, without a traceback and without writing anything."""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tendon_walker_env import cli
from tendon_walker_env.analysis import scaling
from tendon_walker_env.sim import native

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = {
    "tune_controller": "eval/tune_controller.py",
    "bench_sweep": "bench/bench_sweep.py",
    "nominal_walk": "eval/nominal_walk.py",
    "tendon_table": "eval/tendon_table.py",
    "filmstrip": "eval/filmstrip.py",
    "speed_tracking": "eval/speed_tracking.py",
    "video": "eval/video.py",
    "robustness": "eval/robustness.py",
    "capture_step": "eval/capture_step.py",
    "energy_cycle": "eval/energy_cycle.py",
    "recovery_curves": "eval/recovery_curves.py",
    "bench_analytic": "bench/bench_analytic.py",
    "bench_controller": "bench/bench_controller.py",
    "bench_env": "bench/bench_env.py",
    "bench_train": "bench/bench_train.py",
    "bench_vec_env": "bench/bench_vec_env.py",
    "bench_main_job": "bench/bench_main_job.py",
}
WRITERS = ("nominal_walk", "tendon_table", "filmstrip", "energy_cycle", "recovery_curves")
"""The CLIs with ``--out``."""
WALKERS = ("nominal_walk", "tendon_table", "filmstrip")
"""The CLIs that walk the MuJoCo walker (and so take the speed flags)."""


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"cli_{name}", ROOT / SCRIPTS[name])
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


MODULES = {name: _load(name) for name in SCRIPTS}


def _main(name: str, argv: list[str], capsys) -> tuple[int, str, str]:
    """Exit status, stderr and stdout of the CLI's ``main(argv)``; any other exception fails."""
    try:
        code = MODULES[name].main(argv)
    except SystemExit as done:
        code = done.code
    captured = capsys.readouterr()
    return code, captured.err, captured.out


def _assert_refused(name, argv, flag, capsys, out: Path | None = None):
    if name in WRITERS and out is not None:
        argv = [*argv, "--out", str(out)]
    code, err, _ = _main(name, argv, capsys)
    assert code == 2, err
    assert flag in err
    assert "Traceback" not in err
    if out is not None:
        assert not out.exists()


# ----------------------------------------------------------------- bad numbers
BAD_NUMBERS = [
    ("nominal_walk", ["--mass", "nan"], "--mass"),
    ("nominal_walk", ["--mass", "600"], "--mass"),
    ("nominal_walk", ["--speed", "nan"], "--speed"),
    ("nominal_walk", ["--speed", "-0.5"], "--speed"),
    ("nominal_walk", ["--accel", "2"], "--accel"),
    ("nominal_walk", ["--noise-scale", "nan"], "--noise-scale"),
    ("nominal_walk", ["--noise-scale", "inf"], "--noise-scale"),
    ("nominal_walk", ["--seed", "-1"], "--seed"),
    ("nominal_walk", ["--steady-cycles", "1.5"], "--steady-cycles"),
    ("tendon_table", ["--mass", "inf"], "--mass"),
    ("tendon_table", ["--speed", "inf"], "--speed"),
    ("filmstrip", ["--speed-min", "nan"], "--speed-min"),
    ("filmstrip", ["--accel", "-inf"], "--accel"),
    ("energy_cycle", ["--speed", "nan"], "--speed"),
    ("energy_cycle", ["--speed", "inf"], "--speed"),
    ("energy_cycle", ["--speed", "3"], "--speed"),  # a run for the 80 kg walker
    ("energy_cycle", ["--mass", "nan"], "--mass"),
    ("energy_cycle", ["--accels", "0.5", "nan"], "--accels"),
    ("recovery_curves", ["--masses", "nan", "30"], "--masses"),
    ("recovery_curves", ["--speeds", "0.7", "inf"], "--speeds"),
    ("bench_controller", ["--mass", "nan"], "--mass"),
    ("bench_controller", ["--mass", "600"], "--mass"),
]


@pytest.mark.parametrize(("name", "argv", "flag"), BAD_NUMBERS)
def test_bad_numbers_exit_2_naming_the_flag(name, argv, flag, capsys, tmp_path):
    _assert_refused(name, argv, flag, capsys, tmp_path / "out")


# ----------------------------------------------------------------- bad sizes
NINE_SPEEDS = ["--speeds", *(f"0.{k}" for k in range(1, 10))]  # x 2 masses x 1001 > 10000
BAD_SIZES = [
    *(("nominal_walk", ["--seconds", s], "--seconds") for s in ("inf", "1e12", "1e-6", "nan")),
    *(("tendon_table", ["--seconds", s], "--seconds") for s in ("inf", "nan", "1")),
    *(("filmstrip", ["--seconds", s], "--seconds") for s in ("nan", "inf", "0.001")),
    ("filmstrip", ["--seconds", "0.2", "--frames", "24"], "--frames"),  # 10 steps, 24 frames
    ("filmstrip", ["--frames", "1"], "--frames"),
    *(("speed_tracking", ["--seconds", s], "--seconds") for s in ("nan", "inf", "10", "1e9")),
    *(("speed_tracking", ["--workers", w], "--workers") for w in ("0", "-1", "1000")),
    ("speed_tracking", ["--seeds", "0"], "--seeds"),
    ("recovery_curves", ["--accel-count", "100000000"], "--accel-count"),
    ("recovery_curves", ["--accel-count", "1"], "--accel-count"),
    ("recovery_curves", [*NINE_SPEEDS, "--accel-count", "1001"], "--accel-count"),
    ("energy_cycle", ["--accels", *(f"0.{k}" for k in range(1, 9))], "--accels"),
    ("bench_analytic", ["--repeats", "0"], "--repeats"),
    *(("bench_analytic", ["--sample", s], "--sample") for s in ("0", "-2", "201")),
    ("bench_controller", ["--repeats", "0"], "--repeats"),
    *(("bench_controller", ["--seconds", s], "--seconds") for s in ("0", "-1", "nan", "1e9")),
    ("bench_env", ["--repeats", "0"], "--repeats"),
    *(("bench_env", ["--steps", s], "--steps") for s in ("0", "2", "1e3", "10000000")),
    *(("bench_train", ["--rounds", r], "--rounds") for r in ("2", "1001", "1.5")),
    ("bench_train", ["--concurrent", "1"], "--concurrent"),
    ("bench_train", ["--normalize", "numpy"], "--normalize"),
    ("bench_train", ["--walker2d-normalize", "fast"], "--walker2d-normalize"),
    ("bench_train", ["--hyperparams", "/nonexistent/ppo.yml"], "--hyperparams"),
    ("bench_train", ["--concurrent", "2"], "--concurrent"),  # needs --baseline walker2d
    ("bench_train", ["--baseline", "walker2d", "--concurrent", "2"], "--concurrent"),  # parallel
    ("bench_train", ["--baseline", "sb3"], "--baseline"),
    *(("bench_vec_env", ["--envs-per-core", n], "--envs-per-core") for n in ("0", "65", "x")),
    ("bench_vec_env", ["--rounds", "0"], "--rounds"),
    ("bench_vec_env", ["--steps", "10"], "--steps"),
    *(("bench_main_job", ["--steps", n], "--steps") for n in ("100", "1e6", "-1")),
]


@pytest.mark.parametrize(("name", "argv", "flag"), BAD_SIZES)
def test_bad_sizes_exit_2_naming_the_flag(name, argv, flag, capsys, tmp_path):
    _assert_refused(name, argv, flag, capsys, tmp_path / "out")


# ----------------------------------------------------------------- bad output paths
def _bad_outputs(tmp_path: Path) -> dict[str, Path]:
    existing = tmp_path / "existing_file"
    existing.write_text("keep me")
    return {
        "existing file": existing,
        "under a file": existing / "out",
        "unwritable directory": Path("/proc"),
        "unwritable location": Path("/proc/tendon-walker-test/out"),
    }


@pytest.mark.parametrize("case", ["existing file", "under a file", "unwritable directory",
                                  "unwritable location"])  # fmt: skip
@pytest.mark.parametrize("name", WRITERS)
def test_bad_output_paths_exit_2_naming_out_and_write_nothing(name, case, capsys, tmp_path):
    out = _bad_outputs(tmp_path)[case]
    before = sorted(p.name for p in tmp_path.iterdir())
    code, err, _ = _main(name, ["--out", str(out)], capsys)
    assert code == 2, err
    assert "--out" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # the probe left nothing
    assert (tmp_path / "existing_file").read_text() == "keep me"
    if case != "unwritable directory":
        assert not out.exists() or out.is_file()


def test_writability_probe_leaves_nothing_behind(tmp_path):
    assert cli.output_dir_problem(tmp_path) is None
    assert cli.output_dir_problem(tmp_path / "new" / "deeper") is None
    assert list(tmp_path.iterdir()) == []


def test_output_directory_removes_only_what_it_created_on_failure(tmp_path):
    with pytest.raises(RuntimeError), cli.output_directory(tmp_path / "new" / "run") as out:
        (out / "half.csv").write_text("1,2")
        raise RuntimeError("disk full")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RuntimeError), cli.output_directory(tmp_path) as out:
        raise RuntimeError("disk full")
    assert tmp_path.is_dir()


# ----------------------------------------------------------------- speed bounds at 0.5 kg
@pytest.mark.parametrize("name", WALKERS)
@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["--speed-max", "1.0"], "--speed-max=1.0"),  # a run for the 0.18 m leg
        (["--speed", "0.97"], "--speed=0.97"),
        (["--speed", "0.5", "--speed-min", "0.6"], "--speed=0.5"),
        (["--speed-min", "0.5", "--speed-max", "0.4"], "--speed-max=0.4"),
    ],
)
def test_speed_bounds_at_half_a_kilogram_are_checked_naming_the_flag(
    name, argv, flag, capsys, tmp_path
):
    _assert_refused(name, ["--mass", "0.5", *argv], flag, capsys, tmp_path / "out")


@pytest.mark.parametrize("name", WALKERS)
def test_default_speed_bounds_follow_the_mass(name):
    parser = MODULES[name].build_parser()
    leg = scaling.leg_length_m(0.5)
    speed, low, high = scaling.default_speeds_mps(leg)
    out = ["--out", "unused"]
    _, gait = cli.walk_configs(parser, parser.parse_args(["--mass", "0.5", *out]))
    assert (gait.speed_min_mps, gait.speed_mps, gait.speed_max_mps) == (low, speed, high)
    _, gait = cli.walk_configs(parser, parser.parse_args(["--mass", "0.5", "--speed", "0.6", *out]))
    assert (gait.speed_min_mps, gait.speed_mps, gait.speed_max_mps) == (low, 0.6, 0.6)
    _, gait = cli.walk_configs(parser, parser.parse_args(["--mass", "30", *out]))
    assert (gait.speed_min_mps, gait.speed_mps, gait.speed_max_mps) == (0.5, 0.8, 1.0)


def test_energy_cycle_default_speed_is_fig4_at_the_same_froude_number():
    args = MODULES["energy_cycle"].parse_args(["--mass", "0.5", "--out", "unused"])
    leg = args.params.leg_length_m
    assert scaling.froude_number(args.speed, leg, 9.81) == pytest.approx(
        scaling.froude_number(1.5, 1.0, 9.81), rel=1e-12
    )
    assert MODULES["energy_cycle"].parse_args(["--out", "unused"]).speed == 1.5


def test_nominal_walk_at_half_a_kilogram_walks_with_the_default_speeds(capsys, tmp_path):
    out = tmp_path / "walk"
    argv = ["--mass", "0.5", "--seconds", "5", "--out", str(out)]
    code, err, summary = _main("nominal_walk", argv, capsys)
    assert code == 0, err
    assert (out / "nominal_walk.csv").stat().st_size > 0
    speed = scaling.default_speeds_mps(scaling.leg_length_m(0.5))[0]
    assert f"speed {speed:g} m/s" in summary and "no fall" in summary


# ----------------------------------------------------------------- duplicates
@pytest.mark.parametrize(
    ("name", "argv", "flag"),
    [
        ("recovery_curves", ["--masses", "30", "30"], "--masses"),
        ("recovery_curves", ["--masses", "0.5", "30", "30.0"], "--masses"),
        ("recovery_curves", ["--speeds", "0.7", "0.7"], "--speeds"),
        ("energy_cycle", ["--accels", "0.71", "0.71"], "--accels"),
    ],
)
def test_repeated_values_are_refused(name, argv, flag, capsys, tmp_path):
    _assert_refused(name, argv, flag, capsys, tmp_path / "out")


# ----------------------------------------------------------------- no compiler
def _no_library():
    raise native.NativeUnavailableError("tendon_walker_env.sim._native is not built")


@pytest.mark.parametrize("name", ["bench_controller", "bench_env"])
def test_benches_without_the_compiled_controller_exit_2_with_the_reason(name, monkeypatch, capsys):
    monkeypatch.setattr(native, "_library", _no_library)
    assert not native.available()
    code, err, _ = _main(name, [], capsys)
    assert code == 2 and "compiled controller" in err and "C compiler" in err
    assert "Traceback" not in err


def test_bench_controller_reports_a_controller_that_fails_to_load_late(monkeypatch, capsys):
    module = MODULES["bench_controller"]

    def bench(*args, **kwargs):
        raise native.NativeUnavailableError("libmujoco has no mj_step")

    monkeypatch.setattr(native, "available", lambda: True)
    monkeypatch.setattr(module, "bench", bench)
    code, err, _ = _main("bench_controller", ["--seconds", "1"], capsys)
    assert code == 2 and "libmujoco has no mj_step" in err


# ----------------------------------------------------------------- the shared pieces
def test_config_errors_name_flags_not_fields():
    flags = cli.WALK_FLAGS
    message = "speed_max_mps=1.0 is outside (0.0, 0.95]; speed_mps too; motor_mass_kg stays"
    assert cli.rename_fields(message, flags) == (
        "--speed-max=1.0 is outside (0.0, 0.95]; --speed too; motor_mass_kg stays"
    )


def test_argument_types_refuse_non_finite_and_out_of_range_values():
    seconds = cli.finite_float(5.0, 600.0)
    assert seconds("5") == 5.0 and seconds("600") == 600.0
    for text in ("nan", "inf", "-inf", "4.99", "600.1", "ten", ""):
        with pytest.raises(argparse.ArgumentTypeError, match=r"in \[5, 600\]"):
            seconds(text)
    count = cli.bounded_int(1, 3)
    assert count("3") == 3
    for text in ("0", "4", "2.0", "1e1"):
        with pytest.raises(argparse.ArgumentTypeError, match=r"in \[1, 3\]"):
            count(text)
    assert math.isclose(cli.finite_float(0, 1, low_inclusive=False)("1e-9"), 1e-9)


def _bounds_rows() -> dict[str, str]:
    """The bounds table of ``docs/cli.md``: script -> its row."""
    rows = {}
    for line in (ROOT / "docs" / "cli.md").read_text().splitlines():
        for script in SCRIPTS.values():
            if line.startswith(f"| `{script}`"):
                rows[script] = line
    return rows


def test_docs_state_every_bound_the_clis_enforce():
    rows = _bounds_rows()
    assert set(rows) == set(SCRIPTS.values())
    for name, script in SCRIPTS.items():
        parser = MODULES[name].build_parser()
        for action in parser._actions:
            allowed = getattr(action.type, "allowed", None)
            if allowed is not None:
                assert f"`{action.option_strings[-1]}` {allowed}" in rows[script], (script, allowed)


def test_a_bad_flag_ends_the_script_without_a_traceback_end_to_end(tmp_path):
    out = tmp_path / "walk"
    done = subprocess.run(
        [sys.executable, str(ROOT / "eval" / "nominal_walk.py"), "--seconds", "inf", "--out", out],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "PYTHONWARNINGS": "error"},
    )
    assert done.returncode == 2
    assert "argument --seconds: inf is not finite" in done.stderr
    assert "Traceback" not in done.stderr and not out.exists()
