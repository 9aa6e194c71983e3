"""What a sweep runs: its specification (:class:`SweepSpec`, stored as ``sweep.json``), every
trial's :class:`TrainConfig`, resolved and checked as ``train/ppo.py`` resolves its flags
before Ray starts (:func:`trial_configs`), the trials' names, the search mode's
hyperparameters (:data:`SEARCH_SPACE`) and Tune's ``param_space``, which holds only a trial's
name (grid) or its sampled values (search), from which :func:`trial_config` rebuilds the
trial's config.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from tendon_walker_env import ENV_ID
from tendon_walker_env._validate import check_choice, check_int_range
from tendon_walker_env.config.goals import METRIC_GOALS
from tendon_walker_env.config.hyperparameters import resolve_train_config
from tendon_walker_env.config.train import ENV_FLAG_KEYWORDS, MASS_KEYWORD, TrainConfig
from tendon_walker_env.training.sweep_ray import import_ray

MODES = ("grid", "search")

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


@dataclass(frozen=True, kw_only=True)
class SweepSpec:
    """What a sweep runs; stored as ``sweep.json`` and compared on a rerun to resume.

    Attributes:
        mode: ``"grid"``: one trial per (variant, acceleration, mass, seed); ``"search"``:
            ``trials`` trials sampled from :data:`SEARCH_SPACE` on one task, ASHA stopping
            the poor ones.
        accels_mps2: Ramp accelerations [m/s^2] (search: exactly one).
        masses_kg: Walker masses [kg] (search: exactly one).
        seeds: Seeds per combination, the file's seed + 0 ... seeds - 1 (search: exactly 1).
        hyperparams: The hyperparameters: a shipped file's name (``"ppo"``) or a YAML path
            (``config.hyperparameters.hyperparameter_file``).
        variants: The file's variants to train (grid), each a grid axis value
            (``config.hyperparameters.hyperparameter_variants``); empty: the file's entry
            itself (search: at most one).
        env_kwargs: Other env keywords, typed, for every trial.
        overrides: TrainConfig fields over the file's for every trial (``total_timesteps``,
            ``eval_every_steps``, ...); ``checkpoint_every_steps`` is set to the evaluation
            period.
        trials: Search budget: trials sampled (grid: unused, 1).
        metric: Evaluation metric Tune ranks and ASHA stops by (a key of
            ``config.goals.METRIC_GOALS`` with a goal), reported as ``policy_<metric>``.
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
    variants: tuple[str, ...] = ()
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
        object.__setattr__(self, "variants", tuple(str(v) for v in self.variants))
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
        if len(set(self.variants)) != len(self.variants):
            raise ValueError(f"--variants {' '.join(self.variants)} repeats a name")
        if self.mode == "search":
            one = {
                "--accel": len(self.accels_mps2),
                "--mass": len(self.masses_kg),
                "--variants": len(self.variants),
            }
            many = [f"{flag} has {n} values" for flag, n in one.items() if n > 1]
            if self.seeds != 1:
                many.append(f"--seeds is {self.seeds}")
            if many:
                raise ValueError(
                    "a search tunes hyperparameters on one task and seed; "
                    + ", ".join(many)
                    + " (allowed: one --accel, one --mass, one variant, --seeds 1)"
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
        data["variants"] = list(self.variants)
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
    ``train/ppo.py`` resolves its flags, so a bad value fails here, before Ray starts.

    A grid's trials come seed by seed (every variant, acceleration and mass of the first
    seed, then of the next), so a sweep stopped part way has whole seeds of every arm."""
    accel_key, mass_key = ENV_FLAG_KEYWORDS["accel"], ENV_FLAG_KEYWORDS["mass"]
    hyperparams = spec.hyperparams
    variants: tuple[str | None, ...] = spec.variants or (None,)

    def resolve(
        variant: str | None, accel: float | None, mass: float | None, seed_offset: int
    ) -> TrainConfig:
        env_kwargs = dict(spec.env_kwargs)
        if accel is not None:
            env_kwargs[accel_key] = accel
        if mass is not None:
            env_kwargs[mass_key] = mass
        base = resolve_train_config(
            hyperparams,
            env_id=ENV_ID,
            env_kwargs=env_kwargs,
            overrides=spec.overrides,
            variant=variant,
        )
        return base.replace(
            seed=base.seed + seed_offset, checkpoint_every_steps=base.eval_every_steps
        )

    if spec.mode == "search":
        accel = spec.accels_mps2[0] if spec.accels_mps2 else None
        mass = spec.masses_kg[0] if spec.masses_kg else None
        return {"base": resolve(variants[0], accel, mass, 0)}
    configs = {}
    for offset in range(spec.seeds):
        for variant in variants:
            for accel in spec.accels_mps2 or (None,):
                for mass in spec.masses_kg or (None,):
                    config = resolve(variant, accel, mass, offset)
                    name = grid_trial_name(config, variant)
                    if name in configs:
                        raise ValueError(
                            f"two trials would share the name {name}: --accel or "
                            "--mass values differ below 6 significant digits"
                        )
                    configs[name] = config
    return configs


def grid_trial_name(config: TrainConfig, variant: str | None = None) -> str:
    """``[<variant>_]accel<a>_mass<m>kg_seed<s>``: a grid trial's run directory name."""
    env = config.env_kwargs
    accel, mass = env[ENV_FLAG_KEYWORDS["accel"]], env[MASS_KEYWORD]
    prefix = f"{variant}_" if variant else ""
    return f"{prefix}accel{accel:g}_mass{mass:g}kg_seed{config.seed}"


def trial_variant(spec: SweepSpec, name: str) -> str:
    """The variant of the grid trial ``name`` (``""`` for a sweep without variants)."""
    return next((v for v in spec.variants if name.startswith(f"{v}_accel")), "")


def trial_name(params: Mapping[str, Any], trial_id: str) -> str:
    """The run directory name (and Tune trial directory name) of a trial."""
    return params["name"] if params.get("name") else f"search_{trial_id}"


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
