"""``WalkerVecEnv``: several TendonWalker envs in this process as one SB3 ``VecEnv``, stepped
in one loop without Gymnasium's wrappers or SB3's ``Monitor``.

It returns what SB3's ``DummyVecEnv`` of ``Monitor(EpisodeMetricsWrapper(gymnasium.make(env_id,
**env_kwargs), pass_info=False))`` returns, value for value (a test steps both side by side):
the observations, the rewards as float32, ``done = terminated or truncated`` with truncation
at the registered ``max_episode_steps`` (Gymnasium's ``TimeLimit``), and the infos

- ``{"TimeLimit.truncated": False}`` on every step that does not end an episode;
- on the last step of one, also ``"terminal_observation"`` (the env is reset at once and
  the returned observation is the new episode's first), ``"episode"`` (``Monitor``'s
  ``{"r": return, "l": length, "t": seconds since this VecEnv was made}``, rounded to 6
  decimals as ``Monitor`` does) and ``"episode_metrics"`` (``metrics.EpisodeMetrics``).

What it leaves out is what costs time at this env's step rate: the wrappers' call chain and
checks (the env raises on a step after its episode ended, on a bad action, on a bad keyword),
and ``DummyVecEnv``'s deep copies of every step's observations and infos (they are built new
each step here).  ``env_is_wrapped`` is False for every wrapper: there are none.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, cast

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv
from tendon_walker_env.runs.run_dir import space_shape
from tendon_walker_env.tasks.metrics import EPISODE_METRICS_KEY, EpisodeMetrics

TRUNCATED, TERMINAL_OBSERVATION, EPISODE = "TimeLimit.truncated", "terminal_observation", "episode"
"""The info keys SB3 reads (its ``DummyVecEnv``'s and ``Monitor``'s names)."""


class WalkerVecEnv(VecEnv):
    """``n_envs`` envs of ``env_id`` made with ``env_kwargs``, stepped in sequence.

    Args:
        env_id: A registered TendonWalker env id.
        env_kwargs: Its keywords (checked by the env's config when the envs are made).
        n_envs: How many envs, >= 1.
        max_episode_steps: Episode length at which an episode is truncated; default the
            registered one.

    Raises:
        ValueError: if ``n_envs`` < 1 or no episode length is registered or given.
    """

    def __init__(
        self,
        env_id: str,
        env_kwargs: dict[str, Any],
        n_envs: int,
        *,
        max_episode_steps: int | None = None,
    ) -> None:
        if n_envs < 1:
            raise ValueError(f"n_envs must be at least 1, got {n_envs}")
        made = [gymnasium.make(env_id, **env_kwargs) for _ in range(n_envs)]
        spec = made[0].spec
        registered = None if spec is None else spec.max_episode_steps
        limit = registered if max_episode_steps is None else max_episode_steps
        if limit is None or limit < 1:
            raise ValueError(f"{env_id} needs an episode length >= 1: pass max_episode_steps")
        self._made = made
        self.envs = [cast(TendonWalkerEnv, env.unwrapped) for env in made]  # TendonWalker envs
        self.max_episode_steps = int(limit)
        super().__init__(n_envs, self.envs[0].observation_space, self.envs[0].action_space)
        inner = self.envs[0]
        self.metrics = [
            EpisodeMetrics(
                dt_s=inner.dt,
                nominal_command=inner.observation_structure["nominal_command"],
                residual_scale=inner.config.residual_scale,
            )
            for _ in self.envs
        ]
        self._returns = [0.0] * n_envs
        self._lengths = [0] * n_envs
        self._made_at_s = time.time()
        self._obs = np.zeros(
            (n_envs, *space_shape(self.observation_space)), self.observation_space.dtype
        )
        self.actions: np.ndarray | None = None

    def _begin_episode(self, index: int, obs: np.ndarray, info: dict[str, Any]) -> None:
        self.metrics[index].reset(obs, info)
        self._returns[index], self._lengths[index] = 0.0, 0
        self.reset_infos[index] = info
        self._obs[index] = obs

    def reset(self) -> np.ndarray:
        for index, env in enumerate(self.envs):
            options = self._options[index]
            obs, info = env.reset(
                seed=self._seeds[index], **({"options": options} if options else {})
            )
            self._begin_episode(index, obs, info)
        self._reset_seeds()
        self._reset_options()
        return self._obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self.actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        rewards = np.zeros(self.num_envs, np.float32)
        dones = np.zeros(self.num_envs, bool)
        infos: list[dict[str, Any]] = []
        actions = self.actions
        if actions is None:
            raise RuntimeError("step_wait() before step_async()")
        for index, env in enumerate(self.envs):
            action = actions[index]
            obs, reward, terminated, truncated, info = env.step(action)
            self.metrics[index].step(action, obs, reward, terminated, info)
            self._returns[index] += float(reward)
            self._lengths[index] += 1
            truncated = truncated or self._lengths[index] >= self.max_episode_steps
            rewards[index] = reward
            out: dict[str, Any] = {TRUNCATED: truncated and not terminated}
            if terminated or truncated:
                dones[index] = True
                out[EPISODE_METRICS_KEY] = self.metrics[index].summary()
                out[EPISODE] = {
                    "r": round(self._returns[index], 6),
                    "l": self._lengths[index],
                    "t": round(time.time() - self._made_at_s, 6),
                }
                out[TERMINAL_OBSERVATION] = obs
                obs, reset_info = env.reset()
                self._begin_episode(index, obs, reset_info)
            self._obs[index] = obs
            infos.append(out)
        return self._obs.copy(), rewards, dones, infos

    def close(self) -> None:
        for env in self._made:
            env.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [env.render() for env in self.envs]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(env, attr_name) for env in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for env in self._targets(indices):
            setattr(env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        return [getattr(env, method_name)(*method_args, **kwargs) for env in self._targets(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gymnasium.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._targets(indices)]

    def _targets(self, indices: VecEnvIndices) -> list[gymnasium.Env]:
        return [self.envs[i] for i in self._get_indices(indices)]
