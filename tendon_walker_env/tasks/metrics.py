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
from typing import Any, Protocol, SupportsFloat, cast

import gymnasium
import numpy as np

from tendon_walker_env.config import EnvConfig
from tendon_walker_env.sim import model as walker_model
from tendon_walker_env.sim.rollout import ramp_windows

EPISODE_METRICS_KEY = "episode_metrics"
"""The ``info`` key under which :class:`EpisodeMetricsWrapper` puts an episode's metrics."""

REWARD_PREFIX = "reward_"
"""``info`` keys with this prefix are reward terms; each gets an episode sum."""

# The env's info keys this module reads.
_CYCLE, _X, _V, _V_TARGET, _A_TARGET = (
    "cycle_count",
    "x_position",
    "root_x_velocity",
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
_POSITIVE_WORK = "actuator_positive_work"
_STRINGS = tuple(string.name for string in walker_model.STRINGS)
_JOINT_WORKS = (
    _POSITIVE_WORK,
    *(
        f"{joint}_{sign}_work"
        for sign in ("positive", "negative")
        for joint in walker_model.LEG_JOINTS
    ),
)
"""The episode sums of the elastic bound (:meth:`EpisodeMetrics._elastic_bound_share`): the
actuators' positive work, then each joint's positive work, then each joint's negative work."""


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
        # _JOINT_WORKS at each of those steps (NaN where the info lacks one).
        self._boundary_works: list[tuple[float, ...]] = []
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
        self._last_info = info

    def step(
        self,
        action: np.ndarray,
        obs: np.ndarray,
        reward: SupportsFloat,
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
        self._last_info = info

    def _close_cycle(self, info: dict[str, Any]) -> None:
        self._boundaries.append(self._steps)
        self._boundary_works.append(tuple(_value(info.get(key)) for key in _JOINT_WORKS))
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
            **self._energy_flow(),
            "elastic_bound_share": self._elastic_bound_share(),
        }
        result.update(self._rewards)
        return result

    def _energy_flow(self) -> dict[str, float]:
        """Each joint's share of the cost of transport and each string's energy per cycle,
        from the episode sums of the last ``info`` (NaN where it lacks one)."""
        info = self._last_info
        work_j = info.get(_POSITIVE_WORK)
        cost = self._cost_of_transport
        # The env's cost of transport is positive work / (m g distance): each joint's work
        # over the same m g distance is its share (0 when nothing did positive work).
        per_joule = (
            math.nan
            if cost is None or work_j is None
            else float(cost) / float(work_j)
            if work_j > 0.0
            else 0.0
        )
        flow = {
            f"cost_of_transport_{joint}": _value(info.get(f"{joint}_positive_work")) * per_joule
            for joint in walker_model.LEG_JOINTS
        }
        cycles = len(self._boundaries)
        for string in _STRINGS:
            for kind in ("stored", "returned"):
                energy_j = _value(info.get(f"{string}_{kind}_work"))
                flow[f"{string}_{kind}_j_per_cycle"] = energy_j / cycles if cycles else math.nan
        return flow

    def _elastic_bound_share(self) -> float:
        """The share of the actuators' positive work over the episode's complete cycles that
        ideal springs at the leg joints could at most save (``elastic_bound_share`` of
        :data:`METRIC_GOALS`): the sum over cycles and joints of min(positive, negative
        work) over that positive work; NaN without a complete cycle or an episode sum."""
        at_boundaries = np.array(self._boundary_works).reshape(-1, len(_JOINT_WORKS))
        if len(at_boundaries) < 2 or np.isnan(at_boundaries).any():
            return math.nan
        per_cycle = np.diff(at_boundaries, axis=0)
        joints = len(walker_model.LEG_JOINTS)
        positive, negative = per_cycle[:, 1 : 1 + joints], per_cycle[:, 1 + joints :]
        bound_j = float(np.minimum(positive, negative).sum())
        work_j = float(at_boundaries[-1, 0] - at_boundaries[0, 0])
        return bound_j / work_j if work_j > 0.0 else 0.0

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


def _value(value: Any) -> float:
    """An info value as a float; None (no value) is NaN."""
    return math.nan if value is None else float(value)


def _mean(values: np.ndarray) -> float:
    return float(np.mean(values)) if values.size else math.nan


class _TendonWalkerLike(Protocol):
    """What the wrapper reads of a TendonWalker env (``envs.TendonWalkerEnv``, a layer
    above this one)."""

    dt: float
    observation_structure: dict[str, slice]
    config: EnvConfig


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
            (the env's 32 keys cost about 13 us a step, measured).
    """

    def __init__(self, env: gymnasium.Env, *, pass_info: bool = True) -> None:
        super().__init__(env)
        self.pass_info = pass_info
        inner = cast(_TendonWalkerLike, env.unwrapped)
        self.metrics = EpisodeMetrics(
            dt_s=inner.dt,
            nominal_command=inner.observation_structure["nominal_command"],
            residual_scale=inner.config.controller.residual_scale,
        )

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.metrics.reset(obs, info)
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.metrics.step(action, obs, reward, terminated, info)
        out = info if self.pass_info else {}
        if terminated or truncated:
            out = {**out, EPISODE_METRICS_KEY: self.metrics.summary()}
        return obs, reward, terminated, truncated, out
