"""Frozen, typed configuration of one PPO training run, and the hyperparameter file it comes from.

A run is described completely by one :class:`TrainConfig`: the env id and *every* env keyword
(defaults resolved), the PPO hyperparameters (SB3's names), the policy network, and the
run's schedule (steps, checkpoints, evaluations).  It is written to the run directory as
``config.yaml`` and read back from there to resume, evaluate or export the run.

Hyperparameter files are YAML mappings keyed by env id, as in rl-baselines3-zoo, but typed:
values are plain YAML scalars, lists and mappings (never Python source to ``eval``), checked
against the dataclasses below; an unknown key or a value of the wrong type raises
``ValueError`` naming the key, the value and what is allowed.  The dataclasses hold every
default; a file holds only the values that differ from them (tests/test_defaults.py fails
for a shipped file that repeats a default).  One entry::

    TendonWalker-v0:
      base: ppo                       # optional; this entry over that file's (a shipped
                                      # name, or a path relative to this file)
      total_timesteps: 1000000        # TrainConfig fields at the top level
      ppo:                            # PPOConfig: arguments of stable_baselines3.PPO
        learning_rate: 1.0e-4
      policy_kwargs:                  # PolicyConfig: SB3's policy_kwargs, typed
        net_arch: {pi: [128, 128], vf: [128, 128]}
      env_kwargs: {accel_mps2: 0.7}   # keywords of gymnasium.make(env_id, ...)
      mass_overrides:                 # optional; the first entry whose max_mass_kg >= the
        - max_mass_kg: 2.0            # run's mass is merged over the entry above
          env_kwargs: {speed_min_mps: 0.2, speed_max_mps: 0.9}

Precedence, lowest first: the dataclass defaults, the ``base`` file's entry (with its own
mass override), the file's entry, its mass override, the command line.  (PyYAML reads
``3e-4`` as a string; write ``3.0e-4``.  The error says so.)

The files the package ships (package data, :data:`HYPERPARAMETERS_DIR`) are named by their
stem: ``"ppo"`` (the benchmark, :data:`DEFAULT_HYPERPARAMETERS`), ``"fig5"`` (the Fig. 5
task) and ``"robust"`` (the benchmark with sensing latency, delay compensation and domain
randomisation: the policy for a robot); :func:`hyperparameter_file` turns a name or a path
into the file.

The command-line flags that set env keywords are the env config's ``WALK_FLAGS``
(``config.env``; :data:`ENV_FLAG_KEYWORDS` is its view by argparse destination);
``key=value`` strings are parsed in one function, :func:`env_kwargs_from_strings`.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from tendon_walker_env import ENV_ID
from tendon_walker_env._validate import check_choice, check_int_range, check_range, short_repr
from tendon_walker_env.config.env import (
    SECTIONS,
    WALK_FLAGS,
    EnvConfig,
    check_keywords,
    keyword_type,
    parse_keyword_strings,
)

METRIC_GOALS: dict[str, str | None] = {
    "return": "max",
    "length_steps": None,
    "fell": "min",
    "distance_m": "max",
    "target_distance_m": None,
    "distance_ratio": None,
    "recovery_ratio": "max",
    "recovery_ratio_cavagna": "max",
    "cost_of_transport": "min",
    "tracking_rms_rad": "min",
    "speed_error_rms_mps": "min",
    "ramp_accel_mps2": None,
    "ramp_up_accel_mps2": None,
    "ramp_down_accel_mps2": None,
    "ramp_target_accel_mps2": None,
    "ramp_accel_error_rms_mps2": "min",
    "ramps": None,
    "ramp_time_fraction": None,
    "residual_ratio": None,
    "flight_fraction": None,
}
"""Every metric of an episode (besides one ``reward_*`` sum per reward term) and whether
smaller (``"min"``) or larger (``"max"``) is better; ``None``: neither.

- ``return``: sum of rewards; ``length_steps``: env steps.
- ``fell``: 1 if the episode terminated (a fall or a diverged simulation), else 0.
- ``distance_m``: ``x_position`` at the end minus at reset [m]; ``target_distance_m``: the
  target speed's travel over the same steps [m]; ``distance_ratio``: the first over the
  second [-] (1 for a walker that keeps up with the task; NaN without travel).
- ``recovery_ratio``, ``recovery_ratio_cavagna``: mean over the episode's completed cycles of
  the env's per-cycle generalised and Cavagna recovery ratios [-] (NaN without a cycle).
- ``cost_of_transport``: the env's episode cost of transport at the end (positive work) [-].
- ``tracking_rms_rad``: RMS over steps of the env's per-step ``tracking_rms`` [rad].
- ``speed_error_rms_mps``: RMS over steps of ``root_x_velocity - target_velocity`` [m/s].
- ``ramp_accel_mps2``: mean over the episode's complete ramps (runs of steps with
  ``target_accel != 0`` that end before the episode does, with a cycle-long window on both
  sides) of the acceleration achieved over each, signed so that the commanded direction is
  positive [m/s^2]; ``ramp_up_accel_mps2`` and ``ramp_down_accel_mps2``: the same over the
  up and the down ramps alone, signed as measured (a walker that brakes as commanded has a
  negative ``ramp_down_accel_mps2``); ``ramp_target_accel_mps2``: the same estimator on the
  target speed's own track (what a perfect tracker scores: below the commanded magnitude
  when a hold is shorter than a window); ``ramp_accel_error_rms_mps2``: RMS over ramps of
  the achieved acceleration minus the target track's, ramp by ramp (how closely the walker
  follows each ramp as this estimator sees it; 0 for a perfect tracker whatever the holds);
  ``ramps``: how many complete ramps there were (NaN ramp metrics when 0);
  ``ramp_time_fraction``: the fraction of the episode's steps on which the target speed
  ramps (``target_accel != 0``), complete ramps or not [-].
- ``residual_ratio``: size of the residual relative to the nominal command, ``sqrt(sum
  |clip(a) residual_scale|^2 / sum |nominal|^2)`` over steps, both in units of each actuator's
  limit (the observation's ``nominal_command`` block, before the action).
- ``flight_fraction``: the fraction of the episode's steps after which no foot touched the
  ground (``info["foot_contact"]`` False) [-]: a walk has none, a run or a hop does.
"""

TASK_RETURN = "task_return"
"""The criterion that picks ``best/`` by default (``Evaluation.score``): the highest return
among the evaluations in which the policy is no worse than the nominal controller on the
same seeds by every one of :data:`TASK_CRITERIA`; only if none is, the highest return."""
TASK_CRITERIA = (
    "fell",
    "distance_m",
    "cost_of_transport",
    "speed_error_rms_mps",
    "tracking_rms_rad",
    "recovery_ratio",
    "recovery_ratio_cavagna",
)
"""The metrics in which a ``task_return`` evaluation must be no worse than the nominal's: no
more falls, no shorter walk, no higher cost of transport, no larger speed or joint tracking
error, and neither recovery ratio lower."""
UNQUALIFIED_OFFSET = 1e12
"""Subtracted from the return of an evaluation that does not qualify (far beyond any return
the bounded reward terms can add up to)."""
BEST_METRICS = (TASK_RETURN, *(name for name, goal in METRIC_GOALS.items() if goal is not None))
"""Every criterion that can pick ``best/``: ``task_return`` and each ranked metric."""

TRAINING_WALK_FLAGS = ("mass_kg", "speed_mps", "accel_mps2", "speed_min_mps", "speed_max_mps")
"""The env keywords ``train/ppo.py`` has a flag for (their flags: ``WALK_FLAGS``)."""
ENV_FLAG_KEYWORDS: dict[str, str] = {
    WALK_FLAGS[keyword].removeprefix("--").replace("-", "_"): keyword
    for keyword in TRAINING_WALK_FLAGS
}
"""Argparse destination of each training flag -> the env keyword it sets (a view of
``WALK_FLAGS``)."""

MASS_KEYWORD = ENV_FLAG_KEYWORDS["mass"]
"""The env keyword of the walker's total mass [kg], which selects a file's mass override."""

TRAINABLE_ENV_IDS = (ENV_ID,)
"""Env ids :func:`tendon_walker_env.training.train` accepts (it evaluates the nominal
controller alone, which only these envs have)."""

VEC_ENVS = ("parallel", "inline", "dummy", "subproc")
"""``"parallel"``: the envs split over one process per usable core, the training process
stepping the first slice and forked workers the others, each slice with the suite's own
``vec_env.WalkerVecEnv`` (``vec_env.ParallelWalkerVecEnv``; fastest on 2 cores);
``"inline"``: every env in the training process, stepped by one ``WalkerVecEnv``;
``"dummy"``: the same through SB3's ``DummyVecEnv`` with Gymnasium's wrappers and SB3's
``Monitor``; ``"subproc"``: SB3's ``SubprocVecEnv``, one process per env.  All four return
the same values, so they train the same policy."""

ACTIVATIONS = ("tanh", "relu", "elu")
"""Allowed ``PolicyConfig.activation_fn`` values (names of ``torch.nn`` modules, lower case)."""

HYPERPARAMETERS_DIR = Path(__file__).resolve().parent / "hyperparams"
"""The shipped hyperparameter files (package data): ``<name>.yml``, read by their name."""

DEFAULT_HYPERPARAMETERS = "ppo"
"""The shipped hyperparameter file ``train/ppo.py`` reads unless ``--hyperparams`` names
another: the benchmark's."""

HyperparameterSource = str | Path
"""A shipped file's name (``"fig5"``) or a path to a YAML file (``"runs/best.yml"``)."""


# --------------------------------------------------------------------------- dataclasses
@dataclass(frozen=True, kw_only=True)
class NetArch:
    """Hidden layer widths of the actor (``pi``) and of the critic (``vf``), separate networks."""

    pi: tuple[int, ...] = (64, 64)
    vf: tuple[int, ...] = (64, 64)

    def __post_init__(self) -> None:
        for name in ("pi", "vf"):
            widths = getattr(self, name)
            if not widths:
                raise ValueError(f"net_arch.{name}=() is not allowed; give at least one layer")
            for width in widths:
                check_int_range(f"net_arch.{name} width", width, 1, 4096)


@dataclass(frozen=True, kw_only=True)
class PolicyConfig:
    """SB3 ``MlpPolicy`` keyword arguments (``policy_kwargs``), typed.

    Attributes:
        log_std_init: Initial log standard deviation of the Gaussian action noise, in
            [-5, 1]; default -2 (std 0.135 of the [-1, 1] action, i.e. 5 % of an
            actuator's limit at ``residual_scale`` 0.4: exploration that keeps the nominal
            walk's efficiency; with more, the first 150,000-300,000 steps of the benchmark
            walked at a cost of transport of 1.2-1.7 and a Cavagna recovery ratio of 0.1-0.2
            before learning back, on one seed of five too late for the run's end).
        net_arch: Hidden layers of the actor and of the critic.
        activation_fn: ``"tanh"`` (default), ``"relu"`` or ``"elu"``.
        ortho_init: Orthogonal initialisation (default True).  With it SB3 scales the
            action head's weights by 0.01, so the initial deterministic residual is ~0 and
            training starts from the nominal walk.
        fused_adam: Torch's fused Adam (``optimizer_kwargs={"fused": True}``): the same
            update rule in one kernel per parameter tensor instead of a dozen small
            operations each, about a tenth of a minibatch's time at this network's size on
            the CPU.  Default True (a run directory written before this setting existed
            reads as False: ``runs.config_file.load_config``).
    """

    log_std_init: float = -2.0
    net_arch: NetArch = field(default_factory=NetArch)
    activation_fn: str = "tanh"
    ortho_init: bool = True
    fused_adam: bool = True

    def __post_init__(self) -> None:
        check_range("policy_kwargs.log_std_init", self.log_std_init, -5.0, 1.0)
        check_choice("policy_kwargs.activation_fn", self.activation_fn, ACTIVATIONS)


@dataclass(frozen=True, kw_only=True)
class PPOConfig:
    """Arguments of ``stable_baselines3.PPO`` (same names and meanings), typed and checked.

    The defaults were chosen by the wall time to the benchmark's targets on this 2-core
    machine (docs/performance.md): a minibatch costs about 3 ms of SB3 and torch overhead
    whatever its size up to a few hundred samples, and the policy learned on this task in
    proportion to the number of minibatches far more than to their size (at 450,000 steps,
    seed 0: 14,000 minibatches of 256 reached a cost of transport of 0.35, 8,800 of 512 at
    three to seven times the step size 0.42-0.45, 2,200 of 1,024 0.58).

    Attributes:
        learning_rate: Adam step size at step 0, in (0, 1); default 1e-3.
        learning_rate_end: The step size at ``total_timesteps``, in [0, 1]: it falls
            linearly from ``learning_rate`` over the run (SB3's ``LinearSchedule`` of the
            run's progress, so a resumed run continues on the same line); default 0.  None
            keeps ``learning_rate`` constant (a run directory written before this setting
            existed reads as None).  With the benchmark's 450,000 steps the decay from 1e-3
            learned faster and further than a constant 6e-4 (twice SB3's 3e-4 for
            minibatches four times SB3's 64) on the two seeds of seven that the constant step
            left short of the distance target (docs/performance.md).
        n_steps: Steps collected per env per update; default 128 (4,096 per update with the
            default 32 envs).
        batch_size: Minibatch size, at most ``n_steps * n_envs``; default 256.
        n_epochs: Passes over each rollout; default 8 (128 minibatches per update).
        gamma: Discount per env step, in (0, 1]; default 0.99 (a 100-step, 2 s horizon at
            30 kg: about three walking cycles).  Also VecNormalize's reward discount.
        gae_lambda: GAE lambda, in [0, 1]; default 0.95.
        clip_range: PPO's policy clip, in (0, 1); default 0.2.
        ent_coef: Entropy bonus, >= 0; default 0.
        vf_coef: Value-loss weight, >= 0; default 0.5.
        max_grad_norm: Gradient clipping norm, > 0; default 0.5.
        target_kl: Early stop of an update's epochs at this KL divergence; None (default)
            never stops early.
    """

    learning_rate: float = 1.0e-3
    learning_rate_end: float | None = 0.0
    n_steps: int = 128
    batch_size: int = 256
    n_epochs: int = 8
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    target_kl: float | None = None

    def __post_init__(self) -> None:
        check_range("ppo.learning_rate", self.learning_rate, 0.0, 1.0, low_inclusive=False)
        if self.learning_rate_end is not None:
            check_range("ppo.learning_rate_end", self.learning_rate_end, 0.0, 1.0)
        check_int_range("ppo.n_steps", self.n_steps, 1, 1_000_000)
        check_int_range("ppo.batch_size", self.batch_size, 2, 1_000_000)
        check_int_range("ppo.n_epochs", self.n_epochs, 1, 1000)
        check_range("ppo.gamma", self.gamma, 0.0, 1.0, low_inclusive=False)
        check_range("ppo.gae_lambda", self.gae_lambda, 0.0, 1.0)
        check_range("ppo.clip_range", self.clip_range, 0.0, 1.0, low_inclusive=False)
        check_range("ppo.ent_coef", self.ent_coef, 0.0, 1.0)
        check_range("ppo.vf_coef", self.vf_coef, 0.0, 10.0)
        check_range("ppo.max_grad_norm", self.max_grad_norm, 0.0, 1e6, low_inclusive=False)
        if self.target_kl is not None:
            check_range("ppo.target_kl", self.target_kl, 0.0, 10.0, low_inclusive=False)


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """One training run, complete: what ``config.yaml`` of a run directory holds.

    Attributes:
        env_id: Gymnasium id of the task; one of :data:`TRAINABLE_ENV_IDS`.
        env_kwargs: Every keyword of ``gymnasium.make(env_id, ...)``, defaults included,
            under current spellings (:func:`resolve_env_kwargs`); checked by the env's own
            config.
        total_timesteps: Env steps of the whole run (over all envs and sessions), >= 1;
            default 450,000 (the benchmark's evaluation curves still fall there:
            docs/training.md, "The benchmark run").
        n_envs: Envs stepped together, in [1, 64]; default 32 (the policy's forward pass
            is one batched call over them: about 12 us per env step at 32 envs against 92 at
            2 on the reference machine, docs/performance.md).
        vec_env: ``"parallel"`` (default; the envs split over one process per usable core,
            this one and forked workers, ``vec_env.ParallelWalkerVecEnv``), ``"inline"`` (all
            envs in this process, ``vec_env.WalkerVecEnv``), ``"dummy"`` (the same through
            SB3's ``DummyVecEnv``) or ``"subproc"`` (SB3's, one process per env).  Every kind
            returns the same values, so a seed and an env count train the same policy with
            any of them.
        seed: Seed of the policy, of SB3 and of env ``i``'s first reset (``seed + i``).
        device: Torch device, ``"cpu"`` (default; an MLP policy is faster there), ``"cuda"``,
            ``"cuda:N"`` or ``"auto"``.
        torch_threads: Torch intra-op threads in the training process, in [1, 64]; default 1
            (with torch's default of two threads on this 2-core machine PPO ran 4-12x slower).
        check_distributions: Torch's argument checks of the policy's action distributions
            (its default: a Gaussian's mean and scale, and each value given a
            log-probability, checked on every policy call); default False: the same values,
            a tenth or more off each minibatch (``model.distribution_checks``).
        normalize_observations: VecNormalize's running observation normalisation (default on).
        normalize_rewards: VecNormalize's running discounted-return scaling (default on).
        clip_observations: Bound of the normalised observation, > 0; default 10.
        clip_rewards: Bound of the normalised reward, > 0; default 10.
        checkpoint_every_steps: A checkpoint (model + its VecNormalize statistics) at the
            first update boundary after every multiple of this many steps; default 100,000.
        eval_every_steps: A deterministic evaluation of the policy and of the nominal
            controller on the same seeds after every multiple of this many steps (and at step
            0); default 50,000.
        eval_background: Run each periodic evaluation in a forked child process at the
            lowest priority while training goes on, on the core that PPO's update leaves
            idle (``training.background``); default True.  The child is a copy of the
            training process at the evaluation's step, so the results and ``best/`` are the
            same as with False (which evaluates in the training process, pausing it); only
            where ``os.fork`` exists, in the training process elsewhere.
        eval_episodes: Episodes per evaluation, seeds ``eval_seed ... eval_seed + n - 1``;
            in [1, 1000]; default 5.
        eval_seed: First evaluation seed; default 1,000,000 (far from the training seeds).
        best_metric: Criterion that picks ``best/``; default ``"task_return"``: the highest
            return among the evaluations in which the policy is no worse than the nominal
            controller on the same seeds (no more falls, no shorter distance, no higher cost
            of transport, no larger speed or joint tracking error, neither recovery ratio
            lower; ``TASK_CRITERIA``), so that ``best/`` is never a slower or
            costlier walk than the nominal's when any evaluation qualifies.  Or any key of
            ``METRIC_GOALS`` with a goal (``"return"``: the objective PPO
            maximises).
        ppo: PPO hyperparameters.
        policy_kwargs: Policy network.
    """

    env_id: str = ENV_ID
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    total_timesteps: int = 450_000
    n_envs: int = 32
    vec_env: str = "parallel"
    seed: int = 0
    device: str = "cpu"
    torch_threads: int = 1
    check_distributions: bool = False
    normalize_observations: bool = True
    normalize_rewards: bool = True
    clip_observations: float = 10.0
    clip_rewards: float = 10.0
    checkpoint_every_steps: int = 100_000
    eval_every_steps: int = 50_000
    eval_background: bool = True
    eval_episodes: int = 5
    eval_seed: int = 1_000_000
    best_metric: str = TASK_RETURN
    ppo: PPOConfig = field(default_factory=PPOConfig)
    policy_kwargs: PolicyConfig = field(default_factory=PolicyConfig)

    def __post_init__(self) -> None:
        check_choice("env_id", self.env_id, TRAINABLE_ENV_IDS)
        object.__setattr__(self, "env_kwargs", resolve_env_kwargs(self.env_kwargs))
        check_int_range("total_timesteps", self.total_timesteps, 1)
        check_int_range("n_envs", self.n_envs, 1, 64)
        check_choice("vec_env", self.vec_env, VEC_ENVS)
        check_int_range("seed", self.seed, 0, 2**31 - 1)
        if not re.fullmatch(r"cpu|cuda|cuda:\d+|auto", self.device):
            raise ValueError(
                f"device={self.device!r} is not allowed; expected 'cpu', 'cuda', 'cuda:N' or 'auto'"
            )
        check_int_range("torch_threads", self.torch_threads, 1, 64)
        check_range("clip_observations", self.clip_observations, 0.0, math.inf, low_inclusive=False)
        check_range("clip_rewards", self.clip_rewards, 0.0, math.inf, low_inclusive=False)
        check_int_range("checkpoint_every_steps", self.checkpoint_every_steps, 1)
        check_int_range("eval_every_steps", self.eval_every_steps, 1)
        check_int_range("eval_episodes", self.eval_episodes, 1, 1000)
        check_int_range("eval_seed", self.eval_seed, 0, 2**31 - 1 - self.eval_episodes)
        check_choice("best_metric", self.best_metric, BEST_METRICS)
        rollout = self.ppo.n_steps * self.n_envs
        if rollout < 2:
            raise ValueError(f"ppo.n_steps * n_envs = {rollout} must be at least 2")
        if self.ppo.batch_size > rollout:
            raise ValueError(
                f"ppo.batch_size={self.ppo.batch_size} is larger than a rollout "
                f"(ppo.n_steps * n_envs = {rollout}); allowed: 2 to {rollout}"
            )

    @property
    def mass_kg(self) -> float:
        """The walker's total mass [kg]."""
        return float(self.env_kwargs[MASS_KEYWORD])

    def to_dict(self) -> dict[str, Any]:
        """Plain YAML-safe data (lists for tuples); :meth:`from_dict` reads it back."""
        return _plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "config") -> TrainConfig:
        """The config of ``data`` (as :meth:`to_dict` writes it, or a partial one: missing keys
        take their defaults); an unknown key or a wrong type raises ``ValueError``."""
        return _from_mapping(cls, data, where)

    def replace(self, **changes: Any) -> TrainConfig:
        """A copy with ``changes`` applied (and checked)."""
        return dataclasses.replace(self, **changes)


# --------------------------------------------------------------------------- env keywords
def resolve_env_kwargs(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Every env keyword with its value: ``kwargs`` (type-checked) over the env's defaults,
    under their current spellings (``EnvConfig.keywords``: the reward weights and scales
    given, each term's registered default otherwise).

    Raises ``ValueError`` naming an unknown keyword (``config.env.check_keywords``, the
    env's own check), a value of the wrong type, or a value the env's config rejects.
    """
    if not isinstance(kwargs, Mapping):
        raise ValueError(f"env_kwargs={short_repr(kwargs)} is not a mapping of keyword: value")
    check_keywords(list(kwargs), f"{ENV_ID} (env_kwargs)")
    checked = {
        name: value
        if name in SECTIONS
        else _check_type(f"env_kwargs.{name}", value, keyword_type(name))
        for name, value in kwargs.items()
    }
    return _plain_keywords(EnvConfig.from_kwargs(checked).keywords())


def _plain_keywords(keywords: Mapping[str, Any]) -> dict[str, Any]:
    """Keywords as YAML writes and reads them back equal (pairs as tuples, nested)."""
    return {
        k: tuple(tuple(p) for p in v) if k == "perturbations" else v for k, v in keywords.items()
    }


def env_kwargs_from_strings(pairs: Mapping[str, str]) -> dict[str, Any]:
    """Typed env keywords from ``{"keyword": "value"}`` strings (``--env-kwargs key=value``).

    Converted by the env's own ``config.env.parse_keyword_strings`` (a float, an integer,
    ``true``/``false``, a string, ``none`` for an optional value, ``low,high`` for the pitch
    range, ``name=magnitude,...`` for ``perturbations``; nothing is evaluated) and checked
    by its config.  Returns only the keywords given.  Raises ``ValueError`` naming the
    keyword, the text and the expected form, or the range the config enforces.
    """
    values = parse_keyword_strings(dict(pairs))
    EnvConfig.from_kwargs(values)
    return values


# --------------------------------------------------------------------------- hyperparameter file
def shipped_hyperparameters() -> dict[str, Path]:
    """The shipped hyperparameter files by name (``{"fig5": .../fig5.yml, "ppo": ...}``)."""
    return {path.stem: path for path in sorted(HYPERPARAMETERS_DIR.glob("*.yml"))}


def hyperparameter_file(source: HyperparameterSource, relative_to: Path | None = None) -> Path:
    """The file ``source`` names: a shipped file for a string that is a bare name (no
    directory, no ``.yml`` or ``.yaml`` suffix: ``"fig5"``), else the path itself (a
    ``Path`` always is one; relative to ``relative_to`` if given, else to the working
    directory).  Raises ``ValueError`` for a name that is not shipped,
    listing the shipped ones; a path is not checked here (reading it is)."""
    text = str(source)
    path = Path(text)
    if isinstance(source, str) and path.name == text and path.suffix not in (".yml", ".yaml"):
        shipped = shipped_hyperparameters()
        if text not in shipped:
            raise ValueError(
                f"hyperparameters {text!r}: not a shipped file (shipped: "
                f"{', '.join(shipped)}); give a path to a .yml or .yaml file for another"
            )
        return shipped[text]
    return path if relative_to is None or path.is_absolute() else relative_to / path


MAX_YAML_BYTES = 1_000_000
"""The largest hyperparameter (or config) file read [bytes]; the shipped ones are < 5 kB."""


class NoAliasLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses anchors (``&name``) and aliases (``*name``): a file
    of a few hundred bytes of nested aliases expands to gigabytes (a "billion laughs")."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise yaml.composer.ComposerError(
                None,
                None,
                "YAML anchors and aliases (&name, *name) are not allowed; write the values out",
                event.start_mark,
            )
        return super().compose_node(parent, index)


def load_yaml(path: Path, what: str = "hyperparameter file") -> Any:
    """The data of the YAML file ``path``, read with :class:`NoAliasLoader` (plain data, no
    anchors or aliases, no Python tags) and at most :data:`MAX_YAML_BYTES`; ``ValueError``
    naming ``what`` and the file (one line, bounded) if it cannot be read or is not that."""
    path = Path(path)
    try:
        with path.open("rb") as handle:
            raw = handle.read(MAX_YAML_BYTES + 1)
    except OSError as err:
        raise ValueError(f"{what} {path}: cannot be read ({err.strerror})") from None
    if len(raw) > MAX_YAML_BYTES:
        raise ValueError(f"{what} {path}: larger than {MAX_YAML_BYTES:,} bytes; not a {what}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ValueError(f"{what} {path}: not UTF-8 text (byte {err.start})") from None
    try:
        return yaml.load(text, Loader=NoAliasLoader)
    except yaml.YAMLError as err:
        message = " ".join(str(err).split())
        raise ValueError(f"{what} {path}: invalid YAML ({message[:300]})") from None
    except RecursionError:
        raise ValueError(f"{what} {path}: nested too deeply") from None


def load_hyperparameters(
    source: HyperparameterSource, env_id: str, mass_kg: float
) -> dict[str, Any]:
    """The entry for ``env_id`` of the file ``source`` names (:func:`hyperparameter_file`),
    over its ``base`` file's entry, with the mass overrides for ``mass_kg`` merged in.

    Returns partial :class:`TrainConfig` data (checked by :meth:`TrainConfig.from_dict`
    later, once the command line is merged in).  Raises ``ValueError`` naming the file for a
    missing file, invalid YAML, a missing env id, a malformed ``mass_overrides`` or ``base``,
    or a cycle of ``base`` files.
    """
    return _load_entry(hyperparameter_file(source), env_id, mass_kg, ())


def _load_entry(path: Path, env_id: str, mass_kg: float, seen: tuple[Path, ...]) -> dict[str, Any]:
    if not path.exists():
        hint = ""
        if path.stem in shipped_hyperparameters():
            hint = f"; the shipped file of that name is read by its name, {path.stem!r}"
        raise ValueError(f"hyperparameter file {path}: cannot be read (no such file){hint}")
    if not path.is_file():
        raise ValueError(f"hyperparameter file {path}: not a regular file")
    data = load_yaml(path)
    if not isinstance(data, dict) or env_id not in data:
        known = short_repr(list(data)) if isinstance(data, dict) else "none"
        raise ValueError(f"hyperparameter file {path}: no entry for {env_id!r} (entries: {known})")
    entry = data[env_id]
    if not isinstance(entry, dict):
        raise ValueError(f"hyperparameter file {path}: {env_id} must be a mapping")
    entry = dict(entry)
    base = entry.pop("base", None)
    entry = _mass_override(path, env_id, entry, mass_kg)
    if base is None:
        return entry
    if not isinstance(base, str):
        raise ValueError(f"{path}: {env_id}.base={short_repr(base)} must be a file name or a path")
    base_path = hyperparameter_file(base, relative_to=path.parent)
    chain = (*seen, path.resolve())
    if base_path.resolve() in chain:
        files = " -> ".join(str(p) for p in (*chain, base_path.resolve()))
        raise ValueError(f"{path}: {env_id}.base makes a cycle ({files})")
    return _merge(_load_entry(base_path, env_id, mass_kg, chain), entry)


def _mass_override(
    path: Path, env_id: str, entry: dict[str, Any], mass_kg: float
) -> dict[str, Any]:
    """``entry`` with its first mass override that covers ``mass_kg`` merged in."""
    overrides = entry.pop("mass_overrides", [])
    if not isinstance(overrides, list):
        raise ValueError(f"{path}: {env_id}.mass_overrides must be a list of mappings")
    for index, override in enumerate(overrides):
        where = f"{path}: {env_id}.mass_overrides[{index}]"
        if not isinstance(override, dict) or "max_mass_kg" not in override:
            raise ValueError(f"{where} must be a mapping with a max_mass_kg key")
        override = dict(override)
        limit = _check_type(f"{where}.max_mass_kg", override.pop("max_mass_kg"), float)
        for key in ("mass_overrides", "base"):
            if key in override:
                raise ValueError(f"{where}: {key} cannot be given in a mass override")
        if mass_kg <= limit:
            return _merge(entry, override)
    return entry


def resolve_train_config(
    hyperparameters: HyperparameterSource = DEFAULT_HYPERPARAMETERS,
    *,
    env_id: str = ENV_ID,
    env_kwargs: Mapping[str, Any] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> TrainConfig:
    """The run's config: the entry of the hyperparameter file ``hyperparameters`` names (a
    shipped name or a path, :func:`hyperparameter_file`; default the benchmark's) for the
    run's mass, then ``env_kwargs`` over its ``env_kwargs`` and ``overrides`` (TrainConfig
    fields) over the rest.

    The mass that selects the file's mass override is ``env_kwargs``'s, else the entry's, else
    the env's default.  Raises ``ValueError`` naming the file and key of any bad value.
    """
    env_kwargs = dict(env_kwargs or {})
    entry_mass = _base_env_kwargs(hyperparameters, env_id).get(MASS_KEYWORD)
    mass = env_kwargs.get(MASS_KEYWORD, entry_mass)
    if mass is None:
        mass = EnvConfig().walker.mass_kg
    mass = _check_type(MASS_KEYWORD, mass, float)
    data = load_hyperparameters(hyperparameters, env_id, mass)
    data = _merge(data, {"env_id": env_id, "env_kwargs": env_kwargs, **(overrides or {})})
    return TrainConfig.from_dict(data, where=f"{hyperparameters}: {env_id}")


def _base_env_kwargs(source: HyperparameterSource, env_id: str) -> dict[str, Any]:
    entry = load_hyperparameters(source, env_id, math.inf)  # no override below infinite mass
    kwargs = entry.get("env_kwargs") or {}
    return kwargs if isinstance(kwargs, dict) else {}


def _merge(base: Mapping[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    """``top`` over ``base``, mappings merged key by key."""
    merged = dict(base)
    for key, value in top.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = value
    return merged


# --------------------------------------------------------------------------- typed loading
def _is_optional(kind: Any) -> bool:
    return typing.get_origin(kind) in (types.UnionType, typing.Union) and type(None) in (
        typing.get_args(kind)
    )


_NUMBER_STRING = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def _check_type(where: str, value: Any, kind: Any) -> Any:
    """``value`` if it has type ``kind`` (ints accepted as floats, lists as tuples), converted;
    else ``ValueError`` naming ``where``, the value and the expected type."""

    def wrong(expected: str) -> ValueError:
        hint = ""
        if isinstance(value, str) and _NUMBER_STRING.fullmatch(value.strip()):
            hint = " (YAML reads an exponent without a decimal point, e.g. 3e-4, as a string: "
            hint += "write 3.0e-4)"
        return ValueError(
            f"{where}={short_repr(value)} has type {type(value).__name__}; expected "
            f"{expected}{hint}"
        )

    if kind is Any:
        return value
    if _is_optional(kind):
        if value is None:
            return None
        (kind,) = (a for a in typing.get_args(kind) if a is not type(None))
    if kind is bool:
        if isinstance(value, bool):
            return value
        raise wrong("true or false")
    if kind is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise wrong("an integer")
    if kind is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        raise wrong("a number")
    if kind is str:
        if isinstance(value, str):
            return value
        raise wrong("a string")
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise wrong("a list")
        if args[-1] is Ellipsis:
            return tuple(_check_type(f"{where}[{i}]", v, args[0]) for i, v in enumerate(value))
        if len(value) != len(args):
            raise wrong(f"a list of {len(args)}")
        return tuple(
            _check_type(f"{where}[{i}]", v, a)
            for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if origin is dict:
        if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
            raise wrong("a mapping with string keys")
        return dict(value)
    if isinstance(kind, type) and dataclasses.is_dataclass(kind):  # a dataclass, not one's instance
        return _from_mapping(kind, value, where)
    raise TypeError(f"{where}: unsupported field type {kind}")  # a bug in this module


def _from_mapping(cls: type, data: Any, where: str) -> Any:
    if not isinstance(data, Mapping):
        raise ValueError(
            f"{where}={short_repr(data)} has type {type(data).__name__}; expected a mapping"
        )
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = [key for key in data if key not in hints]
    if unknown:
        raise ValueError(
            f"{where}: unknown key(s) {short_repr(unknown)[1:-1]}; allowed: {', '.join(names)}"
        )
    values = {key: _check_type(f"{where}.{key}", value, hints[key]) for key, value in data.items()}
    return cls(**values)


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(item) for item in value]
    return value
