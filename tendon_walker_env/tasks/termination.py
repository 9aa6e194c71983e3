"""When an episode of ``TendonWalker-v0`` ends early (the env's docstring, "Episode End").

A step *falls* when the simulation diverged, or when the hip joints are below
``healthy_height_fraction`` leg lengths or the trunk pitch is outside
``healthy_pitch_range_rad`` after it (``sim.simulation.Simulation.healthy``, the geometric
test on the true state).  A fall terminates the episode when ``terminate_when_unhealthy``;
a divergence always does.  Truncation (the episode length) is Gymnasium's ``TimeLimit``.
"""

from __future__ import annotations

from tendon_walker_env.config.env import TerminationConfig
from tendon_walker_env.sim.simulation import Simulation, StepResult


class Termination:
    """The termination rule of one env (see the module docstring)."""

    def __init__(self, config: TerminationConfig, simulation: Simulation) -> None:
        self.config = config
        self._simulation = simulation
        self._thresholds = (config.healthy_height_fraction, config.healthy_pitch_range_rad)

    def healthy(self, result: StepResult) -> bool:
        """Whether the walker stands after ``result`` (False when it diverged)."""
        return self._simulation.healthy(result, *self._thresholds)

    def terminated(self, result: StepResult, healthy: bool) -> bool:
        """Whether the episode ends with this step: a divergence, or a fall when the config
        ends episodes at falls."""
        return bool(result.diverged) or (self.config.terminate_when_unhealthy and not healthy)
