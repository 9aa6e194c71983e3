"""TendonWalker-v0: registration, arguments, spaces, residual semantics, reward, episode end."""

from __future__ import annotations

import itertools
import math
import pickle
import re
import subprocess
import sys
import warnings

import gymnasium
import mujoco
import numpy as np
import pytest

import tendon_walker_env
from tendon_walker_env.analysis import energetics
from tendon_walker_env.config import GaitConfig, SensorConfig, WalkerConfig
from tendon_walker_env.envs import tendon_walker as env_module
from tendon_walker_env.sim.rollout import run_nominal_walk

ENV_ID = tendon_walker_env.ENV_ID


def _rollout(env, steps: int, seed: int, action=None):
    obs, info = env.reset(seed=seed)
    observations, rewards, infos = [obs], [], [info]
    for _ in range(steps):
        a = np.zeros(env.action_space.shape) if action is None else action(env)
        obs, reward, terminated, truncated, info = env.step(a)
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            break
    return observations, rewards, infos


def test_make_without_importing_the_package_first():
    code = (
        "import gymnasium; "
        "env = gymnasium.make('tendon_walker_env:TendonWalker-v0', accel_mps2=0.7);"
        "obs, _ = env.reset(seed=0); print(obs.shape, env.spec.max_episode_steps)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "1000" in done.stdout


def test_keywords_reach_the_model_controller_and_reward():
    env = gymnasium.make(
        ENV_ID,
        mass_kg=80.0,
        accel_mps2=-0.7,
        speed_mps=1.0,
        speed_min_mps=0.6,
        speed_max_mps=1.2,
        actuation="direct",
        tendons=False,
        residual_scale=0.5,
        ideal_sensors=True,
    ).unwrapped
    assert env.mass_kg == pytest.approx(80.0, rel=1e-6)
    assert env.gait_config.accel_mps2 == -0.7
    assert env.gait_config.speed_max_mps == 1.2
    assert env.action_space.shape == (6,)
    assert env.walker_config.string_stiffness_factor == 0.0
    assert env.sensor_config.ideal
    np.testing.assert_allclose(
        env._residual_per_action, 0.5 * np.abs(env.model.actuator_ctrlrange).max(axis=1)
    )


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"accel_mps2": 1.5}, r"accel_mps2=1.5 is outside the allowed range \[-1.2, 1.2\]"),
        ({"mass_kg": -3.0}, "mass_kg=-3.0"),
        ({"actuation": "hydraulic"}, "actuation='hydraulic'"),
        ({"residual_scale": -0.1}, "residual_scale=-0.1"),
        ({"recovery_reward_weight": -1.0}, "recovery_reward_weight"),
        ({"tendon_stiffness_scale": -1.0}, "string_stiffness_scale"),
        ({"control_period_s": 0.5}, r"policy_period_s=0.5 is outside the allowed range"),
        ({"sensor_latency_s": 0.5}, "sensor_latency"),
        ({"domain_randomization": 0.9}, "domain_randomization"),
        ({"render_mode": "ascii"}, "render_mode='ascii'"),
        ({"ideal_sensors": "yes"}, "ideal_sensors='yes'"),
        ({"speed_max_mps": 3.0}, "speed_max_mps"),
        ({"acel": 0.7}, "unknown keyword argument.*acel.*allowed: accel_mps2"),
        ({"mass": 30.0}, "unknown keyword argument.*mass.*allowed:.*mass_kg"),
        ({"mass_kg": "30"}, "mass_kg='30' is not a real number"),
        ({"healthy_pitch_range_rad": None}, "healthy_pitch_range_rad=None"),
        ({"healthy_pitch_range_rad": (-0.5, 0.0, 0.5)}, "healthy_pitch_range_rad="),
    ],
)
def test_bad_keywords_raise_value_error_naming_them(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gymnasium.make(ENV_ID, **kwargs)


def test_gymnasium_and_sb3_env_checkers_pass_with_warnings_as_errors():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gymnasium.make(ENV_ID, accel_mps2=0.7).unwrapped, skip_render_check=True)
        sb3_check_env(gymnasium.make(ENV_ID, accel_mps2=0.7).unwrapped, warn=True)


def test_zero_action_is_exactly_the_nominal_controller_walk():
    seed, steps = 3, 60
    env = gymnasium.make(ENV_ID).unwrapped
    env.reset(seed=seed)
    x_env = []
    for _ in range(steps):
        info = env.step(np.zeros(env.action_space.shape))[-1]
        x_env.append(float(env.data.xpos[env._trunk][0]))
    alone = run_nominal_walk(
        WalkerConfig(), GaitConfig(), SensorConfig(), seconds=steps * env.dt, seed=seed
    )
    ticks = env.ticks_per_step
    x_alone = alone.series["x_m"][ticks - 1 :: ticks]  # the trunk at the end of each env step
    assert x_alone.size == steps
    np.testing.assert_array_equal(np.array(x_env), x_alone)
    assert x_env[-1] > 0.3  # it really walked
    # The same loop computes the work: the env's sum equals the per-tick record's.
    period = alone.control_period_s
    for info_key, column in (
        ("actuator_positive_work", "actuator_positive_power_w"),
        ("actuator_absolute_work", "actuator_absolute_power_w"),
    ):
        recorded_j = float(np.sum(alone.series[column])) * period
        assert info[info_key] == pytest.approx(recorded_j, rel=1e-12)


def test_residual_changes_the_walk_and_is_clipped_to_actuator_limits():
    env = gymnasium.make(ENV_ID).unwrapped
    env.reset(seed=0)
    nominal = env.controller.command.copy()
    env.step(np.ones(env.action_space.shape))
    ctrl = env.data.ctrl
    low, high = env.model.actuator_ctrlrange.T
    assert np.all(ctrl >= low - 1e-12) and np.all(ctrl <= high + 1e-12)
    expected = np.clip(env.controller.command + env._residual_per_action, low, high)
    np.testing.assert_allclose(ctrl, expected)
    assert not np.allclose(ctrl, np.clip(nominal, low, high))
    # out-of-range actions are clipped to [-1, 1], not rejected
    env.reset(seed=0)
    env.step(5.0 * np.ones(env.action_space.shape))
    np.testing.assert_allclose(env.data.ctrl, expected)


@pytest.mark.parametrize("bad", [np.zeros(3), np.full(10, np.nan), np.r_[np.zeros(9), np.inf]])
def test_bad_actions_raise_a_clear_error(bad):
    env = gymnasium.make(ENV_ID).unwrapped
    env.reset(seed=0)
    message = "Action dimension mismatch" if bad.shape != (10,) else "non-finite elements"
    with pytest.raises(ValueError, match=message):
        env.step(bad)


def test_reward_terms_recomputed_from_the_state_match():
    """Each reward term, recomputed here from the simulation's state by the docstring's
    formulas (not from the env's own reward code), equals the env's; the reward is their sum."""
    env = gymnasium.make(ENV_ID, accel_mps2=0.7).unwrapped
    rng = np.random.default_rng(0)
    env.reset(seed=1)
    m, d, ctrl = env.model, env.data, env.controller
    g = -m.opt.gravity[2]
    weight_n = mujoco.mj_getTotalmass(m) * g
    leg = env.walker_config.leg_length_m
    sigma = 0.1 * math.sqrt(g * leg)
    alpha = env.dt / (env.dt + 2.0 * math.sqrt(leg / g))  # the default windows
    trunk = m.body("trunk").id
    root_x = m.joint("root_x").qposadr[0]
    samples = [(d.subtree_com[trunk, 2], d.subtree_linvel[trunk, 0], d.subtree_linvel[trunk, 2])]
    cycles_seen, work_before, credited, last_ratio, cycle_gate = 0, 0.0, 0, 0.0, 0.0
    cycle_x, cycle_target, cycle_steps = float(d.qpos[root_x]), 0.0, 0
    averages = None
    for _ in range(200):
        x_before = float(d.qpos[root_x])
        action = rng.uniform(-0.2, 0.2, env.action_space.shape)
        _, reward, terminated, _, info = env.step(action)
        assert not terminated
        x_after = float(d.qpos[root_x])
        error = ctrl.q_ref - ctrl.q_meas
        expected_tracking = math.exp(-((np.sqrt(np.mean(error**2)) / 0.1) ** 2))
        target = ctrl.target_speed_mps
        work = info["actuator_positive_work"] - work_before
        work_before = info["actuator_positive_work"]
        sample = np.array(((x_after - x_before) / env.dt - target, work, x_after - x_before))
        target_step = target * env.dt
        if averages is None:
            averages, target_average = sample, target_step
        else:
            weights = np.array((alpha, 1.0, alpha))  # the default: the step's own work
            averages = averages + weights * (sample - averages)
            target_average += alpha * (target_step - target_average)
        gate = math.exp(-((averages[0] / sigma) ** 2))
        expected_speed = 1.0 / (1.0 + (averages[0] / sigma) ** 2)
        cost = averages[1] / (weight_n * max(averages[2], 0.25 * target_average))
        expected_cot = gate * math.exp(-cost)
        samples.append(
            (d.subtree_com[trunk, 2], d.subtree_linvel[trunk, 0], d.subtree_linvel[trunk, 2])
        )
        cycle_target += target * env.dt
        cycle_steps += 1
        if ctrl.cycle_count > cycles_seen:
            if cycles_seen > 0:  # the partial first cycle is not credited
                z, vx, vz = np.array(samples).T
                e = energetics.com_energies(z, vx, vz, env.mass_kg, g)
                general = energetics.recovery_ratio(e.e_kv_j, e.e_kf_j, e.e_p_j).recovery_ratio
                cavagna = energetics.recovery_ratio_cavagna(
                    e.e_kv_j, e.e_kf_j, e.e_p_j
                ).recovery_ratio
                last_ratio = min(max(min(general, cavagna), 0.0), 1.0)
                cycle_error = (x_after - cycle_x - cycle_target) / (cycle_steps * env.dt)
                cycle_gate = math.exp(-((cycle_error / sigma) ** 2))
                credited += 1
            cycles_seen = ctrl.cycle_count
            samples = samples[-1:]
            cycle_x, cycle_target, cycle_steps = x_after, 0.0, 0
        expected_recovery = cycle_gate * last_ratio  # every step, the last completed cycle's
        assert info["reward_tracking"] == pytest.approx(expected_tracking, rel=1e-9)
        assert info["reward_speed"] == pytest.approx(expected_speed, rel=1e-9)
        assert info["efficiency_gate"] == pytest.approx(gate, rel=1e-9)
        assert info["reward_cost_of_transport"] == pytest.approx(expected_cot, rel=1e-9)
        assert info["reward_recovery"] == pytest.approx(expected_recovery, rel=1e-9, abs=1e-12)
        assert info["reward_alive"] == 1.0
        assert reward == sum(info[t] for t in env.unwrapped.reward_terms)
    assert credited >= 2, "too few walking cycles completed in 200 steps"
    assert info["string_elastic_energy"] > 0.0 and math.isfinite(info["cost_of_transport"])


def test_determinism_seeds_memory_and_no_constant_observation():
    env = gymnasium.make(ENV_ID, accel_mps2=0.7).unwrapped
    obs_a, rew_a, info_a = _rollout(env, 150, 7)
    obs_b, rew_b, info_b = _rollout(env, 150, 7)
    obs_c, _, _ = _rollout(env, 150, 8)
    np.testing.assert_array_equal(np.array(obs_a), np.array(obs_b))
    assert rew_a == rew_b
    for a, b in zip(info_a, info_b, strict=True):
        assert a.keys() == b.keys()
        for key in a:
            assert a[key] == b[key]
    assert not np.array_equal(np.array(obs_a[:50]), np.array(obs_c[:50]))
    assert all(not np.shares_memory(x, y) for x, y in itertools.pairwise(obs_a))
    stacked = np.array(obs_a)
    constant = np.flatnonzero(np.ptp(stacked, axis=0) == 0.0)
    assert constant.size == 0, f"constant observation elements {constant}"


def test_docstring_observation_table_matches_the_observation():
    env = gymnasium.make(ENV_ID).unwrapped
    doc = env_module.TendonWalkerEnv.__doc__
    table = doc.split("## Observation Space")[1].split("## Rewards")[0]
    spans = []
    for line in table.splitlines():
        match = re.match(r"\s*\|\s*(\d+)(?:-(\d+|\(36\+n\)))?\s*\|", line)
        if match:
            start = int(match.group(1))
            end = match.group(2)
            stop = env.observation_space.shape[0] if end == "(36+n)" else int(end or start) + 1
            spans.append((start, stop))
    structure = list(env.observation_structure.values())
    assert [(s.start, s.stop) for s in structure] == spans
    assert env.observation_space.shape[0] == 37 + env.action_space.shape[0]
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.zeros(env.action_space.shape))
    s, ctrl = env.observation_structure, env.controller
    np.testing.assert_array_equal(obs[s["joint_angles"]], ctrl.q_meas)
    np.testing.assert_array_equal(obs[s["tracking_errors"]], ctrl.tracking_error_rad)
    assert obs[s["trunk_pitch"]][0] == ctrl.trunk_pitch_rad
    assert obs[s["target_speed"]][0] == ctrl.target_speed_mps
    hip = env.data.xpos[env._trunk][2]
    assert abs(obs[s["hip_height"]][0] - hip) < 0.01 * env.leg_length_m


def test_divergence_terminates_with_a_flag_instead_of_raising():
    env = gymnasium.make(ENV_ID).unwrapped
    env.reset(seed=0)
    env.data.qvel[:] = 1e12
    obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
    assert terminated and not truncated
    assert info["diverged"] is True
    assert np.all(np.isfinite(obs)) and math.isfinite(reward)


def test_a_fall_terminates_and_the_flag_can_be_turned_off():
    def fall(env):
        return -np.ones(env.action_space.shape)

    env = gymnasium.make(ENV_ID, residual_scale=1.0).unwrapped
    _, _, infos = _rollout(env, 500, 0, action=fall)
    assert len(infos) < 500 and infos[-1]["reward_alive"] == 0.0
    env = gymnasium.make(ENV_ID, residual_scale=1.0, terminate_when_unhealthy=False).unwrapped
    _, _, infos = _rollout(env, 300, 0, action=fall)
    assert len(infos) == 301


def test_pickles_and_domain_randomization_changes_the_robot():
    env = gymnasium.make(ENV_ID, domain_randomization=0.2).unwrapped
    clone = pickle.loads(pickle.dumps(env))
    a, _ = env.reset(seed=4)
    b, _ = clone.reset(seed=4)
    np.testing.assert_array_equal(a, b)
    stiffness = env.model.tendon_stiffness.copy()
    env.reset(seed=5)
    assert not np.array_equal(stiffness, env.model.tendon_stiffness)
    plain = gymnasium.make(ENV_ID).unwrapped
    plain.reset(seed=5)
    np.testing.assert_array_equal(
        plain.model.tendon_stiffness, plain._nominal_model["tendon_stiffness"]
    )


def test_rgb_array_renders_headless():
    env = gymnasium.make(ENV_ID, render_mode="rgb_array", width=96, height=64)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (64, 96, 3) and frame.dtype == np.uint8
    assert frame.std() > 5.0
    env.close()


@pytest.mark.slow
def test_vector_envs_gymnasium_and_sb3():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    for mode in ("sync", "async"):
        vec = gymnasium.make_vec(
            "tendon_walker_env:TendonWalker-v0", num_envs=2, vectorization_mode=mode
        )
        obs, _ = vec.reset(seed=0)
        obs, reward, *_ = vec.step(np.zeros(vec.action_space.shape))
        assert obs.shape == (2, 47) and reward.shape == (2,)
        vec.close()
    for cls in (DummyVecEnv, SubprocVecEnv):
        vec = make_vec_env("tendon_walker_env:TendonWalker-v0", n_envs=2, vec_env_cls=cls)
        obs = vec.reset()
        obs, reward, _, _ = vec.step(np.zeros((2, 10)))
        assert obs.shape == (2, 47)
        vec.close()


def test_mis_shaped_actions_follow_gymnasiums_convention_and_out_of_bounds_clip():
    """As Gymnasium's own tests/envs/test_action_dim_check.py asks of its MuJoCo envs."""
    env = gymnasium.make(ENV_ID)
    env.reset(seed=0)
    sample = env.action_space.sample()
    for bad in (sample[1:], np.append(sample, 0), 0.1, sample[None, :], sample[:, None]):
        with pytest.raises(ValueError, match="Action dimension mismatch"):
            env.step(bad)
    clipped = gymnasium.make(ENV_ID, disable_env_checker=True)
    clipped.reset(seed=0)
    env.reset(seed=0)
    high = env.action_space.high
    np.testing.assert_array_equal(env.step(high)[0], clipped.step(high + 100.0)[0])


def test_control_period_rounds_to_whole_ticks_at_any_mass():
    for mass in (0.5, 30.0, 80.0):
        env = gymnasium.make(ENV_ID, mass_kg=mass, policy_period_s=0.02).unwrapped
        tick_s = env.model.opt.timestep * env.controller_config.control_substeps
        assert abs(env.policy_period_s - 0.02) <= tick_s / 2 + 1e-12
        assert env.policy_period_s == pytest.approx(env.ticks_per_step * tick_s)
        assert env.dt == env.policy_period_s
        env.reset(seed=0)
        t0 = env.data.time
        env.step(np.zeros(env.action_space.shape))
        assert env.data.time - t0 == pytest.approx(env.policy_period_s)
    tiny = gymnasium.make(ENV_ID, policy_period_s=1e-4).unwrapped
    assert tiny.ticks_per_step == 1  # at least one controller tick


def test_copies_and_new_envs_refuse_to_step_before_reset():
    import copy

    env = gymnasium.make(ENV_ID).unwrapped
    zero = np.zeros(env.action_space.shape)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(zero)
    env.reset(seed=3)
    for _ in range(20):
        env.step(zero)
    for twin in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        with pytest.raises(RuntimeError, match="copied or unpickled"):
            twin.step(zero)
        twin.reset(seed=3)
        twin.step(zero)  # a fresh episode after reset


def test_the_signature_shows_every_keyword_with_its_default_and_the_docstring_names_it():
    import inspect

    from tendon_walker_env.config.env import EnvConfig

    parameters = inspect.signature(env_module.TendonWalkerEnv).parameters
    defaults = EnvConfig().keywords()
    shown = {
        name: p.default
        for name, p in parameters.items()
        if p.kind is inspect.Parameter.KEYWORD_ONLY and name in defaults
    }
    assert shown == defaults
    assert list(parameters)[:2] == ["config", "render_mode"]
    for name in [*defaults, "tracking_reward_weight", "alive_reward_scale"]:
        assert name in parameters
        assert f"``{name}``" in env_module.TendonWalkerEnv.__doc__


REWARD_WEIGHT_TERMS = {
    "tracking_reward_weight": "reward_tracking",
    "speed_reward_weight": "reward_speed",
    "cost_of_transport_reward_weight": "reward_cost_of_transport",
    "recovery_reward_weight": "reward_recovery",
    "healthy_reward": "reward_alive",
}
"""Each reward weight keyword and the term of ``info`` it scales."""


def _term_rollout(steps: int = 150, **kwargs) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Rewards and every term per step of one env over the same seeded random residuals."""
    env = gymnasium.make(ENV_ID, accel_mps2=0.7, **kwargs)
    rng = np.random.default_rng(3)
    env.reset(seed=5)
    rewards, terms = [], {name: [] for name in REWARD_WEIGHT_TERMS.values()}
    for _ in range(steps):
        _, reward, terminated, truncated, info = env.step(
            rng.uniform(-0.3, 0.3, env.action_space.shape)
        )
        assert not (terminated or truncated)
        rewards.append(reward)
        for name in terms:
            terms[name].append(info[name])
    env.close()
    return np.array(rewards), {name: np.array(values) for name, values in terms.items()}


def test_each_reward_weight_scales_its_own_term_of_the_envs_return():
    """Driven through the env on the same seeded steps: tripling a weight changes the return
    by twice that term's sum and nothing else; zeroing it removes exactly that term from
    ``info`` and from the reward (the walk itself does not depend on the weights)."""

    from tendon_walker_env.tasks.reward_terms import reward_term, reward_terms

    assert set(REWARD_WEIGHT_TERMS.values()) == {f"reward_{t.name}" for t in reward_terms()}
    rewards, terms = _term_rollout()
    np.testing.assert_allclose(rewards, sum(terms.values()), rtol=0, atol=1e-12)
    for weight, term in REWARD_WEIGHT_TERMS.items():
        assert terms[term].sum() > 1.0, f"{term} never paid: the test would prove nothing"
        default = reward_term(term.removeprefix("reward_")).weight
        tripled_rewards, tripled = _term_rollout(**{weight: 3.0 * default})
        np.testing.assert_allclose(tripled[term], 3.0 * terms[term], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(
            tripled_rewards.sum() - rewards.sum(), 2.0 * terms[term].sum(), rtol=1e-9
        )
        zero_rewards, zeroed = _term_rollout(**{weight: 0.0})
        assert np.all(zeroed[term] == 0.0), term
        for other in terms:
            if other != term:
                np.testing.assert_array_equal(zeroed[other], terms[other], err_msg=other)
                np.testing.assert_array_equal(tripled[other], terms[other], err_msg=other)
        np.testing.assert_allclose(zero_rewards, rewards - terms[term], rtol=0, atol=1e-12)


@pytest.mark.parametrize("kwargs", [{}, {"accel_mps2": 0.7}, {"accel_mps2": 0.7, "mass_kg": 80.0}])
def test_walking_beats_falling_at_every_step(kwargs):
    """Falling never pays: every healthy step earns more than 0, so the nominal walk's
    return beats that of a policy that falls at once (full-scale random residuals)."""
    walker = gymnasium.make(ENV_ID, **kwargs)
    _, rewards, infos = _rollout(walker, 1000, 0)
    assert len(rewards) == 1000 and not infos[-1]["diverged"]
    assert min(rewards) > kwargs.get("healthy_reward", 1.0)
    faller = gymnasium.make(ENV_ID, residual_scale=2.0, **kwargs)
    rng = np.random.default_rng(0)
    _, fall_rewards, _ = _rollout(
        faller, 1000, 0, action=lambda e: rng.choice([-1.0, 1.0], e.action_space.shape)
    )
    assert len(fall_rewards) < 300, "the random policy did not fall"
    assert sum(rewards) > sum(fall_rewards) + 500


@pytest.mark.parametrize("window_s", [0.0, 0.4])
def test_the_cost_of_transport_term_divides_the_work_by_the_distance_walked(window_s):
    """The CoT term recomputed from the info's work and position: g exp(-c / scale) with
    c = W / (m g max(d, 0.25 d*)), d and d* the moving averages of the distance walked and of
    the target's travel per step (time constant ``speed_window_s``), W the step's own work
    (window 0) or its moving average with time constant ``cost_of_transport_window_s``,
    which is smoother than the steps."""
    env = gymnasium.make(ENV_ID, cost_of_transport_window_s=window_s, accel_mps2=0.7)
    _, _, infos = _rollout(env, 300, 3)
    u = env.unwrapped
    weight_n = u.mass_kg * u.gravity_mps2
    alpha_distance = u.dt / (u.dt + u.speed_window_s)
    alpha_work = 1.0 if window_s == 0.0 else u.dt / (u.dt + window_s)
    alphas = np.array((alpha_work, alpha_distance, alpha_distance))
    average, works, costs = None, [], []
    for before, info in itertools.pairwise(infos):
        sample = np.array(
            (
                info["actuator_positive_work"] - before["actuator_positive_work"],
                info["x_position"] - before["x_position"],
                info["target_velocity"] * u.dt,
            )
        )
        average = sample if average is None else average + alphas * (sample - average)
        work_j, moved_m, target_m = average
        c = work_j / (weight_n * max(moved_m, 0.25 * target_m))
        works.append(sample[0])
        costs.append(work_j)
        expected = info["efficiency_gate"] * math.exp(-c)
        assert info["reward_cost_of_transport"] == pytest.approx(expected, rel=1e-9)
    if window_s > 0.0:
        assert np.std(np.diff(costs)) < 0.5 * np.std(np.diff(works))


def test_info_foot_contact_is_the_touch_sensors_and_false_in_the_air():
    env = gymnasium.make("TendonWalker-v0")
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape)
    contacts = [env.step(zero)[4]["foot_contact"] for _ in range(200)]
    assert all(isinstance(c, bool) for c in contacts)
    assert np.mean(contacts) > 0.95  # the nominal walk keeps a foot down
    inner = env.unwrapped
    inner.data.qpos[inner.model.joint("root_z").qposadr[0]] += 0.5 * inner.leg_length_m
    mujoco.mj_forward(inner.model, inner.data)
    assert env.step(zero)[4]["foot_contact"] is False  # lifted half a leg: no foot touches
    env.close()
