"""A reward term and a perturbation family added from this file alone: registered, they
reach the env's keywords, its reward and info, the robustness sweep and its table, and
nothing else changes; the registries refuse what is malformed, naming it."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest

from tendon_walker_env import ENV_ID
from tendon_walker_env.evaluation import robustness as rb
from tendon_walker_env.tasks.perturbations import (
    ModelScaling,
    Perturbation,
    register_perturbation,
    unregister_perturbation,
)
from tendon_walker_env.tasks.reward_terms import (
    RewardTerm,
    register_reward_term,
    unregister_reward_term,
)

SEED = 7


def upright(x, weight, scale):
    """weight exp(-(trunk pitch / scale)^2): a reward for an upright trunk."""
    return weight * math.exp(-((x.trunk_pitch_rad / scale) ** 2))


class HeavyFoot(ModelScaling):
    """Both feet's mass times the magnitude."""

    def apply(self, model, x):
        for side in ("left", "right"):
            model.body_mass[model.body(f"foot_{side}").id] *= x


@pytest.fixture
def upright_term():
    register_reward_term(
        RewardTerm("upright", upright, 0.5, 0.2, "rad", "trunk pitch at which it falls to 1/e")
    )
    yield
    unregister_reward_term("upright")


@pytest.fixture
def heavy_foot():
    register_perturbation(
        Perturbation(
            "heavy_foot",
            "heavy feet",
            "x foot mass",
            (1.0, 2.0, 4.0),
            1.0,
            (0.5, 10.0),
            bind=HeavyFoot,
        )
    )
    yield
    unregister_perturbation("heavy_foot")


def _rollout(steps=60, **kwargs):
    env = gymnasium.make(ENV_ID, accel_mps2=0.7, **kwargs)
    rng = np.random.default_rng(0)
    env.reset(seed=SEED)
    rewards, infos = [], []
    for _ in range(steps):
        _, reward, terminated, _, info = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape))
        rewards.append(reward)
        infos.append(info)
        assert not terminated
    env.close()
    return np.array(rewards), infos


def test_a_registered_reward_term_is_summed_with_its_weight_and_scale(upright_term):
    rewards, infos = _rollout()
    upright_paid = np.array([i["reward_upright"] for i in infos])
    assert 0.0 < upright_paid.min() and upright_paid.max() <= 0.5  # in [0, weight]
    doubled, doubled_infos = _rollout(upright_reward_weight=1.0, upright_reward_scale=0.4)
    # A wider scale pays more per step, a doubled weight twice that; nothing else moves.
    assert all(d["reward_upright"] > u for d, u in zip(doubled_infos, upright_paid, strict=True))
    np.testing.assert_allclose(
        doubled - rewards,
        [d["reward_upright"] - u for d, u in zip(doubled_infos, upright_paid, strict=True)],
        rtol=0,
        atol=1e-12,
    )
    for key in ("reward_tracking", "reward_speed", "reward_cost_of_transport"):
        assert [i[key] for i in infos] == [i[key] for i in doubled_infos]
    env = gymnasium.make(ENV_ID).unwrapped
    assert env.reward_terms[-1] == "reward_upright"
    assert env.config.reward.weights["upright"] == 0.5


def test_without_the_term_the_reward_is_the_built_in_sum(upright_term):
    with_term, infos = _rollout(steps=20)
    unregister_reward_term("upright")
    try:
        without, _ = _rollout(steps=20)
    finally:
        register_reward_term(RewardTerm("upright", upright, 0.5, 0.2, "rad", "trunk pitch at 1/e"))
    np.testing.assert_allclose(
        with_term - without, [i["reward_upright"] for i in infos], rtol=0, atol=1e-12
    )


def test_a_weight_for_an_unregistered_term_is_refused_naming_the_registered_ones():
    with pytest.raises(ValueError, match=r"unknown reward term 'upright'; registered: tracking"):
        gymnasium.make(ENV_ID, upright_reward_weight=1.0)


def test_a_registered_family_reaches_the_env_and_the_robustness_sweep(heavy_foot):
    env = gymnasium.make(ENV_ID, perturbations={"heavy_foot": 2.0})
    plain = gymnasium.make(ENV_ID)
    env.reset(seed=SEED)
    plain.reset(seed=SEED)
    foot = env.unwrapped.model.body("foot_left").id
    assert env.unwrapped.model.body_mass[foot] == 2.0 * plain.unwrapped.model.body_mass[foot]
    env.close()
    plain.close()
    assert "heavy_foot" in rb.families()
    jobs = rb.make_jobs(["heavy_foot"], {"accel_mps2": 0.7}, (SEED,), ENV_ID, 50)
    assert [(j.family, j.magnitude) for j in jobs] == [(None, jobs[0].magnitude), *[
        ("heavy_foot", m) for m in (2.0, 4.0)
    ]]  # fmt: skip
    rb._ACT.clear()  # the nominal controller only
    rows = rb.expand([r for job in jobs for r in rb.run_job(job)], ["heavy_foot"])
    summary = rb.summarise(rows)
    table = rb.markdown(summary, ["heavy_foot"], "# planted")
    assert "| heavy feet | x foot mass |" in table
    assert {r["magnitude"] for r in summary} == {1.0, 2.0, 4.0}


def test_malformed_entries_and_magnitudes_are_refused_by_name(heavy_foot):
    with pytest.raises(ValueError, match="registered already"):
        register_perturbation(
            Perturbation("heavy_foot", "x", "x", (), 1.0, (0.0, 2.0), bind=HeavyFoot)
        )
    with pytest.raises(ValueError, match="exactly one of bind and keywords"):
        Perturbation("nothing", "x", "x", (), 0.0, (0.0, 1.0))
    with pytest.raises(ValueError, match=r"heavy_foot: magnitude 20 is outside \[0.5, 10\]"):
        gymnasium.make(ENV_ID, perturbations={"heavy_foot": 20.0})
    with pytest.raises(ValueError, match="unknown perturbation 'wind'; expected one of"):
        gymnasium.make(ENV_ID, perturbations=(("wind", 1.0),))
    with pytest.raises(ValueError, match="is an env setting; give its keywords"):
        gymnasium.make(ENV_ID, perturbations={"latency": 0.004})
    with pytest.raises(ValueError, match="weight 2000"):
        RewardTerm("big", upright, 2000.0, 1.0, "-", "x")
