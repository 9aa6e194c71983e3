"""The training suite: config and hyperparameter files, episode metrics, the run directory,
resume, interruption, determinism and the command line's refusals."""

import io
import json
import math
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from tensorboard.backend.event_processing import event_accumulator

from tendon_walker_env.config.goals import METRIC_GOALS
from tendon_walker_env.config.hyperparameters import (
    DEFAULT_HYPERPARAMETERS,
    hyperparameter_file,
    resolve_train_config,
)
from tendon_walker_env.config.train import (
    ENV_FLAG_KEYWORDS,
    PPOConfig,
    TrainConfig,
    env_kwargs_from_strings,
)
from tendon_walker_env.config.walk import STRING_NAMES
from tendon_walker_env.evaluation.evaluator import Evaluator
from tendon_walker_env.runs import checkpoints, config_file, layout, metadata, results
from tendon_walker_env.runs import run_dir as rd
from tendon_walker_env.tasks.metrics import EpisodeMetrics
from tendon_walker_env.training import callbacks
from tendon_walker_env.training.trainer import make_ppo, make_training_env, normalize, train

ROOT = Path(__file__).resolve().parents[1]
PPO_CLI = ROOT / "train" / "ppo.py"
sys.path.insert(0, str(ROOT / "train"))
import ppo as ppo_cli  # noqa: E402

ACCEL = ENV_FLAG_KEYWORDS["accel"]
MASS = ENV_FLAG_KEYWORDS["mass"]


def tiny(**changes) -> TrainConfig:
    """A run of a few rollouts of 128 steps, one evaluation episode."""
    config = TrainConfig.from_dict(
        {
            "env_kwargs": {ACCEL: 0.7},
            "total_timesteps": 512,
            "n_envs": 2,
            "checkpoint_every_steps": 256,
            "eval_every_steps": 256,
            "eval_episodes": 1,
            "ppo": {"n_steps": 64, "batch_size": 64, "n_epochs": 2},
        }
    )
    return config.replace(**changes)


def scalars(run: Path, tb_run: str = "") -> dict[str, list[tuple[int, float]]]:
    accumulator = event_accumulator.EventAccumulator(
        str(run / layout.TB_DIR / tb_run), size_guidance={event_accumulator.SCALARS: 0}
    )
    accumulator.Reload()
    return {
        tag: [(e.step, e.value) for e in accumulator.Scalars(tag)]
        for tag in accumulator.Tags()["scalars"]
    }


def policy_parameters(checkpoint: Path) -> list[torch.Tensor]:
    model = checkpoints.load_checkpoint(checkpoint).model
    return [p.detach().clone() for p in model.policy.parameters()]


# --------------------------------------------------------------------------- config
def test_hyperparameter_file_resolves_every_env_keyword_and_the_mass_override():
    config = resolve_train_config(DEFAULT_HYPERPARAMETERS, env_kwargs={ACCEL: 0.7})
    assert config.env_kwargs[ACCEL] == 0.7
    assert config.n_envs == 32 and config.vec_env == "parallel" and config.torch_threads == 1
    entry = yaml.safe_load(hyperparameter_file(DEFAULT_HYPERPARAMETERS).read_text())
    for key, value in entry["TendonWalker-v0"]["env_kwargs"].items():
        assert config.env_kwargs[key] == value
    assert config.policy_kwargs == TrainConfig().policy_kwargs  # the file repeats no default
    assert config.total_timesteps == TrainConfig().total_timesteps
    assert config.normalize_observations and config.normalize_rewards
    small = resolve_train_config(DEFAULT_HYPERPARAMETERS, env_kwargs={MASS: 0.5})
    assert small.env_kwargs[MASS] == 0.5  # its speeds follow from the mass in the env
    assert TrainConfig.from_dict(config.to_dict()) == config
    # Everything the env accepts is in the resolved config, defaults included.
    assert set(config.env_kwargs) >= set(ENV_FLAG_KEYWORDS.values()) | {"residual_scale"}


SPEED_SETTINGS = {
    "n_envs": 2,
    "vec_env": "inline",
    "ppo": {
        "n_steps": 1024,
        "batch_size": 64,
        "n_epochs": 10,
        "learning_rate": 3.0e-4,
        "learning_rate_end": None,
    },
    "policy_kwargs": {"fused_adam": False},
}
"""The training-speed settings the shipped fig5 and robust runs were trained with (the
defaults of their day), which the fast defaults replaced; everything else of theirs is what
their hyperparameter file resolves to."""


def _with_speed_of_the_shipped_runs(config: dict) -> dict:
    config = dict(config)
    for key, value in SPEED_SETTINGS.items():
        config[key] = {**config[key], **value} if isinstance(value, dict) else value
    return config


NEW_SPELLINGS = {
    "strings",
    "string_stiffness_scale",
    "policy_period_s",
    "push_impulse_msqrtgl",
    "perturbations",
    "command_profiles",
    "capture_step",
    "sensor_latency_jitter_ticks",
    "alive_reward_weight",
    *(f"{t}_reward_scale" for t in ("tracking", "speed", "cost_of_transport", "recovery", "alive")),
    *(f"{s}_{p}" for s in STRING_NAMES for p in ("stiffness_mg_per_l", "slack_l")),
}
"""Keywords a run directory written before they had their current spelling (or existed)
lacks; its config reads the old spellings as them."""


@pytest.mark.parametrize("mass", ["0.5", "30", "80"])
def test_general_file_resolves_to_the_shipped_generalists(mass):
    """``--hyperparams general --mass M`` is docs/runs/general_<M>kg's configuration: the
    command envelope of that mass, on the push-off walk."""
    config = resolve_train_config("general", env_kwargs={"mass_kg": float(mass)}).to_dict()
    shipped = config_file.load_config(ROOT / "docs" / "runs" / f"general_{mass}kg").to_dict()
    assert config == shipped
    kwargs = config["env_kwargs"]
    assert kwargs["pre_push_off"] is True and kwargs["accel_mps2"] == 1.2
    assert set(kwargs["command_profiles"]) == {"alternating", "levels", "random", "steady"}


def test_robot_file_resolves_to_the_shipped_robot_run():
    """``--hyperparams robot`` is docs/runs/robot_30kg's configuration: the robust file's
    plant on the default walk's command envelope, with random pushes and the capture step."""
    config = resolve_train_config("robot").to_dict()
    shipped = config_file.load_config(ROOT / "docs" / "runs" / "robot_30kg").to_dict()
    assert {**config, "seed": shipped["seed"]} == shipped
    kwargs = config["env_kwargs"]
    assert kwargs["capture_step"] is True and kwargs["delay_compensation"] is True
    assert kwargs["push_impulse_msqrtgl"] == 0.5 and kwargs["pre_push_off"] is False
    assert set(kwargs["command_profiles"]) == {"alternating", "levels", "random", "steady"}


def test_robust_file_resolves_to_the_shipped_robust_run():
    """``--hyperparams robust --accel 0.7`` is docs/runs/robust_accel0.7_seed0's configuration:
    the benchmark's with latency, delay compensation and randomisation."""
    config = resolve_train_config("robust", env_kwargs={"accel_mps2": 0.7}).to_dict()
    path = ROOT / "docs" / "runs" / "robust_accel0.7_seed0" / "config.yaml"
    recorded = yaml.safe_load(path.open())
    shipped = config_file.load_config(path.parent).to_dict()  # later keywords take their defaults
    assert (
        set(shipped["env_kwargs"]) - set(recorded["env_kwargs"])
        == {
            "compensated_latency_s",
            "pre_push_off",
        }
        | NEW_SPELLINGS
    )
    assert _with_speed_of_the_shipped_runs(config) == shipped
    benchmark = resolve_train_config(
        DEFAULT_HYPERPARAMETERS, env_kwargs={"accel_mps2": 0.7}
    ).to_dict()
    changed = {k for k, v in config["env_kwargs"].items() if benchmark["env_kwargs"][k] != v}
    assert changed == {
        "sensor_latency_s",
        "delay_compensation",
        "domain_randomization",
    }


@pytest.mark.parametrize("mass", [0.5, 30.0, 80.0])
def test_fig5_file_resolves_to_the_shipped_fig5_runs(mass):
    """``--hyperparams fig5 --mass M`` is the configuration docs/runs/fig5_<M>kg was trained
    with, and differs from the benchmark's file only by the Fig. 5 task and the run's length."""
    config = resolve_train_config("fig5", env_kwargs={MASS: mass}).to_dict()
    run = ROOT / "docs" / "runs" / f"fig5_{mass:g}kg"
    recorded = yaml.safe_load((run / "config.yaml").open())
    # As this version reads the record: env keywords added since take their defaults.
    shipped = config_file.load_config(run).to_dict()
    assert (
        set(shipped["env_kwargs"]) - set(recorded["env_kwargs"])
        == {
            "delay_compensation",
            "compensated_latency_s",
            "pre_push_off",
        }
        | NEW_SPELLINGS
    )
    assert _with_speed_of_the_shipped_runs(config) == shipped
    benchmark = resolve_train_config(DEFAULT_HYPERPARAMETERS, env_kwargs={MASS: mass}).to_dict()
    differs = {k for k in config if config[k] != benchmark[k]}
    assert differs == {"env_kwargs", "total_timesteps"}
    task = {
        k for k in config["env_kwargs"] if config["env_kwargs"][k] != benchmark["env_kwargs"][k]
    }
    assert task == {
        "speed_mps",
        "accel_mps2",
        "speed_min_mps",
        "speed_max_mps",
        "speed_profile",
        "speed_levels",
        "gait_actions",
    }


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ({"ppo": {"lr": 0.1}}, "unknown key(s) 'lr'"),
        ({"ppo": {"learning_rate": "3e-4"}}, "write 3.0e-4"),
        ({"n_envs": 2.5}, "n_envs=2.5 has type float; expected an integer"),
        ({"policy_kwargs": {"net_arch": {"pi": [64, "x"]}}}, "net_arch.pi[1]='x'"),
        ({"env_kwargs": {"nope": 1}}, "unknown keyword argument(s) nope"),
        ({"env_kwargs": {"tendons": "yes"}}, "env_kwargs.tendons='yes'"),
        ({"ppo": {"batch_size": 8192}}, "ppo.batch_size=8192 is larger than a rollout"),
        ({"total_timesteps": -5}, "total_timesteps=-5 is outside"),
    ],
)
def test_a_wrong_key_or_type_in_the_file_is_an_error_naming_it(tmp_path, entry, message):
    path = tmp_path / "ppo.yml"
    path.write_text(yaml.safe_dump({"TendonWalker-v0": entry}))
    with pytest.raises(ValueError) as error:
        resolve_train_config(path)
    assert message in str(error.value)


def test_a_file_is_written_over_its_base_and_a_cycle_of_bases_is_an_error(tmp_path):
    (tmp_path / "over.yml").write_text(
        "TendonWalker-v0:\n  base: ppo\n  n_envs: 4\n  env_kwargs: {hold_cycles: 3}\n"
    )
    config = resolve_train_config(tmp_path / "over.yml")
    benchmark = resolve_train_config(DEFAULT_HYPERPARAMETERS)
    assert config.n_envs == 4 and config.env_kwargs["hold_cycles"] == 3
    assert config.env_kwargs["residual_scale"] == benchmark.env_kwargs["residual_scale"] == 0.4
    (tmp_path / "b.yml").write_text("TendonWalker-v0:\n  base: c.yml\n")
    (tmp_path / "c.yml").write_text("TendonWalker-v0:\n  base: b.yml\n")
    with pytest.raises(ValueError, match=r"base makes a cycle"):
        resolve_train_config(tmp_path / "b.yml")
    (tmp_path / "d.yml").write_text("TendonWalker-v0:\n  base: nope\n")
    with pytest.raises(
        ValueError,
        match=r"'nope': not a shipped file \(shipped: fig5, general, ppo, robot, robust, strings\)",
    ):
        resolve_train_config(tmp_path / "d.yml")


def test_env_kwargs_strings_are_typed_by_the_env_config():
    values = env_kwargs_from_strings(
        {
            "tendons": "false",
            "steady_cycles": "3",
            "control_period_s": "none",
            "healthy_pitch_range_rad": "-0.5,0.5",
            "actuation": "direct",
        }
    )
    assert values == {
        "tendons": False,
        "steady_cycles": 3,
        "control_period_s": None,
        "healthy_pitch_range_rad": (-0.5, 0.5),
        "actuation": "direct",
    }
    for pairs, message in (
        ({"tendons": "yes"}, "expected a bool"),
        ({"steady_cycles": "2.5"}, "expected an integer"),
        ({"__import__('os')": "1"}, "unknown keyword"),
        ({"residual_scale": "5"}, "residual_scale=5.0 is outside"),
    ):
        with pytest.raises(ValueError, match=message):
            env_kwargs_from_strings(pairs)


# --------------------------------------------------------------------------- metrics
def _target_speed_mps(step: int) -> float:
    """1 m/s; a ramp at +0.5 m/s^2 over steps 21-30 to 1.5, held over 31-40, a ramp at
    -0.5 over 41-50 back to 1 (dt 0.1 s: the target at the end of each step)."""
    if step <= 20:
        return 1.0
    if step <= 30:
        return 1.0 + 0.05 * (step - 20)
    if step <= 40:
        return 1.5
    if step <= 50:
        return 1.5 - 0.05 * (step - 40)
    return 1.0


def _hand_made_episode(metrics: EpisodeMetrics, speed_of_step) -> dict[str, float]:
    """80 steps of dt 0.1 s, a cycle every 10 (ends at steps 5, 15, ..., 75); the walker
    moves at ``speed_of_step(step)`` [m/s]; the target follows ``_target_speed_mps``."""
    base = {
        "cycle_count": 0,
        "x_position": 0.0,
        "recovery_ratio": None,
        "recovery_ratio_cavagna": None,
        "cost_of_transport": None,
        "tracking_rms": 0.1,
        "root_x_velocity": 1.0,
        "target_velocity": 1.0,
        "target_accel": 0.0,
        "reward_a": 0.0,
        "reward_b": 0.0,
    }
    metrics.reset(np.array([0.6, 0.8]), base)
    x, cycle = 0.0, 0
    for step in range(1, 81):
        target = _target_speed_mps(step)
        x += 0.1 * speed_of_step(step)
        if step % 10 == 5:
            cycle += 1
        info = {
            **base,
            "cycle_count": cycle,
            "x_position": x,
            "target_accel": 0.5 if 20 < step <= 30 else -0.5 if 40 < step <= 50 else 0.0,
            "target_velocity": target,
            "root_x_velocity": target + 0.2,
            "recovery_ratio": 0.4 + 0.05 * cycle,
            "recovery_ratio_cavagna": 0.3,
            "cost_of_transport": 0.8,
            "reward_a": 1.0,
            "reward_b": -0.5,
            "foot_contact": step % 8 != 0,  # 10 of the 80 steps in flight
        }
        metrics.step(np.array([2.0, 0.0]), np.array([0.6, 0.8]), 0.5, False, info)
    return metrics.summary()


def test_episode_metrics_of_a_hand_made_episode():
    """A walker that moves exactly at the target speed.  The ramps' windows are one cycle
    (1 s) wide: the up ramp runs from t0 = 2.1 s to t1 = 3.1 s, its windows' mean speeds are
    (9 x 1 + 1.05) / 10 = 1.005 before and (9 x 1.5 + 1.45) / 10 = 1.495 after, so it
    achieves 0.49 m/s^2; the down ramp (4.1-5.1 s) -0.495."""
    metrics = EpisodeMetrics(dt_s=0.1, nominal_command=slice(0, 2), residual_scale=0.5)
    m = _hand_made_episode(metrics, _target_speed_mps)
    assert set(METRIC_GOALS) <= set(m)
    assert m["return"] == pytest.approx(40.0) and m["length_steps"] == 80
    assert m["reward_a"] == pytest.approx(80.0) and m["reward_b"] == pytest.approx(-40.0)
    assert m["fell"] == 0.0 and m["distance_m"] == pytest.approx(
        sum(0.1 * _target_speed_mps(k) for k in range(1, 81))
    )
    assert m["cost_of_transport"] == 0.8
    assert m["tracking_rms_rad"] == pytest.approx(0.1)
    assert m["speed_error_rms_mps"] == pytest.approx(0.2)
    assert m["ramps"] == 2
    assert m["ramp_time_fraction"] == pytest.approx(20 / 80)  # two ramps of 1 s in 8 s
    assert m["ramp_up_accel_mps2"] == pytest.approx(0.49)
    assert m["ramp_down_accel_mps2"] == pytest.approx(-0.495)
    assert m["ramp_accel_mps2"] == pytest.approx((0.49 + 0.495) / 2)
    # The walker is the target: the target track's estimate is the same.
    assert m["ramp_target_accel_mps2"] == pytest.approx(m["ramp_accel_mps2"])
    assert m["ramp_accel_error_rms_mps2"] == pytest.approx(0.0, abs=1e-12)
    assert m["recovery_ratio"] == pytest.approx(np.mean(0.4 + 0.05 * np.arange(1, 9)))
    # Residual: clip(2) * 0.5 = 0.5 against a nominal of norm 1.
    assert m["residual_ratio"] == pytest.approx(0.5)
    assert m["flight_fraction"] == pytest.approx(10 / 80)


def test_episode_metrics_of_a_walker_that_ignores_the_ramps():
    """Walking on at 1 m/s: nothing achieved; the error is the target's own estimate, what a
    perfect tracker would have scored (0.49 and -0.495 m/s^2)."""
    metrics = EpisodeMetrics(dt_s=0.1, nominal_command=slice(0, 2), residual_scale=0.5)
    m = _hand_made_episode(metrics, lambda step: 1.0)
    assert m["ramps"] == 2
    assert m["ramp_accel_mps2"] == pytest.approx(0.0, abs=1e-12)
    assert m["ramp_up_accel_mps2"] == pytest.approx(0.0, abs=1e-12)
    assert m["ramp_accel_error_rms_mps2"] == pytest.approx(math.sqrt((0.49**2 + 0.495**2) / 2))
    assert m["ramp_target_accel_mps2"] == pytest.approx((0.49 + 0.495) / 2)


def test_episode_metrics_leave_out_a_ramp_that_runs_past_the_episode():
    metrics = EpisodeMetrics(dt_s=0.1, nominal_command=slice(0, 2), residual_scale=0.5)
    base = {"cycle_count": 0, "x_position": 0.0, "target_velocity": 1.0, "target_accel": 0.0}
    metrics.reset(np.array([0.6, 0.8]), base)
    for step in range(1, 31):
        info = {
            **base,
            "cycle_count": (step + 5) // 10,
            "x_position": 0.1 * step,
            "target_accel": 0.5 if step > 25 else 0.0,
            "root_x_velocity": 1.0,
            "tracking_rms": 0.0,
            "recovery_ratio": None,
            "recovery_ratio_cavagna": None,
            "cost_of_transport": None,
            "foot_contact": True,
        }
        metrics.step(np.zeros(2), np.array([0.6, 0.8]), 0.0, False, info)
    m = metrics.summary()
    assert m["ramps"] == 0 and math.isnan(m["ramp_accel_mps2"])
    assert math.isnan(m["ramp_accel_error_rms_mps2"])


def test_nominal_controller_metrics_on_the_real_env():
    # Seed 4: the nominal walk stalls (under 8 m in 20 s) on about 2 of 90 seeds, seed 3
    # among them (docs/controller.md); this test is about the metrics, not that.
    evaluator = Evaluator("TendonWalker-v0", {ACCEL: 0.7}, [4])
    (episode,) = evaluator.nominal()
    evaluator.close()
    assert episode["fell"] == 0.0 and episode["length_steps"] == 1000
    assert episode["residual_ratio"] == 0.0
    assert 0.3 < episode["recovery_ratio"] < 0.7 and 0.5 < episode["cost_of_transport"] < 3.0
    assert episode["ramps"] >= 2 and episode["ramp_target_accel_mps2"] > 0.15
    assert episode["ramp_up_accel_mps2"] > 0.0 > episode["ramp_down_accel_mps2"]
    assert 10.0 < episode["distance_m"] < 25.0


def test_the_residual_starts_near_zero():
    config = tiny()
    env = normalize(make_training_env(config, seed=0), config)
    model = make_ppo(config, env)
    obs = env.reset()
    actions = []
    for _ in range(20):
        action, _ = model.predict(obs, deterministic=True)
        actions.append(action)
        obs, *_ = env.step(np.zeros_like(action))
    env.close()
    # SB3's action head starts at 0.01 gain: at most 1 % of an actuator's limit here.
    residual_scale = config.env_kwargs["residual_scale"]
    assert np.abs(np.array(actions)).max() * residual_scale < 0.01
    assert math.exp(config.policy_kwargs.log_std_init) < 0.4


# --------------------------------------------------------------------------- run directory
@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "smoke"
    summary = train(tiny(), run, command=["python", "train/ppo.py", "--test"], verbose=0)
    return run, summary


def test_smoke_run_leaves_every_file_of_the_run_directory(smoke_run):
    run, summary = smoke_run
    assert summary.status == "finished" and summary.steps == 512
    assert config_file.load_config(run) == tiny()
    info = metadata.load_metadata(run)
    assert info["format_version"] == layout.FORMAT_VERSION and info["env_id"] == "TendonWalker-v0"
    assert info["env"]["observation_shape"] == [47] and info["env"]["action_shape"] == [10]
    assert info["env"]["observation_structure"]["nominal_command"] == [37, 47]
    assert set(info["packages"]) == set(metadata.PACKAGES) and info["packages"]["torch"]
    assert "commit" in info["git"] and len(info["sessions"]) == 1
    assert "train/ppo.py --test" in (run / layout.COMMAND_FILE).read_text()
    names = sorted(p.name for p in (run / layout.CHECKPOINTS_DIR).iterdir())
    assert names == ["step_000000256"]
    for checkpoint in (
        run / layout.CHECKPOINTS_DIR / "step_000000256",
        run / layout.BEST_DIR,
        run / layout.FINAL_DIR,
    ):
        assert sorted(p.name for p in checkpoint.iterdir()) == sorted(
            [layout.MODEL_FILE, layout.STATISTICS_FILE, layout.MANIFEST_FILE]
        )
        loaded = checkpoints.load_checkpoint(checkpoint)
        assert loaded.manifest["steps"] == loaded.model.num_timesteps
    assert checkpoints.read_manifest(run / layout.FINAL_DIR)["steps"] == 512
    assert "evaluation" in checkpoints.read_manifest(run / layout.BEST_DIR)
    rows = results.read_evaluations(run)
    assert [int(r["steps"]) for r in rows] == [0, 256, 512]
    assert float(rows[0]["nominal_return"]) == float(rows[-1]["nominal_return"])
    written = json.loads((run / layout.SUMMARY_FILE).read_text())
    assert written["steps"] == 512 and written["status"] == "finished"
    tags = scalars(run)
    for tag in (
        "eval/return",
        "eval_policy_minus_nominal/recovery_ratio",
        "time/fps",
        "train/std",
    ):
        assert tag in tags, tag
    assert [s for s, _ in tags["eval/return"]] == [0, 256, 512]
    nominal = scalars(run, "nominal")  # the nominal controller's TensorBoard run, same tags
    assert [s for s, _ in nominal["eval/return"]] == [0, 256, 512]
    assert "eval/cost_of_transport" in nominal and "eval_policy/return" not in tags
    assert not any(p.name.startswith(".") for p in run.rglob("*"))  # no temporary leftovers
    assert "falls" in summary.line() and "steps/s" in summary.line()


def test_a_checkpoint_with_statistics_of_another_is_refused(smoke_run, tmp_path):
    run, _ = smoke_run
    mixed = tmp_path / "mixed"
    shutil.copytree(run / layout.FINAL_DIR, mixed)
    shutil.copy(run / layout.CHECKPOINTS_DIR / "step_000000256" / layout.STATISTICS_FILE, mixed)
    with pytest.raises(layout.RunDirError, match=r"statistics\.npz does not match"):
        checkpoints.load_checkpoint(mixed)
    (mixed / layout.MANIFEST_FILE).unlink()
    with pytest.raises(layout.RunDirError, match="not a complete checkpoint"):
        checkpoints.load_checkpoint(mixed)


def test_a_resumed_run_continues_the_same_way_every_time(tmp_path):
    """Two copies of a stopped run, resumed with the default VecEnv (envs in two processes),
    end with the same parameters: a resume continues from the checkpoint's model, optimiser
    and statistics, with envs seeded by the step count, nothing else."""
    first = tmp_path / "first"
    train(tiny(total_timesteps=256), first, verbose=0)
    copy = tmp_path / "copy"
    shutil.copytree(first, copy)
    for run in (first, copy):
        train(tiny(total_timesteps=512), run, resume=True, verbose=0)
    ours = policy_parameters(first / layout.FINAL_DIR)
    theirs = policy_parameters(copy / layout.FINAL_DIR)
    assert all(torch.equal(x, y) for x, y in zip(ours, theirs, strict=True))
    assert _without_time(results.read_evaluations(first)) == _without_time(
        results.read_evaluations(copy)
    )


def test_resume_continues_the_step_counter_and_the_tensorboard_step(tmp_path):
    run = tmp_path / "run"
    # Episodes end within a few steps (tight pitch limits), so training episodes are logged.
    short = {ACCEL: 0.7, "healthy_pitch_range_rad": (-0.1, 0.1)}
    first = train(tiny(total_timesteps=256, env_kwargs=short), run, verbose=0)
    assert first.steps == 256
    before = scalars(run)
    assert "episode/fell" in before and "episode/reward_alive" in before
    with pytest.raises(ValueError, match=r"differs .* in: seed"):
        train(tiny(total_timesteps=512, env_kwargs=short, seed=1), run, resume=True, verbose=0)
    second = train(tiny(total_timesteps=512, env_kwargs=short), run, resume=True, verbose=0)
    assert second.steps == 512 and second.session_steps == 256
    assert config_file.load_config(run).total_timesteps == 512
    assert len(metadata.load_metadata(run)["sessions"]) == 2
    after = scalars(run)
    for tag in ("time/fps", "eval/return", "episode/fell"):
        steps = [s for s, _ in after[tag]]
        assert steps == sorted(steps) and len(set(steps)) == len(steps), tag
        assert steps[-1] > 256 and steps[: len(before[tag])] == [s for s, _ in before[tag]]
    assert checkpoints.read_manifest(run / layout.FINAL_DIR)["steps"] == 512


def test_subprocess_envs_train_too(tmp_path):
    config = tiny(vec_env="subproc", total_timesteps=128, eval_every_steps=10_000)
    summary = train(config, tmp_path / "run", verbose=0)
    assert summary.status == "finished" and summary.steps == 128
    checkpoints.load_checkpoint(tmp_path / "run" / layout.FINAL_DIR)


def test_same_seed_gives_the_same_first_update(tmp_path):
    one_update = {
        "total_timesteps": 128,
        "eval_every_steps": 10_000,
        "checkpoint_every_steps": 10_000,
        # A constant step: the decay reaches its end value, 0, at the run's only update.
        "ppo": PPOConfig(n_steps=64, batch_size=64, n_epochs=2, learning_rate_end=None),
    }
    a = train(tiny(**one_update), tmp_path / "a", verbose=0)
    b = train(tiny(**one_update), tmp_path / "b", verbose=0)
    c = train(tiny(**one_update, seed=1), tmp_path / "c", verbose=0)
    # Every VecEnv kind trains alike: the envs split over processes (the default), all in
    # this process, and SB3's DummyVecEnv stack.
    d = train(tiny(**one_update, vec_env="dummy"), tmp_path / "d", verbose=0)
    e = train(tiny(**one_update, vec_env="inline"), tmp_path / "e", verbose=0)
    assert tiny().vec_env == "parallel"
    assert a.steps == b.steps == c.steps == d.steps == e.steps == 128
    same = policy_parameters(tmp_path / "a" / layout.FINAL_DIR)
    for other in ("b", "d", "e"):
        assert all(
            torch.equal(x, y)
            for x, y in zip(
                same, policy_parameters(tmp_path / other / layout.FINAL_DIR), strict=True
            )
        )
    assert not all(
        torch.equal(x, y)
        for x, y in zip(same, policy_parameters(tmp_path / "c" / layout.FINAL_DIR), strict=True)
    )
    initial = make_ppo(tiny(), normalize(make_training_env(tiny(), seed=0), tiny()))
    assert not all(
        torch.equal(x, y.detach()) for x, y in zip(same, initial.policy.parameters(), strict=True)
    )
    initial.get_env().close()


def test_a_decaying_step_size_falls_linearly_over_the_run_and_resumes_on_its_line(tmp_path):
    ppo = {"n_steps": 64, "batch_size": 64, "n_epochs": 2}
    config = tiny(ppo=PPOConfig(**ppo, learning_rate=1.0e-3, learning_rate_end=1.0e-4))
    model = make_ppo(config, normalize(make_training_env(config, seed=0), config))
    assert [model.lr_schedule(p) for p in (1.0, 0.5, 0.0)] == pytest.approx([1e-3, 5.5e-4, 1e-4])
    model.get_env().close()
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    config = config.replace(checkpoint_every_steps=128)
    train(config, straight, verbose=0)
    train(config.replace(total_timesteps=256), resumed, verbose=0)
    train(config, resumed, resume=True, verbose=0)

    def step_size(run: Path, which: str) -> float:
        """Adam's step size as the checkpoint's optimizer state holds it."""
        with zipfile.ZipFile(run / which / layout.MODEL_FILE) as archive:
            entry = io.BytesIO(archive.read("policy.optimizer.pth"))
        return torch.load(entry, weights_only=True)["param_groups"][0]["lr"]

    # SB3 counts the progress after each rollout: the update after 384 of 512 steps ran at
    # a quarter of the way from the end value, on the resumed run as on the straight one,
    # and the last update at the end value.
    for run in (straight, resumed):
        assert step_size(
            run, f"{layout.CHECKPOINTS_DIR}/{checkpoints.checkpoint_name(384)}"
        ) == pytest.approx(1e-4 + 0.25 * 9e-4)
        assert step_size(run, layout.FINAL_DIR) == pytest.approx(1e-4)
    with pytest.raises(ValueError, match="learning_rate_end"):
        PPOConfig(learning_rate_end=-0.1)


def test_training_is_deterministic_for_a_seed_and_env_count_across_vec_envs(tmp_path):
    """Several updates with the default's many envs split over processes: the same seed and
    env count give the same parameters, the same evaluations and the same best checkpoint,
    whichever VecEnv steps them."""
    config = tiny(n_envs=5, total_timesteps=640, eval_every_steps=320, checkpoint_every_steps=320)
    runs = {kind: tmp_path / kind for kind in ("parallel", "inline")}
    for kind, run in runs.items():
        train(config.replace(vec_env=kind), run, verbose=0)
    again = tmp_path / "again"
    train(config, again, verbose=0)
    reference = policy_parameters(runs["parallel"] / layout.FINAL_DIR)
    for run in (runs["inline"], again):
        params = policy_parameters(run / layout.FINAL_DIR)
        assert all(torch.equal(x, y) for x, y in zip(reference, params, strict=True))
        assert _without_time(results.read_evaluations(run)) == _without_time(
            results.read_evaluations(runs["parallel"])
        )
        best = checkpoints.read_manifest(run / layout.BEST_DIR)
        assert (
            best["steps"] == checkpoints.read_manifest(runs["parallel"] / layout.BEST_DIR)["steps"]
        )


def test_background_evaluations_record_what_evaluations_in_place_record(tmp_path):
    """Evaluations in a forked child while training goes on give the same rows, the same
    ``best/`` (step, evaluation, weights), the same TensorBoard curves of the policy and of
    the nominal, and the same training, as evaluations that pause training."""
    config = tiny(total_timesteps=768, eval_every_steps=128, checkpoint_every_steps=10_000)
    runs = {flag: tmp_path / str(flag) for flag in (True, False)}
    for flag, run in runs.items():
        summary = train(config.replace(eval_background=flag), run, verbose=0)
        assert summary.status == "finished" and summary.last.steps == 768
    here, there = runs[False], runs[True]
    rows = _without_time(results.read_evaluations(here))
    assert [int(row["steps"]) for row in rows] == list(range(0, 769, 128))
    assert _without_time(results.read_evaluations(there)) == rows
    best_here, best_there = (
        checkpoints.read_manifest(run / layout.BEST_DIR) for run in (here, there)
    )
    assert best_there["evaluation"] == best_here["evaluation"]
    assert best_there["steps"] == best_here["steps"]
    for which in (layout.BEST_DIR, layout.FINAL_DIR):
        ours, theirs = (policy_parameters(run / which) for run in (here, there))
        assert all(torch.equal(x, y) for x, y in zip(ours, theirs, strict=True))
    for tb_run in ("", callbacks.NOMINAL_RUN):
        curves_here, curves_there = scalars(here, tb_run), scalars(there, tb_run)
        tags = [tag for tag in curves_here if tag.startswith(("eval/", "eval_policy_"))]
        assert tags and all(curves_there[tag] == curves_here[tag] for tag in tags)


def _without_time(rows):
    """Evaluation rows without the session's wall time (the one column that may differ)."""
    return [{k: v for k, v in row.items() if k != "session_time_s"} for row in rows]


# --------------------------------------------------------------------------- interruption
def _start_cli(run: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [
            sys.executable,
            str(PPO_CLI),
            "--accel",
            "0.7",
            "--total-timesteps",
            "1000000",
            "--checkpoint-every-steps",
            "2048",
            "--eval-every-steps",
            "1000000",
            "--eval-episodes",
            "1",
            "--no-progress-bar",
            "--run-dir",
            str(run),
            *extra,
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_checkpoint(process: subprocess.Popen, run: Path, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not list((run / layout.CHECKPOINTS_DIR).glob(f"step_*/{layout.MANIFEST_FILE}")):
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "no checkpoint in time"
        time.sleep(0.1)


def test_sigint_mid_run_saves_a_checkpoint_and_statistics_that_load_and_predict(tmp_path):
    run = tmp_path / "run"
    process = _start_cli(run)
    _wait_for_checkpoint(process, run)
    time.sleep(0.5)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert "SIGINT: stopping" in err and "interrupted:" in out
    latest = checkpoints.checkpoint_path(run, "latest")
    manifest = checkpoints.read_manifest(latest)
    assert manifest["reason"] == "interrupt" and manifest["steps"] % 2048 == 0
    loaded = checkpoints.load_checkpoint(latest)
    env = Evaluator("TendonWalker-v0", config_file.load_config(run).env_kwargs, [0]).envs[0]
    obs, _ = env.reset(seed=0)
    action, _ = loaded.model.predict(loaded.statistics.normalize_obs(obs), deterministic=True)
    assert action.shape == (10,) and np.all(np.abs(action) <= 1.0)
    assert json.loads((run / layout.SUMMARY_FILE).read_text())["status"] == "interrupted"


def test_a_second_sigint_still_leaves_a_loadable_run(tmp_path):
    run = tmp_path / "run"
    process = _start_cli(run)
    _wait_for_checkpoint(process, run)
    process.send_signal(signal.SIGINT)
    time.sleep(0.02)
    process.send_signal(signal.SIGINT)
    process.communicate(timeout=60)
    # 130 from the script; killed by the signal only if it lands in interpreter shutdown.
    assert process.returncode in (130, -signal.SIGINT)
    assert layout.is_run_dir(run)
    for entry in checkpoints.list_checkpoints(run):
        checkpoints.load_checkpoint(entry.path)
    checkpoints.load_checkpoint(checkpoints.checkpoint_path(run, "latest"))


# --------------------------------------------------------------------------- command line
def _cli_in_process(capsys, *argv: str) -> tuple[int, str]:
    with pytest.raises(SystemExit) as exit_info:
        sys.exit(ppo_cli.main(list(argv)))
    return exit_info.value.code, capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--total-timesteps", "-5"], "--total-timesteps: -5 is not allowed"),
        (["--env-kwargs", "no_such_keyword=1"], "unknown keyword argument(s) no_such_keyword"),
        (["--env-kwargs", "tendons"], "expected KEY=VALUE"),
        (["--accel", "0.5", "--env-kwargs", "accel_mps2=0.5"], "both set"),
        (["--accel", "5"], "accel"),
        (["--mass", "0.5", "--speed", "1.0"], "outside"),
        (["--hyperparams", "{bad_key}"], "unknown key(s) 'n_env'"),
        (["--hyperparams", "{bad_type}"], "ppo.n_steps='many' has type str"),
        (
            ["--hyperparams", "fig6"],
            "'fig6': not a shipped file (shipped: fig5, general, ppo, robot, robust, strings)",
        ),
        (["--hyperparams", "{missing}"], "cannot be read"),
        (["--hyperparams", "train/hyperparams/fig5.yml"], "read by its name, 'fig5'"),
        (["--resume", "{not_a_run}"], "not a run directory"),
        (["--resume", "{existing}", "--accel", "0.7"], "--accel cannot be given"),
        (["--resume", "{existing}", "--hyperparams", "{bad_key}"], "--hyperparams cannot be"),
        (["--run-dir", "{existing}"], "exists"),
        (["--run-dir", "{not_a_run}", "--overwrite"], "refuses to replace"),
    ],
)
def test_bad_flags_exit_2_with_a_clear_message_and_write_nothing(tmp_path, capsys, argv, message):
    (tmp_path / "bad_key.yml").write_text("TendonWalker-v0:\n  n_env: 2\n")
    (tmp_path / "bad_type.yml").write_text("TendonWalker-v0:\n  ppo: {n_steps: many}\n")
    not_a_run = tmp_path / "not_a_run"
    not_a_run.mkdir()
    (not_a_run / "notes.txt").write_text("keep me")
    existing = tmp_path / "existing"
    rd.create(existing, tiny(), {}, overwrite=False)
    names = {
        "bad_key": tmp_path / "bad_key.yml",
        "bad_type": tmp_path / "bad_type.yml",
        "missing": tmp_path / "missing.yml",
        "not_a_run": not_a_run,
        "existing": existing,
    }
    argv = [a.format(**names) for a in argv]
    before = sorted(str(p) for p in tmp_path.rglob("*"))
    if "--run-dir" not in argv and "--resume" not in argv:
        argv += ["--run-dir", str(tmp_path / "new")]
    code, err = _cli_in_process(capsys, *argv)
    assert code == 2
    assert message in err
    assert sorted(str(p) for p in tmp_path.rglob("*")) == before


def test_bad_flag_exit_status_of_the_script(tmp_path):
    done = subprocess.run(
        [sys.executable, str(PPO_CLI), "--total-timesteps", "-5", "--run-dir", str(tmp_path / "r")],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert done.returncode == 2 and "--total-timesteps" in done.stderr
    assert not (tmp_path / "r").exists()


def test_help_gives_every_flag_with_unit_and_default():
    text = ppo_cli.build_parser().format_help()
    for flag in (
        "--accel",
        "--speed",
        "--speed-min",
        "--speed-max",
        "--mass",
        "--total-timesteps",
        "--n-envs",
        "--seed",
        "--run-dir",
        "--resume",
        "--hyperparams",
        "--device",
        "--env-kwargs",
        "--overwrite",
    ):
        assert flag in text, flag
    for unit in ("[m/s^2]", "[m/s]", "[kg]", "[steps]"):
        assert unit in text, unit
    assert "(default 450,000)" in text


def test_walking_beats_falling_in_the_training_configuration():
    """For the env the training file configures, every step the nominal walker stays up
    earns more than the alive reward, so its return beats an immediate fall's (a full-scale
    bang-bang residual falls in well under 300 steps)."""
    import gymnasium

    from tendon_walker_env import ENV_ID

    config = resolve_train_config(DEFAULT_HYPERPARAMETERS, env_kwargs={ACCEL: 0.7})
    kwargs = dict(config.env_kwargs)
    returns = {}
    for name, scale in (("nominal", kwargs["residual_scale"]), ("faller", 2.0)):
        env = gymnasium.make(ENV_ID, **{**kwargs, "residual_scale": scale})
        env.reset(seed=0)
        rng = np.random.default_rng(0)
        total, steps, done = 0.0, 0, False
        while steps < 1000 and not done:
            if name == "nominal":
                action = np.zeros(env.action_space.shape)
            else:
                action = rng.choice([-1.0, 1.0], env.action_space.shape)
            _, reward, terminated, truncated, _ = env.step(action)
            steps += 1
            assert reward > 0.0 or terminated  # a step that ends fallen earns 0
            total += reward
            done = terminated or truncated
        returns[name] = (total, steps)
    assert returns["nominal"][1] == 1000 and returns["faller"][1] < 300
    assert returns["nominal"][0] > returns["faller"][0] + 500


def test_heldout_judges_a_run_from_its_directory_alone(smoke_run, tmp_path, capsys):
    """train/heldout.py: the policy and the nominal on the same held-out seeds; a directory
    that is not a run, or a checkpoint that does not exist, exits 2 and writes nothing."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "train"))
    import heldout

    run, _ = smoke_run
    out = tmp_path / "judged"
    assert heldout.main([str(run), "--checkpoint", "final", "--seeds", "2", "--out", str(out)]) == 0
    text = (out / "heldout.md").read_text()
    assert "2 held-out seeds (2000000...)" in text and "| cost of transport" in text
    rows = (out / "heldout.csv").read_text().splitlines()
    assert rows[0].startswith("controller,seed,fell") and len(rows) == 1 + 2 * 2
    # The nominal rows are the zero residual: its residual ratio is exactly 0.
    assert all(line.split(",")[-1] == "0.0" for line in rows if line.startswith("nominal"))
    # A variant of the run's task: both controllers walk it, and the table says so.
    variant = tmp_path / "variant"
    argv = [str(run), "--checkpoint", "final", "--seeds", "1", "--out", str(variant)]
    assert heldout.main([*argv, "--env-kwargs", "hold_cycles=3"]) == 0
    assert "on the run's task with hold_cycles=3" in (variant / "heldout.md").read_text()
    # Several runs (here one twice): each judged on the same seeds, then side by side.
    both = tmp_path / "both"
    argv = [str(run), str(run), "--checkpoint", "final", "--seeds", "1", "--out", str(both)]
    assert heldout.main(argv) == 0
    text = (both / "heldout.md").read_text()
    assert "2 runs on the same 1 held-out seeds" in text and text.count("| cost of transport") == 3
    rows = (both / "heldout.csv").read_text().splitlines()
    assert rows[0].startswith("run,controller,seed,fell") and len(rows) == 1 + 2 * 2 * 1
    for argv, message in (
        ([str(tmp_path)], "is not a run directory"),
        ([str(run), "--checkpoint", "123"], "step_000000123"),
        ([str(run), "--checkpoint", "worst"], "--checkpoint"),
        ([str(run), "--env-kwargs", "hold_cycles=0"], "hold_cycles"),
        ([str(run), "--env-kwargs", "no_such_keyword=1"], "no_such_keyword"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            heldout.main([*argv, "--out", str(tmp_path / "never")])
        assert exit_info.value.code == 2
        assert message in capsys.readouterr().err
        assert not (tmp_path / "never").exists()


def test_heldout_grid_judges_every_cell_and_refuses_what_does_not_go_with_it(
    smoke_run, tmp_path, capsys
):
    """train/heldout.py --grid: nine cells over the given envelope, each on the held-out
    seeds, as grid.md and grid.csv; flags that do not go with it exit 2 writing nothing."""
    import heldout

    from tendon_walker_env.evaluation.grid import run_task_bounds

    run, _ = smoke_run
    out = tmp_path / "grid"
    argv = [str(run), "--checkpoint", "final", "--seeds", "1", "--workers", "1"]
    grid_argv = [*argv, "--grid", "--grid-speeds", "0.4", "0.9", "--grid-accel", "0.7"]
    assert heldout.main([*grid_argv, "--out", str(out)]) == 0
    text = (out / "grid.md").read_text()
    assert "Task grid over 0.40-0.90 m/s (up to 0.7 m/s^2): 1 held-out seeds" in text
    assert "| steady 0.65 m/s (middle) |" in text and "cells pass every criterion" in text
    rows = (out / "grid.csv").read_text().splitlines()
    assert len(rows) == 1 + 9 * 2 and rows[1].startswith("alternating 0.3 m/s^2,alternating,0.4")
    for extra, message in (
        (["--grid-speeds", "0.9", "0.4"], "slowest < fastest"),
        (["--env-kwargs", "hold_cycles=3"], "does not go with --grid"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            heldout.main([*argv, "--grid", *extra, "--out", str(tmp_path / "never")])
        assert exit_info.value.code == 2 and message in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        heldout.main([*argv, "--grid-accel", "0.7", "--out", str(tmp_path / "never")])
    assert exit_info.value.code == 2 and "go with --grid" in capsys.readouterr().err
    # A run of a steady task: the grid's ramps need an acceleration from the flag.
    steady = tmp_path / "steady_run"
    shutil.copytree(run, steady)
    data = yaml.safe_load((steady / layout.CONFIG_FILE).read_text())
    data["env_kwargs"][ACCEL] = 0.0
    (steady / layout.CONFIG_FILE).write_text(yaml.safe_dump(data, sort_keys=False))
    assert run_task_bounds(steady)[2] == 0.0
    with pytest.raises(SystemExit) as exit_info:
        heldout.main([str(steady), "--grid", "--seeds", "1", "--out", str(tmp_path / "never")])
    assert exit_info.value.code == 2 and "--grid-accel A" in capsys.readouterr().err
    assert not (tmp_path / "never").exists()


def test_the_runs_table_gives_each_runs_nominal_when_their_tasks_differ():
    from types import SimpleNamespace

    import heldout

    def judged(policy_cot, nominal_cot):
        policy = {key: 1.0 for key, _ in heldout.ROWS}
        nominal = {key: 2.0 for key, _ in heldout.ROWS}
        policy["cost_of_transport"], nominal["cost_of_transport"] = policy_cot, nominal_cot
        return SimpleNamespace(seeds=[0, 1], policy=policy, nominal=nominal)

    same = heldout.runs_table(["a", "b"], [judged(0.3, 0.9), judged(0.4, 0.9)])
    assert "| 0.3 | 0.4 | 0.35 (0.3 to 0.4) | 0.9 |" in same
    differ = heldout.runs_table(["a", "b"], [judged(0.3, 0.844), judged(0.4, 1.03)])
    assert "| 0.3 | 0.4 | 0.35 (0.3 to 0.4) | 0.844 / 1.03 |" in differ
