"""The reward of ``TendonWalker-v0`` and the state it keeps over an episode.

:class:`WalkReward` measures what the terms of ``tasks.reward_terms`` are functions of
(:class:`~tendon_walker_env.tasks.reward_terms.RewardInputs`), as the env's docstring
("Rewards") specifies: the joint tracking error, the windowed speed error and the gate it
sets, the cost of transport (eq. 5) over the step's work and the averaged distance, and the
recovery ratio (eqs. 1-4, generalised, and Cavagna's) of the last completed cycle with the
gate of that cycle's speed error.  It then sums the registered terms, each with its weight
and scale.  The env feeds it what each step measured (the COM sample, the distance moved,
the actuators' positive work, the tracking error); it holds the moving averages, the open
cycle's samples and the last cycle's ratios.
"""

from __future__ import annotations

import math

import numpy as np

from tendon_walker_env.analysis import energetics
from tendon_walker_env.config.env import RewardConfig
from tendon_walker_env.tasks.reward_terms import (
    SPEED_TERM,
    RewardInputs,
    RewardTerm,
    reward_term,
    reward_terms,
)

INFO_PREFIX = "reward_"
"""Each term's reward is in ``info["reward_<name>"]``."""
SPEED_WINDOW_TS = 2.0
"""Default time constant of the reward's moving averages [sqrt(L/g)]: about one walking step
(0.55 s at 30 kg, where a step takes about 0.5 s)."""
COST_OF_TRANSPORT_FLOOR = 0.25
"""The rewarded cost of transport divides by the distance walked, never by less than this
fraction of the target speed's travel over the same window (a stander's is then finite)."""

ComSample = tuple[float, float, float]
"""One COM sample: height [m], forward velocity [m/s], vertical velocity [m/s]."""


class WalkReward:
    """The reward terms of one env, step by step (see the module docstring).

    Args:
        config: the env's reward section (weights and scales by term, windows); a term it
            names must be registered (``ValueError`` listing the registered ones).
        dt_s: the env step [s].
        mass_kg, gravity_mps2, leg_length_m: the walker's, for the weight, the speed unit
            sqrt(g L) and the default window.
    """

    def __init__(
        self,
        config: RewardConfig,
        *,
        dt_s: float,
        mass_kg: float,
        gravity_mps2: float,
        leg_length_m: float,
    ) -> None:
        self.config = config
        self.dt_s = dt_s
        self.mass_kg = mass_kg
        self.gravity_mps2 = gravity_mps2
        self.weight_n = mass_kg * gravity_mps2
        for name in (*config.weights, *config.scales):
            reward_term(name)  # refuses an unregistered name
        self.terms: tuple[RewardTerm, ...] = reward_terms()
        """The registered terms, in the order they are summed."""
        self.weights = tuple(config.weights.get(t.name, t.weight) for t in self.terms)
        """Each term's weight [-]."""
        self.scales = tuple(config.scales.get(t.name, t.scale) for t in self.terms)
        """Each term's scale, in its unit."""
        self.info_keys = tuple(f"{INFO_PREFIX}{t.name}" for t in self.terms)
        """``info`` key of each term."""
        self._table = tuple(
            zip(
                self.info_keys,
                [t.value for t in self.terms],
                self.weights,
                self.scales,
                strict=True,
            )
        )  # (info key, function, weight, scale) of each term, in the order they are summed
        speed_scale = config.scales.get(SPEED_TERM, reward_term(SPEED_TERM).scale)
        self.speed_unit_mps = math.sqrt(gravity_mps2 * leg_length_m)
        self.speed_scale_mps = speed_scale * self.speed_unit_mps
        self.speed_window_s = (
            SPEED_WINDOW_TS * math.sqrt(leg_length_m / gravity_mps2)
            if config.speed_window_s is None
            else config.speed_window_s
        )
        """Time constant of the moving averages of the speed error and of the distances
        [s] (``speed_window_s`` resolved)."""
        # Weights of the newest step in the moving averages: speed error, work, distance.
        alpha_speed = dt_s / (dt_s + self.speed_window_s)
        alpha_work = dt_s / (dt_s + config.cost_of_transport_window_s)
        self._alphas = np.array((alpha_speed, alpha_work, alpha_speed))
        self.reset(0.0, (0.0, 0.0, 0.0))

    def reset(self, x_m: float, com_sample: ComSample) -> None:
        """Start an episode with the root at ``x_m`` [m] and the COM at ``com_sample``."""
        self._com_samples: list[ComSample] = [com_sample]
        self._cycle_open = False
        self.recovery_ratio: float | None = None
        """Generalised recovery ratio of the last completed cycle (None before the first)."""
        self.recovery_ratio_cavagna: float | None = None
        """Cavagna's recovery ratio of the last completed cycle (None before the first)."""
        self._averages: np.ndarray | None = None  # speed error [m/s], work [J], distance [m]
        self._target_step_m = 0.0  # the cost of transport's floor: the target's travel, averaged
        self.speed_error_mps = 0.0
        """The moving average e of the speed error [m/s]."""
        self.gate = 1.0
        """The efficiency gate g = exp(-(e / sigma)^2) [-]."""
        self._cycle_x_m = x_m  # root x at the open cycle's start
        self._cycle_target_m = 0.0  # the target speed's travel in the open cycle so far
        self._cycle_steps = 0
        self._recovery_gate = 0.0

    def record(
        self, com_sample: ComSample, target_mps: float, cycle_done: bool, x_m: float
    ) -> None:
        """Record a step's COM sample and target speed [m/s]; with ``cycle_done``, close the
        cycle at root x ``x_m`` [m] (its recovery ratios and the gate of its speed error)."""
        self._com_samples.append(com_sample)
        self._cycle_target_m += target_mps * self.dt_s
        self._cycle_steps += 1
        if cycle_done:
            self._close_cycle(x_m)

    def _close_cycle(self, x_m: float) -> None:
        samples = np.array(self._com_samples)
        self._com_samples = [self._com_samples[-1]]
        distance_m, target_m = x_m - self._cycle_x_m, self._cycle_target_m
        duration_s = self._cycle_steps * self.dt_s
        self._cycle_x_m, self._cycle_target_m, self._cycle_steps = x_m, 0.0, 0
        was_open, self._cycle_open = self._cycle_open, True
        if not was_open or samples.shape[0] < energetics.MIN_SAMPLES:
            return
        times_s = self.dt_s * np.arange(samples.shape[0])  # one sample per env step
        height_m, vx_mps, vz_mps = samples.T  # the (height, vx, vz) columns
        try:
            general, classic = energetics.recovery_from_com(
                times_s, height_m, vx_mps, vz_mps, self.mass_kg, self.gravity_mps2
            )
        except ValueError:  # a cycle without energy increments (the walker stood still)
            return
        self.recovery_ratio = general.recovery_ratio
        self.recovery_ratio_cavagna = classic.recovery_ratio
        self._recovery_gate = self._gate_of((distance_m - target_m) / duration_s)

    def _gate_of(self, speed_error_mps: float) -> float:
        """The efficiency gate exp(-(e / sigma)^2) of a speed error [m/s], sigma the speed
        term's scale times sqrt(g L)."""
        return math.exp(-((speed_error_mps / self.speed_scale_mps) ** 2))

    def update_averages(self, moved_m: float, target_mps: float, positive_j: float) -> None:
        """Advance the moving averages of the speed error, the positive work and the
        distance by one step (from the first step's values at the episode's first step)."""
        sample = np.array((moved_m / self.dt_s - target_mps, positive_j, moved_m))
        if self._averages is None:
            self._averages, self._target_step_m = sample, target_mps * self.dt_s
        else:
            self._averages += self._alphas * (sample - self._averages)
            self._target_step_m += self._alphas[2] * (target_mps * self.dt_s - self._target_step_m)
        self.speed_error_mps = float(self._averages[0])
        self.gate = self._gate_of(self.speed_error_mps)

    def zero_terms(self) -> dict[str, float]:
        """Every term's info key with 0 (a fallen or diverged step, the reset info)."""
        return dict.fromkeys(self.info_keys, 0.0)

    def step_terms(
        self,
        healthy: bool,
        tracking_rms_rad: float,
        trunk_pitch_rad: float = 0.0,
        forward_speed_mps: float = 0.0,
        target_speed_mps: float = 0.0,
    ) -> dict[str, float]:
        """The reward terms after :meth:`update_averages`, by info key; all 0 once the
        walker has fallen."""
        if not healthy:
            return self.zero_terms()
        assert self._averages is not None
        work_j, moved_m = float(self._averages[1]), float(self._averages[2])
        distance_m = max(moved_m, COST_OF_TRANSPORT_FLOOR * self._target_step_m)
        recovery = 0.0
        if self.recovery_ratio is not None and self.recovery_ratio_cavagna is not None:
            recovery = min(max(min(self.recovery_ratio, self.recovery_ratio_cavagna), 0.0), 1.0)
        inputs = RewardInputs(
            tracking_rms_rad=tracking_rms_rad,
            speed_error_ratio=self.speed_error_mps / self.speed_scale_mps,
            gate=self.gate,
            cost_of_transport=work_j / (self.weight_n * distance_m),
            recovery=recovery,
            recovery_gate=self._recovery_gate,
            trunk_pitch_rad=trunk_pitch_rad,
            forward_speed_mps=forward_speed_mps,
            target_speed_mps=target_speed_mps,
        )
        return {key: value(inputs, weight, scale) for key, value, weight, scale in self._table}
