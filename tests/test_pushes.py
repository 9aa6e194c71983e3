"""Random training pushes (env keyword ``push_impulse_msqrtgl``, the ``random_pushes``
family of tasks/families.py)."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest

import tendon_walker_env  # noqa: F401
from tendon_walker_env.tasks.families import PUSH_INTERVAL_S, RandomPushes
from tendon_walker_env.tasks.perturbations import PUSH_DURATION_S


def _pushes(inner):
    """The env's random pushes, or None."""
    return next((a for a in inner.perturbations if isinstance(a, RandomPushes)), None)


def _episode(seed, steps=400, **kwargs):
    env = gymnasium.make("TendonWalker-v0", accel_mps2=0.7, **kwargs)
    inner = env.unwrapped
    obs, _ = env.reset(seed=seed)
    observations, forces = [obs], []
    zero = np.zeros(env.action_space.shape)
    for _ in range(steps):
        forces.append(0.0 if _pushes(inner) is None else _pushes(inner).force_n())
        obs, _, terminated, _, _ = env.step(zero)
        observations.append(obs)
        assert inner.data.xfrc_applied[:, 0].tolist() == [0.0] * inner.model.nbody
        if terminated:
            break
    env.close()
    return np.array(observations), np.array(forces), inner


def test_no_pushes_by_default():
    _, forces, inner = _episode(0, steps=5)
    assert _pushes(inner) is None and not forces.any()


def test_pushes_are_seeded_and_leave_the_other_streams_alone():
    plain, _, _ = _episode(4, steps=30)
    pushed, forces, inner = _episode(4, steps=400, push_impulse=0.5)
    again, forces_again, _ = _episode(4, steps=400, push_impulse=0.5)
    np.testing.assert_array_equal(pushed, again)  # the same seed, the same pushes
    np.testing.assert_array_equal(forces, forces_again)
    np.testing.assert_array_equal(pushed[0], plain[0])  # reset: the same start, same noise
    pushes = _pushes(inner)
    # Each push is a run of equal forces over whole steps, its impulse within the bound.
    unit_ns = inner.mass_kg * math.sqrt(inner.gravity_mps2 * inner.leg_length_m)
    assert pushes.steps_per_push == max(1, round(PUSH_DURATION_S / inner.dt))
    pushed_steps = np.flatnonzero(forces)
    assert pushed_steps.size > 0
    assert np.all(np.abs(forces[pushed_steps]) * pushes.duration_s <= 0.5 * unit_ns)
    # And they move the walker: the observations part from the unpushed walk's.
    assert not np.array_equal(pushed[: len(plain)], plain)


def test_pushes_come_at_the_documented_rate_with_both_signs():
    env = gymnasium.make("TendonWalker-v0", push_impulse=0.2)
    pushes = _pushes(env.unwrapped)
    pushes.start(np.random.default_rng(0), None)
    forces = []
    for _ in range(20_000):  # the schedule alone, without stepping the walker
        forces.append(pushes.force_n())
        pushes.advance()
    env.close()
    forces = np.array(forces)
    starts = np.flatnonzero((forces != 0.0) & (np.roll(forces, 1) == 0.0))
    seconds = forces.size * env.unwrapped.dt
    expected = seconds / (PUSH_INTERVAL_S + pushes.duration_s)  # a push runs, then waits
    assert starts.size == pytest.approx(expected, rel=0.1)
    assert (forces > 0).any() and (forces < 0).any()


def test_a_refused_action_starts_no_push_and_leaves_no_force():
    env = gymnasium.make("TendonWalker-v0", push_impulse=0.5)
    inner = env.unwrapped
    env.reset(seed=1)
    state = _pushes(inner)._rng.bit_generator.state
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.full(env.action_space.shape, np.nan))
    assert _pushes(inner)._rng.bit_generator.state == state
    assert not inner.data.xfrc_applied.any()
    env.close()


@pytest.mark.parametrize("value", [-0.1, 1.5, math.nan])
def test_a_bad_push_impulse_is_refused_by_name(value):
    with pytest.raises(ValueError, match="push_impulse_msqrtgl"):
        gymnasium.make("TendonWalker-v0", push_impulse=value)
    with pytest.raises(ValueError, match="push_impulse_msqrtgl"):
        gymnasium.make("TendonWalker-v0", push_impulse_msqrtgl=value)
