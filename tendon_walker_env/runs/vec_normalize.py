"""``WalkerVecNormalize``: SB3's ``VecNormalize`` with its training step in compiled code.

``VecNormalize.step_wait`` spends about 120 us of Python and NumPy call overhead on each
vector step of this suite's two envs, on arrays of a few dozen numbers: two
``RunningMeanStd`` updates (a dozen NumPy calls each), the observation and reward
normalisation, and a deep copy of the observations.  Next to the envs' ~330 us that is a
quarter of a rollout's env-side time (measured inside a training; the README's "Training
throughput").  ``WalkerVecNormalize`` does the same arithmetic in one call into
``_vec_normalize.c`` and gives the same numbers bit for bit: observations, rewards, the
discounted returns and both statistics, step after step (``tests/test_vec_normalize.py``
runs both side by side).  Everything else is ``VecNormalize``'s own: reset, the terminal
observations' normalisation, ``normalize_obs`` for inference, saving and loading.

The compiled step is used when all of these hold, and ``VecNormalize.step_wait`` otherwise:

- the extension ``tendon_walker_env.runs._vec_normalize`` is built (it is optional, as
  the controller's is);
- NumPy >= 2 (whose promotion rules, NEP 50, make a float32 reward divided by a float64
  statistic a float64, as the C code computes it);
- ``training``, ``norm_obs`` and ``norm_reward`` are all on (the training configuration);
- the observations are a float64 vector space (TendonWalker's are).

``save`` pickles a ``VecNormalize``, not this class, so a ``vecnormalize.pkl`` written from
one is the file a ``VecNormalize`` with the same statistics writes, and loads without this
package; :func:`compiled` turns a loaded ``VecNormalize`` into one of these.
"""

from __future__ import annotations

import importlib
import pickle
from types import ModuleType
from typing import cast

import numpy as np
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
