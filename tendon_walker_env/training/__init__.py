"""The training suite: PPO on a residual policy over the nominal controller (issue 10).

- :mod:`.config`: the frozen, typed :class:`TrainConfig` and the YAML hyperparameter files;
- :mod:`.metrics`: per-episode metrics from the env's ``info`` (recovery ratios, cost of
  transport, tracking, speed error, acceleration achieved over ramps, residual size, ...);
- :mod:`.evaluation`: deterministic evaluation of a policy and of the nominal controller on
  the same seeds;
- :mod:`.run_dir`: the run directory's layout, metadata and checkpoints (model and
  VecNormalize statistics checked to belong together);
- :mod:`.vec_env`: ``WalkerVecEnv``, the in-process envs as one SB3 VecEnv without wrappers;
- :mod:`.vec_normalize`: ``WalkerVecNormalize``, SB3's VecNormalize with a compiled training
  step (the same numbers);
- :mod:`.callbacks`: the SB3 callbacks (TensorBoard metrics, checkpoints, evaluations);
- :mod:`.trainer`: :func:`train`, one run into a run directory (what ``train/ppo.py`` and a
  Ray Tune trial call).

``from tendon_walker_env.training import train`` imports Stable-Baselines3 and torch; the
config module alone does not.
"""

from __future__ import annotations

from typing import Any

__all__ = ["TrainConfig", "TrainSummary", "train"]


def __getattr__(name: str) -> Any:
    if name == "TrainConfig":
        from tendon_walker_env.training.config import TrainConfig

        return TrainConfig
    if name in ("train", "TrainSummary"):
        from tendon_walker_env.training import trainer

        return getattr(trainer, name)
    raise AttributeError(name)
