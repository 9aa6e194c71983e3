"""Export to the hardware controller: parity of the ONNX graph with SB3 and of the C code with
onnxruntime, the normaliser inside, the manifest, refusals of corrupt or mismatched exports,
the controller-side runtime in closed loop against the simulated robot, and the shipped
policy.

The source checkpoint is the committed benchmark run ``docs/runs/bench_accel0.7_seed0``, the
run the shipped policy was exported from.
"""

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnx
import onnxruntime
import pytest
import torch
import yaml

from tendon_walker_env import export as ex
from tendon_walker_env.config import EnvConfig
from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv
from tendon_walker_env.evaluation.evaluator import checkpoint_act, make_env
from tendon_walker_env.runs import checkpoints, config_file, files, layout

ROOT = Path(__file__).resolve().parents[1]
BENCHMARK_RUN = ROOT / "docs" / "runs" / "bench_accel0.7_seed0"
SHIPPED = ROOT / "policies" / "accel0.7_30kg"
SEEDS = (2_000_000, 2_000_001, 2_000_002)
"""Held-out seeds of the recorded rollouts (``evaluation.HELD_OUT_FIRST_SEED`` on)."""
TOLERANCE = 1e-5
"""Parity bound in action units; in actuator units it is this times residual_per_action."""

torch.set_num_threads(1)


def _load_script(name: str):
    spec = importlib.util.spec_from_file_location(
        f"policies_{name}", ROOT / "policies" / f"{name}.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def source_run() -> Path:
    assert (BENCHMARK_RUN / layout.BEST_DIR / layout.MANIFEST_FILE).is_file(), BENCHMARK_RUN
    return BENCHMARK_RUN


@pytest.fixture(scope="module")
def checkpoint(source_run):
    return checkpoints.load_checkpoint(checkpoints.checkpoint_path(source_run, "best"))


@pytest.fixture(scope="module")
def exported(source_run, tmp_path_factory) -> ex.Export:
    out = tmp_path_factory.mktemp("exports") / "policy"
    return ex.load_export(ex.export_run(source_run, out, "best"))


def _rollout(config, act, seed: int, steps: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """The env's evaluation rollout under ``act``: observations (n + 1) and actions (n)."""
    env = make_env(config.env_id, config.env_kwargs)
    obs, _ = env.reset(seed=seed)
    observations, actions = [obs], []
    for _ in range(steps):
        action = np.asarray(act(obs[None])[0], dtype=np.float64)
        obs, _, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        actions.append(action)
        if terminated or truncated:
            break
    env.close()
    return np.array(observations), np.array(actions)


@pytest.fixture(scope="module")
def recorded(source_run, checkpoint) -> list[tuple[np.ndarray, np.ndarray]]:
    """SB3's deterministic evaluation rollouts on ``SEEDS``, as ``evaluation`` runs them."""
    config = config_file.load_config(source_run)
    return [_rollout(config, checkpoint_act(checkpoint), seed) for seed in SEEDS]


@pytest.fixture(scope="module")
def observations(recorded) -> np.ndarray:
    return np.concatenate([obs for obs, _ in recorded])


# --------------------------------------------------------------------------- parity
def test_onnx_on_raw_observations_matches_sb3_predict_on_normalised_ones(
    exported, checkpoint, observations
):
    assert observations.shape[0] >= 2000
    residual, action = ex.OnnxResidual(exported).run(observations)
    expected, _ = checkpoint.model.policy.predict(
        checkpoint.statistics.normalize_obs(observations), deterministic=True
    )
    rpa = exported.residual_per_action
    assert np.abs(action - expected).max() <= TOLERANCE
    assert (np.abs(residual - expected.astype(np.float64) * rpa) <= TOLERANCE * rpa).all()
    assert np.abs(action).max() <= 1.0
    single = ex.OnnxResidual(exported)(observations[7])
    np.testing.assert_array_equal(single, residual[7])


def test_the_normaliser_is_inside_the_graph(exported, checkpoint, observations):
    """Isaac Lab has shipped policies without their normaliser: feeding the graph already
    normalised observations must not give SB3's actions, raw ones must."""
    statistics = checkpoint.statistics
    model = onnx.load_model(exported.path / ex.ONNX_FILE)
    constants = {t.name: onnx.numpy_helper.to_array(t) for t in model.graph.initializer}
    np.testing.assert_array_equal(constants["obs_mean"], statistics.obs_rms.mean)
    np.testing.assert_array_equal(
        constants["obs_std"], np.sqrt(statistics.obs_rms.var + statistics.epsilon)
    )
    assert constants["obs_clip_high"] == statistics.clip_obs
    normalised = statistics.normalize_obs(observations)
    expected, _ = checkpoint.model.policy.predict(normalised, deterministic=True)
    assert np.abs(ex.OnnxResidual(exported).run(observations)[1] - expected).max() <= TOLERANCE
    # The graph itself (the runtime's wrapper refuses normalised observations: out of bounds).
    graph = onnxruntime.InferenceSession(
        str(exported.path / ex.ONNX_FILE), providers=["CPUExecutionProvider"]
    )
    feed = {ex.OBSERVATION_INPUT: np.asarray(normalised, dtype=np.float64)}
    actions = graph.run([ex.ACTION_OUTPUT], feed)[0]
    assert np.abs(actions - expected).max() > 100 * TOLERANCE


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler `cc` on PATH")
def test_the_c_code_compiled_here_matches_onnxruntime(exported, observations):
    c = ex.CResidual(exported)  # compiled with -Wall -Wextra -pedantic -Werror
    residual = np.array([c(obs).copy() for obs in observations])
    expected, _ = ex.OnnxResidual(exported).run(observations)
    rpa = exported.residual_per_action
    assert (np.abs(residual - expected) <= TOLERANCE * rpa).all()
    bad = observations[0].copy()
    bad[5] = np.nan
    with pytest.raises(ex.ObservationError, match=r"observation element 5 \(joint_angles\[5\]"):
        c(bad)


# --------------------------------------------------------------------------- the manifest
def test_the_manifest_round_trips_and_describes_the_env(exported, source_run, checkpoint):
    manifest = exported.manifest
    ex.validate_manifest(json.loads(json.dumps(manifest)))
    again = ex.load_export(exported.path)
    assert again.manifest == manifest
    config = config_file.load_config(source_run)
    env = TendonWalkerEnv(**config.env_kwargs)
    assert (
        EnvConfig.from_kwargs(
            {k: tuple(v) if isinstance(v, list) else v for k, v in manifest["env_kwargs"].items()}
        )
        == env.config
    )
    blocks = {b["name"]: (b["start"], b["stop"]) for b in manifest["observation"]}
    assert blocks == {k: (s.start, s.stop) for k, s in env.observation_structure.items()}
    assert all(b["unit"] for b in manifest["observation"])
    assert [a["name"] for a in manifest["actions"]] == list(env.actuator_names)
    np.testing.assert_array_equal(exported.residual_per_action, env.residual_per_action)
    assert manifest["timing"]["policy_period_s"] == env.dt
    assert manifest["timing"]["ticks_per_policy_step"] == env.ticks_per_step
    assert manifest["settings"]["controller"]["control_substeps"] == env.physics_substeps
    assert manifest["source"]["steps"] == checkpoint.manifest["steps"]
    assert manifest["source"]["checkpoint_sha256"] == checkpoint.manifest["sha256"]
    assert manifest["normalizer"]["clip_obs"] == checkpoint.statistics.clip_obs
    assert manifest["exported_by"]["packages"]["onnxruntime"] == onnxruntime.__version__
    env.close()


@pytest.mark.parametrize("actuation", ["proximal", "direct"])
def test_every_observation_element_names_its_mjcf_source(actuation):
    env = TendonWalkerEnv(actuation=actuation)
    m = env.model
    names = {m.sensor(i).name for i in range(m.nsensor)} | {m.joint(i).name for i in range(m.njnt)}
    names |= {m.actuator(i).name for i in range(m.nu)} | {"controller"}
    layout = ex.observation_layout(env)
    assert sum(b["stop"] - b["start"] for b in layout) == env.observation_space.shape[0]
    for block in layout:
        assert set(block["mjcf"]) <= names, block["name"]
    units = {a["name"]: a["unit"] for a in ex.action_layout(env)}
    assert units["hip_left_motor"] == "N m"
    assert all(
        unit == ("N m" if actuation == "direct" or "motor" in n else "N")
        for n, unit in units.items()
    )
    env.close()


def _copy(exported: ex.Export, tmp_path: Path) -> Path:
    target = tmp_path / "copy"
    shutil.copytree(exported.path, target)
    return target


def _edit_manifest(directory: Path, change) -> None:
    path = directory / ex.MANIFEST_FILE
    manifest = json.loads(path.read_text())
    change(manifest)
    path.write_text(json.dumps(manifest))


def _rehash(directory: Path, name: str) -> None:
    digest = files.file_sha256(directory / name)
    _edit_manifest(directory, lambda m: m["sha256"].__setitem__(name, digest))


def _truncate_onnx(directory: Path) -> None:
    path = directory / ex.ONNX_FILE
    path.write_bytes(path.read_bytes()[:1000])


def _smaller_observation(m: dict) -> None:
    """A layout of one observation fewer, consistent in itself (the graph still takes 47)."""
    last = m["observation"][-1]
    last["stop"] -= 1
    for key in ("mjcf", "low", "high"):
        last[key] = last[key][:-1]
    m["observation_size"] -= 1


CORRUPTIONS = {
    "a changed byte of policy.c": (
        lambda d: (d / ex.C_SOURCE_FILE).write_text((d / ex.C_SOURCE_FILE).read_text() + " "),
        "policy.c does not match .*SHA-256 differs",
    ),
    "a truncated policy.onnx": (_truncate_onnx, "policy.onnx does not match .*SHA-256"),
    "a truncated policy.onnx with its hash updated": (
        lambda d: (_truncate_onnx(d), _rehash(d, ex.ONNX_FILE)),
        "policy.onnx is not a valid ONNX model",
    ),
    "a missing policy.h": (
        lambda d: (d / ex.C_HEADER_FILE).unlink(),
        "policy.h is missing",
    ),
    "an observation size that disagrees with the blocks": (
        lambda d: _edit_manifest(d, lambda m: m.__setitem__("observation_size", 48)),
        "the observation blocks cover 47 elements, observation_size is 48",
    ),
    "an observation size that disagrees with the graph": (
        lambda d: _edit_manifest(d, _smaller_observation),
        "policy.onnx has inputs and outputs .*describes",
    ),
    "another schema version": (
        lambda d: _edit_manifest(d, lambda m: m.__setitem__("schema_version", 2)),
        "schema version 2; this package reads version 1",
    ),
    "an ill-typed entry": (
        lambda d: _edit_manifest(
            d, lambda m: m["timing"].__setitem__("ticks_per_policy_step", "10")
        ),
        r"timing\['ticks_per_policy_step'\] is '10'; expected int",
    ),
    "no manifest": (lambda d: (d / ex.MANIFEST_FILE).unlink(), "manifest.json is missing"),
    "a manifest that is not JSON": (
        lambda d: (d / ex.MANIFEST_FILE).write_text("{"),
        "manifest.json cannot be read",
    ),
}


@pytest.mark.parametrize("corruption", list(CORRUPTIONS))
def test_a_corrupt_or_mismatched_export_is_refused(exported, tmp_path, corruption):
    damage, message = CORRUPTIONS[corruption]
    directory = _copy(exported, tmp_path)
    damage(directory)
    with pytest.raises(ex.ExportError, match=message):
        ex.load_export(directory)
    with pytest.raises(ex.ExportError, match=message):
        ex.ControllerRuntime(directory)


def test_a_manifest_this_package_would_not_build_is_refused_by_the_runtime(exported, tmp_path):
    directory = _copy(exported, tmp_path)
    _edit_manifest(directory, lambda m: m["actions"][0].__setitem__("ctrl_high", 1.0))
    ex.load_export(directory)  # consistent in itself
    with pytest.raises(ex.ExportError, match="its 'actions' differs from what this package builds"):
        ex.ControllerRuntime(directory)


def test_a_policy_for_another_nominal_walk_is_refused_by_the_runtime(exported, tmp_path):
    directory = _copy(exported, tmp_path)
    _edit_manifest(directory, lambda m: m["settings"]["controller"].update(placement_cv=0.25))
    ex.load_export(directory)  # consistent in itself
    with pytest.raises(
        ex.ExportError, match=r"another nominal walk .*controller\.placement_cv: recorded 0\.25"
    ):
        ex.ControllerRuntime(directory)
    # Overriding the sensors for hardware leaves the controller's settings checked.
    with pytest.raises(ex.ExportError, match=r"controller\.placement_cv"):
        ex.ControllerRuntime(directory, sensor_noise_scale=0.0)


def test_the_runtime_refuses_ideal_sensors(exported, tmp_path):
    directory = _copy(exported, tmp_path)
    _edit_manifest(directory, lambda m: m["env_kwargs"].__setitem__("ideal_sensors", True))
    with pytest.raises(ex.ExportError, match="ideal_sensors=True reads the true state"):
        ex.ControllerRuntime(directory)


def test_the_runtime_refuses_bad_input(exported):
    with pytest.raises(ex.ExportError, match="backend='tflite' is not allowed"):
        ex.ControllerRuntime(exported, backend="tflite")
    with pytest.raises(ex.ExportError, match=r"cannot override \['mass_kg'\]"):
        ex.ControllerRuntime(exported, mass_kg=80.0)
    runtime = ex.ControllerRuntime(exported)
    n = runtime.sensordata_size
    with pytest.raises(ValueError, match=f"sensordata must be {n} finite numbers.*shape \\(3,\\)"):
        runtime.tick(np.zeros(3))
    with pytest.raises(ValueError, match=r"sensordata\[0\] \(root_x_pos.*\) is nan"):
        runtime.tick(np.full(n, np.nan))
    with pytest.raises(ValueError, match="launch_qvel must be 9 finite numbers"):
        runtime.reset(np.zeros(n), np.zeros(2), np.random.default_rng(0))
    runtime.close()


# --------------------------------------------------------------------------- the CLI
def test_the_export_command_writes_refuses_and_overwrites(source_run, tmp_path, capsys):
    cli = _load_script("export")
    out = tmp_path / "cli"
    assert cli.main(["--run-dir", str(source_run), "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} >= {*ex.EXPORT_FILES, ex.MANIFEST_FILE}
    (out / "README.md").write_text("kept")
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--run-dir", str(source_run), "--out", str(out)])
    assert exit_info.value.code == 2
    assert "holds an export; pass --overwrite" in capsys.readouterr().err
    assert cli.main(["--run-dir", str(source_run), "--out", str(out), "--overwrite"]) == 0
    assert (out / "README.md").read_text() == "kept"
    ex.load_export(out)
    for argv, message in (
        (
            ["--run-dir", str(tmp_path / "nothing"), "--out", str(tmp_path / "x")],
            "does not exist; expected a run directory",
        ),
        (
            ["--run-dir", str(source_run), "--checkpoint", "worst", "--out", str(tmp_path / "x")],
            "'worst' is not allowed",
        ),
        (
            ["--run-dir", str(source_run), "--checkpoint", "7", "--out", str(tmp_path / "x")],
            "step_000000007",
        ),
        (["--run-dir", str(source_run), "--out", str(out / "README.md")], "is an existing file"),
        (["--run-dir", str(source_run), "--out", str(source_run)], "is not an export directory"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            cli.main(argv)
        assert exit_info.value.code == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


# --------------------------------------------------------------------------- the runtime
def test_the_runtime_reproduces_the_env_driven_by_the_export_bit_for_bit(source_run, exported):
    """The runtime composes nominal controller and residual exactly as the env's step does:
    a whole episode, every observation and action equal."""
    config = config_file.load_config(source_run)
    session = ex.OnnxResidual(exported)
    observations, actions = _rollout(config, lambda obs: session.run(obs)[1], SEEDS[0])
    runtime = ex.ControllerRuntime(exported, backend="onnx")
    walk = ex.run_closed_loop(runtime, SEEDS[0], 10 * len(actions))
    runtime.close()
    assert walk.observations.shape == observations.shape
    assert np.abs(walk.observations - observations).max() <= 1e-6
    rpa = exported.residual_per_action
    assert np.abs(walk.residuals[:-1] / rpa - actions).max() <= 1e-6


def test_the_runtime_reproduces_a_delay_compensated_env_bit_for_bit(tmp_path):
    """With delay compensation the controller steps its model with the command last sent:
    the runtime's (its frame's ``ctrl``) must be the env's, tick for tick."""
    directory = tmp_path / "compensated"
    shutil.copytree(SHIPPED, directory)
    path = directory / ex.MANIFEST_FILE
    manifest = json.loads(path.read_text())
    manifest["env_kwargs"].update(sensor_latency_s=0.01, delay_compensation=True)
    manifest["settings"]["sensors"]["latency_s"] = 0.01
    manifest["settings"]["controller"]["delay_compensation"] = True
    path.write_text(json.dumps(manifest))
    export = ex.load_export(directory)
    kwargs = {
        key: tuple(value) if isinstance(value, list) else value
        for key, value in manifest["env_kwargs"].items()
    }
    config = type("Config", (), {"env_id": "TendonWalker-v0", "env_kwargs": kwargs})
    session = ex.OnnxResidual(export)
    observations, actions = _rollout(config, lambda obs: session.run(obs)[1], SEEDS[1], 300)
    runtime = ex.ControllerRuntime(export, backend="onnx")
    assert runtime.controller.cfg.delay_compensation
    walk = ex.run_closed_loop(runtime, SEEDS[1], 10 * len(actions))
    runtime.close()
    assert walk.observations.shape == observations.shape and not walk.fell
    assert np.abs(walk.observations - observations).max() <= 1e-6
    rpa = export.residual_per_action
    assert np.abs(walk.residuals[:-1] / rpa - actions).max() <= 1e-6


def test_the_runtime_follows_the_sb3_evaluation_rollout(exported, recorded):
    """Against the env's evaluation rollout under SB3: the same observations and actions to
    1e-6 over the first 4 policy steps (0.08 s; on the shipped run's three held-out seeds
    they part after 4, 15 and 13 steps, on eight seeds after 4-20).  Beyond, onnxruntime's
    and torch's float32 sums (4e-7 apart) part: the walk amplifies a 1e-7 change of the
    actions to O(1) changes of the observations within about 20-50 steps (quantised
    encoders, foot switches), so no second implementation can follow it to 1e-6 for a whole
    episode.  Both walk on."""
    observations, actions = recorded[0]
    runtime = ex.ControllerRuntime(exported)
    walk = ex.run_closed_loop(runtime, SEEDS[0], 10 * len(actions))
    runtime.close()
    rpa = exported.residual_per_action
    assert np.abs(walk.observations[:4] - observations[:4]).max() <= 1e-6
    assert np.abs(walk.residuals[:4] / rpa - actions[:4]).max() <= 1e-6
    assert walk.observations.shape == observations.shape  # same length: both fell or neither


def test_the_runtime_imports_neither_sb3_nor_torch():
    script = (
        "import runpy, sys\n"
        f"sys.argv = ['runtime.py', '--policy', {str(SHIPPED)!r}, '--seconds', '0.5']\n"
        "try:\n"
        f"    runpy.run_path({str(ROOT / 'policies' / 'runtime.py')!r}, run_name='__main__')\n"
        "except SystemExit as done:\n"
        "    assert done.code == 0, done.code\n"
        "loaded = sorted(m for m in ('torch', 'stable_baselines3') if m in sys.modules)\n"
        "print('loaded:', loaded)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert "no fall" in done.stdout
    assert "loaded: []" in done.stdout


# --------------------------------------------------------------------------- the shipped policy
@pytest.mark.parametrize(
    "backend",
    [
        "onnx",
        pytest.param(
            "c",
            marks=pytest.mark.skipif(
                shutil.which("cc") is None, reason="no C compiler `cc` on PATH"
            ),
        ),
    ],
)
def test_the_shipped_policy_loads_and_walks(backend):
    export = ex.load_export(SHIPPED)
    assert export.manifest["source"]["run_dir"] == "docs/runs/bench_accel0.7_seed0"
    runtime = ex.ControllerRuntime(export, backend=backend)
    walk = ex.run_closed_loop(runtime, 0, 1000)  # 2 s
    runtime.close()
    assert walk.ticks == 1000 and not walk.fell
    assert walk.distance_m > 1.0
    assert np.abs(walk.residuals).max() > 0.0


def test_the_shipped_policy_is_the_export_of_its_run(tmp_path):
    shipped = ex.load_export(SHIPPED)
    checkpoint = checkpoints.read_manifest(BENCHMARK_RUN / layout.BEST_DIR)
    assert shipped.manifest["source"]["checkpoint_sha256"] == checkpoint["sha256"]
    again = ex.export_run(BENCHMARK_RUN, tmp_path / "again", "best")
    for name in (*ex.EXPORT_FILES, ex.HELDOUT_FILE):
        assert (again / name).read_bytes() == (SHIPPED / name).read_bytes(), name


def _set_env_kwargs(run: Path, **changes) -> None:
    """Rewrite the run's ``config.yaml`` with these env keywords changed (the run trained
    without them: what the exporter must read from the record alone)."""
    data = yaml.safe_load((run / layout.CONFIG_FILE).read_text())
    data["env_kwargs"].update(changes)
    (run / layout.CONFIG_FILE).write_text(yaml.safe_dump(data, sort_keys=False))


def test_a_run_with_gait_actions_is_refused_by_name(source_run, tmp_path):
    run = tmp_path / "gait_run"
    shutil.copytree(source_run, run)
    _set_env_kwargs(run, gait_actions=True)
    assert "gait_actions: true" in (run / layout.CONFIG_FILE).read_text()
    with pytest.raises(ex.ExportError, match=r"gait_actions=True; the export .* residuals only"):
        ex.export_run(run, tmp_path / "out", "best")
    assert not (tmp_path / "out").exists()


def test_training_perturbations_stay_out_of_the_controller_side(source_run, tmp_path):
    """A run trained on a randomised, pushed robot exports a controller for the nominal one:
    the manifest's env_kwargs hold no randomisation and no pushes, its source the run's."""
    run = tmp_path / "perturbed_run"
    shutil.copytree(source_run, run)
    _set_env_kwargs(run, domain_randomization=0.3, push_impulse=0.5)
    assert "domain_randomization: 0.3" in (run / layout.CONFIG_FILE).read_text()
    export = ex.load_export(ex.export_run(run, tmp_path / "out", "best"))
    manifest = export.manifest
    assert manifest["env_kwargs"]["domain_randomization"] == 0.0
    assert manifest["env_kwargs"]["push_impulse_msqrtgl"] == 0.0
    assert manifest["source"]["training_perturbations"] == {
        "domain_randomization": 0.3,
        "push_impulse_msqrtgl": 0.5,
        "perturbations": [],
    }
    runtime = ex.ControllerRuntime(export, backend="onnx")
    walk = ex.run_closed_loop(runtime, SEEDS[0], 500)  # the nominal robot: allowed
    runtime.close()
    assert not walk.fell


ROBUST = ROOT / "policies" / "robust_accel0.7_30kg"


def test_the_robust_policy_walks_on_readings_that_arrive_late():
    """As on hardware: the robot's readings reach the runtime 10 ms late, the runtime models
    no latency and the delay-compensated controller predicts over 10 ms.  The benchmark
    policy's controller has no compensation and falls."""
    robust = ex.ControllerRuntime(
        ROBUST, backend="onnx", sensor_latency_s=0.0, compensated_latency_s=0.01
    )
    assert robust.controller.cfg.delay_compensation
    walk = ex.run_closed_loop(robust, SEEDS[0], 5000, reading_delay_ticks=5)
    robust.close()
    assert not walk.fell and walk.distance_m > 5.0
    bench = ex.ControllerRuntime(SHIPPED, backend="onnx", sensor_latency_s=0.0)
    walk = ex.run_closed_loop(bench, SEEDS[0], 5000, reading_delay_ticks=5)
    bench.close()
    assert walk.fell


@pytest.mark.parametrize("delay", [-1, 1.5, True])
def test_a_bad_reading_delay_is_refused(exported, delay):
    runtime = ex.ControllerRuntime(exported, backend="onnx")
    with pytest.raises(ValueError, match="reading_delay_ticks"):
        ex.run_closed_loop(runtime, SEEDS[0], 10, reading_delay_ticks=delay)
    runtime.close()


GENERAL = ROOT / "policies" / "general_30kg"


def test_the_general_policy_walks_a_commanded_profile_from_its_c_file():
    """The command-envelope export on the C backend: a commanded levels profile inside the
    trained envelope walks without a fall, its target's travel the integrated command; a
    speed outside the envelope or a field that is not the profile's is refused by name."""
    runtime = ex.ControllerRuntime(GENERAL, backend="c")
    trained = runtime.env.gait_config
    runtime.set_speed_profile(speed_profile="levels", speed_min_mps=0.4, speed_max_mps=1.2)
    assert runtime.controller.gait_cfg.speed_profile == "levels"
    walk = ex.run_closed_loop(runtime, SEEDS[0], 7500)  # 15 s
    assert not walk.fell and walk.distance_m > 5.0
    assert abs(walk.distance_m / walk.target_distance_m - 1.0) < 0.1
    assert walk.cost_of_transport == pytest.approx(
        walk.positive_work_j / (walk.weight_n * walk.distance_m)
    )
    assert 0.05 < walk.cost_of_transport < 1.0
    runtime.set_speed_profile(speed_profile="single", speed_mps=0.6, accel_mps2=0.0)
    steady = ex.run_closed_loop(runtime, SEEDS[1], 2500)  # 5 s at 0.6 m/s
    assert not steady.fell and steady.target_distance_m == pytest.approx(0.6 * 5.0, rel=1e-6)
    with pytest.raises(ValueError, match=r"speed_max_mps=1\.6 is not allowed: the export"):
        runtime.set_speed_profile(speed_max_mps=1.6)
    bench = ex.ControllerRuntime(SHIPPED, backend="onnx")  # trained up to 0.7 m/s^2
    with pytest.raises(ValueError, match=r"accel_mps2=-1\.2 is not allowed"):
        bench.set_speed_profile(accel_mps2=-1.2)
    bench.close()
    with pytest.raises(ValueError, match="trunk_lean_rad not allowed"):
        runtime.set_speed_profile(trunk_lean_rad=0.2)
    runtime.close()
    assert trained.speed_min_mps == 0.2 and trained.speed_max_mps == 1.4


def test_the_closed_loop_pushes_the_robot_as_scheduled():
    """Pushes on the simulated robot deliver their impulses, change the walk, and a push
    after the run's end changes nothing; a malformed push is refused by name."""
    runtime = ex.ControllerRuntime(SHIPPED, backend="onnx")
    calm = ex.run_closed_loop(runtime, SEEDS[0], 2500)  # 5 s
    late = ex.run_closed_loop(runtime, SEEDS[0], 2500, pushes=[(100.0, 10.0)])
    pushed = ex.run_closed_loop(runtime, SEEDS[0], 2500, pushes=[(1.0, 20.0), (3.0, -15.0)])
    assert calm.push_impulse_ns == 0.0 and late.push_impulse_ns == 0.0
    assert late.distance_m == calm.distance_m and late.positive_work_j == calm.positive_work_j
    assert pushed.push_impulse_ns == pytest.approx(5.0)
    assert pushed.distance_m != calm.distance_m
    for bad, message in (
        ([(1.0,)], "not a"),
        ([(-1.0, 5.0)], "finite time >= 0"),
        ([(1.0, float("nan"))], "must be finite"),
        ([(1.0, 2000.0)], "within"),
    ):
        with pytest.raises(ValueError, match=message):
            ex.run_closed_loop(runtime, SEEDS[0], 10, pushes=bad)
    runtime.close()


def test_the_runtime_script_walks_pushes_and_a_command_and_refuses_bad_ones(capsys):
    runtime_script = _load_script("runtime")
    argv = ["--policy", str(GENERAL), "--backend", "onnx", "--seconds", "4"]
    code = runtime_script.main([*argv, "--profile", "steady", "--speed", "0.9", "--pushes", "2:10"])
    out = capsys.readouterr().out
    assert code == 0 and "no fall" in out and "(single from 0.90 m/s" in out
    assert "1 pushes (+10.0 N s delivered)" in out and "cost of transport" in out
    for extra, message in (
        (["--pushes", "2"], "is not a push"),
        (["--pushes", "2:5000"], "within +-1000"),
        (["--profile", "steady", "--accel", "0.5"], "does not go with --profile steady"),
        (["--speed", "1.6"], "speed_mps=1.6"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            runtime_script.main([*argv, *extra])
        assert exit_info.value.code == 2 and message in capsys.readouterr().err, extra


ROBOT = ROOT / "policies" / "robot_30kg"


@pytest.mark.slow
def test_the_robot_policy_takes_late_readings_shoves_and_a_changing_command_from_c():
    """The robot export on the C backend, as on hardware: no latency of the runtime's own,
    the readings 10 ms late and the prediction told so; speed levels that change during
    the walk and a 30 N s shove each way; its manifest runs the capture step."""
    runtime = ex.ControllerRuntime(
        ROBOT, backend="c", sensor_latency_s=0.0, compensated_latency_s=0.01
    )
    assert runtime.env.controller_config.capture_step
    runtime.set_speed_profile(speed_profile="levels", speed_min_mps=0.3, speed_max_mps=1.0)
    delay_ticks = round(0.01 / runtime.export.manifest["timing"]["tick_period_s"])
    walk = ex.run_closed_loop(runtime, 0, 7500, delay_ticks, pushes=[(4.0, 30.0), (9.0, -30.0)])
    assert not walk.fell and walk.distance_m > 5.0
    assert walk.push_impulse_ns == pytest.approx(0.0, abs=1e-6)  # +30 then -30 N s
    assert 0.05 < walk.cost_of_transport < 2.0
