"""Sweeps of training runs on Ray Tune: a grid over tasks and seeds, or a search over PPO
hyperparameters with ASHA early stopping (:func:`run_sweep`).  ``train/sweep.py`` is the
command line.

The driver resolves every trial's config before Ray starts (:mod:`.sweep_spec`), checks the
sweep directory (:mod:`.sweep_dir`) and the record of Tune's state (:mod:`.sweep_tune_state`)
before Ray reads any of it, starts or joins Ray (:mod:`.sweep_ray`), runs the trials
(:mod:`.sweep_trial`) with Tune, restoring the experiment of the same sweep, records Tune's
state when ``fit`` returns or is interrupted, and writes ``sweep.csv`` and ``sweep.md``
(:mod:`.sweep_tables`) and, for a search, the best hyperparameters (:mod:`.sweep_best`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tendon_walker_env._validate import check_int_range
from tendon_walker_env.config.goals import METRIC_GOALS
from tendon_walker_env.config.train import TrainConfig
from tendon_walker_env.training.sweep_best import _write_best
from tendon_walker_env.training.sweep_dir import (
    BEST_HYPERPARAMS_FILE,
    TUNE_DIR,
    check_sweep_dir,
    prepare_sweep_dir,
)
from tendon_walker_env.training.sweep_ray import check_address, connect, import_ray
from tendon_walker_env.training.sweep_spec import (
    SweepSpec,
    param_space,
    trial_configs,
    trial_name,
)
from tendon_walker_env.training.sweep_tables import sweep_rows, write_tables
from tendon_walker_env.training.sweep_trial import run_trial
from tendon_walker_env.training.sweep_tune_state import check_tune_state, record_tune_state
from tendon_walker_env.training.vec_env import default_processes


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did.

    Attributes:
        rows: ``sweep.csv``'s rows.
        restored: Whether Tune's experiment was restored (a rerun of the same sweep).
        best_hyperparams: The search's YAML file (None in grid mode or without a result).
        wall_time_s: Wall time of this call [s], Ray's start-up included.
    """

    rows: list[dict[str, Any]]
    restored: bool
    best_hyperparams: Path | None
    wall_time_s: float

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [row for row in self.rows if row["status"] != "finished" and row["error"]]


def run_sweep(
    spec: SweepSpec,
    sweep_dir: Path | str,
    *,
    address: str = "local",
    max_concurrent: int | None = None,
    best_out: Path | str | None = None,
    node_ip_address: str | None = None,
    verbose: int = 1,
) -> SweepOutcome:
    """Run (or resume) the sweep ``spec`` in ``sweep_dir`` and write its tables.

    Args:
        spec: The sweep.
        sweep_dir: Its directory (layout: :mod:`.sweep_dir`).  The same spec there is
            resumed with Tune's experiment restore (finished trials are kept, errored and
            interrupted ones continue from their run directories); another is refused.
        address: ``"local"`` (Ray in this process, one trial per core), ``"auto"`` (the
            cluster this machine joined with ``ray start``), ``HOST:PORT`` or
            ``ray://HOST:PORT``.  On a cluster, ``sweep_dir`` must be a path every node
            sees (a shared file system): trials write their run directories there.
        max_concurrent: Trials at once (None: as many as the cluster's CPUs hold).
        best_out: Where the search writes its best hyperparameters (default
            ``sweep_dir/best_hyperparams.yml``).
        node_ip_address: A local Ray's address (:func:`sweep_ray.connect`).
        verbose: Tune's console output (0 silent, 1 status tables, 2 every result).

    Raises ``ValueError`` for a bad spec or sweep directory before Ray starts, and
    ``RayMissing`` without Ray.
    """
    started = time.monotonic()
    sweep_dir = Path(sweep_dir).resolve()
    if max_concurrent is not None:
        check_int_range("max_concurrent", max_concurrent, 1, 100_000)
    check_address(address, node_ip_address)
    if best_out is not None and Path(best_out).is_dir():
        raise ValueError(f"best_out {best_out} is a directory; expected a file name")
    import_ray()
    configs = trial_configs(spec)
    if check_sweep_dir(sweep_dir, spec) and (sweep_dir / TUNE_DIR).exists():
        check_tune_state(sweep_dir)  # before Ray reads (and unpickles) any of it
    ray = connect(address, node_ip_address=node_ip_address)
    try:
        restore = prepare_sweep_dir(sweep_dir, spec)
    except BaseException:
        ray.shutdown()
        raise
    _, tune = import_ray()
    sample = next(iter(configs.values()))
    cpus = {"subproc": sample.n_envs, "parallel": default_processes(sample.n_envs)}.get(
        sample.vec_env, 1
    )
    data = {name: config.to_dict() for name, config in configs.items()}
    trainable = tune.with_resources(
        tune.with_parameters(run_trial, configs=data, sweep_dir=str(sweep_dir)), {"cpu": cpus}
    )
    experiment = sweep_dir / TUNE_DIR
    metric, mode = f"policy_{spec.metric}", METRIC_GOALS[spec.metric]
    if mode is None:  # SweepSpec allows only metrics with a goal
        raise ValueError(f"metric {spec.metric!r} has no goal to optimise")
    try:
        restored = restore and tune.Tuner.can_restore(str(experiment))
        if restored:
            tuner = tune.Tuner.restore(str(experiment), trainable, resume_errored=True)
        else:
            tuner = tune.Tuner(
                trainable,
                param_space=param_space(spec, configs),
                tune_config=_tune_config(spec, sample, metric, mode, max_concurrent),
                run_config=tune.RunConfig(
                    name=TUNE_DIR,
                    storage_path=str(sweep_dir),
                    failure_config=tune.FailureConfig(max_failures=spec.max_failures),
                    verbose=verbose,
                ),
            )
        grid = tuner.fit()
    finally:
        ray.shutdown()
        record_tune_state(sweep_dir)
    rows = sweep_rows(spec, grid, configs, sweep_dir)
    write_tables(sweep_dir, spec, rows)
    best = None
    if spec.mode == "search":
        best = _write_best(
            spec, configs["base"], rows, best_out or sweep_dir / BEST_HYPERPARAMS_FILE
        )
    return SweepOutcome(rows, restored, best, time.monotonic() - started)


def _tune_config(
    spec: SweepSpec, sample: TrainConfig, metric: str, mode: str, max_concurrent: int | None
) -> Any:
    _, tune = import_ray()
    from ray.tune.schedulers import ASHAScheduler
    from ray.tune.search.basic_variant import BasicVariantGenerator

    common = {
        "metric": metric,
        "mode": mode,
        "max_concurrent_trials": max_concurrent,
        "trial_dirname_creator": _tune_dirname,
        "trial_name_creator": _tune_dirname,
    }
    if spec.mode == "grid":
        return tune.TuneConfig(**common)
    budget = sample.total_timesteps
    grace = spec.grace_steps or max(sample.eval_every_steps, budget // 9)
    return tune.TuneConfig(
        **common,
        num_samples=spec.trials,
        search_alg=BasicVariantGenerator(random_state=spec.search_seed),
        scheduler=ASHAScheduler(
            time_attr="steps",
            max_t=budget,
            grace_period=min(grace, budget),
            reduction_factor=spec.reduction_factor,
        ),
    )


def _tune_dirname(trial: Any) -> str:
    return trial_name(trial.config, trial.trial_id)
