"""The command of ``TendonWalker-v0``: the target-speed profile the task asks for, and the
one the nominal controller is commanded.

The task's profile is ``EnvConfig.task`` resolved for the walker (speeds left None follow
the mass by dynamic similarity); the controller is commanded that profile times
``nominal_speed_factor`` (``EnvConfig.commanded_gait``), and generates the target speed and
acceleration tick by tick (``sim.gait``).  The reward, the info and the metrics see the
task's target: the controller's command over the factor.
"""

from __future__ import annotations

from tendon_walker_env.config.env import EnvConfig
from tendon_walker_env.config.walk import ResolvedGait
from tendon_walker_env.sim.protocols import Controller


class Command:
    """The task's target speed and acceleration now, read from ``controller``."""

    def __init__(self, config: EnvConfig, leg_length_m: float, gravity_mps2: float) -> None:
        self.factor = config.controller.nominal_speed_factor
        self.task_gait: ResolvedGait = config.gait_config().resolved(leg_length_m, gravity_mps2)
        """The task's target-speed profile, every speed resolved (what the reward tracks)."""
        self.commanded_gait: ResolvedGait = config.commanded_gait(leg_length_m, gravity_mps2)
        """The profile the nominal controller is commanded, every speed resolved."""

    def target_speed_mps(self, controller: Controller) -> float:
        """The task's target speed now [m/s]: the controller's command over the factor."""
        return float(controller.target_speed_mps) / self.factor

    def target_accel_mps2(self, controller: Controller) -> float:
        """The task's target acceleration now [m/s^2]."""
        return float(controller.target_accel_mps2) / self.factor
