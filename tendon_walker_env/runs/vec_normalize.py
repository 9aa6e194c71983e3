"""``WalkerVecNormalize``: SB3's ``VecNormalize`` with its training step in compiled code.

``VecNormalize.step_wait`` spends about 120 us of Python and NumPy call overhead on each
vector step of two envs, on arrays of a few dozen numbers: two ``RunningMeanStd`` updates (a
dozen NumPy calls each), the observation and reward normalisation, and a deep copy of the
observations.  Next to the two envs' ~330 us that is a quarter of a rollout's env-side time
(measured inside a training; ``docs/performance.md``, "Training throughput").
``WalkerVecNormalize`` does the same arithmetic in one call into ``_vec_normalize.c`` and
gives the same numbers bit for bit: observations, rewards, the discounted returns and both
statistics, step after step (``tests/test_vec_normalize.py`` runs both side by side).
Everything else is ``VecNormalize``'s own: reset, the terminal observations' normalisation,
``normalize_obs`` for inference, saving and loading.

The compiled step is used when all of these hold, and ``VecNormalize.step_wait`` otherwise:

- the extension ``tendon_walker_env.runs._vec_normalize`` is built (it is optional, as
  the controller's is);
- NumPy >= 2 (whose promotion rules, NEP 50, make a float32 reward divided by a float64
  statistic a float64, as the C code computes it);
- ``training``, ``norm_obs`` and ``norm_reward`` are all on (the training configuration);
- the observations are a float64 vector space (TendonWalker's are).

A checkpoint keeps the statistics as data, never as a pickle: :func:`save_statistics` writes
``statistics.npz`` (the observation and return ``RunningMeanStd`` mean, var and count, the
settings clip_obs, clip_reward, gamma, epsilon, norm_obs, norm_reward, training, the spaces'
bounds and the last raw observations and rewards) and :func:`load_statistics` reads it with
``np.load(allow_pickle=False)`` into a ``WalkerVecNormalize`` whose numbers are bit for bit
the ones saved.  ``save`` pickles a ``VecNormalize`` (SB3's own file, which loads
without this package); :func:`compiled` turns such a ``VecNormalize`` into one of these.
"""

from __future__ import annotations

import importlib
import pickle
import zipfile
from pathlib import Path
from types import ModuleType
from typing import Any, cast

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecNormalize
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

_compiled: ModuleType | None
try:
    _compiled = importlib.import_module("tendon_walker_env.runs._vec_normalize")
except ImportError:  # built without a C compiler: VecNormalize's own step
    _compiled = None

COMPILED_STEP_AVAILABLE = _compiled is not None and int(np.__version__.split(".")[0]) >= 2
"""Whether this install can use the compiled step (extension built, NumPy >= 2)."""


class WalkerVecNormalize(VecNormalize):
    """``VecNormalize`` (same arguments, same results) whose training step is compiled."""

    def uses_compiled_step(self) -> bool:
        """Whether :meth:`step_wait` runs the compiled step (see the module docstring)."""
        space = self.observation_space
        return (
            COMPILED_STEP_AVAILABLE
            and self.training
            and self.norm_obs
            and self.norm_reward
            and space.dtype == np.float64
            and space.shape is not None
            and len(space.shape) == 1
        )

    def step_wait(self) -> VecEnvStepReturn:
        if _compiled is None or not self.uses_compiled_step():
            return super().step_wait()
        # uses_compiled_step: a 1-D float64 Box space, so one array and one RunningMeanStd
        # (VecNormalize types them for dict spaces too).
        venv_obs, rewards, dones, infos = self.venv.step_wait()
        obs = cast(np.ndarray, venv_obs)
        self.old_obs, self.old_reward = obs, rewards
        obs_rms, ret_rms = cast(RunningMeanStd, self.obs_rms), self.ret_rms
        normalized = np.empty(obs.shape, np.float32)
        scaled = np.empty(rewards.shape, np.float32)
        returns = np.empty(self.returns.shape)
        mean, var = np.empty(obs_rms.mean.shape), np.empty(obs_rms.var.shape)
        obs_rms.count, ret_mean, ret_var, ret_rms.count = _compiled.step(
            np.ascontiguousarray(obs),  # the same array unless a VecEnv returns a view
            rewards,
            dones,
            self.returns,
            obs_rms.mean,
            obs_rms.var,
            normalized,
            scaled,
            returns,
            mean,
            var,
            obs_rms.count,
            ret_rms.mean,
            ret_rms.var,
            ret_rms.count,
            self.gamma,
            self.epsilon,
            self.clip_obs,
            self.clip_reward,
        )
        obs_rms.mean, obs_rms.var = mean, var
        # SB3 types RunningMeanStd.mean / var as arrays, but its own update leaves NumPy
        # scalars in the return statistics (shape ()); so does this step.
        ret_rms.mean, ret_rms.var = np.float64(ret_mean), np.float64(ret_var)  # type: ignore[assignment]
        self.returns = returns
        for index in np.flatnonzero(dones):
            info = infos[index]
            if "terminal_observation" in info:
                info["terminal_observation"] = self.normalize_obs(info["terminal_observation"])
        return normalized, scaled, dones, infos

    def save(self, save_path: str) -> None:
        """``VecNormalize.save``, pickled as a ``VecNormalize`` (see the module docstring)."""
        stock = VecNormalize.__new__(VecNormalize)
        stock.__dict__.update(self.__dict__)
        with open(save_path, "wb") as handle:
            pickle.dump(stock, handle)


def compiled(statistics: VecNormalize) -> WalkerVecNormalize:
    """``statistics``, a ``VecNormalize`` without a venv (as loaded from a pickle), as a
    :class:`WalkerVecNormalize` with the same state (``set_venv`` to attach one);
    ``statistics`` itself if it is one already.

    Raises:
        ValueError: if ``statistics`` wraps a venv.
    """
    if isinstance(statistics, WalkerVecNormalize):
        return statistics
    if statistics.venv is not None:
        raise ValueError("compiled() takes VecNormalize statistics without a venv")
    fast = WalkerVecNormalize.__new__(WalkerVecNormalize)
    fast.__dict__.update(statistics.__dict__)
    return fast


STATISTICS_FORMAT_VERSION = 1
"""Version of :func:`save_statistics`' layout (the array ``format_version``)."""

_FLOATS = ("clip_obs", "clip_reward", "gamma", "epsilon")
_FLAGS = ("norm_obs", "norm_reward", "training")
_ARRAYS = (
    "obs_mean",
    "obs_var",
    "obs_count",
    "ret_mean",
    "ret_var",
    "ret_count",
    "observation_low",
    "observation_high",
    "action_low",
    "action_high",
    "old_obs",
    "old_reward",
    "num_envs",
    "format_version",
    *_FLOATS,
    *_FLAGS,
)
MAX_STATISTICS_BYTES = 64 << 20
"""A larger statistics file is refused before it is read."""


class StatisticsError(ValueError):
    """A statistics file that is not this format (the message names what is wrong)."""


def statistics_arrays(statistics: VecNormalize) -> dict[str, np.ndarray]:
    """The arrays :func:`save_statistics` writes (a 1-D ``Box`` observation space only)."""
    obs_rms, ret_rms = statistics.obs_rms, statistics.ret_rms
    obs_space, act_space = statistics.observation_space, statistics.action_space
    if not isinstance(obs_rms, RunningMeanStd) or not isinstance(obs_space, spaces.Box):
        raise StatisticsError("only statistics of a Box observation space can be saved")
    if not isinstance(act_space, spaces.Box):
        raise StatisticsError("only statistics of a Box action space can be saved")
    arrays = {
        "format_version": np.int64(STATISTICS_FORMAT_VERSION),
        "obs_mean": np.asarray(obs_rms.mean, np.float64),
        "obs_var": np.asarray(obs_rms.var, np.float64),
        "obs_count": np.float64(obs_rms.count),
        "ret_mean": np.float64(ret_rms.mean),
        "ret_var": np.float64(ret_rms.var),
        "ret_count": np.float64(ret_rms.count),
        "observation_low": np.asarray(obs_space.low),
        "observation_high": np.asarray(obs_space.high),
        "action_low": np.asarray(act_space.low),
        "action_high": np.asarray(act_space.high),
        "old_obs": np.asarray(getattr(statistics, "old_obs", np.array([]))),
        "old_reward": np.asarray(getattr(statistics, "old_reward", np.array([]))),
        "num_envs": np.int64(statistics.num_envs),
    }
    arrays.update({name: np.float64(getattr(statistics, name)) for name in _FLOATS})
    arrays.update({name: np.bool_(getattr(statistics, name)) for name in _FLAGS})
    return arrays


def save_statistics(statistics: VecNormalize, path: Path) -> None:
    """Write ``statistics`` to ``path`` as an ``.npz`` of plain arrays (no pickle)."""
    with open(path, "wb") as handle:
        np.savez(handle, **statistics_arrays(statistics))  # type: ignore[arg-type]


def _array(data: Any, name: str, kinds: str, ndim: int | None = None) -> np.ndarray:
    if name not in data.files:
        raise StatisticsError(f"it has no array {name!r}")
    value = data[name]
    if value.dtype.kind not in kinds or (ndim is not None and value.ndim != ndim):
        raise StatisticsError(
            f"its {name!r} is a {value.ndim}-d {value.dtype} array, not the expected kind"
        )
    return value


def load_statistics(path: Path) -> WalkerVecNormalize:
    """The statistics :func:`save_statistics` wrote to ``path``, without an env (``set_venv``
    to attach one; ``normalize_obs`` works without); ``StatisticsError`` or ``OSError`` for a
    file that is not one.  Reads with ``allow_pickle=False``: nothing in it executes."""
    path = Path(path)
    if path.stat().st_size > MAX_STATISTICS_BYTES:
        raise StatisticsError(f"it is larger than {MAX_STATISTICS_BYTES} bytes")
    try:
        with np.load(path, allow_pickle=False) as data:
            extra = sorted(set(data.files) - set(_ARRAYS))
            if extra:
                raise StatisticsError(f"it has unexpected arrays {extra}")
            version = int(_array(data, "format_version", "iu", 0))
            if version != STATISTICS_FORMAT_VERSION:
                raise StatisticsError(f"its format_version is {version}, not 1")
            values = {
                name: _array(data, name, "f", 0)
                for name in ("obs_count", "ret_mean", "ret_var", "ret_count", *_FLOATS)
            }
            mean, var = _array(data, "obs_mean", "f"), _array(data, "obs_var", "f")
            low, high = _array(data, "observation_low", "f"), _array(data, "observation_high", "f")
            a_low, a_high = _array(data, "action_low", "f"), _array(data, "action_high", "f")
            old_obs, old_reward = _array(data, "old_obs", "f"), _array(data, "old_reward", "f")
            flags = {name: bool(_array(data, name, "b", 0)) for name in _FLAGS}
            num_envs = int(_array(data, "num_envs", "iu", 0))
    except (ValueError, zipfile.BadZipFile, EOFError, KeyError) as err:
        if isinstance(err, StatisticsError):
            raise
        raise StatisticsError(f"it is not an npz of plain arrays ({err})") from None
    if not (mean.shape == var.shape == low.shape == high.shape) or mean.ndim != 1:
        raise StatisticsError(
            f"its observation arrays' shapes differ: mean {mean.shape}, var {var.shape}, "
            f"bounds {low.shape} and {high.shape}"
        )
    if a_low.shape != a_high.shape or a_low.ndim != 1 or a_low.dtype != a_high.dtype:
        raise StatisticsError("its action bounds are not two 1-D arrays of one shape and dtype")
    if low.dtype != high.dtype:
        raise StatisticsError("its observation bounds differ in dtype")
    if not 1 <= num_envs <= 100_000:
        raise StatisticsError(f"its num_envs is {num_envs}")
    finite = [mean, var, *(values[k] for k in ("obs_count", "ret_mean", "ret_var", "ret_count"))]
    if not all(np.all(np.isfinite(a)) for a in finite) or np.any(var < 0):
        raise StatisticsError("its means, variances or counts are not finite, or negative")
    obs_rms = RunningMeanStd(shape=mean.shape)
    obs_rms.mean, obs_rms.var, obs_rms.count = mean, var, float(values["obs_count"])
    ret_rms = RunningMeanStd(shape=())
    # SB3's own update leaves NumPy scalars in the return statistics; so does this.
    ret_rms.mean = np.float64(values["ret_mean"])  # type: ignore[assignment]
    ret_rms.var = np.float64(values["ret_var"])  # type: ignore[assignment]
    ret_rms.count = float(values["ret_count"])
    statistics = WalkerVecNormalize.__new__(WalkerVecNormalize)
    statistics.__dict__.update(
        num_envs=num_envs,
        observation_space=spaces.Box(low, high, dtype=low.dtype.type),
        action_space=spaces.Box(a_low, a_high, dtype=a_low.dtype.type),
        reset_infos=[{} for _ in range(num_envs)],
        _seeds=[None for _ in range(num_envs)],
        _options=[{} for _ in range(num_envs)],
        render_mode=None,
        metadata={"render_modes": []},
        norm_obs=flags["norm_obs"],
        norm_obs_keys=None,
        obs_rms=obs_rms,
        ret_rms=ret_rms,
        clip_obs=float(values["clip_obs"]),
        clip_reward=float(values["clip_reward"]),
        gamma=float(values["gamma"]),
        epsilon=float(values["epsilon"]),
        training=flags["training"],
        norm_reward=flags["norm_reward"],
        old_reward=old_reward,
        old_obs=old_obs,
        venv=None,
    )
    return statistics


def unpickle_statistics(path: Path) -> VecNormalize:
    """A pickled ``VecNormalize`` (``vecnormalize.pkl`` of the old checkpoint format).

    This UNPICKLES the file, which runs whatever code it carries: only the conversion of a
    trusted run directory (``train/convert_run.py --trust-pickles``) calls it."""
    with open(path, "rb") as handle:
        statistics = pickle.load(handle)
    if not isinstance(statistics, VecNormalize):
        raise StatisticsError(f"it holds a {type(statistics).__name__}, not VecNormalize")
    return statistics
