"""runs.vec_normalize.WalkerVecNormalize against SB3's VecNormalize, bit for bit."""

from __future__ import annotations

import copy
import hashlib
import json
import pickle
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize

from tendon_walker_env.config.train import TrainConfig
from tendon_walker_env.runs import checkpoints, layout
from tendon_walker_env.runs.vec_normalize import (
    COMPILED_STEP_AVAILABLE,
    WalkerVecNormalize,
    compiled,
    save_statistics,
    unpickle_statistics,
)
from tendon_walker_env.training.trainer import make_ppo, make_training_env, normalize

pytestmark = pytest.mark.skipif(
    not COMPILED_STEP_AVAILABLE, reason="the compiled VecNormalize step is not built"
)


class Noise(gymnasium.Env):
    """Observations of ``dim`` coordinates on very different scales, rewards of both signs,
    exact zeros now and then, and episodes that end every ``length`` steps."""

    def __init__(self, dim: int, seed: int, length: int) -> None:
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (dim,), np.float64)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.rng, self.length, self.t = np.random.default_rng(seed), length, 0
        self.scale = 10.0 ** np.linspace(-3, 3, dim)

    def _obs(self) -> np.ndarray:
        obs = self.rng.normal(size=self.scale.size) * self.scale + self.scale
        obs[self.rng.random(self.scale.size) < 0.1] = -0.0
        return obs

    def reset(self, seed=None, options=None):
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        reward = 0.0 if self.t % 7 == 0 else float(self.rng.normal() * 3.0 - 1.0)
        return self._obs(), reward, self.t % self.length == 0, False, {}


class Float64Rewards(VecEnv):
    """A VecEnv that returns float64 rewards, as SB3's SubprocVecEnv does."""

    def __init__(self, venv: VecEnv) -> None:
        self.venv = venv
        super().__init__(venv.num_envs, venv.observation_space, venv.action_space)

    def reset(self):
        return self.venv.reset()

    def step_async(self, actions):
        self.venv.step_async(actions)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        return obs, rewards.astype(np.float64), dones, infos

    def close(self):
        self.venv.close()

    def get_attr(self, attr_name, indices=None):
        return self.venv.get_attr(attr_name, indices)

    def set_attr(self, attr_name, value, indices=None):
        self.venv.set_attr(attr_name, value, indices)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        return self.venv.env_method(method_name, *args, indices=indices, **kwargs)

    def env_is_wrapped(self, wrapper_class, indices=None):
        return self.venv.env_is_wrapped(wrapper_class, indices)


def _noise_venv(n_envs: int, dim: int, float64_rewards: bool = False) -> VecEnv:
    venv = DummyVecEnv([lambda i=i: Noise(dim, seed=i, length=11 + i) for i in range(n_envs)])
    return Float64Rewards(venv) if float64_rewards else venv


def _same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _assert_same_state(ours: VecNormalize, theirs: VecNormalize) -> None:
    for name in ("obs_rms", "ret_rms") if theirs.norm_obs else ("ret_rms",):
        mine, stock = getattr(ours, name), getattr(theirs, name)
        assert _same_bits(mine.mean, stock.mean) and _same_bits(mine.var, stock.var)
        assert type(mine.mean) is type(stock.mean) and type(mine.count) is type(stock.count)
        assert mine.count == stock.count
    assert _same_bits(ours.returns, theirs.returns)


def _step_side_by_side(ours: VecNormalize, theirs: VecNormalize, steps: int, seed: int = 0):
    """Step both with the same random actions; every array returned and every statistic
    must be the same to the bit.  Returns how many episodes ended."""
    assert _same_bits(ours.reset(), theirs.reset())
    rng, ended = np.random.default_rng(seed), 0
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (ours.num_envs, *ours.action_space.shape))
        actions = actions.astype(np.float32)
        mine, stock = ours.step(actions), theirs.step(actions)
        for x, y in zip(mine[:3], stock[:3], strict=True):
            assert _same_bits(x, y)
        for info, reference in zip(mine[3], stock[3], strict=True):
            assert info.keys() == reference.keys()
            if "terminal_observation" in reference:
                ended += 1
                assert _same_bits(info["terminal_observation"], reference["terminal_observation"])
        assert _same_bits(ours.get_original_obs(), theirs.get_original_obs())
        assert _same_bits(ours.get_original_reward(), theirs.get_original_reward())
        _assert_same_state(ours, theirs)
    return ended


@pytest.mark.parametrize(
    ("n_envs", "dim"),
    [(1, 47), (2, 47), (3, 5), (2, 1), (9, 1), (16, 3), (130, 2), (300, 1)],
    ids=lambda v: str(v),
)
def test_compiled_step_equals_vecnormalize_bit_for_bit(n_envs, dim):
    # 9, 16, 130 and 300 envs take NumPy's pairwise summation past its first block, and
    # past its recursion (> 128); one coordinate takes the pairwise path for observations.
    kwargs = {"gamma": 0.97, "clip_obs": 3.0, "clip_reward": 2.0}
    ours = WalkerVecNormalize(_noise_venv(n_envs, dim), **kwargs)
    theirs = VecNormalize(_noise_venv(n_envs, dim), **kwargs)
    assert ours.uses_compiled_step()
    assert _step_side_by_side(ours, theirs, steps=60) > 0


def test_float64_rewards_take_the_same_arithmetic():
    ours = WalkerVecNormalize(_noise_venv(2, 4, float64_rewards=True))
    theirs = VecNormalize(_noise_venv(2, 4, float64_rewards=True))
    assert _step_side_by_side(ours, theirs, steps=40) > 0


@pytest.mark.parametrize("off", [{"norm_obs": False}, {"norm_reward": False}, {"training": False}])
def test_other_configurations_fall_back_to_vecnormalize(off):
    ours = WalkerVecNormalize(_noise_venv(2, 3), **off)
    theirs = VecNormalize(_noise_venv(2, 3), **off)
    assert not ours.uses_compiled_step()
    _step_side_by_side(ours, theirs, steps=30)


def test_tendon_walker_stack_equals_vecnormalize_and_trains_to_the_same_policy():
    """The training stack end to end: the inline VecEnv stepped through both, and two PPO
    updates through each give the same parameters and statistics to the bit."""
    config = TrainConfig.from_dict(
        {
            "env_kwargs": {"accel_mps2": 0.7},
            "n_envs": 2,
            "ppo": {"n_steps": 64, "batch_size": 64, "n_epochs": 2},
        }
    )
    ours = normalize(make_training_env(config, seed=3), config)
    theirs = normalize(make_training_env(config, seed=3), config, compiled=False)
    assert type(ours) is WalkerVecNormalize and type(theirs) is VecNormalize
    assert ours.uses_compiled_step()
    _step_side_by_side(ours, theirs, steps=50)
    models = []
    for compiled_step in (True, False):
        venv = normalize(make_training_env(config, seed=3), config, compiled=compiled_step)
        model = make_ppo(config, venv)
        model.learn(256)
        models.append(model)
    for x, y in zip(models[0].policy.parameters(), models[1].policy.parameters(), strict=True):
        assert torch.equal(x, y)
    _assert_same_state(models[0].get_env(), models[1].get_env())
    for model in models:
        model.get_env().close()


def test_saved_statistics_are_a_vecnormalize_file_and_load_back_compiled(tmp_path):
    ours = WalkerVecNormalize(_noise_venv(2, 4))
    theirs = VecNormalize(_noise_venv(2, 4))
    _step_side_by_side(ours, theirs, steps=20)
    ours.save(str(tmp_path / "ours.pkl"))
    theirs.save(str(tmp_path / "theirs.pkl"))
    saved = (tmp_path / "ours.pkl").read_bytes()
    assert b"WalkerVecNormalize" not in saved
    assert type(pickle.loads(saved)) is VecNormalize
    loaded = compiled(unpickle_statistics(tmp_path / "ours.pkl"))
    assert type(loaded) is WalkerVecNormalize
    # The statistics go on as they were (returns restart at 0 in both, as set_venv does).
    stock = VecNormalize.load(str(tmp_path / "theirs.pkl"), _noise_venv(2, 4))
    loaded.set_venv(_noise_venv(2, 4))
    _assert_same_state(loaded, stock)
    _step_side_by_side(loaded, stock, steps=20, seed=1)
    assert type(copy.deepcopy(loaded)) is WalkerVecNormalize
    assert compiled(loaded) is loaded
    with pytest.raises(ValueError, match="without a venv"):
        compiled(stock)


def test_statistics_as_data_load_back_bit_for_bit_and_go_on_as_before(tmp_path):
    ours = WalkerVecNormalize(_noise_venv(2, 4))
    theirs = VecNormalize(_noise_venv(2, 4))
    _step_side_by_side(ours, theirs, steps=20)
    save_statistics(ours, tmp_path / "ours.npz")
    with np.load(tmp_path / "ours.npz", allow_pickle=False) as data:
        assert all(data[name].dtype != object for name in data.files)
    loaded = checkpoints.load_statistics(tmp_path / "ours.npz")
    assert type(loaded) is WalkerVecNormalize
    theirs.save(str(tmp_path / "theirs.pkl"))
    stock = VecNormalize.load(str(tmp_path / "theirs.pkl"), _noise_venv(2, 4))
    loaded.set_venv(_noise_venv(2, 4))
    _assert_same_state(loaded, stock)
    assert type(loaded.ret_rms.mean) is type(stock.ret_rms.mean)
    assert type(loaded.obs_rms.count) is type(stock.obs_rms.count)
    assert loaded.observation_space == stock.observation_space
    assert loaded.action_space == stock.action_space
    _step_side_by_side(loaded, stock, steps=20, seed=1)


def test_the_shipped_statistics_equal_the_pickles_they_were_converted_from(tmp_path):
    """The conversion kept the numbers: the statistics.npz that the conversion wrote equal,
    bit for bit, the vecnormalize.pkl of the commit before it (both read back from git: the
    run has been retrained since)."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    best = "docs/runs/bench_accel0.7_seed0/best"

    def git(*args: str, check: bool = False) -> subprocess.CompletedProcess:
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, check=check)

    converted = git("log", "--all", "--format=%H", "-1", "--", f"{best}/vecnormalize.pkl")
    blob = converted.stdout.decode().strip()
    if not blob:
        pytest.skip("no git history of the old statistics here")
    old = git("show", f"{blob}^:{best}/vecnormalize.pkl", check=True)  # the commit deleted it
    for name in (layout.MANIFEST_FILE, layout.STATISTICS_FILE):
        (tmp_path / name).write_bytes(git("show", f"{blob}:{best}/{name}", check=True).stdout)
    manifest = json.loads((tmp_path / layout.MANIFEST_FILE).read_text())
    assert manifest["converted"]["from"] == layout.LEGACY_STATISTICS_FILE
    loaded = checkpoints.load_statistics(tmp_path / layout.STATISTICS_FILE)
    assert hashlib.sha256(old.stdout).hexdigest() == manifest["converted"]["from_sha256"]
    stock = pickle.loads(old.stdout)  # our own shipped file, from our own history
    for a, b in ((loaded.obs_rms, stock.obs_rms), (loaded.ret_rms, stock.ret_rms)):
        assert np.asarray(a.mean).tobytes() == np.asarray(b.mean).tobytes()
        assert np.asarray(a.var).tobytes() == np.asarray(b.var).tobytes()
        assert a.count == b.count
    for name in ("clip_obs", "clip_reward", "gamma", "epsilon", "norm_obs", "norm_reward"):
        assert getattr(loaded, name) == getattr(stock, name)
    assert loaded.observation_space == stock.observation_space


def test_the_compiled_step_rejects_what_it_cannot_take_and_writes_nothing():
    from tendon_walker_env.runs import _vec_normalize

    n, d = 2, 3
    obs, rewards, dones = np.ones((n, d)), np.ones(n, np.float32), np.zeros(n, bool)
    returns, mean, var = np.zeros(n), np.zeros(d), np.ones(d)
    outputs = [np.full((n, d), 7, np.float32), np.full(n, 7, np.float32), np.full(n, 7.0)]
    outputs += [np.full(d, 7.0), np.full(d, 7.0)]
    scalars = [1e-4, 0.0, 1.0, 1e-4, 0.99, 1e-8, 10.0, 10.0]

    def call(*inputs, outs=outputs):
        return _vec_normalize.step(*inputs, *outs, *scalars)

    with pytest.raises(TypeError, match="obs must be a 2-dimensional C-contiguous array"):
        call(obs.astype(np.float32), rewards, dones, returns, mean, var)
    with pytest.raises(TypeError, match="dones"):
        call(obs, rewards, dones.astype(np.int8), returns, mean, var)
    with pytest.raises(ValueError, match="shapes disagree"):
        call(obs, rewards[:1], dones, returns, mean, var)
    with pytest.raises((BufferError, ValueError), match="not C-contiguous"):
        call(np.ones((d, n)).T, rewards, dones, returns, mean, var)
    with pytest.raises(TypeError, match="takes 19 arguments"):
        _vec_normalize.step(obs)
    for out in outputs:
        assert np.all(out == 7)
    counts = call(obs, rewards, dones, returns, mean, var)
    assert counts[0] == counts[3] == pytest.approx(2.0001)
