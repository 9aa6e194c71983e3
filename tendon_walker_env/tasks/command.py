"""The command of ``TendonWalker-v0``: the target-speed profile the task asks for, and the
one the nominal controller is commanded.

The task's profile is ``EnvConfig.task`` resolved for the walker (speeds left None follow
the mass by dynamic similarity); the controller is commanded that profile times
``nominal_speed_factor`` (``EnvConfig.commanded_gait``), and generates the target speed and
acceleration tick by tick (``sim.gait``).  The reward, the info and the metrics see the
task's target: the controller's command over the factor.

With ``command_profiles`` (the command envelope) each reset draws the episode's profile
(:meth:`Command.draw`); the ramps of the 'levels' and 'random' profiles draw their speeds
and accelerations again during the episode, as they always do.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from tendon_walker_env.config.env import EnvConfig
from tendon_walker_env.config.walk import ResolvedGait
from tendon_walker_env.sim.gait import RANDOM_ACCEL_MIN_FRACTION
from tendon_walker_env.sim.protocols import Controller


class Command:
    """The task's target speed and acceleration now, read from ``controller``."""

    def __init__(self, config: EnvConfig, leg_length_m: float, gravity_mps2: float) -> None:
        self.config = config
        self.leg_length_m, self.gravity_mps2 = leg_length_m, gravity_mps2
        self.factor = config.controller.nominal_speed_factor
        self.task_gait: ResolvedGait = config.gait_config().resolved(leg_length_m, gravity_mps2)
        """The task's target-speed profile, every speed resolved (what the reward tracks);
        with ``command_profiles``, the episode's drawn profile."""
        self.commanded_gait: ResolvedGait = config.commanded_gait(leg_length_m, gravity_mps2)
        """The profile the nominal controller is commanded, every speed resolved."""
        self.envelope: ResolvedGait = self.task_gait
        """The configured profile: with ``command_profiles``, the envelope the draws keep
        in (its speed bounds, its largest acceleration, its speed levels)."""
        profiles = config.task.command_profiles
        if "levels" in profiles and not self.envelope.speed_max_mps > self.envelope.speed_min_mps:
            raise ValueError(
                "command_profiles with 'levels' needs speed_max_mps > speed_min_mps; got "
                f"{self.envelope.speed_min_mps!r} and {self.envelope.speed_max_mps!r}"
            )

    def draw(self, rng: np.random.Generator) -> ResolvedGait | None:
        """Draw the next episode's command from ``rng`` (``command_profiles``); returns the
        profile to command the controller, or None (and draws nothing) without
        ``command_profiles``.

        The profile is uniform among ``command_profiles``; with the envelope's bounds
        [v_min, v_max] and largest acceleration a_max = ``|accel_mps2|``:

        - ``"steady"``: one speed uniform in [v_min, v_max], held (``"single"`` at zero
          acceleration);
        - ``"alternating"``: ramps between v_min and v_max at one magnitude uniform in
          [``RANDOM_ACCEL_MIN_FRACTION``, 1] x a_max, from a speed uniform in the bounds,
          the first ramp's sign drawn;
        - ``"random"``: the same with each ramp's magnitude drawn (the ``"random"``
          profile, at a_max);
        - ``"levels"``: ramps at drawn magnitudes between drawn levels (the ``"levels"``
          profile at a_max, ``speed_levels`` levels), from a level drawn.

        Everything else (steady cycles, holds) is the configured profile's.
        """
        profiles = self.config.task.command_profiles
        if not profiles:
            return None
        envelope = self.envelope
        low, high = envelope.speed_min_mps, envelope.speed_max_mps
        top = abs(envelope.accel_mps2)
        kind = profiles[int(rng.integers(len(profiles)))]
        sign = 1.0 if rng.random() < 0.5 else -1.0
        if kind == "steady":
            profile, speed, accel = "single", float(rng.uniform(low, high)), 0.0
        elif kind == "levels":
            levels = np.linspace(low, high, envelope.speed_levels)
            profile, accel = "levels", sign * top
            speed = float(levels[int(rng.integers(len(levels)))])
        else:
            speed = float(rng.uniform(low, high))
            magnitude = top
            if kind == "alternating":
                magnitude = top * float(rng.uniform(RANDOM_ACCEL_MIN_FRACTION, 1.0))
            profile, accel = kind, sign * magnitude
        task = dataclasses.replace(
            self.config.task,
            speed_mps=speed,
            speed_min_mps=low,
            speed_max_mps=high,
            accel_mps2=accel,
            speed_profile=profile,
            command_profiles=(),
        )
        episode = dataclasses.replace(self.config, task=task)
        self.task_gait = episode.gait_config().resolved(self.leg_length_m, self.gravity_mps2)
        self.commanded_gait = episode.commanded_gait(self.leg_length_m, self.gravity_mps2)
        return self.commanded_gait

    def target_speed_mps(self, controller: Controller) -> float:
        """The task's target speed now [m/s]: the controller's command over the factor."""
        return float(controller.target_speed_mps) / self.factor

    def target_accel_mps2(self, controller: Controller) -> float:
        """The task's target acceleration now [m/s^2]."""
        return float(controller.target_accel_mps2) / self.factor
