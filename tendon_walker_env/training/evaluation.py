"""Deterministic evaluation: a policy and the nominal controller alone on the same seeds.

The nominal controller alone is the zero residual.  Episodes run in lockstep (one batched
policy call per step for all seeds), each in its own env reset with its own seed, so an
evaluation is reproducible and the policy and the nominal meet exactly the same initial
states and sensor noise.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np

from tendon_walker_env.training.metrics import (
    EPISODE_METRICS_KEY,
    METRIC_GOALS,
    EpisodeMetricsWrapper,
)

Act = Callable[[np.ndarray], np.ndarray]
"""A controller for evaluation: a batch of raw observations ``(n, obs_dim)`` -> a batch of
actions ``(n, act_dim)``."""


def make_env(
    env_id: str, env_kwargs: Mapping[str, Any], *, pass_info: bool = True
) -> gymnasium.Env:
    """``gymnasium.make(env_id, **env_kwargs)`` with :class:`EpisodeMetricsWrapper` outside
    (``pass_info``: see there)."""
    return EpisodeMetricsWrapper(gymnasium.make(env_id, **env_kwargs), pass_info=pass_info)


@dataclass(frozen=True)
class Evaluation:
    """One evaluation of a policy against the nominal controller on the same seeds.

    Attributes:
        steps: Training steps of the evaluated policy.
        seeds: Reset seed of each episode.
        policy: Mean over episodes of each metric of the policy (NaNs ignored; NaN if every
            episode's is NaN); ``fell`` becomes the fraction of episodes that fell.
        nominal: The same for the nominal controller alone.
        policy_episodes, nominal_episodes: Every episode's metrics, in seed order.
    """

    steps: int
    seeds: tuple[int, ...]
    policy: dict[str, float]
    nominal: dict[str, float]
    policy_episodes: tuple[dict[str, float], ...]
    nominal_episodes: tuple[dict[str, float], ...]

    def score(self, metric: str) -> float:
        """The policy's ``metric`` oriented so that larger is better (for picking ``best/``)."""
        goal = METRIC_GOALS[metric]
        if goal is None:
            raise ValueError(f"metric {metric!r} has no better direction")
        value = self.policy[metric]
        return value if goal == "max" else -value

    def line(self, metrics: Sequence[str] = ("return", "fell", "cost_of_transport")) -> str:
        """``name policy (nominal)`` for ``metrics``, one line."""
        parts = [f"{m} {self.policy[m]:.3g} (nominal {self.nominal[m]:.3g})" for m in metrics]
        seeds = f"{len(self.seeds)} seed" + ("s" if len(self.seeds) != 1 else "")
        return f"evaluation at {self.steps:,} steps on {seeds}: " + ", ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe data (NaN as null); :meth:`from_dict` reads it back."""
        return {
            "steps": self.steps,
            "seeds": list(self.seeds),
            "policy": _json_safe(self.policy),
            "nominal": _json_safe(self.nominal),
            "policy_episodes": [_json_safe(e) for e in self.policy_episodes],
            "nominal_episodes": [_json_safe(e) for e in self.nominal_episodes],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Evaluation:
        return cls(
            steps=int(data["steps"]),
            seeds=tuple(int(s) for s in data["seeds"]),
            policy=_from_json(data["policy"]),
            nominal=_from_json(data["nominal"]),
            policy_episodes=tuple(_from_json(e) for e in data["policy_episodes"]),
            nominal_episodes=tuple(_from_json(e) for e in data["nominal_episodes"]),
        )


def _json_safe(metrics: Mapping[str, float]) -> dict[str, float | None]:
    return {k: (None if math.isnan(v) else v) for k, v in metrics.items()}


def _from_json(metrics: Mapping[str, float | None]) -> dict[str, float]:
    return {k: (math.nan if v is None else float(v)) for k, v in metrics.items()}


def mean_metrics(episodes: Sequence[Mapping[str, float]]) -> dict[str, float]:
    """Per-metric mean over episodes, NaNs ignored (NaN when all are NaN)."""
    keys = dict.fromkeys(k for episode in episodes for k in episode)
    means = {}
    for key in keys:
        values = np.array([e.get(key, math.nan) for e in episodes], dtype=float)
        finite = values[~np.isnan(values)]
        means[key] = float(finite.mean()) if finite.size else math.nan
    return means


class Evaluator:
    """Runs deterministic episodes on fixed seeds; its envs are built once and reused.

    Args:
        env_id, env_kwargs: The task (the training env's).
        seeds: One episode per seed.
    """

    def __init__(self, env_id: str, env_kwargs: Mapping[str, Any], seeds: Sequence[int]) -> None:
        self.seeds = tuple(int(s) for s in seeds)
        self.envs = [make_env(env_id, env_kwargs, pass_info=False) for _ in self.seeds]
        self._nominal: tuple[dict[str, float], ...] | None = None

    def run(self, act: Act) -> tuple[dict[str, float], ...]:
        """Every episode's metrics under ``act``, in seed order."""
        observations = [
            env.reset(seed=seed)[0] for env, seed in zip(self.envs, self.seeds, strict=True)
        ]
        results: list[dict[str, float] | None] = [None] * len(self.envs)
        active = list(range(len(self.envs)))
        while active:
            actions = act(np.stack([observations[i] for i in active]))
            still = []
            for row, i in enumerate(active):
                obs, _, terminated, truncated, info = self.envs[i].step(actions[row])
                observations[i] = obs
                if terminated or truncated:
                    results[i] = info[EPISODE_METRICS_KEY]
                else:
                    still.append(i)
            active = still
        return tuple(r for r in results if r is not None)

    def nominal(self) -> tuple[dict[str, float], ...]:
        """The nominal controller's episodes (zero residual), computed once."""
        if self._nominal is None:
            shape = self.envs[0].action_space.shape
            self._nominal = self.run(lambda obs: np.zeros((obs.shape[0], *shape)))
        return self._nominal

    def evaluate(self, act: Act, steps: int) -> Evaluation:
        """``act`` and the nominal controller on the same seeds."""
        policy = self.run(act)
        nominal = self.nominal()
        return Evaluation(
            steps=int(steps),
            seeds=self.seeds,
            policy=mean_metrics(policy),
            nominal=mean_metrics(nominal),
            policy_episodes=policy,
            nominal_episodes=nominal,
        )

    def close(self) -> None:
        for env in self.envs:
            env.close()


HELD_OUT_FIRST_SEED = 2_000_000
"""First reset seed of held-out evaluations: far from the training seeds (0, 1, ...) and from
the periodic evaluation's (``TrainConfig.eval_seed``, 1,000,000 by default)."""


def policy_act(policy: Any, statistics: Any) -> Act:
    """An SB3 policy's deterministic actions as an ``Act``: raw observations, normalised by
    ``statistics`` (a ``VecNormalize``) as in training."""

    def act(obs: np.ndarray) -> np.ndarray:
        actions, _ = policy.predict(statistics.normalize_obs(obs), deterministic=True)
        return actions

    return act


def checkpoint_act(checkpoint: Any) -> Act:
    """The deterministic policy of a loaded checkpoint (``run_dir.load_checkpoint``), with
    the checkpoint's own statistics."""
    return policy_act(checkpoint.model.policy, checkpoint.statistics)


def evaluate_run(
    run_dir: Any, which: str | int = "best", seeds: Sequence[int] | None = None
) -> Evaluation:
    """The checkpoint ``which`` (best, final, latest or a step count) of ``run_dir`` against
    the nominal controller, on ``seeds`` (default: 10 held-out seeds from
    ``HELD_OUT_FIRST_SEED``), with the run's own env keywords.  Raises
    ``run_dir.RunDirError`` naming a missing or corrupt file."""
    from tendon_walker_env.training import run_dir as rd

    config = rd.load_config(run_dir)
    checkpoint = rd.load_checkpoint(rd.checkpoint_path(run_dir, which))
    seeds = tuple(range(HELD_OUT_FIRST_SEED, HELD_OUT_FIRST_SEED + 10)) if seeds is None else seeds
    evaluator = Evaluator(config.env_id, config.env_kwargs, seeds)
    try:
        return evaluator.evaluate(checkpoint_act(checkpoint), int(checkpoint.manifest["steps"]))
    finally:
        evaluator.close()
