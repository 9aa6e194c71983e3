"""Sweeps of training runs on Ray Tune: a grid over tasks and seeds, or a search over PPO
hyperparameters with ASHA early stopping.  ``train/sweep.py`` is the command line.

Every trial is one call of :func:`tendon_walker_env.training.trainer.train`, the function
``train/ppo.py`` calls, with the trial's complete :class:`TrainConfig`, resolved by the
driver and passed with ``tune.with_parameters`` (a restored trial runs in another worker,
whose environment is not the driver's; Tune's ``param_space`` holds only the trial's name or
sampled values).  It leaves a normal run directory, which evaluation and export read unchanged.
Each periodic evaluation is reported to Tune (:func:`report_metrics`: ``steps`` and the
``policy_*`` / ``nominal_*`` means of ``evaluations.csv``) with a copy of the run's
checkpoint written at that step; the last report carries ``final/``.

The run directory, not Tune's copy, is the trial's state: a retried or resumed trial calls
``train(..., resume=True)``, which continues from the run's latest complete checkpoint (or
returns a finished run as it is), so repeating a trial from any report is safe.  Trials
evaluate and checkpoint at the same period (``eval_every_steps``), so every report but the
first (step 0) has a checkpoint.

The sweep directory::

    SWEEP_DIR/sweep.json     the sweep's specification; rerunning with the same one resumes
             runs/<trial>/   one run directory per trial (grid: accel<a>_mass<m>kg_seed<s>;
                             search: search_<Tune trial id>)
             tune/           Tune's experiment: its state, each trial's results, checkpoints
             tune_state.json the SHA-256 of every file of tune/ when this code ended
                             the sweep (a restore is refused unless they match)
             sweep.csv       one row per trial: configuration, final and best evaluation,
                             wall time, sessions, status, error (:data:`CSV_METRICS`)
             sweep.md        the same as a table, and the best trial
             best_hyperparams.yml   (search) the best trial's hyperparameters, a file
                             ``train/ppo.py --hyperparams`` reads

Tune's restore (``Tuner.restore``) unpickles ``tune/tuner.pkl`` (the Tuner, its trainable
and search space), the trials and search algorithm of ``tune/experiment_state-*.json`` and
``tune/basic-variant-state-*.json`` (cloudpickled entries), any ``searcher-state-*.pkl``,
and each trial's ``params.pkl``: files that can run code.  So when ``fit`` returns (or is
interrupted), :func:`record_tune_state` writes ``tune_state.json`` beside ``tune/`` with the
SHA-256 of every file in it, and before Ray touches the experiment, :func:`check_tune_state`
refuses a restore whose files differ from that record (changed, added or removed) or that
has no record (a sweep killed hard).  This ties Ray's files to the last run of this code on
them; it does not make a sweep directory from someone else trustworthy (its author can write
the record too): to rerun one, move its ``tune/`` away, and the trials continue from their
run directories, which load without unpickling.

Importing this module sets :data:`TELEMETRY_ENV` in ``os.environ``: ``ray start`` and
``ray.init`` send a usage report to an outside server otherwise.  Ray itself is imported only
when a sweep runs (:func:`import_ray`), so the package works without the ``sweep`` extra.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import ipaddress
import json
import math
import os
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from tendon_walker_env import ENV_ID
from tendon_walker_env._validate import check_choice, check_int_range
from tendon_walker_env.config.train import (
    ENV_FLAG_KEYWORDS,
    MASS_KEYWORD,
    METRIC_GOALS,
    TrainConfig,
    load_hyperparameters,
    resolve_train_config,
)
from tendon_walker_env.runs import run_dir as rd
from tendon_walker_env.training.vec_env import default_processes

TELEMETRY_ENV = {
    "RAY_USAGE_STATS_ENABLED": "0",
    "RAY_USAGE_STATS_REPORT_URL": "http://127.0.0.1:1/",
}
"""Set before Ray starts: usage stats off, and the report URL a closed loopback port, because
``ray start --head`` sent a usage request even with ``--disable-usage-stats`` (Ray 2.60)."""
os.environ.update(TELEMETRY_ENV)

INSTALL_HINT = 'pip install -e ".[sweep]"'
"""How to install what a sweep needs (Ray Tune), quoted in the error when it is missing."""

MODES = ("grid", "search")
SWEEP_FILE, CSV_FILE, MD_FILE = "sweep.json", "sweep.csv", "sweep.md"
BEST_HYPERPARAMS_FILE = "best_hyperparams.yml"
RUNS_DIR, TUNE_DIR = "runs", "tune"
TUNE_STATE_FILE = "tune_state.json"
"""Beside ``tune/``: the SHA-256 of each of its files when this code ended the sweep."""

CSV_METRICS = (
    "return",
    "fell",
    "cost_of_transport",
    "recovery_ratio",
    "tracking_rms_rad",
    "speed_error_rms_mps",
)
"""Evaluation metrics in ``sweep.csv``: ``final_*`` (last evaluation), ``best_*`` (the run's
``best/``), ``nominal_*`` (the nominal controller on the same seeds)."""

SEARCH_SPACE: dict[str, tuple[str, Any]] = {
    "ppo.learning_rate": ("loguniform", (3.0e-5, 1.0e-3)),
    "ppo.n_steps": ("choice", (256, 512, 1024, 2048)),
    "ppo.batch_size": ("choice", (32, 64, 128, 256)),
    "ppo.n_epochs": ("choice", (5, 10, 20)),
    "ppo.gamma": ("choice", (0.98, 0.99, 0.995)),
    "ppo.gae_lambda": ("uniform", (0.9, 0.99)),
    "ppo.clip_range": ("choice", (0.1, 0.2, 0.3)),
    "policy_kwargs.log_std_init": ("uniform", (-2.0, -0.5)),
}
"""The search mode's hyperparameters (``section.key`` of a TrainConfig) and their Tune
distributions.  Every combination is a valid config: the smallest rollout (256 steps, one
env) holds the largest batch."""


class RayMissing(ImportError):
    """Ray Tune is not installed."""


def import_ray() -> tuple[Any, Any]:
    """``(ray, ray.tune)``; :class:`RayMissing` saying how to install them if absent."""
    try:
        import ray
        from ray import tune
    except ImportError as err:
        raise RayMissing(
            f"Ray Tune is not installed ({err}); sweeps need it: {INSTALL_HINT}"
        ) from None
    return ray, tune


# --------------------------------------------------------------------------- specification
@dataclass(frozen=True, kw_only=True)
class SweepSpec:
    """What a sweep runs; stored as ``sweep.json`` and compared on a rerun to resume.

    Attributes:
        mode: ``"grid"``: one trial per (acceleration, mass, seed); ``"search"``: ``trials``
            trials sampled from :data:`SEARCH_SPACE` on one task, ASHA stopping the poor ones.
        accels_mps2: Ramp accelerations [m/s^2] (search: exactly one).
        masses_kg: Walker masses [kg] (search: exactly one).
        seeds: Seeds per combination, the file's seed + 0 ... seeds - 1 (search: exactly 1).
        hyperparams: The hyperparameters: a shipped file's name (``"ppo"``) or a YAML path
            (``config.train.hyperparameter_file``).
        env_kwargs: Other env keywords, typed, for every trial.
        overrides: TrainConfig fields over the file's for every trial (``total_timesteps``,
            ``eval_every_steps``, ...); ``checkpoint_every_steps`` is set to the evaluation
            period.
        trials: Search budget: trials sampled (grid: unused, 1).
        metric: Evaluation metric Tune ranks and ASHA stops by (a key of
            ``config.train.METRIC_GOALS`` with a goal), reported as ``policy_<metric>``.
        grace_steps: ASHA: steps before a trial can be stopped (None: 1/9 of the budget, at
            least one evaluation period).
        reduction_factor: ASHA: 1/reduction_factor of the trials go on at each rung.
        search_seed: Seed of the search's sampling.
        max_failures: Retries of a failed trial (an exception, a killed worker) before it is
            reported as an error.
    """

    mode: str = "grid"
    accels_mps2: tuple[float, ...] = ()
    masses_kg: tuple[float, ...] = ()
    seeds: int = 1
    hyperparams: str = ""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    overrides: dict[str, Any] = field(default_factory=dict)
    trials: int = 1
    metric: str = "return"
    grace_steps: int | None = None
    reduction_factor: int = 3
    search_seed: int = 0
    max_failures: int = 2

    def __post_init__(self) -> None:
        check_choice("mode", self.mode, MODES)
        object.__setattr__(self, "accels_mps2", tuple(float(a) for a in self.accels_mps2))
        object.__setattr__(self, "masses_kg", tuple(float(m) for m in self.masses_kg))
        check_int_range("seeds", self.seeds, 1, 10_000)
        check_int_range("trials", self.trials, 1, 100_000)
        ranked = [name for name, goal in METRIC_GOALS.items() if goal is not None]
        check_choice("metric", self.metric, ranked)
        check_int_range("reduction_factor", self.reduction_factor, 2, 100)
        check_int_range("max_failures", self.max_failures, 0, 1000)
        check_int_range("search_seed", self.search_seed, 0, 2**31 - 1)
        if self.grace_steps is not None:
            check_int_range("grace_steps", self.grace_steps, 1)
        for name, values in (("--accel", self.accels_mps2), ("--mass", self.masses_kg)):
            if len(set(values)) != len(values):
                raise ValueError(f"{name} {' '.join(f'{v:g}' for v in values)} repeats a value")
        if self.mode == "search":
            one = {"--accel": len(self.accels_mps2), "--mass": len(self.masses_kg)}
            many = [f"{flag} has {n} values" for flag, n in one.items() if n > 1]
            if self.seeds != 1:
                many.append(f"--seeds is {self.seeds}")
            if many:
                raise ValueError(
                    "a search tunes hyperparameters on one task and seed; "
                    + ", ".join(many)
                    + " (allowed: one --accel, one --mass, --seeds 1)"
                )
        reserved = {ENV_FLAG_KEYWORDS["accel"], MASS_KEYWORD} & set(self.env_kwargs)
        if reserved:
            raise ValueError(
                f"--env-kwargs {', '.join(sorted(reserved))}: give them with --accel / --mass"
            )
        if "seed" in self.overrides or "checkpoint_every_steps" in self.overrides:
            raise ValueError("overrides: seed and checkpoint_every_steps are set by the sweep")

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe data (what ``sweep.json`` holds)."""
        data = dataclasses.asdict(self)
        data["accels_mps2"], data["masses_kg"] = list(self.accels_mps2), list(self.masses_kg)
        return json.loads(json.dumps(data))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SweepSpec:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"sweep spec: unknown key(s) {', '.join(unknown)}")
        return cls(**dict(data))


def trial_configs(spec: SweepSpec) -> dict[str, TrainConfig]:
    """Every trial's config by trial name (grid), or ``{"base": config}`` (search, whose
    trials change its :data:`SEARCH_SPACE` entries).  Each is resolved and checked as
    ``train/ppo.py`` resolves its flags, so a bad value fails here, before Ray starts."""
    accel_key, mass_key = ENV_FLAG_KEYWORDS["accel"], ENV_FLAG_KEYWORDS["mass"]
    hyperparams = spec.hyperparams

    def resolve(accel: float | None, mass: float | None, seed_offset: int) -> TrainConfig:
        env_kwargs = dict(spec.env_kwargs)
        if accel is not None:
            env_kwargs[accel_key] = accel
        if mass is not None:
            env_kwargs[mass_key] = mass
        base = resolve_train_config(
            hyperparams, env_id=ENV_ID, env_kwargs=env_kwargs, overrides=spec.overrides
        )
        return base.replace(
            seed=base.seed + seed_offset, checkpoint_every_steps=base.eval_every_steps
        )

    if spec.mode == "search":
        accel = spec.accels_mps2[0] if spec.accels_mps2 else None
        mass = spec.masses_kg[0] if spec.masses_kg else None
        return {"base": resolve(accel, mass, 0)}
    configs = {}
    for accel in spec.accels_mps2 or (None,):
        for mass in spec.masses_kg or (None,):
            for offset in range(spec.seeds):
                config = resolve(accel, mass, offset)
                name = grid_trial_name(config)
                if name in configs:
                    raise ValueError(
                        f"two trials would share the name {name}: --accel or "
                        "--mass values differ below 6 significant digits"
                    )
                configs[name] = config
    return configs


def grid_trial_name(config: TrainConfig) -> str:
    """``accel<a>_mass<m>kg_seed<s>``: a grid trial's run directory name."""
    env = config.env_kwargs
    accel, mass = env[ENV_FLAG_KEYWORDS["accel"]], env[MASS_KEYWORD]
    return f"accel{accel:g}_mass{mass:g}kg_seed{config.seed}"


def trial_name(params: Mapping[str, Any], trial_id: str) -> str:
    """The run directory name (and Tune trial directory name) of a trial."""
    return params["name"] if params.get("name") else f"search_{trial_id}"


def _tune_dirname(trial: Any) -> str:
    return trial_name(trial.config, trial.trial_id)


def trial_config(
    params: Mapping[str, Any], configs: Mapping[str, Mapping[str, Any]]
) -> TrainConfig:
    """A trial's TrainConfig from its Tune ``config`` (its entry of :func:`param_space`) and
    the sweep's configs (:func:`trial_configs` as ``to_dict`` data)."""
    if params.get("name"):
        return TrainConfig.from_dict(configs[params["name"]])
    data = json.loads(json.dumps(configs["base"]))
    for dotted in SEARCH_SPACE:
        section, key = dotted.split(".")
        data[section][key] = params[section][key]
    return TrainConfig.from_dict(data, where="search trial")


def sampled_values(params: Mapping[str, Any]) -> dict[str, Any]:
    """A search trial's :data:`SEARCH_SPACE` values, by ``section.key``."""
    values = {}
    for dotted in SEARCH_SPACE:
        section, key = dotted.split(".")
        values[dotted] = params.get(section, {}).get(key)
    return values


def param_space(spec: SweepSpec, configs: Mapping[str, TrainConfig]) -> dict:
    """Tune's ``param_space``: the trial's name (grid) or its sampled hyperparameters
    (search).  The configs themselves reach the trials through ``tune.with_parameters``
    (Ray's object store), which keeps Tune's tables and state small."""
    _, tune = import_ray()
    if spec.mode == "grid":
        return {"name": tune.grid_search(list(configs))}
    space: dict[str, Any] = {"name": None}
    domains = {
        "loguniform": lambda bounds: tune.loguniform(*bounds),
        "uniform": lambda bounds: tune.uniform(*bounds),
        "choice": lambda values: tune.choice(list(values)),
    }
    for dotted, (kind, values) in SEARCH_SPACE.items():
        section, key = dotted.split(".")
        space.setdefault(section, {})[key] = domains[kind](values)
    return space


# --------------------------------------------------------------------------- the trial
def report_metrics(row: Mapping[str, Any]) -> dict[str, Any]:
    """What a trial reports for one evaluation: ``steps`` and the ``policy_*`` and
    ``nominal_*`` means, as in a row of ``evaluations.csv`` (``row``)."""
    metrics: dict[str, Any] = {"steps": int(row["steps"])}
    for key, value in row.items():
        if key.startswith(("policy_", "nominal_")):
            metrics[key] = float(value) if value not in (None, "") else math.nan
    return metrics


def _evaluation_row(evaluation: Any) -> dict[str, Any]:
    row: dict[str, Any] = {"steps": evaluation.steps}
    row.update({f"policy_{k}": v for k, v in evaluation.policy.items()})
    row.update({f"nominal_{k}": v for k, v in evaluation.nominal.items()})
    return row


def run_trial(
    params: dict[str, Any], *, configs: Mapping[str, Mapping[str, Any]], sweep_dir: str
) -> None:
    """Tune's trainable: train one trial into its run directory, reporting each evaluation.

    ``params`` is the trial's entry of :func:`param_space`; ``configs`` and ``sweep_dir``
    come through ``tune.with_parameters`` (nothing is read from the worker's environment,
    which on a cluster or after a restore is not the driver's).  The final evaluation is
    reported after ``final/`` is written, with it as the checkpoint; a run that a previous
    attempt finished is reported from its ``evaluations.csv`` without training.
    """
    import ray
    from ray import tune

    from tendon_walker_env.training.trainer import train

    context = tune.get_context()
    name = trial_name(params, context.get_trial_id())
    config = trial_config(params, configs)
    run = Path(sweep_dir) / RUNS_DIR / name
    where = {"node_id": ray.get_runtime_context().get_node_id(), "pid": os.getpid()}
    deferred: list[dict[str, Any]] = []

    def on_evaluation(evaluation: Any, checkpoint: Path | None) -> None:
        row = _evaluation_row(evaluation)
        if evaluation.steps >= config.total_timesteps:
            deferred.append(row)  # reported below, with final/
            return
        tune.report(
            {**report_metrics(row), **where},
            checkpoint=None if checkpoint is None else tune.Checkpoint.from_directory(checkpoint),
        )

    summary = train(config, run, resume=True, verbose=0, on_evaluation=on_evaluation)
    if summary.status != "finished":
        raise RuntimeError(f"trial {name}: training stopped early ({summary.status})")
    rows = deferred or rd.read_evaluations(run)[-1:]
    if not rows:
        raise RuntimeError(f"trial {name}: {run / rd.EVALUATIONS_FILE} has no evaluation")
    tune.report(
        {**report_metrics(rows[-1]), **where},
        checkpoint=tune.Checkpoint.from_directory(run / rd.FINAL_DIR),
    )


# --------------------------------------------------------------------------- the driver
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


def _tune_hashes(experiment: Path) -> dict[str, str]:
    return {
        path.relative_to(experiment).as_posix(): rd.file_sha256(path)
        for path in sorted(experiment.rglob("*"))
        if path.is_file() and not path.is_symlink()
    }


def record_tune_state(sweep_dir: Path) -> None:
    """Write ``tune_state.json``: the SHA-256 of every file of ``sweep_dir/tune``."""
    experiment = Path(sweep_dir) / TUNE_DIR
    if not experiment.is_dir():
        return
    record = {"format_version": 1, "sha256": _tune_hashes(experiment)}
    rd.atomic_write_text(Path(sweep_dir) / TUNE_STATE_FILE, json.dumps(record, indent=2) + "\n")


def check_tune_state(sweep_dir: Path) -> None:
    """``ValueError`` unless every file of ``sweep_dir/tune`` is the one
    :func:`record_tune_state` recorded (Ray unpickles them on restore)."""
    sweep_dir = Path(sweep_dir)
    experiment, path = sweep_dir / TUNE_DIR, sweep_dir / TUNE_STATE_FILE
    advice = (
        f"Ray would unpickle it, so it is not restored; move {experiment} away to rerun the "
        "sweep's unfinished trials from their run directories"
    )
    if any(p.is_symlink() for p in [experiment, *experiment.rglob("*")]):
        raise ValueError(f"{experiment} holds symbolic links; {advice}")
    try:
        record = rd.read_json_object(path, "the record of Tune's state")
    except rd.RunDirError as err:
        raise ValueError(f"{err}; {advice}") from None
    recorded = record.get("sha256")
    if not isinstance(recorded, dict):
        raise ValueError(f"{path}: 'sha256' is missing or not an object; {advice}")
    found = _tune_hashes(experiment)
    if found != recorded:
        changed = sorted(k for k in set(found) | set(recorded) if found.get(k) != recorded.get(k))
        shown = ", ".join(changed[:3]) + (", ..." if len(changed) > 3 else "")
        raise ValueError(
            f"{experiment} differs from {path} ({len(changed)} files: {shown}): Tune's state "
            f"was changed after this code's last run of the sweep ended; {advice}"
        )


def check_sweep_dir(sweep_dir: Path, spec: SweepSpec) -> bool:
    """Whether ``sweep_dir`` holds ``spec`` already (resume) or can take it (False);
    ``ValueError`` for another sweep or a directory that is not a sweep's.  Writes nothing."""
    path = sweep_dir / SWEEP_FILE
    if path.is_file():
        try:
            stored = SweepSpec.from_dict(json.loads(path.read_text()))
        except (OSError, ValueError, TypeError) as err:
            raise ValueError(f"{path} is not a sweep specification: {err}") from None
        mine, theirs = spec.to_dict(), stored.to_dict()
        differ = sorted(key for key in mine if mine[key] != theirs[key])
        if differ:
            detail = "; ".join(f"{k}: {theirs[k]!r} there, {mine[k]!r} now" for k in differ)
            raise ValueError(
                f"{sweep_dir} holds another sweep ({detail}); rerun its own command to resume "
                "it, or choose another --out"
            )
        return True
    if sweep_dir.exists() and (not sweep_dir.is_dir() or any(sweep_dir.iterdir())):
        raise ValueError(f"--out {sweep_dir} exists and is not a sweep directory (no {SWEEP_FILE})")
    return False


def prepare_sweep_dir(sweep_dir: Path, spec: SweepSpec) -> bool:
    """Create ``sweep_dir`` for ``spec`` or check that it holds the same sweep; return whether
    it already did (resume).  ``ValueError`` for another sweep or a directory that is not a
    sweep's, before anything is written."""
    if check_sweep_dir(sweep_dir, spec):
        return True
    sweep_dir.mkdir(parents=True, exist_ok=True)
    rd.atomic_write_text(sweep_dir / SWEEP_FILE, json.dumps(spec.to_dict(), indent=2) + "\n")
    return False


_ADDRESS = re.compile(r"(ray://)?[A-Za-z0-9._\-\[\]:]+:\d{1,5}")


def check_address(address: str, node_ip_address: str | None = None) -> None:
    """``ValueError`` unless ``address`` is ``"local"``, ``"auto"``, ``HOST:PORT`` or
    ``ray://HOST:PORT``, and ``node_ip_address`` is given only with ``"local"``."""
    if address not in ("local", "auto") and not _ADDRESS.fullmatch(address):
        raise ValueError(
            f"address {address[:100]!r} is not allowed; expected local, auto, HOST:PORT or "
            "ray://HOST:PORT"
        )
    if node_ip_address is not None:
        if address != "local":
            raise ValueError("node_ip_address is for a local Ray; a cluster's nodes chose theirs")
        try:
            ipaddress.ip_address(node_ip_address)
        except ValueError:
            raise ValueError(
                f"node_ip_address {node_ip_address[:100]!r} is not an IP address"
            ) from None


def connect(address: str, *, node_ip_address: str | None = None) -> Any:
    """Start Ray in this process (``"local"``: as many CPUs as the machine has, no dashboard)
    or join a running cluster (``"auto"``, ``HOST:PORT`` or ``ray://HOST:PORT``); return the
    ``ray`` module.  ``node_ip_address`` (local only) is the address Ray's processes talk on
    (default Ray's choice, the machine's network address; ``127.0.0.2`` keeps it on loopback,
    where ``127.0.0.1`` was replaced by the network address in Ray 2.60)."""
    check_address(address, node_ip_address)
    ray, _ = import_ray()
    if address == "local":
        ray.init(
            address="local",
            num_cpus=os.cpu_count(),
            include_dashboard=False,
            log_to_driver=False,
            _node_ip_address=node_ip_address,
        )
    else:
        ray.init(address=address, log_to_driver=False)
    return ray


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
        sweep_dir: Its directory (layout: the module docstring).  The same spec there is
            resumed with Tune's experiment restore (finished trials are kept, errored and
            interrupted ones continue from their run directories); another is refused.
        address: ``"local"`` (Ray in this process, one trial per core), ``"auto"`` (the
            cluster this machine joined with ``ray start``), ``HOST:PORT`` or
            ``ray://HOST:PORT``.  On a cluster, ``sweep_dir`` must be a path every node
            sees (a shared file system): trials write their run directories there.
        max_concurrent: Trials at once (None: as many as the cluster's CPUs hold).
        best_out: Where the search writes its best hyperparameters (default
            ``sweep_dir/best_hyperparams.yml``).
        node_ip_address: A local Ray's address (:func:`connect`).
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


# --------------------------------------------------------------------------- tables
def sweep_rows(
    spec: SweepSpec, grid: Any, configs: Mapping[str, TrainConfig], sweep_dir: Path
) -> list[dict[str, Any]]:
    """One ``sweep.csv`` row per trial of Tune's result grid, read from its run directory."""
    data = {name: config.to_dict() for name, config in configs.items()}
    rows = []
    for result in grid:
        name = Path(result.path).name
        run = sweep_dir / RUNS_DIR / name
        params = result.config or {}
        row: dict[str, Any] = {"trial": name}
        if spec.mode == "grid":
            config = configs[name]
            row["accel_mps2"] = config.env_kwargs[ENV_FLAG_KEYWORDS["accel"]]
            row["mass_kg"] = config.mass_kg
            row["seed"] = config.seed
        else:
            row.update(sampled_values(params))
            config = trial_config(params, data)
        row.update(_run_columns(run, config))
        row["wall_time_s"] = round(float(result.metrics.get("time_total_s", math.nan)), 1)
        row["node_ip"] = result.metrics.get("node_ip", "")
        row["run_dir"] = str(run.relative_to(sweep_dir))
        error = result.error
        if error is not None:
            row["status"] = "error"
        elif row["steps"] >= config.total_timesteps:
            row["status"] = "finished"
        elif result.metrics and spec.mode == "search":
            row["status"] = "stopped early"
        else:
            row["status"] = "unfinished"
        row["error"] = "" if error is None else _one_line(error)
        rows.append(row)
    return sorted(rows, key=lambda row: row["trial"])


def _run_columns(run: Path, config: TrainConfig | None) -> dict[str, Any]:
    """Steps, sessions, final/best/nominal metrics of a run directory (empty if absent)."""
    columns: dict[str, Any] = {"steps": 0, "sessions": 0}
    for prefix in ("final", "best", "nominal"):
        columns.update({f"{prefix}_{m}": math.nan for m in CSV_METRICS})
    columns["best_steps"] = 0
    if not rd.is_run_dir(run):
        return columns
    columns["sessions"] = len(rd.load_metadata(run).get("sessions", []))
    entries = rd.list_checkpoints(run)
    columns["steps"] = entries[-1].steps if entries else 0
    evaluations = rd.read_evaluations(run)
    if evaluations:
        last = report_metrics(evaluations[-1])
        for m in CSV_METRICS:
            columns[f"final_{m}"] = last.get(f"policy_{m}", math.nan)
            columns[f"nominal_{m}"] = last.get(f"nominal_{m}", math.nan)
    try:
        best = rd.read_manifest(run / rd.BEST_DIR)
    except rd.RunDirError:
        return columns
    evaluation = best.get("evaluation", {})
    columns["best_steps"] = int(best["steps"])
    for m in CSV_METRICS:
        value = evaluation.get("policy", {}).get(m)
        columns[f"best_{m}"] = math.nan if value is None else float(value)
    return columns


def _one_line(error: BaseException) -> str:
    lines = [line.strip() for line in str(error).strip().splitlines() if line.strip()]
    text = f"{type(error).__name__}: {lines[-1] if lines else ''}"
    return text[:300]


def write_tables(sweep_dir: Path, spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> None:
    """``sweep.csv`` and ``sweep.md`` of ``rows``."""
    columns = list(dict.fromkeys(key for row in rows for key in row))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    rd.atomic_write_text(sweep_dir / CSV_FILE, buffer.getvalue())
    rd.atomic_write_text(sweep_dir / MD_FILE, sweep_markdown(spec, rows))


def sweep_markdown(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> str:
    """``sweep.md``: the trials as a table, then the best finished trial by the metric."""
    counts: dict[str, int] = {}
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    status = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    lines = [
        f"# Sweep ({spec.mode}): {len(rows)} trials, {status}",
        "",
        f"Ranked by the periodic evaluation's `{spec.metric}` "
        f"({METRIC_GOALS[spec.metric]}); final = last evaluation, best = the run's `best/`; "
        "evaluations on the same seeds as the nominal controller.",
        "",
    ]
    keys = ["accel_mps2", "mass_kg", "seed"] if spec.mode == "grid" else list(SEARCH_SPACE)
    head = ["trial", *keys, "status", "steps", "sessions", "wall_time_s"]
    head += [f"final_{m}" for m in CSV_METRICS] + [f"best_{spec.metric}", "nominal_return"]
    lines.append(
        "| " + " | ".join(h.replace("policy_kwargs.", "").replace("ppo.", "") for h in head) + " |"
    )
    lines.append("|" + "---|" * len(head))
    for row in rows:
        lines.append("| " + " | ".join(_cell(row.get(h, "")) for h in head) + " |")
    errors = [row for row in rows if row["error"]]
    if errors:
        lines += ["", "Errors:", ""]
        lines += [f"- `{row['trial']}`: {row['error']}" for row in errors]
    best = _best_row(spec, rows)
    if best is not None:
        lines += [
            "",
            f"Best finished trial by `{spec.metric}`: `{best['trial']}` "
            f"({best[f'best_{spec.metric}']:.4g}; run directory `{best['run_dir']}`).",
        ]
    return "\n".join(lines) + "\n"


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.4g}"
    return str(value)


def _best_row(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> Mapping[str, Any] | None:
    key = f"best_{spec.metric}"
    sign = 1.0 if METRIC_GOALS[spec.metric] == "max" else -1.0
    done = [r for r in rows if r["status"] in ("finished", "stopped early")]
    done = [r for r in done if isinstance(r[key], float) and math.isfinite(r[key])]
    # A finished trial ran the whole budget; an early-stopped one's score is from fewer steps.
    return max(done, key=lambda r: (r["status"] == "finished", sign * r[key]), default=None)


# --------------------------------------------------------------------------- search result
def best_hyperparameters_entry(
    spec: SweepSpec, base: TrainConfig, values: Mapping[str, Any]
) -> dict[str, Any]:
    """The hyperparameter file entry for ``values`` (``section.key`` -> value): the file's
    entry at the task's mass, the searched values over it, and the task's env keywords.  The
    schedule (``total_timesteps``, ...) is the file's, not the sweep's budget."""
    entry = load_hyperparameters(spec.hyperparams, base.env_id, base.mass_kg)
    entry = json.loads(json.dumps(entry))
    for dotted, value in values.items():
        section, key = dotted.split(".")
        entry.setdefault(section, {})[key] = value
    task = dict(entry.get("env_kwargs") or {})
    task.update(spec.env_kwargs)
    if spec.accels_mps2:
        task[ENV_FLAG_KEYWORDS["accel"]] = spec.accels_mps2[0]
    if spec.masses_kg:
        task[MASS_KEYWORD] = spec.masses_kg[0]
    entry["env_kwargs"] = task
    TrainConfig.from_dict(entry, where="best hyperparameters")  # what train/ppo.py will check
    return entry


def _write_best(
    spec: SweepSpec, base: TrainConfig, rows: Sequence[Mapping[str, Any]], path: Path | str
) -> Path | None:
    best = _best_row(spec, rows)
    if best is None:
        return None
    values = {dotted: best[dotted] for dotted in SEARCH_SPACE}
    entry = best_hyperparameters_entry(spec, base, values)
    header = (
        f"# Best of a {spec.trials}-trial search (train/sweep.py --search) by the periodic\n"
        f"# evaluation's {spec.metric}: trial {best['trial']}, {best[f'best_{spec.metric}']:.4g} "
        f"after {best['steps']:,} steps.\n"
        f"# Searched: {', '.join(SEARCH_SPACE)}; the rest is {Path(spec.hyperparams).stem}'s.\n"
        "# Train with it: python train/ppo.py --hyperparams THIS_FILE\n"
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = header + yaml.safe_dump({base.env_id: entry}, sort_keys=False)
    rd.atomic_write_text(path, text)
    return path
