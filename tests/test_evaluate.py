"""eval/evaluate.py and the MuJoCo sources of eval/recovery_curves.py on the committed run."""

from __future__ import annotations

import csv
import importlib.util
import itertools
import json
import math
import re
import shutil
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

from tendon_walker_env.analysis import curve_bins, curve_coverage, curve_csv, curves
from tendon_walker_env.evaluation import evaluator as evaluation
from tendon_walker_env.evaluation import suite
from tendon_walker_env.runs import metadata

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "docs" / "runs" / "bench_accel0.7_seed0"
STEPS = "250"  # 5 s at 30 kg: 4-5 whole cycles, two or three with an acceleration


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "eval" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


evaluate = _script("evaluate")
recovery_curves = _script("recovery_curves")


def _read(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open(newline="") as handle:
        reader = csv.DictReader(handle)
        return list(reader.fieldnames or []), list(reader)


def test_evaluate_writes_every_column_and_row(tmp_path):
    out = tmp_path / "ev"
    argv = ["--run-dir", str(RUN), "--out", str(out), "--seeds", "2", "--accels", "0", "0.7"]
    assert evaluate.main([*argv, "--max-episode-steps", STEPS, "--workers", "1"]) == 0
    header, rows = _read(out / "evaluation.csv")
    assert tuple(header) == suite.COLUMNS
    episodes = [r for r in rows if r["level"] == "episode"]
    cycles = [r for r in rows if r["level"] == "cycle"]
    assert {r["level"] for r in rows} == {"episode", "cycle"}
    for controller in ("policy", "nominal"):
        mine = [r for r in episodes if r["controller"] == controller]
        # One row per case x seed, each case with both held-out seeds.
        assert sorted((float(r["accel_mps2"]), int(r["seed"])) for r in mine) == [
            (a, s) for a in (0.0, 0.7) for s in (2_000_000, 2_000_001)
        ]
        ok = [r for r in cycles if r["controller"] == controller and r["status"] == "ok"]
        matched = [r for r in cycles if r["matched_to"] == controller]
        assert ok and len(matched) == len(ok)  # the model walked every ok cycle once
        model_episodes = [r for r in episodes if r["matched_to"] == controller]
        assert len(model_episodes) == len({(r["accel_mps2"], r["seed"]) for r in ok})
        for row in mine:
            assert float(row["fell"]) in (0.0, 1.0) and float(row["distance_m"]) > 0.0
            for column in ("recovery_ratio", "cost_of_transport", "tracking_rms_rad"):
                assert math.isfinite(float(row[column])), column
        for row in mine:  # up and down apart: both NaN without ramps, signed as measured
            up, down = float(row["achieved_up_accel_mps2"]), float(row["achieved_down_accel_mps2"])
            if float(row["accel_mps2"]) == 0.0:
                assert math.isnan(up) and math.isnan(down)
            assert not up < -3.0 and not down > 3.0
        for row in ok:
            assert math.isnan(float(row["achieved_up_accel_mps2"]))  # an episode figure
            assert abs(float(row["achieved_accel_mps2"])) < 3.0
            assert 0.0 < float(row["cycle_duration_s"]) < 3.0
            assert math.isfinite(float(row["recovery_ratio_cavagna"]))
    assert all(r["run"] == str(RUN) for r in episodes if r["controller"] == "policy")
    text = (out / "evaluation.md").read_text()
    assert "policy - nominal" in text and "Distance from the analytic model" in text
    assert (out / "evaluation.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cycle_rows_agree_with_the_episode_metrics():
    """The per-cycle ratios are the env's, as the episode metrics average them."""
    config, checkpoint = evaluation.load_run(RUN, "best")
    evaluator = evaluation.Evaluator(
        config.env_id, config.env_kwargs, [2_000_000], record_cycles=True, max_episode_steps=400
    )
    try:
        (episode,) = evaluator.run(evaluation.checkpoint_act(checkpoint))
        (cycles,) = evaluator.cycles()
    finally:
        evaluator.close()
    ratios = [c["recovery_ratio"] for c in cycles if math.isfinite(c["recovery_ratio"])]
    assert len(cycles) >= 6 and len(ratios) >= len(cycles) - 1
    assert np.mean(ratios) == pytest.approx(episode["recovery_ratio"], rel=1e-12)
    assert sum(c["distance_m"] for c in cycles) < episode["distance_m"]
    for before, cycle in itertools.pairwise(cycles):
        assert cycle["start_step"] == before["start_step"] + round(before["duration_s"] / 0.02)
        if math.isfinite(cycle["achieved_accel_mps2"]) and math.isfinite(
            before["achieved_accel_mps2"]
        ):
            assert cycle["start_speed_mps"] == pytest.approx(before["end_speed_mps"])


class _UniformAcceleration(gymnasium.Env):
    """A walker whose position follows x = v0 t + a t^2 / 2 exactly, with a cycle every
    ``period`` steps and an energy ratio per cycle: the cycle estimator's known answer."""

    observation_space = gymnasium.spaces.Box(-1.0, 1.0, (1,))
    action_space = gymnasium.spaces.Box(-1.0, 1.0, (1,))
    dt, mass_kg, gravity_mps2 = 0.02, 30.0, 9.81
    v0, accel, period, power_w = 0.6, 0.25, 37, 50.0

    def reset(self, *, seed=None, options=None):
        self.k = 0
        return np.zeros(1), self._info()

    def step(self, action):
        self.k += 1
        return np.zeros(1), 0.0, False, self.k >= 400, self._info()

    def _info(self):
        t = self.k * self.dt
        cycles = (self.k + 11) // self.period  # the episode starts inside a cycle
        return {
            "cycle_count": cycles,
            "x_position": self.v0 * t + self.accel * t**2 / 2,
            "target_velocity": self.v0 + self.accel * t,
            "tracking_rms": 0.01 * (1 + self.k % 2),
            "actuator_positive_work": self.power_w * t,
            # At the 4th boundary the env has no new ratio and repeats the last one.
            "recovery_ratio": 0.5 + 0.01 * (3 if cycles == 4 else cycles) if cycles > 1 else None,
            "recovery_ratio_cavagna": 0.3 if cycles > 1 else None,
        }


def test_cycle_estimator_recovers_a_known_uniform_acceleration():
    env = evaluation.CycleRecorder(_UniformAcceleration())
    env.reset(seed=0)
    truncated = False
    while not truncated:
        *_, truncated, _ = env.step(np.zeros(1))
    cycles = env.cycles()
    fake = _UniformAcceleration
    duration = fake.period * fake.dt
    assert len(cycles) == (400 + 11) // fake.period - 1
    inner = cycles[1:-1]
    assert [math.isnan(c["achieved_accel_mps2"]) for c in cycles] == [True] + [False] * len(
        inner
    ) + [True]
    for c in cycles:
        start_s = c["start_step"] * fake.dt
        assert c["duration_s"] == pytest.approx(duration)
        # The mean speed over a cycle of a uniformly accelerating body is its mid-cycle speed.
        mid = fake.v0 + fake.accel * (start_s + duration / 2)
        assert c["cycle_speed_mps"] == pytest.approx(mid, rel=1e-12)
        assert c["cost_of_transport"] == pytest.approx(
            fake.power_w * duration / (fake.mass_kg * fake.gravity_mps2 * c["distance_m"])
        )
        assert c["tracking_rms_rad"] == pytest.approx(math.sqrt((0.01**2 + 0.02**2) / 2), 1e-2)
    for c in inner:
        start_s = c["start_step"] * fake.dt
        assert c["achieved_accel_mps2"] == pytest.approx(fake.accel, rel=1e-9)
        assert c["start_speed_mps"] == pytest.approx(fake.v0 + fake.accel * start_s, rel=1e-9)
        # The target speed, integrated per step, through the same estimator.
        assert c["target_accel_mps2"] == pytest.approx(fake.accel, rel=1e-9)
    # A cycle's ratio is the env's at its end; a repeated one (no new value) is not credited.
    ratios = [c["recovery_ratio"] for c in cycles[:4]]
    assert ratios[:2] == pytest.approx([0.52, 0.53]) and math.isnan(ratios[2])
    assert ratios[3] == pytest.approx(0.55)


def _copy_run(tmp_path: Path) -> Path:
    run = tmp_path / "run"
    run.mkdir()
    for name in ("config.yaml", "metadata.json"):
        shutil.copy(RUN / name, run / name)
    shutil.copytree(RUN / "best", run / "best")
    shutil.copytree(RUN / "final", run / "final")
    return run


def _corrupt_model(run: Path) -> str:
    (run / "best" / "model.zip").write_bytes(b"not a zip")
    return "best/model.zip does not match"


def _missing_model(run: Path) -> str:
    (run / "best" / "model.zip").unlink()
    return "best/model.zip is missing"


def _other_statistics(run: Path) -> str:
    # Another run's statistics, of the same shape (the benchmark run's best checkpoint may
    # be its final one, whose statistics are then the same file).
    other = ROOT / "docs" / "runs" / "mass80_accel0.7_seed0" / "best" / "statistics.npz"
    shutil.copy(other, run / "best" / "statistics.npz")
    return "best/statistics.npz does not match"


def _missing_statistics(run: Path) -> str:
    (run / "best" / "statistics.npz").unlink()
    return "best/statistics.npz is missing"


def _corrupt_manifest(run: Path) -> str:
    (run / "best" / "checkpoint.json").write_text("{")
    return "best/checkpoint.json is corrupt"


def _moved_block(run: Path) -> str:
    metadata = json.loads((run / "metadata.json").read_text())
    metadata["env"]["observation_structure"]["forward_speed"] = [15, 16]
    (run / "metadata.json").write_text(json.dumps(metadata))
    return "metadata.json records observation_structure"


def _fewer_actuators(run: Path) -> str:
    metadata = json.loads((run / "metadata.json").read_text())
    metadata["env"]["action_shape"] = [6]
    (run / "metadata.json").write_text(json.dumps(metadata))
    return "metadata.json records action_shape"


def _other_controller_gain(run: Path) -> str:
    metadata = json.loads((run / "metadata.json").read_text())
    metadata["env"]["settings"]["controller"]["placement_cv"] += 0.1
    (run / "metadata.json").write_text(json.dumps(metadata))
    return "controller.placement_cv: recorded"


def _bad_config(run: Path) -> str:
    (run / "config.yaml").write_text("env_id: TendonWalker-v0\nbogus_key: 1\n")
    return "config.yaml is not a valid training configuration"


@pytest.mark.parametrize(
    "damage",
    [
        _corrupt_model,
        _missing_model,
        _other_statistics,
        _missing_statistics,
        _corrupt_manifest,
        _moved_block,
        _fewer_actuators,
        _other_controller_gain,
        _bad_config,
    ],
)
def test_a_bad_run_directory_exits_2_naming_the_file_and_writes_nothing(tmp_path, capsys, damage):
    run = _copy_run(tmp_path)
    message = damage(run)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exit_info:
        evaluate.main(["--run-dir", str(run), "--out", str(out), "--seeds", "1"])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()
    # The same check guards the policy source of the recovery curves.
    with pytest.raises(SystemExit) as exit_info:
        recovery_curves.main(["--source", "policy", "--run-dir", str(run), "--out", str(out)])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--checkpoint", "newest"], "argument --checkpoint"),
        (["--checkpoint", "123"], "checkpoints/step_000000123 is not a complete checkpoint"),
        (["--accels", "2"], "argument --accels"),
        (["--accels", "0.7", "0.7"], "--accels repeats 0.7"),
        (["--seeds", "0"], "argument --seeds"),
        (["--workers", "0"], "argument --workers"),
    ],
)
def test_bad_flags_exit_2(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exit_info:
        evaluate.main(["--run-dir", str(RUN), "--out", str(out), *args])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_not_a_run_directory_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        evaluate.main(["--run-dir", str(tmp_path), "--out", str(tmp_path / "out")])
    assert exit_info.value.code == 2
    assert "is not a run directory" in capsys.readouterr().err


def test_recovery_curves_nominal_writes_the_analytic_columns_and_more(tmp_path):
    out = tmp_path / "fig5"
    argv = ["--source", "nominal", "--out", str(out), "--masses", "30", "--speeds", "0.8"]
    argv += ["--seeds", "1", "--ramp-accels", "0.6", "--max-episode-steps", STEPS]
    assert recovery_curves.main([*argv, "--workers", "1", "--no-progress"]) == 0
    header, rows = _read(out / "recovery_curves_mujoco_nominal.csv")
    assert tuple(header[: len(curves.CSV_COLUMNS)]) == curves.CSV_COLUMNS
    assert tuple(header) == curve_bins.MUJOCO_COLUMNS
    assert {"seed", "cycle"} <= set(header)
    assert rows and {r["source"] for r in rows} == {"nominal"}
    # One steady walk and one ramp walk, one seed each.
    assert {float(r["profile_accel_mps2"]) for r in rows} == {0.0, 0.6}
    for name in (
        "recovery_curves_mujoco_nominal.png",
        "recovery_curves_mujoco_nominal_cavagna.png",
    ):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    claims = (out / "claims_mujoco_nominal.md").read_text()
    assert "Claims not judged: they compare two masses" in claims
    # Two walks, neither falls; flight is reported; the panel's reach is a table cell.
    assert "2 walks, 0 fell; flight (no foot touching, steps) mean" in claims
    assert re.search(r"\| 30 kg \| [-+]\d\.\d\d\.\.[-+]\d\.\d\d \(\d\.\d\d s\) \|", claims)


def test_recovery_curves_combined_overlays_the_three_sources(tmp_path, capsys):
    out = tmp_path / "fig5"
    with pytest.raises(SystemExit) as exit_info:
        recovery_curves.main(["--source", "combined", "--out", str(out)])
    assert exit_info.value.code == 2
    assert "recovery_curves.csv: run --source analytic first" in capsys.readouterr().err
    grid = ["--masses", "30", "--speeds", "0.8"]
    assert recovery_curves.main(["--source", "analytic", "--out", str(out), *grid]) == 0
    nominal = ["--source", "nominal", "--out", str(out), *grid, "--seeds", "2"]
    nominal += ["--ramp-accels", "0.6", "--max-episode-steps", "400", "--min-cycles", "2"]
    assert recovery_curves.main([*nominal, "--workers", "1", "--no-progress"]) == 0
    argv = ["--source", "combined", "--out", str(out), *grid, "--min-cycles", "2"]
    assert recovery_curves.main(argv) == 0
    for name in ("recovery_curves_combined.png", "recovery_curves_combined_cavagna.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (out / "recovery_curves_combined.md").read_text()
    assert "| nominal | 30 kg | 0.8 m/s | generalised |" in text


def test_recovery_curves_policy_says_when_a_mass_has_no_run(tmp_path):
    out = tmp_path / "fig5"
    argv = ["--source", "policy", "--run-dir", str(RUN), "--out", str(out)]
    argv += ["--masses", "0.5", "30", "--seeds", "1", "--max-episode-steps", STEPS]
    assert recovery_curves.main([*argv, "--workers", "1", "--no-progress"]) == 0
    rows = curve_csv.read_mujoco_csv(out / "recovery_curves_mujoco_policy.csv")
    assert rows and {r["mass_kg"] for r in rows} == {30.0}
    assert {r["run"] for r in rows} == {str(RUN)}
    claims = (out / "claims_mujoco_policy.md").read_text()
    assert "no policy run at 0.5 kg" in claims and "(the paper's pair) not judged" in claims


def _cycle(accel: float, speed: float = 0.8, rr: float = 0.5) -> dict:
    return {
        "source": "nominal",
        "mass_kg": 30.0,
        "speed_mps": speed,
        "accel_achieved_mps2": accel,
        "recovery_ratio": rr,
        "recovery_ratio_cavagna": rr / 2,
        "cost_of_transport": 1.0,
        "valid": True,
    }


def test_binning_never_reports_a_bin_without_enough_cycles():
    rng = np.random.default_rng(0)
    rows = [
        _cycle(a, s)
        for a, s in zip(rng.normal(0, 0.4, 300), rng.uniform(0.55, 1.0, 300), strict=True)
    ]
    rows += [{**_cycle(0.0), "valid": False, "recovery_ratio": float("nan")}] * 50
    bins = curve_bins.Bins((0.6, 0.7, 0.8, 0.9), tuple(np.linspace(-1.2, 1.2, 13)), min_cycles=8)
    binned = curve_bins.bin_cycles(rows, bins)
    assert len(binned) == 4 * 13
    assert any(r["valid"] for r in binned) and any(not r["valid"] for r in binned)
    for r in binned:
        inside = [
            c
            for c in rows
            if c["valid"]
            and abs(c["speed_mps"] - r["speed_mps"]) <= 0.05 + 1e-12
            and abs(c["accel_achieved_mps2"] - r["accel_mps2"]) <= 0.1 + 1e-12
        ]
        assert r["cycles"] == len(inside)
        assert r["valid"] == (len(inside) >= 8)
        if not r["valid"]:
            assert math.isnan(r["recovery_ratio"]) and math.isnan(r["recovery_ratio_sd"])
    # Only drawn bins reach the claims: a curve of too-few-cycle bins has no slope.
    span = curve_coverage.reached_range(binned, 30.0)
    assert span is not None and -1.2 < span[0] and span[1] < 1.2


def test_panel_coverage_is_the_longest_gap_free_span():
    def row(speed, accel, valid):
        return {"mass_kg": 30.0, "speed_mps": speed, "accel_mps2": accel, "valid": valid}

    accels = [round(a, 1) for a in np.linspace(-1.2, 1.2, 13)]
    # 0.6 m/s: -0.4..+0.6 drawn, a gap at +0.8, +1.0 drawn again.
    drawn = {-0.4, -0.2, 0.0, 0.2, 0.4, 0.6, 1.0}
    binned = [row(0.6, a, a in drawn) for a in accels]
    binned += [row(0.7, a, a in {-0.8, -0.6, 0.4, 0.6}) for a in accels]  # two equal runs
    binned += [row(0.8, a, True) for a in accels]
    binned += [row(0.9, a, False) for a in accels]
    assert curve_coverage.panel_coverage(binned, 30.0, 0.6) == (-0.4, 0.6, True)
    assert curve_coverage.panel_coverage(binned, 30.0, 0.7) == (0.4, 0.6, True)  # the nearer 0
    assert curve_coverage.panel_coverage(binned, 30.0, 0.8) == (-1.2, 1.2, False)
    assert curve_coverage.panel_coverage(binned, 30.0, 0.9) is None
    assert curve_coverage.panel_coverage(binned, 80.0, 0.8) is None
    table = curve_coverage.coverage_markdown(binned, [30.0, 80.0])
    assert "| 30 kg | -0.4..+0.6 + | +0.4..+0.6 + | -1.2..+1.2 | none |" in table
    assert "| 80 kg | none | none | none | none |" in table


def test_panel_reach_is_the_walks_speed_range_over_one_cycle():
    def cycle(speed, duration, valid=True, mass=30.0):
        return {"mass_kg": mass, "speed_mps": speed, "cycle_duration_s": duration, "valid": valid}

    rows = [cycle(0.6, 0.8), cycle(0.62, 1.0), cycle(0.58, 0.9), cycle(0.3, 1.2), cycle(1.1, 0.7)]
    rows += [cycle(2.0, 0.5, valid=False), cycle(1.5, 0.5, mass=80.0)]  # neither counts
    low, high, duration = curve_coverage.panel_reach(rows, 30.0, 0.6, 0.05)
    assert duration == pytest.approx(0.9)  # the median of the panel's three cycles
    assert low == pytest.approx((0.3 - 0.6) / 0.9) and high == pytest.approx((1.1 - 0.6) / 0.9)
    # A walker that never leaves the panel's speed cannot reach any acceleration.
    steady = [cycle(0.6, 1.0), cycle(0.6, 1.0)]
    assert curve_coverage.panel_reach(steady, 30.0, 0.6, 0.05) == (0.0, 0.0, 1.0)
    assert curve_coverage.panel_reach(rows, 30.0, 0.8, 0.05) is None
    table = curve_coverage.reach_markdown(rows, [30.0, 80.0], [0.6, 0.8], 0.05)
    assert "| 30 kg | -0.33..+0.56 (0.90 s) | none |" in table
    assert "| 80 kg | none | none |" in table


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: suite.Case(0.0, None, 0.7), "mass_kg"),
        (lambda: suite.Case(30.0, -1.0, 0.7), "speed_mps"),
        (lambda: suite.Case(30.0, None, 1.5), "accel_mps2"),
        (lambda: suite.Job(suite.Case(30.0, None, 0.0), {}, (), ("nominal",)), "seeds"),
        (lambda: suite.Job(suite.Case(30.0, None, 0.0), {}, (1,), ("random",)), "controllers"),
        (lambda: suite.Job(suite.Case(30.0, None, 0.0), {}, (1,), ("policy",)), "run_dir"),
    ],
)
def test_cases_and_jobs_reject_bad_values(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_bins_reject_bad_settings():
    with pytest.raises(ValueError, match="min_cycles"):
        curve_bins.Bins((0.8,), (-1.0, 0.0, 1.0), min_cycles=0)
    with pytest.raises(ValueError, match="accels_mps2"):
        curve_bins.Bins((0.8,), (0.0,))


@pytest.mark.slow
def test_two_workers_give_the_same_rows_as_one(tmp_path):
    jobs = suite.nominal_curve_jobs([30.0], [0.8], [2_000_000], [0.6], max_episode_steps=150)
    one = suite.walk(jobs, workers=1, progress=False)
    two = suite.walk(jobs, workers=2, progress=False)
    assert len(one) == len(two) > 2
    for a, b in zip(one, two, strict=True):
        assert a.keys() == b.keys()
        for key in a:
            same = a[key] == b[key] or (
                isinstance(a[key], float) and math.isnan(a[key]) and math.isnan(b[key])
            )
            assert same, key


def test_checkpoint_layout_matches_the_committed_run():
    config, checkpoint = evaluation.load_run(RUN, "final")
    assert metadata.load_metadata(RUN)["env"]["observation_shape"] == [47]
    assert checkpoint.manifest["reason"] == "final" and config.env_kwargs["accel_mps2"] == 0.7


def test_policy_on_the_nominal_walks_keeps_its_run_keywords():
    seeds = evaluation.held_out_seeds(2)
    own = suite.policy_curve_jobs([RUN], seeds)
    walks = suite.policy_curve_jobs([RUN], seeds, tasks="nominal", speeds_mps=(0.7, 0.8))
    nominal = suite.nominal_curve_jobs([30.0], (0.7, 0.8), seeds)
    assert [job.case for job in own] == [suite.Case(30.0, None, 0.7)]
    assert [job.case for job in walks] == [job.case for job in nominal]
    for job, reference in zip(walks, nominal, strict=True):
        assert job.controllers == ("policy",) and job.run_dir == str(RUN)
        assert {k: job.env_kwargs[k] for k in reference.env_kwargs} == reference.env_kwargs
        assert job.env_kwargs["residual_scale"] == own[0].env_kwargs["residual_scale"]
    with pytest.raises(ValueError, match="tasks"):
        suite.policy_curve_jobs([RUN], seeds, tasks="any")


def test_nominal_curve_env_kwargs_reach_every_walk_and_cannot_replace_the_grid():
    seeds = evaluation.held_out_seeds(1)
    default = suite.nominal_curve_jobs([30.0], (0.7,), seeds, (0.6,))
    preset = suite.nominal_curve_jobs(
        [30.0], (0.7,), seeds, (0.6,), env_kwargs={"pre_push_off": True}
    )
    assert [job.case for job in preset] == [job.case for job in default]
    for job, reference in zip(preset, default, strict=True):
        assert job.env_kwargs == {**reference.env_kwargs, "pre_push_off": True}
    with pytest.raises(ValueError, match=r"speed_mps: the Fig\. 5 walks set these"):
        suite.nominal_curve_jobs([30.0], (0.7,), seeds, env_kwargs={"speed_mps": 1.0})


def _refused_by_recovery_curves(refusals, base, capsys) -> None:
    """Every ``(argv, message)`` of ``refusals`` (with ``base`` after it) exits 2 with
    ``message`` in its error."""
    for argv, message in refusals:
        with pytest.raises(SystemExit) as exit_info:
            recovery_curves.parse_args([*argv, *base])
        assert exit_info.value.code == 2
        assert message in capsys.readouterr().err


def test_recovery_curves_env_kwargs_is_typed_by_the_env_and_only_for_nominal(tmp_path, capsys):
    out = tmp_path / "fig5"
    base = ["--out", str(out), "--masses", "30", "--speeds", "0.8", "--seeds", "1"]
    refusals = (
        (["--source", "nominal", "--env-kwargs", "pre_push_off=maybe"], "pre_push_off"),
        (["--source", "nominal", "--env-kwargs", "no_such_keyword=1"], "no_such_keyword"),
        (["--source", "nominal", "--env-kwargs", "accel_mps2=1"], "set these themselves"),
        (["--source", "nominal", "--env-kwargs", "pre_push_off"], "expected KEY=VALUE"),
        (["--source", "analytic", "--env-kwargs", "pre_push_off=true"], "for --source nominal"),
    )
    _refused_by_recovery_curves(refusals, base, capsys)
    assert not out.exists()
    args = recovery_curves.parse_args(
        ["--source", "nominal", "--env-kwargs", "pre_push_off=true", *base]
    )
    assert args.jobs and all(job.env_kwargs["pre_push_off"] is True for job in args.jobs)


def test_nominal_on_a_training_task_walks_the_runs_env_keywords_at_each_mass():
    """``--task fig5``: the nominal walks what ``train/ppo.py --hyperparams fig5`` trains
    on, the file's mass overrides applied per mass, ``--env-kwargs`` over them."""
    from tendon_walker_env.config.hyperparameters import resolve_train_config

    seeds = evaluation.held_out_seeds(2)
    jobs = suite.nominal_task_jobs([0.5, 30.0], seeds, "fig5", 200, {"pre_push_off": True})
    for job, mass in zip(jobs, (0.5, 30.0), strict=True):
        trained = resolve_train_config("fig5", env_kwargs={"mass_kg": mass}).env_kwargs
        assert job.env_kwargs == {**trained, "pre_push_off": True}
        assert job.case == suite.Case(mass, 0.6, 1.2) and job.controllers == ("nominal",)
        assert job.seeds == tuple(seeds) and job.max_episode_steps == 200
    assert jobs[0].env_kwargs["speed_max_mps"] == 0.9 and jobs[1].env_kwargs["speed_levels"] == 10
    with pytest.raises(ValueError, match="mass_kg: the walks' masses are --masses"):
        suite.nominal_task_jobs([30.0], seeds, "fig5", env_kwargs={"mass_kg": 80.0})
    with pytest.raises(ValueError, match="not_shipped"):
        suite.nominal_task_jobs([30.0], seeds, "not_shipped")


def test_recovery_curves_task_is_for_the_nominal_and_replaces_its_curve_walks(tmp_path, capsys):
    out = tmp_path / "fig5"
    base = ["--out", str(out), "--masses", "30", "--speeds", "0.8", "--seeds", "1"]
    refusals = (
        (["--source", "analytic", "--task", "fig5"], "--task is for --source nominal"),
        (["--source", "nominal", "--task", "fig5", "--ramp-accels", "0.3"], "--ramp-accels is"),
        (["--source", "nominal", "--task", "nope"], "--task nope:"),
        (["--source", "nominal", "--task", "fig5", "--env-kwargs", "mass_kg=3"], "--masses"),
    )
    _refused_by_recovery_curves(refusals, base, capsys)
    assert not out.exists()
    args = recovery_curves.parse_args(
        ["--source", "nominal", "--task", "fig5", "--env-kwargs", "speed_levels=5", *base]
    )
    assert [job.case for job in args.jobs] == [suite.Case(30.0, 0.6, 1.2)]
    assert args.jobs[0].env_kwargs["speed_profile"] == "levels"
    assert args.jobs[0].env_kwargs["speed_levels"] == 5


def test_the_push_off_task_file_keeps_the_fig5_levels_at_the_panels_speeds():
    """``eval/data/fig5_push_off_task.yml``: the fig5 task on the push-off walk, its speed
    levels still 0.1 m/s apart and through the panels' speeds each walker reaches (0.6 and
    0.7 m/s at 0.5 kg, 0.6-0.9 m/s at 30 and 80 kg), above the slowest levels of fig5."""
    task = ROOT / "eval" / "data" / "fig5_push_off_task.yml"
    panels = {0.5: (0.6, 0.7), 30.0: (0.6, 0.7, 0.8, 0.9), 80.0: (0.6, 0.7, 0.8, 0.9)}
    for mass, job in zip(panels, suite.nominal_task_jobs(list(panels), [0], task), strict=True):
        kw = job.env_kwargs
        fig5 = suite.nominal_task_jobs([mass], [0], "fig5")[0].env_kwargs
        assert kw["pre_push_off"] is True and not fig5["pre_push_off"]
        assert {k: kw[k] for k in ("speed_profile", "accel_mps2", "gait_actions")} == {
            k: fig5[k] for k in ("speed_profile", "accel_mps2", "gait_actions")
        }
        levels = np.linspace(kw["speed_min_mps"], kw["speed_max_mps"], kw["speed_levels"])
        assert np.allclose(np.diff(levels), 0.1)
        assert all(np.isclose(levels, v).any() for v in panels[mass])
        assert kw["speed_min_mps"] > fig5["speed_min_mps"]
