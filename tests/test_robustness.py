"""Robustness curves: each perturbation changes the plant as specified (and not the
controller's model) and changes the walk, pushes deliver the requested impulse, the
survived-magnitude rule, and a tiny run of the command line writing its table and figure."""

from __future__ import annotations

import csv
import importlib.util
import math
import sys
from pathlib import Path

import gymnasium
import mujoco
import numpy as np
import pytest

from tendon_walker_env import ENV_ID
from tendon_walker_env.evaluation import robustness as rb
from tendon_walker_env.sim import model as walker_model
from tendon_walker_env.tasks.families import PUSHES_PER_EPISODE
from tendon_walker_env.tasks.perturbations import PUSH_DURATION_S

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "docs" / "runs" / "bench_accel0.7_seed0"
KWARGS = {"accel_mps2": 0.7}
SEED = 2_000_000


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "eval" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


robustness_cli = _script("robustness")
compare_cli = _script("robustness_compare")


def _model_snapshot(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    fields = ("body_mass", "body_inertia", "tendon_stiffness", "actuator_gear", "dof_damping")
    snapshot = {f: getattr(model, f).copy() for f in fields}
    snapshot["geom_friction"] = model.geom_friction.copy()
    snapshot["gravity"] = model.opt.gravity.copy()
    return snapshot


def _perturbed(family, magnitude, **kwargs):
    """An env with one perturbation family at ``magnitude`` (the env keyword)."""
    return gymnasium.make(ENV_ID, **KWARGS, **kwargs, perturbations=((family, magnitude),))


def _expected_payload(expected, inner, x):
    trunk = inner.model.body("trunk").id
    expected["body_mass"][trunk] *= x
    expected["body_inertia"][trunk] *= x


def _expected_string_stiffness(expected, inner, x):
    expected["tendon_stiffness"][walker_model.string_ids(inner.model)] *= x


def _expected_motor_strength(expected, inner, x):
    expected["actuator_gear"] *= x


def _expected_joint_damping(expected, inner, x):
    unit = inner.mass_kg * inner.gravity_mps2 * inner.leg_length_m
    unit *= math.sqrt(inner.leg_length_m / inner.gravity_mps2)
    legs = [int(inner.model.joint(f"{j}_{s}").dofadr[0]) for s in ("left", "right")
            for j in ("hip", "knee", "ankle")]  # fmt: skip
    expected["dof_damping"][legs] += x * unit


def _expected_floor_friction(expected, inner, x):
    expected["geom_friction"][:, 0] *= x


def _expected_slope(expected, inner, x):
    g = np.linalg.norm(expected["gravity"])
    angle = math.radians(x)
    expected["gravity"] = np.array([-g * math.sin(angle), 0.0, -g * math.cos(angle)])


MODEL_CASES = {
    "payload": (1.6, _expected_payload),
    "string_stiffness": (0.5, _expected_string_stiffness),
    "motor_strength": (0.6, _expected_motor_strength),
    "joint_damping": (0.05, _expected_joint_damping),
    "floor_friction": (0.3, _expected_floor_friction),
    "slope": (4.0, _expected_slope),
}
"""Each built-in model family's magnitude and what it must do to the model: the spec,
written out independently of tasks/families.py."""


@pytest.mark.parametrize("family", list(MODEL_CASES))
def test_model_perturbation_changes_the_plant_as_specified_not_the_controller(family):
    magnitude, expect = MODEL_CASES[family]
    plain = gymnasium.make(ENV_ID, **KWARGS)
    before = _model_snapshot(plain.unwrapped.model)
    settings = plain.unwrapped.nominal_settings()
    env = _perturbed(family, magnitude)
    inner = env.unwrapped
    for _ in range(2):  # a second reset does not compound the change
        env.reset(seed=SEED)
        after = _model_snapshot(inner.model)
        expected = {k: v.copy() for k, v in before.items()}
        expect(expected, inner, magnitude)
        for field, values in expected.items():
            np.testing.assert_allclose(after[field], values, err_msg=field)
        changed = [f for f in expected if not np.array_equal(after[f], before[f])]
        assert len(changed) == (2 if family == "payload" else 1)
        # The controller's internal model (walker, gait, sensors, gains) is the nominal one.
        assert inner.nominal_settings() == settings
        assert inner.mass_kg == pytest.approx(30.0)
    env.close()
    plain.close()


def test_unperturbed_magnitudes_change_nothing():
    env = gymnasium.make(ENV_ID, **KWARGS)
    before = _model_snapshot(env.unwrapped.model)
    for name, family in rb.families().items():
        if family.bind is not None:
            perturbed = _perturbed(name, family.unperturbed)
            perturbed.reset(seed=SEED)
            after = _model_snapshot(perturbed.unwrapped.model)
            for field in before:
                np.testing.assert_array_equal(after[field], before[field], err_msg=name)
            perturbed.close()
    env.close()


def test_pushes_deliver_the_requested_impulse_at_seeded_times():
    env = _perturbed("pushes", 0.3)
    inner = env.unwrapped
    inner.episode_steps = 400
    (pushes,) = inner.perturbations
    env.reset(seed=SEED)
    schedule = list(pushes.plan)
    unit = inner.mass_kg * math.sqrt(inner.gravity_mps2 * inner.leg_length_m)
    assert unit == pytest.approx(30.0 * math.sqrt(9.80665 * inner.leg_length_m), rel=1e-3)
    assert pushes.impulse_ns == pytest.approx(0.3 * unit)
    assert pushes.duration_s == pytest.approx(PUSH_DURATION_S)
    zero = np.zeros(env.action_space.shape)
    forces = []
    for _ in range(400):
        forces.append(pushes.force_n())
        *_, terminated, truncated, _ = env.step(zero)
        assert inner.data.xfrc_applied[inner.model.body("trunk").id, 0] == 0.0  # cleared
        if terminated or truncated:
            break
    forces = np.array(forces)
    dt = inner.dt
    pushed = np.flatnonzero(forces)
    reached = [start for start, _ in schedule if start < len(forces)]
    assert sorted(pushed.tolist()) == sorted(reached)
    for start, sign in schedule:
        if start < len(forces):
            assert forces[start] * dt == pytest.approx(sign * 0.3 * unit)
    assert len(schedule) == PUSHES_PER_EPISODE
    assert all(50 <= s < 350 for s, _ in schedule)
    # The same seed draws the same pushes; another seed others.
    env.reset(seed=SEED)
    assert pushes.plan == schedule
    env.reset(seed=SEED + 1)
    assert pushes.plan != schedule
    env.close()


def test_directed_pushes_come_at_the_same_times_all_one_way():
    plans = {}
    for name in ("pushes", "pushes_forward", "pushes_backward"):
        env = _perturbed(name, 0.3)
        env.unwrapped.episode_steps = 400
        env.reset(seed=SEED)
        (pushes,) = env.unwrapped.perturbations
        plans[name] = list(pushes.plan)
        env.close()
    times = [first for first, _ in plans["pushes"]]
    assert {sign for _, sign in plans["pushes"]} == {-1.0, 1.0}  # the mixed family: both ways
    assert plans["pushes_forward"] == [(t, 1.0) for t in times]
    assert plans["pushes_backward"] == [(t, -1.0) for t in times]


PERTURBED = {
    "payload": 1.6,
    "string_stiffness": 0.5,
    "motor_strength": 0.8,
    "joint_damping": 0.02,
    "floor_friction": 0.3,
    "latency": 0.004,
    "latency_jitter": 1,
    "sensor_noise": 3.0,
    "pushes": 0.1,
    "pushes_forward": 0.1,
    "pushes_backward": 0.1,
    "slope": 2.0,
}


def _nominal_episode(family, magnitude, steps):
    rb._ACT.clear()  # no policy in this process: the nominal controller only
    kwargs = rb.env_kwargs_for(family, magnitude, KWARGS)
    job = rb.Job(family, magnitude, kwargs, (SEED,), ENV_ID, steps)
    (row,) = rb.run_job(job)
    assert row["controller"] == "nominal"
    return row


def test_every_perturbation_changes_the_walk_and_the_extremes_hurt():
    steps = 250
    base = _nominal_episode(None, math.nan, steps)
    assert base["fell"] == 0.0
    for family, magnitude in PERTURBED.items():
        row = _nominal_episode(family, magnitude, steps)
        assert (row["distance_m"], row["return"]) != (base["distance_m"], base["return"]), family
    # Ten ms of sensing latency makes the nominal walk fall; a light trunk costs more.
    assert _nominal_episode("latency", 0.010, steps)["fell"] == 1.0
    light = _nominal_episode("payload", 0.5, steps)
    assert light["fell"] == 1.0 or light["cost_of_transport"] > 1.2 * base["cost_of_transport"]


def _rows(family, survival_by_magnitude, controller="policy"):
    return [
        {"family": family, "magnitude": m, "controller": controller, "survival": s}
        for m, s in survival_by_magnitude.items()
    ]


def test_survived_range_walks_outward_from_the_unperturbed_value():
    rows = _rows("payload", {0.5: 0.5, 0.7: 1.0, 1.0: 1.0, 1.3: 1.0, 1.6: 0.8, 2.0: 1.0})
    assert rb.survived_range(rows, "payload", "policy") == (0.7, 1.3)  # 2.0 after a fall
    assert rb.range_text("payload", (0.7, 1.3), [0.5, 0.7, 1.0, 1.3, 1.6, 2.0]) == "0.7 to 1.3"
    # One-sided sweeps give one number; "+" marks the sweep's end.
    rows = _rows("motor_strength", {0.4: 0.0, 0.6: 1.0, 0.8: 1.0, 1.0: 1.0})
    interval = rb.survived_range(rows, "motor_strength", "policy")
    assert interval == (0.6, 1.0)
    assert rb.range_text("motor_strength", interval, [0.4, 0.6, 0.8, 1.0]) == "0.6"
    rows = _rows("latency", {0.0: 1.0, 0.002: 1.0, 0.004: 1.0})
    interval = rb.survived_range(rows, "latency", "policy")
    assert rb.range_text("latency", interval, [0.0, 0.002, 0.004]) == "0+ to 0.004+"
    # Falling unperturbed survives nothing; the other controller's rows do not count.
    rows = _rows("pushes", {0.0: 0.5, 0.1: 1.0}) + _rows("pushes", {0.0: 1.0}, "nominal")
    assert rb.survived_range(rows, "pushes", "policy") is None
    assert rb.survived_range(rows, "pushes", "nominal") == (0.0, 0.0)
    assert rb.range_text("pushes", (0.0, 0.0), [0.0, 0.1]) == "0 only"
    assert rb.range_text("pushes", None, [0.0, 0.1]) == "none"


def test_a_tiny_run_writes_the_table_csv_and_figure(tmp_path):
    # Two workers, each loading the checkpoint once; one family at two magnitudes.
    out = tmp_path / "robust"
    argv = [
        "--run-dir", str(RUN), "--out", str(out), "--families", "payload",
        "--magnitudes", "1.6", "--seeds", "1", "--max-episode-steps", "100",
        "--workers", "2", "--no-progress",
    ]  # fmt: skip
    assert robustness_cli.main(argv) == 0
    with (out / "robustness.csv").open(newline="") as handle:
        summary = list(csv.DictReader(handle))
    assert [(r["magnitude"], r["controller"]) for r in summary] == [
        ("1.0", "policy"),
        ("1.0", "nominal"),
        ("1.6", "policy"),
        ("1.6", "nominal"),
    ]
    assert all(r["family"] == "payload" and r["episodes"] == "1" for r in summary)
    with (out / "robustness_episodes.csv").open(newline="") as handle:
        assert len(list(csv.DictReader(handle))) == 4
    text = (out / "robustness.md").read_text()
    assert "| trunk payload | x trunk mass |" in text and "1 (unperturbed)" in text
    assert (out / "robustness.png").stat().st_size > 10_000


def test_the_nominal_alone_walks_with_other_settings(tmp_path):
    out = tmp_path / "nominal"
    argv = [
        "--run-dir", str(RUN), "--out", str(out), "--families", "payload",
        "--magnitudes", "1.6", "--seeds", "1", "--max-episode-steps", "100",
        "--workers", "1", "--no-progress", "--nominal-only", "--env-kwargs", "capture_step=true",
    ]  # fmt: skip
    assert robustness_cli.main(argv) == 0
    with (out / "robustness.csv").open(newline="") as handle:
        assert {r["controller"] for r in csv.DictReader(handle)} == {"nominal"}
    text = (out / "robustness.md").read_text()
    assert "alone with capture_step=true" in text and "| family | magnitude | nominal |" in text


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--families", "payload", "latency", "--magnitudes", "1.2"], "exactly one family"),
        (["--families", "latency", "--magnitudes", "0.2"], "outside"),
        (["--families", "wind"], "invalid choice"),
        (["--seeds", "0"], "--seeds"),
        (["--env-kwargs", "capture_step=true"], "only with --nominal-only"),
        (["--nominal-only", "--env-kwargs", "capture_step=maybe"], "capture_step"),
    ],
)
def test_bad_flags_exit_2_before_anything_runs(tmp_path, capsys, extra, message):
    out = tmp_path / "never"
    with pytest.raises(SystemExit) as exit_info:
        robustness_cli.parse_args(["--run-dir", str(RUN), "--out", str(out), *extra])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_every_job_walks_the_runs_task_on_the_nominal_plant():
    base = {
        "accel_mps2": 0.7,
        "mass_kg": 30.0,
        "domain_randomization": 0.2,
        "push_impulse": 0.5,
        "sensor_latency_s": 0.006,
        "sensor_noise_scale": 3.0,
        "delay_compensation": True,
    }
    jobs = rb.make_jobs(["latency", "sensor_noise", "payload"], base, (SEED,), ENV_ID)
    assert jobs[0].family is None
    for job in jobs:
        assert job.env_kwargs["accel_mps2"] == 0.7 and job.env_kwargs["mass_kg"] == 30.0
        assert job.env_kwargs["domain_randomization"] == 0.0
        assert job.env_kwargs["push_impulse_msqrtgl"] == 0.0
        assert job.env_kwargs["perturbations"] == (
            ((job.family, job.magnitude),) if job.family == "payload" else ()
        )
        assert job.env_kwargs["delay_compensation"]  # the controller's setting: the run's
        latency = job.magnitude if job.family == "latency" else None
        noise = job.magnitude if job.family == "sensor_noise" else 1.0
        assert job.env_kwargs["sensor_latency_s"] == latency
        assert job.env_kwargs["sensor_noise_scale"] == noise
    swept = {(j.family, j.magnitude) for j in jobs[1:]}
    assert ("latency", 0.002) not in swept and ("payload", 1.0) not in swept  # shared
    assert ("latency", 0.010) in swept and ("payload", 2.5) in swept


def test_a_model_perturbation_scales_the_envs_own_randomisation():
    plain = gymnasium.make(ENV_ID, **KWARGS, domain_randomization=0.2)
    plain.reset(seed=SEED)
    trunk = plain.unwrapped.model.body("trunk").id
    randomised = float(plain.unwrapped.model.body_mass[trunk])
    env = _perturbed("payload", 1.3, domain_randomization=0.2)
    for _ in range(2):
        env.reset(seed=SEED)
        assert env.unwrapped.model.body_mass[trunk] == pytest.approx(1.3 * randomised)
    plain.close()
    env.close()


def _episodes(folder, controllers, seeds=(SEED, SEED + 1), fell=0.0):
    """A robustness evaluation's episode file: payload at 1.0 and 1.6, each controller."""
    folder.mkdir()
    columns = ("family", "magnitude", "controller", "seed", *rb.EPISODE_COLUMNS)
    rows = [
        {
            "family": "payload",
            "magnitude": magnitude,
            "controller": controller,
            "seed": seed,
            "fell": fell if magnitude > 1.0 else 0.0,
            "length_steps": 1000.0,
            "cost_of_transport": 0.3 + k,
            "speed_error_rms_mps": 0.1,
            "distance_m": 15.0,
            "return": 1.0,
        }
        for magnitude in (1.0, 1.6)
        for k, controller in enumerate(controllers)
        for seed in seeds
    ]
    rb.write_csv(rows, columns, folder / "robustness_episodes.csv")
    return folder


def test_the_comparison_puts_several_runs_controllers_in_one_table(tmp_path):
    robot = _episodes(tmp_path / "robot", ("policy", "nominal"))
    bench = _episodes(tmp_path / "bench", ("policy", "nominal"), fell=1.0)
    out = tmp_path / "both"
    argv = [
        "--source", f"robot={robot}", "--source", f"benchmark={bench}",
        "--source", f"its nominal={robot}:nominal", "--out", str(out),
    ]  # fmt: skip
    assert compare_cli.main(argv) == 0
    text = (out / "robustness.md").read_text()
    assert "| family | magnitude | robot | benchmark | its nominal |" in text
    # The robot survives x1.6 on every seed, the benchmark on none; costs per source.
    assert "| trunk payload | x trunk mass | 1.6+ | 1 only | 1.6+ |" in text
    assert "| trunk payload | 1.6 | 100% / 0% / 100% | 0.3 / n/a / 1.3 |" in text
    with (out / "robustness.csv").open(newline="") as handle:
        labels = [r["controller"] for r in csv.DictReader(handle)]
    assert set(labels) == {"robot", "benchmark", "its nominal"}
    assert (out / "robustness.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "sources, message",
    [
        (["a={robot}"], "2 to 6"),
        (["a={robot}", "a={bench}"], "given twice"),
        (["a={robot}", "b={robot}:teacher"], "not one of"),
        (["a={robot}", "b={other}"], "other magnitudes or seeds"),
        (["a={robot}", "b={tmp}/missing"], "cannot be read"),
        (["a={robot}", "nolabel"], "not LABEL=DIR"),
    ],
)
def test_a_bad_comparison_exits_2_and_writes_nothing(tmp_path, capsys, sources, message):
    robot = _episodes(tmp_path / "robot", ("policy", "nominal"))
    bench = _episodes(tmp_path / "bench", ("policy", "nominal"))
    other = _episodes(tmp_path / "other", ("policy",), seeds=(SEED, SEED + 2))
    out = tmp_path / "never"
    argv = ["--out", str(out)]
    for source in sources:
        argv += ["--source", source.format(robot=robot, bench=bench, other=other, tmp=tmp_path)]
    with pytest.raises(SystemExit) as exit_info:
        compare_cli.parse_args(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()
