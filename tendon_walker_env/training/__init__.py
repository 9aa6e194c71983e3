"""The training suite: PPO on a residual policy over the nominal controller.

- :mod:`.vec_env`: ``WalkerVecEnv``, the in-process envs as one SB3 VecEnv without wrappers,
  and ``ParallelWalkerVecEnv``, the same split over one process per core (the default);
- :mod:`.callbacks`: the SB3 callbacks (TensorBoard metrics, checkpoints, evaluations);
- :mod:`.background`: a call in a forked, lowest-priority child (the periodic evaluations);
- :mod:`.trainer`: :func:`train`, one run into a run directory (what ``train/ppo.py`` and a
  Ray Tune trial call);
- :mod:`.sweep`: hyperparameter sweeps on Ray Tune (what ``train/sweep.py`` calls), in
  parts: :mod:`.sweep_spec` (what a sweep runs), :mod:`.sweep_ray` (Ray, its usage report
  off), :mod:`.sweep_dir` (the sweep directory), :mod:`.sweep_tune_state` (the record a
  restore of Tune's state must match), :mod:`.sweep_trial` (one trial),
  :mod:`.sweep_tables` (``sweep.csv``, ``sweep.md``) and :mod:`.sweep_best` (the search's
  best hyperparameters).

Its frozen config is :class:`tendon_walker_env.config.train.TrainConfig`; the run directory
it writes is :mod:`tendon_walker_env.runs`; the evaluation it runs is
:mod:`tendon_walker_env.evaluation`.  ``from tendon_walker_env.training import train``
imports Stable-Baselines3 and torch; ``TrainConfig`` from here does not.
"""

from __future__ import annotations

from typing import Any

__all__ = ["TrainConfig", "TrainSummary", "train"]


def __getattr__(name: str) -> Any:
    if name == "TrainConfig":
        from tendon_walker_env.config.train import TrainConfig

        return TrainConfig
    if name in ("train", "TrainSummary"):
        from tendon_walker_env.training import trainer

        return getattr(trainer, name)
    raise AttributeError(name)
