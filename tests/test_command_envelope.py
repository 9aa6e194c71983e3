"""The command envelope (``command_profiles``): each reset draws the episode's command
inside the configured bounds, the same from a seed with either controller backend, and
nothing changes for an env without it."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import tendon_walker_env  # noqa: F401  (registers the env)
from tendon_walker_env.config import GaitConfig
from tendon_walker_env.config.env import COMMAND_PROFILES
from tendon_walker_env.sim.gait import RANDOM_ACCEL_MIN_FRACTION

ENVELOPE = {
    "command_profiles": list(COMMAND_PROFILES),
    "speed_min_mps": 0.3,
    "speed_max_mps": 1.2,
    "accel_mps2": 1.0,
    "speed_levels": 4,
}


def _env(**kwargs):
    return gym.make("TendonWalker-v0", **{**ENVELOPE, **kwargs}).unwrapped


def test_each_reset_draws_a_command_inside_the_envelope():
    env = _env()
    kinds = set()
    levels = np.linspace(0.3, 1.2, 4)
    for seed in range(60):
        env.reset(seed=seed)
        task, commanded = env.task_gait_config, env.gait_config
        assert commanded == env.controller.gait_cfg == task  # nominal_speed_factor 1
        assert (task.speed_min_mps, task.speed_max_mps) == (0.3, 1.2)
        assert 0.3 <= task.speed_mps <= 1.2
        profile, accel = task.speed_profile, task.accel_mps2
        if profile == "single":
            kinds.add("steady")
            assert accel == 0.0
        elif profile == "alternating":
            kinds.add(profile)
            assert RANDOM_ACCEL_MIN_FRACTION * 1.0 <= abs(accel) <= 1.0
        else:
            kinds.add(profile)
            assert abs(accel) == 1.0
            if profile == "levels":
                assert np.isclose(levels, task.speed_mps).any()
        # The controller walks the drawn command from its first tick.
        assert env.target_speed_mps() == pytest.approx(task.speed_mps)
    assert kinds == set(COMMAND_PROFILES)


def test_a_steady_draw_holds_its_speed_and_a_ramp_draw_ramps():
    env = _env(command_profiles=["steady"])
    env.reset(seed=3)
    speed = env.task_gait_config.speed_mps
    for _ in range(200):
        *_, info = env.step(np.zeros(env.action_space.shape))
    assert info["target_velocity"] == pytest.approx(speed) and info["target_accel"] == 0.0
    env = _env(command_profiles=["alternating"], steady_cycles=0)
    env.reset(seed=3)
    targets = []
    for _ in range(200):
        *_, info = env.step(np.zeros(env.action_space.shape))
        targets.append(info["target_velocity"])
    assert np.ptp(targets) > 0.3  # the ramps run between the bounds


def test_the_draw_is_the_seeds_and_the_same_on_both_backends():
    trajectories = []
    for backend in ("native", "python"):
        env = _env(controller_backend=backend)
        run = []
        for seed in (5, 11):
            obs, _ = env.reset(seed=seed)
            run.append((env.task_gait_config, obs))
            for _ in range(60):
                obs, *_ = env.step(np.full(env.action_space.shape, 0.1))
                run.append(obs)
        trajectories.append(run)
    native, python = trajectories
    assert native[0][0] == python[0][0] and native[61][0] == python[61][0]
    assert native[0][0] != native[61][0]  # two seeds, two commands
    flat = [x[1] if isinstance(x, tuple) else x for x in native]
    other = [x[1] if isinstance(x, tuple) else x for x in python]
    assert all(np.array_equal(a, b) for a, b in zip(flat, other, strict=True))


def test_without_the_envelope_reset_draws_nothing_and_settings_stay():
    plain = gym.make("TendonWalker-v0").unwrapped
    plain.reset(seed=4)
    before = plain.np_random.bit_generator.state
    assert plain.command.draw(plain.np_random) is None
    assert plain.np_random.bit_generator.state == before
    env = _env()
    settings = env.nominal_settings()
    for seed in range(4):
        env.reset(seed=seed)
        assert env.nominal_settings() == settings  # the configured profile, not the draw


def test_the_controller_takes_only_a_profile_between_walks():
    env = _env()
    gait = env.controller.gait_cfg
    with pytest.raises(ValueError, match="trunk_lean_rad"):
        env.controller.set_speed_profile(dataclasses.replace(gait, trunk_lean_rad=0.3))
    assert isinstance(gait, GaitConfig)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"command_profiles": ["sprint"]}, "command_profiles='sprint' is not allowed"),
        ({"command_profiles": "steady"}, "expected a list of"),
        ({"command_profiles": ["steady", "steady"]}, "names a profile twice"),
        (
            {"command_profiles": ["levels"], "speed_min_mps": 0.8, "speed_max_mps": 0.8},
            "speed_max_mps > speed_min_mps",
        ),
    ],
)
def test_a_bad_envelope_is_refused_naming_it(kwargs, message):
    with pytest.raises(ValueError, match=message):
        _env(**kwargs)


def test_a_generalist_walks_the_nominal_fig5_walks_as_given():
    """``--policy-tasks nominal`` on a command-envelope run: each walk is its one command,
    not a draw, and the run's own bounds give way to the walk's."""
    from pathlib import Path

    from tendon_walker_env.evaluation.suite import policy_curve_jobs

    run = Path(__file__).resolve().parents[1] / "docs" / "runs" / "general_30kg"
    jobs = policy_curve_jobs([run], [2_000_000], "final", tasks="nominal", speeds_mps=(0.7,))
    assert len(jobs) == 1 + 4  # one steady walk, four ramp walks
    for job in jobs:
        assert job.env_kwargs["command_profiles"] == ()
        assert job.env_kwargs["pre_push_off"] is True  # the run's nominal walk stays
    ramps = [j.env_kwargs for j in jobs if j.env_kwargs["accel_mps2"] != 0.0]
    assert [k["accel_mps2"] for k in ramps] == [0.3, 0.6, 0.9, 1.2]
    assert all(k["speed_max_mps"] == 1.4 for k in ramps)
