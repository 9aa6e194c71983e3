"""The controller-side runtime is total: the C function's finiteness check survives
``-ffast-math``, both residual backends refuse the same observations with the same error,
sensor readings outside physical bounds are refused before any state changes (and within
them every command is finite), and a manifest whose env keywords do not build is one
error naming the entry.

Run on the shipped export ``policies/accel0.7_30kg`` and its source run.
"""

import ctypes
import json
import shutil
import subprocess
from pathlib import Path

import mujoco
import numpy as np
import pytest

from tendon_walker_env import export as ex
from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv
from tendon_walker_env.runs import checkpoints, config_file
from tendon_walker_env.sim import model as walker_model
from tendon_walker_env.sim.simulation import initial_state

ROOT = Path(__file__).resolve().parents[1]
BENCHMARK_RUN = ROOT / "docs" / "runs" / "bench_accel0.7_seed0"
SHIPPED = ROOT / "policies" / "accel0.7_30kg"
TOLERANCE = 1e-5
"""Parity bound in action units (as tests/test_export.py)."""
NEEDS_CC = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler `cc` on PATH")


@pytest.fixture(scope="module")
def shipped() -> ex.Export:
    return ex.load_export(SHIPPED)


@pytest.fixture(scope="module")
def walk_observations(shipped) -> np.ndarray:
    """Observations of a 2 s closed-loop walk of the shipped export (in bounds)."""
    runtime = ex.ControllerRuntime(shipped)
    walk = ex.run_closed_loop(runtime, 0, 1000)
    runtime.close()
    return walk.observations


def _bounds(export: ex.Export) -> tuple[np.ndarray, np.ndarray]:
    check = ex.ObservationCheck(export)
    return check.low, check.high


# --------------------------------------------------------------------------- the C check
@pytest.fixture(scope="module")
def bounded_sources(shipped, tmp_path_factory) -> Path:
    """policy.c / policy.h of the shipped checkpoint generated with the observation bounds."""
    checkpoint = checkpoints.load_checkpoint(checkpoints.checkpoint_path(BENCHMARK_RUN, "best"))
    env = TendonWalkerEnv(**config_file.load_config(BENCHMARK_RUN).env_kwargs)
    arrays = ex.policy_arrays(
        checkpoint.model.policy, checkpoint.statistics, env.residual_per_action
    )
    bounds = (env.observation_space.low, env.observation_space.high)
    env.close()
    np.testing.assert_array_equal(bounds[0], _bounds(shipped)[0])  # the manifest's
    header, body = ex.c_sources(arrays, "the shipped checkpoint", bounds=bounds)
    out = tmp_path_factory.mktemp("bounded")
    (out / ex.C_HEADER_FILE).write_text(header)
    (out / ex.C_SOURCE_FILE).write_text(body)
    assert "isfinite(" not in body.replace("isfinite()", "")  # only named in comments
    assert "0x7FF" in body and "0x7FF" in header and "-ffast-math" in header
    return out


def _compile(source_dir: Path, flags: list[str], out: Path):
    library = out / f"lib{'_'.join(f.strip('-') for f in flags) or 'plain'}.so"
    command = [
        "cc", "-std=c99", "-fPIC", "-shared", *flags,
        "-Wall", "-Wextra", "-pedantic", "-Wconversion", "-Werror",
        str(source_dir / ex.C_SOURCE_FILE), "-o", str(library), "-lm",
    ]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    infer = ctypes.CDLL(str(library)).tw_policy_infer
    infer.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    infer.restype = ctypes.c_int

    def call(obs: np.ndarray) -> tuple[int, np.ndarray]:
        obs = np.ascontiguousarray(obs, dtype=np.float64)
        residual = np.full(10, -7.0)
        return infer(obs.ctypes.data, residual.ctypes.data), residual

    return call


@NEEDS_CC
@pytest.mark.parametrize("flags", [["-O2"], ["-O2", "-ffast-math"]], ids=["O2", "fast-math"])
@pytest.mark.parametrize("bounded", [False, True], ids=["shipped", "with-bounds"])
def test_the_c_check_survives_fast_math(
    shipped, bounded_sources, walk_observations, tmp_path, flags, bounded
):
    """NaN, +inf and -inf in any element are refused (1 + index), also under -ffast-math
    (which lets a compiler drop isfinite()); finite values give onnxruntime's residual; with
    the bounds, out-of-bounds elements are refused as -(1 + index)."""
    call = _compile(bounded_sources if bounded else shipped.path, flags, tmp_path)
    base = walk_observations[50]
    low, high = _bounds(shipped)
    for i in range(shipped.observation_size):
        for value in (np.nan, np.inf, -np.inf):
            obs = base.copy()
            obs[i] = value
            code, residual = call(obs)
            assert code == 1 + i, (i, value, code)
            assert (residual == -7.0).all()  # not written
        if bounded:
            for value in (high[i] + 1.0, low[i] - 1.0, 1e200):
                obs = base.copy()
                obs[i] = value
                assert call(obs)[0] == -(1 + i), (i, value)
            obs = base.copy()
            obs[i] = high[i]
            assert call(obs)[0] == 0  # the bounds themselves are allowed
    obs = base.copy()
    obs[3], obs[9] = 1e200 if bounded else 0.0, np.nan
    assert call(obs)[0] == (-4 if bounded else 10)  # the first refused element, in order
    expected, _ = ex.OnnxResidual(shipped).run(walk_observations)
    residuals = []
    for obs in walk_observations:
        code, residual = call(obs)
        assert code == 0
        residuals.append(residual)
    rpa = shipped.residual_per_action
    assert (np.abs(np.array(residuals) - expected) <= TOLERANCE * rpa).all()
    if flags == ["-O2"]:  # the build CResidual makes, bit for bit
        c = ex.CResidual(shipped)
        np.testing.assert_array_equal(np.array(residuals), [c(o).copy() for o in walk_observations])


# --------------------------------------------------------------------------- the shared refusal
def _residual(backend: str, export: ex.Export):
    return ex.OnnxResidual(export) if backend == "onnx" else ex.CResidual(export)


BACKENDS = ["onnx", pytest.param("c", marks=NEEDS_CC)]
REFUSED = {
    "nan": lambda low, high: np.nan,
    "+inf": lambda low, high: np.inf,
    "-inf": lambda low, high: -np.inf,
    "above": lambda low, high: high + 1e-9 * max(1.0, abs(high)),
    "below": lambda low, high: low - 1.0,
    "1e200": lambda low, high: 1e200,
}


def _message(backend, export, obs) -> str:
    with pytest.raises(ex.ObservationError) as raised:
        _residual(backend, export)(obs)
    return str(raised.value)


@pytest.mark.parametrize("index", [0, 6, 15, 33, 46])
@pytest.mark.parametrize("kind", list(REFUSED))
def test_both_backends_refuse_the_same_observations_with_the_same_error(
    shipped, walk_observations, kind, index
):
    low, high = _bounds(shipped)
    obs = walk_observations[10].copy()
    obs[index] = REFUSED[kind](low[index], high[index])
    block = next(b for b in shipped.manifest["observation"] if b["start"] <= index < b["stop"])
    messages = {
        backend: _message(backend, shipped, obs)
        for backend in ("onnx", "c")
        if backend == "onnx" or shutil.which("cc")
    }
    assert len(set(messages.values())) == 1, messages
    message = messages["onnx"]
    k = index - block["start"]
    assert message.startswith(
        f"observation element {index} ({block['name']}[{k}], {block['mjcf'][k]}) is "
    ), message
    assert f"allowed: a finite number in [{float(low[index])!r}, {float(high[index])!r}]" in message
    # The batch entry point refuses the same element with the same message.
    batch = np.array([walk_observations[0], obs])
    with pytest.raises(ex.ObservationError) as raised:
        ex.OnnxResidual(shipped).run(batch)
    assert str(raised.value) == message


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_backends_accept_the_bounds_and_refuse_wrong_shapes(
    shipped, walk_observations, backend
):
    residual = _residual(backend, shipped)
    low, high = _bounds(shipped)
    for edge in (low, high):
        assert np.isfinite(residual(edge)).all()
    with pytest.raises(ex.ObservationError, match=r"shape \(47,\); got \(46,\)"):
        residual(walk_observations[0][:46])


@NEEDS_CC
def test_the_c_return_codes_map_to_the_shared_error(
    shipped, bounded_sources, walk_observations, tmp_path, monkeypatch
):
    """With the Python check out of the way, the C function's own refusals (1 + i, and
    -(1 + i) with the bounds) give the same error."""
    copy = tmp_path / "bounded_export"
    shutil.copytree(shipped.path, copy)
    shutil.copyfile(bounded_sources / ex.C_SOURCE_FILE, copy / ex.C_SOURCE_FILE)
    shutil.copyfile(bounded_sources / ex.C_HEADER_FILE, copy / ex.C_HEADER_FILE)
    bounded = ex.Export(copy, shipped.manifest)
    obs_nan, obs_out = walk_observations[5].copy(), walk_observations[5].copy()
    obs_nan[7], obs_out[20] = np.nan, 5.0
    expected = {
        "nan": _message("onnx", shipped, obs_nan),
        "out": _message("onnx", shipped, obs_out),
    }
    monkeypatch.setattr(ex.ObservationCheck, "__call__", lambda self, observations: None)
    c = ex.CResidual(bounded)
    for key, obs in (("nan", obs_nan), ("out", obs_out)):
        with pytest.raises(ex.ObservationError) as raised:
            c(obs)
        assert str(raised.value) == expected[key]


# --------------------------------------------------------------------------- sensor readings
@pytest.fixture(scope="module")
def runtime_and_readings(shipped):
    """A runtime and the readings and launch velocities of a walk 30 ticks in."""
    runtime = ex.ControllerRuntime(shipped)
    env = runtime.env
    model = walker_model.build_model(env.walker_config)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    initial_state(model, data, env.walker_config, env.gait_config, rng, 1.0)
    runtime.reset(data.sensordata, data.qvel, rng)
    for _ in range(30):
        data.ctrl[:] = runtime.tick(data.sensordata)
        for _ in range(env.physics_substeps):
            mujoco.mj_step(model, data)
    yield runtime, data.sensordata.copy(), data.qvel.copy()
    runtime.close()


def _commands(runtime, readings, qvel, sequence) -> np.ndarray:
    runtime.reset(readings, qvel, np.random.default_rng(1))
    return np.array([runtime.tick(r).copy() for r in sequence])


N_SENSORDATA = 16
ABSURD = {"1e200": 1e200, "-1e200": -1e200, "1e-300": 1e-300, "nan": np.nan, "inf": np.inf}


@pytest.mark.parametrize("value", list(ABSURD))
@pytest.mark.parametrize("element", range(N_SENSORDATA))
def test_an_absurd_reading_is_refused_by_name_or_gives_a_finite_command(
    runtime_and_readings, element, value
):
    """Each sensordata element set to 1e200, -1e200, 1e-300, NaN or inf: the tick raises
    naming the sensor and leaves the runtime as it was, or every command is finite (the
    reading held for 30 ticks, three policy steps, and then 30 normal ticks)."""
    runtime, readings, qvel = runtime_and_readings
    assert runtime.sensordata_size == N_SENSORDATA
    bad = readings.copy()
    bad[element] = ABSURD[value]
    normal = _commands(runtime, readings, qvel, [readings] * 30)
    runtime.reset(readings, qvel, np.random.default_rng(1))
    try:
        runtime.tick(bad)
    except ValueError as err:
        name = runtime.sensor_bounds.names[element].split(",")[0]
        assert str(err).startswith(f"sensordata[{element}] ({name}, "), err
        assert "allowed: a finite number" in str(err)
        assert len(str(err).splitlines()) == 1
        assert value != "1e-300"  # a tiny reading is within every sensor's bounds
        # Refused before any state changed: the walk goes on as if the tick had not come.
        after = np.array([runtime.tick(readings).copy() for _ in range(30)])
        np.testing.assert_array_equal(after, normal)
        return
    assert element >= 12 or value == "1e-300"  # touch sensors: any force >= 0
    commands = _commands(runtime, readings, qvel, [bad] * 30 + [readings] * 30)
    assert np.isfinite(commands).all()
    assert np.isfinite(runtime.observation).all()


@pytest.mark.parametrize("edge", ["low", "high"])
@pytest.mark.parametrize("element", range(N_SENSORDATA))
def test_every_reading_within_its_bounds_gives_a_finite_command(
    runtime_and_readings, element, edge
):
    runtime, readings, qvel = runtime_and_readings
    bounds = runtime.sensor_bounds
    bad = readings.copy()
    bad[element] = bounds.low[element] if edge == "low" else bounds.high[element]
    for sequence in ([bad] * 30 + [readings] * 30, [bad] + [readings] * 59):
        commands = _commands(runtime, readings, qvel, sequence)
        assert np.isfinite(commands).all(), (element, edge)
        assert np.isfinite(runtime.observation).all()


def test_absurd_launch_velocities_are_refused_by_dof(runtime_and_readings):
    runtime, readings, qvel = runtime_and_readings
    for dof in range(qvel.shape[0]):
        for value in (1e200, np.nan, -np.inf):
            bad = qvel.copy()
            bad[dof] = value
            with pytest.raises(ValueError, match=rf"launch_qvel\[{dof}\] \(\w+, "):
                runtime.reset(readings, bad, np.random.default_rng(0))


# --------------------------------------------------------------------------- bad env_kwargs
BAD_ENV_KWARGS = {
    "an unknown keyword": ({"wings": 2}, "unknown keyword argument"),
    "a string for a number": ({"mass_kg": "heavy"}, "mass_kg='heavy' is not a real number"),
    "a value out of range": ({"mass_kg": -1.0}, r"mass_kg=-1\.0 is outside the allowed range"),
    "an unknown choice": ({"actuation": "jets"}, "actuation='jets' is not allowed"),
    "a pair of one": ({"healthy_pitch_range_rad": [0.5]}, "healthy_pitch_range_rad="),
}


def _with_env_kwargs(tmp_path: Path, change: dict) -> Path:
    directory = tmp_path / "bad_kwargs"
    shutil.copytree(SHIPPED, directory)
    path = directory / ex.MANIFEST_FILE
    manifest = json.loads(path.read_text())
    manifest["env_kwargs"].update(change)
    path.write_text(json.dumps(manifest))
    return directory


def _runtime_script():
    import importlib.util

    spec = importlib.util.spec_from_file_location("policies_runtime", ROOT / "policies/runtime.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("case", list(BAD_ENV_KWARGS))
def test_a_manifest_with_bad_env_kwargs_is_one_error_naming_the_entry(tmp_path, capsys, case):
    change, message = BAD_ENV_KWARGS[case]
    directory = _with_env_kwargs(tmp_path, change)
    with pytest.raises(ex.ExportError, match=r"manifest\.json: its 'env_kwargs' do not build"):
        ex.ControllerRuntime(directory)
    with pytest.raises(ex.ExportError, match=message):
        ex.ControllerRuntime(directory)
    with pytest.raises(SystemExit) as exit_info:
        _runtime_script().main(["--policy", str(directory), "--seconds", "0.1"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    error_lines = [line for line in err.splitlines() if "error:" in line]
    assert len(error_lines) == 1 and "Traceback" not in err, err
    assert f"{directory / ex.MANIFEST_FILE}: its 'env_kwargs'" in error_lines[0]


def test_a_manifest_for_a_randomised_robot_is_one_error(tmp_path, capsys):
    directory = _with_env_kwargs(tmp_path, {"domain_randomization": 0.1})
    with pytest.raises(SystemExit) as exit_info:
        _runtime_script().main(["--policy", str(directory), "--seconds", "0.1"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert "manifest.json: run_closed_loop simulates the nominal robot" in err
