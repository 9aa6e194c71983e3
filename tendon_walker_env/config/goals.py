"""What a policy is judged by: every per-episode metric and whether it is to be raised or
lowered (:data:`METRIC_GOALS`), the task's criteria (:data:`TASK_CRITERIA`) and the criteria
that can pick a run's ``best/`` checkpoint (:data:`BEST_METRICS`)."""

from __future__ import annotations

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
    "cost_of_transport_hip": "min",
    "cost_of_transport_knee": "min",
    "cost_of_transport_ankle": "min",
    "achilles_stored_j_per_cycle": None,
    "achilles_returned_j_per_cycle": None,
    "knee_spring_stored_j_per_cycle": None,
    "knee_spring_returned_j_per_cycle": None,
    "hip_spring_stored_j_per_cycle": None,
    "hip_spring_returned_j_per_cycle": None,
    "elastic_bound_share": None,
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
- ``cost_of_transport_hip``, ``cost_of_transport_knee``, ``cost_of_transport_ankle``: the
  env's ``hip_positive_work``, ``knee_positive_work`` and ``ankle_positive_work`` at the
  end over the same weight and distance as ``cost_of_transport`` [-]: they add up to it
  (NaN where it is).
- ``<string>_stored_j_per_cycle`` and ``<string>_returned_j_per_cycle`` for ``achilles``,
  ``knee_spring`` and ``hip_spring``: the env's ``<string>_stored_work`` and
  ``<string>_returned_work`` at the end over the episode's completed cycles [J] (NaN
  without a cycle).
- ``elastic_bound_share``: an upper bound on the share of the actuators' positive work that
  ideal springs in parallel with the leg joints could save [-]: over each complete cycle
  (from one increment of ``cycle_count`` to the next; the partial cycles at the episode's
  ends are left out) and each joint, the smaller of the joint's positive and negative work
  (the env's ``hip_positive_work`` and ``hip_negative_work`` at the cycle's ends, and so
  on), summed over joints and cycles, over ``actuator_positive_work`` over the same cycles
  (0 when that is 0; NaN without a complete cycle).  A passive elastic element can return
  within a cycle at most the energy the joint absorbs in it, and it replaces only positive
  work, so per cycle and joint it saves at most min(W+, W-); the bound ignores timing (a
  real string must store energy before it returns it), so it is an upper bound.

A metric whose ``info`` value is missing is NaN.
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
