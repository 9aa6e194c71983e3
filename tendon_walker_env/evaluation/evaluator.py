"""Deterministic evaluation: a policy and the nominal controller alone on the same seeds.

The nominal controller alone is the zero residual.  Episodes run in lockstep, each in its
own env reset with its own seed, so an evaluation is reproducible and the policy and the
nominal meet exactly the same initial states and sensor noise.  The policy sees one
observation at a time (:func:`policy_act`), so a seed's episode is the same whether it runs
alone or beside others, in one process or in several.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, SupportsFloat, cast

import gymnasium
import numpy as np

from tendon_walker_env.config import settings_differences
from tendon_walker_env.config.goals import (
    METRIC_GOALS,
    TASK_CRITERIA,
    TASK_RETURN,
    UNQUALIFIED_OFFSET,
)
from tendon_walker_env.runs import layout as rd
from tendon_walker_env.runs.checkpoints import checkpoint_path, load_checkpoint
from tendon_walker_env.runs.config_file import load_config
from tendon_walker_env.runs.metadata import env_layout, load_metadata
from tendon_walker_env.tasks.metrics import EPISODE_METRICS_KEY, EpisodeMetricsWrapper

if TYPE_CHECKING:
    from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv

Act = Callable[[np.ndarray], np.ndarray]
"""A controller for evaluation: a batch of raw observations ``(n, obs_dim)`` -> a batch of
actions ``(n, act_dim)``."""


def make_env(
    env_id: str,
    env_kwargs: Mapping[str, Any],
    *,
    pass_info: bool = True,
    record_cycles: bool = False,
    max_episode_steps: int | None = None,
) -> EpisodeMetricsWrapper:
    """``gymnasium.make(env_id, **env_kwargs)`` with :class:`EpisodeMetricsWrapper` outside
    (``pass_info``: see there), :class:`CycleRecorder` between them with ``record_cycles``,
    and ``max_episode_steps`` replacing the registered episode length when given."""
    limit: dict[str, Any] = (
        {} if max_episode_steps is None else {"max_episode_steps": int(max_episode_steps)}
    )
    env = gymnasium.make(env_id, **env_kwargs, **limit)
    if max_episode_steps is not None and hasattr(env.unwrapped, "episode_steps"):
        env.unwrapped.episode_steps = int(max_episode_steps)  # what scheduled pushes plan over
    if record_cycles:
        env = CycleRecorder(env)
    return EpisodeMetricsWrapper(env, pass_info=pass_info)


CYCLE_METRICS = (
    "cycle",
    "start_step",
    "duration_s",
    "cycle_speed_mps",
    "start_speed_mps",
    "end_speed_mps",
    "target_speed_mps",
    "target_accel_mps2",
    "achieved_accel_mps2",
    "recovery_ratio",
    "recovery_ratio_cavagna",
    "cost_of_transport",
    "tracking_rms_rad",
    "speed_error_mps",
    "distance_m",
)
"""Every whole walking cycle's figures (:meth:`CycleRecorder.cycles`), SI units:

- ``cycle``: index of the whole cycle in the episode (0 = the first that starts at a cycle
  boundary; the partial cycle the episode starts in is not one); ``start_step``: env steps
  from reset to its start; ``duration_s``: its duration [s].
- ``cycle_speed_mps``: ``x_position``'s change over the cycle / its duration [m/s], as
  ``metrics.EpisodeMetrics`` measures cycles; ``target_speed_mps``: the mean target speed
  over its steps; ``speed_error_mps``: the first minus the second.
- ``start_speed_mps``: the speed at the cycle's start, from cycle-averaged positions only
  (impacts make instantaneous speeds noisy): the change of ``x_position`` from the middle
  of the previous cycle to the middle of this one over that time (a window of one cycle
  centred on the boundary; positions interpolated between steps); ``end_speed_mps``: the
  same at its end.  ``achieved_accel_mps2``: ``(end - start) / duration_s``, the paper's
  a_aver over the cycle, as the analytic walker measures its own; NaN (and the speeds) for
  the first and last cycle.  ``target_accel_mps2``: the same estimator on the target speed.
- ``recovery_ratio``, ``recovery_ratio_cavagna``: the env's ratios of the cycle (``info``
  at its last step; NaN when the env had no new value: a cycle without energy increments).
- ``cost_of_transport``: actuator positive work over the cycle / (m g ``distance_m``) [-]
  (NaN unless it moved forward); ``distance_m``: ``x_position``'s change [m].
- ``tracking_rms_rad``: RMS over its steps of the env's ``tracking_rms`` [rad].
"""


class CycleRecorder(gymnasium.Wrapper):
    """Records every whole walking cycle of a TendonWalker episode (:data:`CYCLE_METRICS`);
    :meth:`cycles` returns them.  Wrap inside :class:`EpisodeMetricsWrapper` (it needs the
    env's full ``info``); cycles are delimited as there, by ``info["cycle_count"]``."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        inner = cast("TendonWalkerEnv", env.unwrapped)
        self.dt_s = float(inner.dt)
        self.weight_n = float(inner.mass_kg * inner.gravity_mps2)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._count = int(info["cycle_count"])
        self._step = 0
        # At each cycle boundary: step, x, positive work, recovery ratios (None: none yet).
        self._boundaries: list[tuple[int, float, float, Any, Any]] = []
        self._open: list[tuple[float, float]] = []  # (target speed, tracking rms) per step
        self._whole: list[list[tuple[float, float]]] = []
        self._x = [float(info["x_position"])]  # x_position and target speed after each step
        self._target = [float(info["target_velocity"])]
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._step += 1
        self._open.append((float(info["target_velocity"]), float(info["tracking_rms"])))
        self._x.append(float(info["x_position"]))
        self._target.append(float(info["target_velocity"]))
        if int(info["cycle_count"]) > self._count:
            self._count = int(info["cycle_count"])
            if self._boundaries:
                self._whole.append(self._open)
            self._open = []
            self._boundaries.append(
                (
                    self._step,
                    float(info["x_position"]),
                    float(info["actuator_positive_work"]),
                    info["recovery_ratio"],
                    info["recovery_ratio_cavagna"],
                )
            )
        return obs, reward, terminated, truncated, info

    def cycles(self) -> list[dict[str, float]]:
        """The whole cycles of the episode so far, in order (:data:`CYCLE_METRICS`)."""
        rows = []
        for k, cycle_steps in enumerate(self._whole):
            (s0, x0, w0, rr0, rc0), (s1, x1, w1, rr1, rc1) = self._boundaries[k : k + 2]
            duration = (s1 - s0) * self.dt_s
            distance = x1 - x0
            targets = np.array([t for t, _ in cycle_steps])
            tracking = np.array([e for _, e in cycle_steps])
            new = rr1 is not None and (rr1, rc1) != (rr0, rc0)
            rows.append(
                {
                    "cycle": float(k),
                    "start_step": float(s0),
                    "duration_s": duration,
                    "cycle_speed_mps": distance / duration,
                    "target_speed_mps": float(targets.mean()),
                    "recovery_ratio": float(rr1) if new else math.nan,
                    "recovery_ratio_cavagna": float(rc1) if new else math.nan,
                    "cost_of_transport": (w1 - w0) / (self.weight_n * distance)
                    if distance > 0.0
                    else math.nan,
                    "tracking_rms_rad": math.sqrt(float(np.mean(tracking**2))),
                    "speed_error_mps": distance / duration - float(targets.mean()),
                    "distance_m": distance,
                }
            )
        steps = np.arange(len(self._x), dtype=float)
        x = np.array(self._x)
        # The target speed integrated to a position, so that one estimator serves both.
        target_x = np.r_[0.0, np.cumsum(self._target[1:])] * self.dt_s
        mids = [r["start_step"] + r["duration_s"] / self.dt_s / 2 for r in rows]

        def speed(position: np.ndarray, k: int) -> float:
            """Mean speed from the middle of cycle k-1 to the middle of cycle k [m/s]."""
            a, b = mids[k - 1], mids[k]
            moved = np.interp(b, steps, position) - np.interp(a, steps, position)
            return float(moved / ((b - a) * self.dt_s))

        for k, row in enumerate(rows):
            start = end = achieved = target_accel = math.nan
            if 0 < k < len(rows) - 1:
                start, end = speed(x, k), speed(x, k + 1)
                achieved = (end - start) / row["duration_s"]
                target_accel = (speed(target_x, k + 1) - speed(target_x, k)) / row["duration_s"]
            row.update(
                start_speed_mps=start,
                end_speed_mps=end,
                achieved_accel_mps2=achieved,
                target_accel_mps2=target_accel,
            )
        return [{key: row[key] for key in CYCLE_METRICS} for row in rows]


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

    def qualifies(self) -> bool:
        """Whether the policy is no worse than the nominal controller on these seeds in every
        way the task asks (``config.goals.TASK_CRITERIA``): it falls no more often, walks at least
        as far, at no higher cost of transport, with no larger speed or joint tracking error
        and neither recovery ratio lower.  A metric the nominal has no value of (NaN) is not
        compared; one only the policy lacks disqualifies it."""
        for metric in TASK_CRITERIA:
            policy, nominal = self.policy[metric], self.nominal[metric]
            if math.isnan(nominal):
                continue
            if math.isnan(policy):
                return False
            if METRIC_GOALS[metric] == "max" and policy < nominal:
                return False
            if METRIC_GOALS[metric] == "min" and policy > nominal:
                return False
        return True

    def score(self, metric: str) -> float:
        """The policy's ``metric`` oriented so that larger is better (for picking ``best/``);
        ``"task_return"``: the return, less :data:`UNQUALIFIED_OFFSET` unless the policy
        :meth:`qualifies` (so every qualifying evaluation ranks above every other).  A
        metric that this evaluation does not hold (one recorded with fewer metrics) scores
        -inf, below every evaluation that holds it."""
        if metric == TASK_RETURN:
            penalty = 0.0 if self.qualifies() else UNQUALIFIED_OFFSET
            return self.policy["return"] - penalty
        goal = METRIC_GOALS[metric]
        if goal is None:
            raise ValueError(f"metric {metric!r} has no better direction")
        if metric not in self.policy:
            return -math.inf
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
        record_cycles: Also record every walking cycle (:class:`CycleRecorder`; then
            :meth:`cycles` gives the last run's).
        max_episode_steps: Episode length [env steps]; None keeps the registered one.
    """

    def __init__(
        self,
        env_id: str,
        env_kwargs: Mapping[str, Any],
        seeds: Sequence[int],
        *,
        record_cycles: bool = False,
        max_episode_steps: int | None = None,
    ) -> None:
        self.seeds = tuple(int(s) for s in seeds)
        self.envs = [
            make_env(
                env_id,
                env_kwargs,
                pass_info=False,
                record_cycles=record_cycles,
                max_episode_steps=max_episode_steps,
            )
            for _ in self.seeds
        ]
        self.record_cycles = record_cycles
        self._nominal: tuple[dict[str, float], ...] | None = None

    def cycles(self) -> tuple[list[dict[str, float]], ...]:
        """Each seed's cycles (:data:`CYCLE_METRICS`) in the last episodes run, in seed order
        (:meth:`nominal`'s only on the call that runs them: it caches its metrics, not these)."""
        if not self.record_cycles:
            raise ValueError("this Evaluator was made with record_cycles=False")
        return tuple(cast(CycleRecorder, env.env).cycles() for env in self.envs)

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
            shape = rd.space_shape(self.envs[0].action_space)
            self._nominal = self.run(lambda obs: np.zeros((obs.shape[0], *shape)))
        return self._nominal

    def keep_nominal(self, episodes: Sequence[Mapping[str, float]]) -> None:
        """Take ``episodes`` as :meth:`nominal`'s if it has not run yet: the nominal episodes
        that a forked copy of this evaluator ran (they depend on nothing but the seeds)."""
        if self._nominal is None:
            self._nominal = tuple(dict(e) for e in episodes)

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
    ``statistics`` (a ``VecNormalize``) as in training, then the float32 network run on one
    observation at a time, so that each row's action is the one ``policy.predict`` gives
    that observation alone, bit for bit, whatever else is in the batch.

    A batched call is not: the BLAS kernels torch picks, and the order they sum in, depend on
    the batch's shape, and a last-bit change of an action grows into a different walk within
    a few dozen steps, so an episode's metrics would depend on the seeds evaluated beside
    it (and a float64 copy of the network is no cure: it differs at 1e-16 with the shape).
    The normalisation, the cast to float32 and ``predict``'s clipping to the action space are
    elementwise and run on the whole batch.
    """
    import torch

    def act(obs: np.ndarray) -> np.ndarray:
        policy.set_training_mode(False)
        observations, _ = policy.obs_to_tensor(statistics.normalize_obs(obs))
        with torch.no_grad():
            rows = [
                policy._predict(observations[i : i + 1], deterministic=True)
                for i in range(observations.shape[0])
            ]
        shape = policy.action_space.shape
        actions = torch.cat(rows).cpu().numpy().reshape((-1, *shape))
        if isinstance(policy.action_space, gymnasium.spaces.Box):
            if policy.squash_output:
                return cast(np.ndarray, policy.unscale_action(actions))
            return np.clip(actions, policy.action_space.low, policy.action_space.high)
        return cast(np.ndarray, actions)

    return act


def checkpoint_act(checkpoint: Any) -> Act:
    """The deterministic policy of a loaded checkpoint (``runs.checkpoints.load_checkpoint``), with
    the checkpoint's own statistics."""
    return policy_act(checkpoint.model.policy, checkpoint.statistics)


LAYOUT_KEYS = ("observation_shape", "action_shape", "observation_structure", "actuator_names")
"""The parts of ``metadata.json``'s env layout a checkpoint's inputs and outputs depend on."""


def check_layout(run_dir: Any, config: Any, checkpoint: Any) -> None:
    """Raise ``runs.layout.RunDirError`` naming the file unless the env that ``config`` builds
    has the observation and action layout and the nominal controller's settings recorded in
    the run's ``metadata.json`` (:func:`check_recorded_layout`) and the shapes
    ``checkpoint``'s model takes and returns: a checkpoint of another env version (a block
    moved, an actuator added, a controller gain changed) would otherwise run on the wrong
    inputs, or correct another walk, silently."""
    layout = check_recorded_layout(run_dir, config)
    model_file = Path(checkpoint.path) / rd.MODEL_FILE
    for name, space in (("observation", "observation_space"), ("action", "action_space")):
        shape = list(getattr(checkpoint.model, space).shape)
        if shape != layout[f"{name}_shape"]:
            raise rd.RunDirError(
                f"{model_file} takes {name}s of shape {shape} but {config.env_id} has "
                f"{layout[f'{name}_shape']}"
            )


def check_recorded_layout(
    run_dir: Any, config: Any, layout: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The env layout (``runs.metadata.env_layout``) that ``config`` builds in this version (or
    ``layout``, one already built), after checking that it has the observation and action
    layout and the nominal controller's settings recorded in the run's ``metadata.json``;
    ``runs.layout.RunDirError`` naming the file and what differs otherwise.  Evaluation, export
    and ``--resume`` refuse the same runs."""
    metadata_path = Path(run_dir) / rd.METADATA_FILE
    recorded = load_metadata(run_dir).get("env")
    if not isinstance(recorded, Mapping):
        raise rd.RunDirError(f"{metadata_path} has no env layout (key 'env')")
    if layout is None:
        env = gymnasium.make(config.env_id, **config.env_kwargs)
        try:
            layout = env_layout(env)
        finally:
            env.close()
    layout = dict(layout)
    for key in LAYOUT_KEYS:
        if recorded.get(key) != layout[key]:
            raise rd.RunDirError(
                f"{metadata_path} records {key} {recorded.get(key)} but this version's "
                f"{config.env_id} (with {Path(run_dir) / rd.CONFIG_FILE}'s keywords) has "
                f"{layout[key]}: the checkpoint was trained on another env layout"
            )
    # A run whose metadata has no "settings" (format 1) is not checked.
    if "settings" in recorded:
        differences = settings_differences(recorded["settings"], layout["settings"])
        if differences:
            shown = "; ".join(differences[:5]) + ("; ..." if len(differences) > 5 else "")
            raise rd.RunDirError(
                f"{metadata_path}: the checkpoint's residual corrects another nominal walk than "
                f"this version's {config.env_id} builds ({len(differences)} settings differ: "
                f"{shown}); evaluate it with the version it was trained with (its git commit is "
                "in the same file), or train again"
            )
    return layout


def load_run(run_dir: Any, which: str | int = "best") -> tuple[Any, Any]:
    """``(config, checkpoint)`` of the checkpoint ``which`` (best, final, latest or a step
    count) of ``run_dir``: files present, hashes matching their manifest, layout matching
    the env (:func:`check_layout`).  Raises ``runs.layout.RunDirError`` naming the file."""
    config = load_config(run_dir)
    load_metadata(run_dir)  # a damaged metadata.json is named before the checkpoint loads
    checkpoint = load_checkpoint(checkpoint_path(run_dir, which), config=config)
    check_layout(run_dir, config, checkpoint)
    return config, checkpoint


def held_out_seeds(count: int) -> tuple[int, ...]:
    """``count`` held-out reset seeds from :data:`HELD_OUT_FIRST_SEED`."""
    return tuple(range(HELD_OUT_FIRST_SEED, HELD_OUT_FIRST_SEED + int(count)))


def evaluate_run(
    run_dir: Any,
    which: str | int = "best",
    seeds: Sequence[int] | None = None,
    env_overrides: Mapping[str, Any] | None = None,
) -> Evaluation:
    """The checkpoint ``which`` (best, final, latest or a step count) of ``run_dir`` against
    the nominal controller, on ``seeds`` (default: 10 held-out seeds from
    ``HELD_OUT_FIRST_SEED``), with the run's own env keywords updated by ``env_overrides``
    (a variant of the task, e.g. ``{"hold_cycles": 3}``; both controllers walk it).  Raises
    ``runs.layout.RunDirError`` naming a missing, corrupt or mismatched file (:func:`load_run`)
    and ``ValueError`` naming a bad override (the env's own check)."""
    config, checkpoint = load_run(run_dir, which)
    seeds = held_out_seeds(10) if seeds is None else seeds
    env_kwargs = {**config.env_kwargs, **(env_overrides or {})}
    evaluator = Evaluator(config.env_id, env_kwargs, seeds)
    try:
        return evaluator.evaluate(checkpoint_act(checkpoint), int(checkpoint.manifest["steps"]))
    finally:
        evaluator.close()
