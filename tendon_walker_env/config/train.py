"""Frozen, typed configuration of one PPO training run (the files it comes from:
:mod:`.hyperparameters`; the metrics it is judged by: :mod:`.goals`).

A run is described completely by one :class:`TrainConfig`: the env id and *every* env keyword
(defaults resolved), the PPO hyperparameters (SB3's names), the policy network, and the
run's schedule (steps, checkpoints, evaluations).  It is written to the run directory as
``config.yaml`` and read back from there to resume, evaluate or export the run.

The command-line flags that set env keywords are the env config's ``WALK_FLAGS``
(``config.env``; :data:`ENV_FLAG_KEYWORDS` is its view by argparse destination);
``key=value`` strings are parsed in one function, :func:`env_kwargs_from_strings`.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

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
from tendon_walker_env.config.goals import BEST_METRICS, TASK_RETURN
from tendon_walker_env.config.typed import check_type, from_mapping, plain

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
            walk's efficiency; with more, the benchmark walks its first 150,000-300,000 steps
            at a cost of transport of 1.2-1.7 and a Cavagna recovery ratio of 0.1-0.2 before
            it learns back, on one seed of five too late for the run's end).
        net_arch: Hidden layers of the actor and of the critic.
        activation_fn: ``"tanh"`` (default), ``"relu"`` or ``"elu"``.
        ortho_init: Orthogonal initialisation (default True).  With it SB3 scales the
            action head's weights by 0.01, so the initial deterministic residual is ~0 and
            training starts from the nominal walk.
        fused_adam: Torch's fused Adam (``optimizer_kwargs={"fused": True}``): the same
            update rule in one kernel per parameter tensor instead of a dozen small
            operations each, about a tenth of a minibatch's time at this network's size on
            the CPU.  Default True (a ``config.yaml`` without the setting reads as False:
            ``runs.config_file.CONFIG_KEYS_ADDED``).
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

    The defaults minimise the wall time to the benchmark's targets on a 2-core machine
    (docs/performance.md): a minibatch costs about 3 ms of SB3 and torch overhead whatever
    its size up to a few hundred samples, and the policy learns on this task in proportion
    to the number of minibatches far more than to their size (at 450,000 steps, seed 0:
    14,000 minibatches of 256 reach a cost of transport of 0.35, 8,800 of 512 at three to
    seven times the step size 0.42-0.45, 2,200 of 1,024 0.58).

    Attributes:
        learning_rate: Adam step size at step 0, in (0, 1); default 1e-3.
        learning_rate_end: The step size at ``total_timesteps``, in [0, 1]: it falls
            linearly from ``learning_rate`` over the run (SB3's ``LinearSchedule`` of the
            run's progress, so a resumed run continues on the same line); default 0.  None
            keeps ``learning_rate`` constant (a ``config.yaml`` without the setting reads as
            None).  With the benchmark's 450,000 steps the decay from 1e-3 learns faster and
            further than a constant 6e-4 (twice SB3's 3e-4 for minibatches four times SB3's
            64): seeds 4 and 6, short of the distance target with the constant step, reach it
            (docs/performance.md).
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
            (with torch's default of two threads on a 2-core machine PPO runs 4-12x slower).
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
            lower; ``config.goals.TASK_CRITERIA``), so that ``best/`` is never a slower or
            costlier walk than the nominal's when any evaluation qualifies.  Or any key of
            ``config.goals.METRIC_GOALS`` with a goal (``"return"``: the objective PPO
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
        return plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "config") -> TrainConfig:
        """The config of ``data`` (as :meth:`to_dict` writes it, or a partial one: missing keys
        take their defaults); an unknown key or a wrong type raises ``ValueError``."""
        return from_mapping(cls, data, where)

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
        else check_type(f"env_kwargs.{name}", value, keyword_type(name))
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
