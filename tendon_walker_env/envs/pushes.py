"""Random pushes on the trunk during training: the env keyword ``push_impulse``.

Like ``legged_gym``'s pushes, a disturbance the policy learns to recover from: at every env
step without a push running, a push starts with probability ``dt / PUSH_INTERVAL_S`` (on
average one every :data:`PUSH_INTERVAL_S` seconds); it is a horizontal force on the trunk,
forward or backward with equal odds, held for :data:`PUSH_DURATION_S` (whole env steps, at
least one), whose impulse is uniform in [0, ``push_impulse``] in units of m sqrt(g L) (the
walker's momentum scale: 80 N s at 30 kg).  The draws come from a generator of their own,
seeded from the env's ``np_random`` at each reset, so the env's other streams (sensor
noise, the speed profile, the start state, domain randomisation) are those of the same
seed without pushes.  ``eval/robustness.py`` pushes on a fixed schedule instead
(``evaluation.robustness.Pushes``), with the same duration.
"""

from __future__ import annotations

import mujoco
import numpy as np

PUSH_DURATION_S = 0.02
"""Duration of one push [s] (rounded to whole env steps, at least one)."""
PUSH_INTERVAL_S = 4.0
"""Mean time between the starts of pushes [s]."""


class RandomPushes:
    """The push schedule of one env (see the module docstring).

    Args:
        data: The env's MuJoCo data (the force goes to ``xfrc_applied``).
        trunk_body: The trunk's body id.
        max_impulse: Largest impulse [m sqrt(g L)], > 0.
        unit_ns: m sqrt(g L) of the walker [N s].
        dt_s: Simulated time per env step [s].
    """

    def __init__(
        self,
        data: mujoco.MjData,
        trunk_body: int,
        max_impulse: float,
        unit_ns: float,
        dt_s: float,
    ) -> None:
        self._force = data.xfrc_applied[trunk_body]  # a view: (force xyz, torque xyz)
        self.steps_per_push = max(1, round(PUSH_DURATION_S / dt_s))
        self.duration_s = self.steps_per_push * dt_s
        self.max_impulse_ns = float(max_impulse) * float(unit_ns)
        self.start_probability = min(1.0, dt_s / PUSH_INTERVAL_S)
        self._rng = np.random.default_rng(0)
        self._steps_left = 0
        self._force_n = 0.0

    def reset(self, seeds: np.random.Generator) -> None:
        """A new episode: the generator reseeded from one draw of ``seeds``, and whether a
        push starts with the first step drawn."""
        self._rng = np.random.default_rng(int(seeds.integers(2**63)))
        self._steps_left = 0
        self._force_n = 0.0
        self._force[0] = 0.0
        self._draw()

    def _draw(self) -> None:
        if self._steps_left == 0 and self._rng.random() < self.start_probability:
            impulse_ns = self._rng.uniform(0.0, self.max_impulse_ns)
            sign = 1.0 if self._rng.random() < 0.5 else -1.0
            self._force_n = sign * impulse_ns / self.duration_s
            self._steps_left = self.steps_per_push

    @property
    def force_n(self) -> float:
        """The horizontal force on the trunk during the next step [N] (0: no push)."""
        return self._force_n if self._steps_left > 0 else 0.0

    def apply(self) -> None:
        """Put the next step's force on the trunk."""
        self._force[0] = self.force_n

    def clear(self) -> None:
        """Take the force off (after the step, or when it raised)."""
        self._force[0] = 0.0

    def advance(self) -> None:
        """A step ran: one step of the running push is done; draw whether one starts next."""
        if self._steps_left > 0:
            self._steps_left -= 1
        self._draw()
