"""Per-episode metrics of TendonWalker-v0 from what the env returns: its ``info`` dict, the raw
observation and the action.

:class:`EpisodeMetrics` accumulates one episode; :class:`EpisodeMetricsWrapper` runs it
inside a ``gymnasium.Env`` and adds ``info["episode_metrics"]`` (:data:`METRIC_GOALS`'s keys)
on the episode's last step, so the same numbers reach TensorBoard from training envs (also in
subprocesses) and from the periodic evaluation.  Nothing here depends on the reward's values:
the reward terms are summed as they come, whatever they are.

Walking cycles are delimited by the steps on which ``info["cycle_count"]`` increments; the
partial cycle the episode starts in is not a cycle.  The acceleration achieved on a ramp of
the target speed is that of the acceptance table (``rollout.ramp_windows``): the change of
the cycle-averaged speed (``x_position`` travelled over one median cycle duration) from
the cycle-long window that ends where the ramp starts to the one that begins where it ends,
over the ramp's duration; the paper's a_aver, never the speed at a touchdown (impacts make
that noisy), and independent of where the ramp falls in the walker's cycle.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np

from tendon_walker_env.rollout import ramp_windows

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
- ``speed_error_rms_mps``: RMS over steps of ``x_velocity - target_velocity`` [m/s].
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

EPISODE_METRICS_KEY = "episode_metrics"
"""The ``info`` key under which :class:`EpisodeMetricsWrapper` puts an episode's metrics."""

REWARD_PREFIX = "reward_"
"""``info`` keys with this prefix are reward terms; each gets an episode sum."""

# The env's info keys this module reads.
_CYCLE, _X, _V, _V_TARGET, _A_TARGET = (
    "cycle_count",
    "x_position",
    "x_velocity",
    "target_velocity",
    "target_accel",
)
_RR, _RR_CAVAGNA, _COT, _TRACKING, _CONTACT = (
    "recovery_ratio",
    "recovery_ratio_cavagna",
    "cost_of_transport",
    "tracking_rms",
    "foot_contact",
)


class EpisodeMetrics:
    """Accumulates one episode of TendonWalker-v0 and summarises it (:data:`METRIC_GOALS`).

    Args:
        dt_s: Env step duration [s] (``env.unwrapped.dt``).
        nominal_command: Slice of the observation holding the nominal command over each
            actuator's limit (``env.unwrapped.observation_structure["nominal_command"]``).
        residual_scale: The env's ``residual_scale``: the residual in units of the limit is
            ``clip(action, -1, 1) * residual_scale``.
    """

    def __init__(self, *, dt_s: float, nominal_command: slice, residual_scale: float) -> None:
        self.dt_s = float(dt_s)
        self.nominal_command = nominal_command
        self.residual_scale = float(residual_scale)

    def reset(self, obs: np.ndarray, info: dict[str, Any]) -> None:
        """Start an episode from the observation and info of ``env.reset``."""
        self._obs = np.asarray(obs)
        self._steps = 0
        self._return = 0.0
        self._reward_keys = tuple(key for key in info if key.startswith(REWARD_PREFIX))
        self._rewards = dict.fromkeys(self._reward_keys, 0.0)
        self._x_start = float(info[_X])
        self._cycle_count = int(info[_CYCLE])
        self._boundaries: list[int] = []  # the steps at which cycles end
        # Per-step tracks from the reset on: x_position, the target speed's travel, target_accel.
        self._x_track = [self._x_start]
        self._target_track = [self._x_start]
        self._accel_track = [float(info[_A_TARGET])]
        self._recovery: list[tuple[float, float]] = []
        self._tracking_sq, self._speed_sq, self._speed_steps = 0.0, 0.0, 0
        self._actions: list[np.ndarray] = []  # each step's action
        self._nominals: list[np.ndarray] = []  # the nominal command block the action corrected
        self._terminated = False
        self._cost_of_transport: float | None = None
        self._x_end = self._x_start
        self._flight_steps = 0

    def step(
        self,
        action: np.ndarray,
        obs: np.ndarray,
        reward: float,
        terminated: bool,
        info: dict[str, Any],
    ) -> None:
        """Add one ``env.step(action)`` and what it returned."""
        # Kept (copies) and reduced once in summary(): cheaper than two reductions per step.
        self._actions.append(np.array(action, dtype=np.float64))
        self._nominals.append(np.array(self._obs[self.nominal_command], dtype=np.float64))
        self._obs = obs
        self._steps += 1
        self._return += float(reward)
        rewards = self._rewards
        for key in self._reward_keys:
            rewards[key] += info[key]
        self._tracking_sq += float(info[_TRACKING]) ** 2
        if info[_V] is not None:
            self._speed_sq += (float(info[_V]) - float(info[_V_TARGET])) ** 2
            self._speed_steps += 1
        self._x_end = float(info[_X])
        self._x_track.append(self._x_end)
        self._target_track.append(self._target_track[-1] + float(info[_V_TARGET]) * self.dt_s)
        self._accel_track.append(float(info[_A_TARGET]))
        if int(info[_CYCLE]) > self._cycle_count:
            self._cycle_count = int(info[_CYCLE])
            self._close_cycle(info)
        self._terminated = bool(terminated)
        self._cost_of_transport = info[_COT]
        self._flight_steps += not info[_CONTACT]

    def _close_cycle(self, info: dict[str, Any]) -> None:
        self._boundaries.append(self._steps)
        recovery = (info[_RR], info[_RR_CAVAGNA])
        # The env reports the last valid cycle's ratio; a repeated value is not a new cycle's.
        if recovery[0] is not None and (not self._recovery or self._recovery[-1] != recovery):
            self._recovery.append((float(recovery[0]), float(recovery[1])))

    def summary(self) -> dict[str, float]:
        """The episode's metrics (:data:`METRIC_GOALS` and one ``reward_*`` sum per term)."""
        steps = max(self._steps, 1)
        commanded, achieved, target = self._ramp_accelerations()
        signed = np.sign(commanded)
        recovery = np.array(self._recovery).reshape(-1, 2)
        target_m = self._target_track[-1] - self._x_start
        result = {
            "return": self._return,
            "length_steps": float(self._steps),
            "fell": 1.0 if self._terminated else 0.0,
            "distance_m": self._x_end - self._x_start,
            "target_distance_m": target_m,
            "distance_ratio": (self._x_end - self._x_start) / target_m
            if target_m > 0.0
            else math.nan,
            "recovery_ratio": _mean(recovery[:, 0]),
            "recovery_ratio_cavagna": _mean(recovery[:, 1]),
            "cost_of_transport": math.nan
            if self._cost_of_transport is None
            else float(self._cost_of_transport),
            "tracking_rms_rad": math.sqrt(self._tracking_sq / steps),
            "speed_error_rms_mps": math.sqrt(self._speed_sq / self._speed_steps)
            if self._speed_steps
            else math.nan,
            "ramp_accel_mps2": _mean(signed * achieved),
            "ramp_up_accel_mps2": _mean(achieved[commanded > 0.0]),
            "ramp_down_accel_mps2": _mean(achieved[commanded < 0.0]),
            "ramp_target_accel_mps2": _mean(signed * target),
            "ramp_accel_error_rms_mps2": math.sqrt(_mean((achieved - target) ** 2)),
            "ramps": float(commanded.size),
            "ramp_time_fraction": float(np.count_nonzero(self._accel_track[1:])) / steps,
            "residual_ratio": self._residual_ratio(),
            "flight_fraction": self._flight_steps / steps,
        }
        result.update(self._rewards)
        return result

    def _residual_ratio(self) -> float:
        if not self._actions:
            return math.nan
        residual = np.clip(np.array(self._actions), -1.0, 1.0) * self.residual_scale
        nominal_sq = float(np.sum(np.square(np.array(self._nominals))))
        return (
            math.sqrt(float(np.sum(np.square(residual))) / nominal_sq) if nominal_sq else math.nan
        )

    def _ramp_accelerations(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(commanded, achieved, target-track) accelerations of the episode's complete ramps
        [m/s^2] (``rollout.ramp_windows``; ramps whose windows leave the episode are left
        out)."""
        time_s = self.dt_s * np.arange(len(self._x_track))
        accel = np.array(self._accel_track)
        cycle_s = (
            float(np.median(np.diff(self._boundaries))) * self.dt_s
            if len(self._boundaries) >= 2
            else math.nan
        )
        walker = ramp_windows(time_s, np.array(self._x_track), accel, cycle_s)
        target = ramp_windows(time_s, np.array(self._target_track), accel, cycle_s)
        rows = [
            (accel[first], achieved, ideal)
            for (first, _, achieved), (_, _, ideal) in zip(walker, target, strict=True)
            if math.isfinite(achieved)
        ]
        if not rows:
            return np.zeros(0), np.zeros(0), np.zeros(0)
        commanded, achieved, ideal = np.array(rows).T
        return commanded, achieved, ideal


def _mean(values: np.ndarray) -> float:
    return float(np.mean(values)) if values.size else math.nan


class EpisodeMetricsWrapper(gymnasium.Wrapper):
    """Adds ``info["episode_metrics"]`` (:meth:`EpisodeMetrics.summary`) on the last step of
    every episode of a TendonWalker env (wrap outside ``TimeLimit``, so truncation counts).

    Sees the raw observation and the action as the env receives them (inside any
    ``VecNormalize``), so the residual is measured against the true nominal command.

    Args:
        env: A TendonWalker env (``gymnasium.make``'s, with its ``TimeLimit``).
        pass_info: Return the env's ``info`` (default).  False returns only
            ``{"episode_metrics": ...}`` at an episode's end and ``{}`` otherwise: what
            training needs, since SB3's ``DummyVecEnv`` deep-copies every info of every step
            (the env's 25 keys cost about 10 us a step, measured).
    """

    def __init__(self, env: gymnasium.Env, *, pass_info: bool = True) -> None:
        super().__init__(env)
        self.pass_info = pass_info
        inner = env.unwrapped
        self.metrics = EpisodeMetrics(
            dt_s=inner.dt,
            nominal_command=inner.observation_structure["nominal_command"],
            residual_scale=inner.config.residual_scale,
        )

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.metrics.reset(obs, info)
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.metrics.step(action, obs, reward, terminated, info)
        out = info if self.pass_info else {}
        if terminated or truncated:
            out = {**out, EPISODE_METRICS_KEY: self.metrics.summary()}
        return obs, reward, terminated, truncated, out
