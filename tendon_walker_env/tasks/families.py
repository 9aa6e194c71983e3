"""The built-in perturbation families (registered on import, in this order).

Training (not swept by the robustness evaluation):

- ``domain_randomization`` (magnitude f, the env keyword of that name): each reset scales
  the floor friction, the strings' stiffness and the trunk's mass by factors uniform in
  [1-f, 1+f], drawn from the env's ``np_random`` before the initial state;
- ``random_pushes`` (magnitude p [m sqrt(g L)], the env keyword ``push_impulse_msqrtgl``):
  like legged_gym's pushes, a disturbance to recover from.  At every env step without a
  push running one starts with probability dt / :data:`PUSH_INTERVAL_S`, forward or
  backward with equal odds, its impulse uniform in [0, p].  The draws come from a generator
  of their own, seeded from one draw of the env's ``np_random`` at each reset, so the env's
  other streams are those of the same seed without pushes.

Robustness (each swept over its magnitudes, the unperturbed one included):

- model families, applied after every reset on top of the nominal model: ``payload``
  (trunk body mass and inertia x: a payload spread like the trunk), ``string_stiffness``
  (the strings' ``tendon_stiffness`` x), ``motor_strength`` (every ``actuator_gear`` x:
  torque and force per command), ``joint_damping`` (``dof_damping`` of the leg joints, plus
  this many m g L / sqrt(g/L): the torque at the walker's natural rate sqrt(g/L) in units
  of m g L), ``floor_friction`` (sliding ``geom_friction`` x), ``slope`` (the floor tilted
  by rotating ``opt.gravity`` about the lateral axis [deg]; positive is uphill);
- env-setting families: ``latency`` (``sensor_latency_s`` [s]; the sensors round it to
  whole 2 ms ticks at 30 kg, so the sweep uses multiples of 2 ms; the unperturbed value is
  the default, one tick), ``latency_jitter`` (:data:`JITTER_LATENCY_S` of latency, each
  reading that many ticks earlier or later, ``sensor_latency_jitter_ticks``; the unperturbed
  walk is the default latency without jitter) and ``sensor_noise`` (``sensor_noise_scale``);
- ``pushes``: :data:`PUSHES_PER_EPISODE` horizontal pushes on the trunk per episode, each an
  impulse of the magnitude [m sqrt(g L)] forward or backward; start times and signs drawn
  from the reset seed mixed with :data:`PUSH_STREAM`, one push in each third of
  [1 s, end - 1 s] of the episode; ``pushes_forward`` and ``pushes_backward``: the same
  pushes at the same times, every one forward or every one backward.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from tendon_walker_env.tasks.perturbations import (
    Active,
    ModelScaling,
    Perturbation,
    Target,
    TrunkPushes,
    register_perturbation,
)

PUSH_INTERVAL_S = 4.0
"""Mean time between the starts of random pushes [s]."""
PUSHES_PER_EPISODE = 3
PUSH_MARGIN_S = 1.0
"""No scheduled push in the first or last second of an episode."""
PUSH_STREAM = 24_601
"""Mixed into the reset seed for the scheduled push times (the env's streams stay untouched)."""
PUSH_IMPULSES = (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6)
"""The robustness sweep of the three push families [m sqrt(g L)]."""
JITTER_LATENCY_S = 0.01
"""The latency the ``latency_jitter`` family varies around [s] (the robot policy's)."""


# --------------------------------------------------------------------------- training
class DomainRandomization(Active):
    """Friction, string stiffness and trunk mass scaled at each reset (module docstring)."""

    def __init__(self, target: Target, fraction: float) -> None:
        self.target, self.fraction = target, fraction

    def randomize(self, np_random: np.random.Generator) -> None:
        t, f = self.target, self.fraction
        factors = np_random.uniform(1.0 - f, 1.0 + f, size=3)
        m, nominal = t.model, t.nominal
        m.geom_friction[:, 0] = nominal["geom_friction"][:, 0] * factors[0]
        m.tendon_stiffness[t.string_ids] = nominal["tendon_stiffness"][t.string_ids] * factors[1]
        m.body_mass[t.trunk_body] = nominal["body_mass"][t.trunk_body] * factors[2]


class RandomPushes(TrunkPushes):
    """Pushes at random times (module docstring)."""

    def __init__(self, target: Target, max_impulse: float) -> None:
        super().__init__(target)
        self.max_impulse_ns = float(max_impulse) * target.momentum_unit_ns
        self.start_probability = min(1.0, target.dt_s / PUSH_INTERVAL_S)
        self._rng = np.random.default_rng(0)

    def start(self, np_random: np.random.Generator, seed: int | None) -> None:
        self._rng = np.random.default_rng(int(np_random.integers(2**63)))
        super().start(np_random, seed)

    def schedule(self) -> tuple[float, float] | None:
        if self._rng.random() < self.start_probability:
            impulse_ns = self._rng.uniform(0.0, self.max_impulse_ns)
            return (1.0 if self._rng.random() < 0.5 else -1.0), impulse_ns
        return None


# --------------------------------------------------------------------------- robustness
class ScheduledPushes(TrunkPushes):
    """:data:`PUSHES_PER_EPISODE` pushes at times drawn from the reset seed (module
    docstring); ``plan`` holds the episode's (first step, sign) pairs."""

    def __init__(self, target: Target, impulse: float) -> None:
        super().__init__(target)
        self.target = target
        self.impulse_ns = float(impulse) * target.momentum_unit_ns
        self._rng = np.random.default_rng(PUSH_STREAM)
        self.plan: list[tuple[int, float]] = []

    def start(self, np_random: np.random.Generator, seed: int | None) -> None:
        if seed is not None:
            self._rng = np.random.default_rng([int(seed), PUSH_STREAM])
        dt, horizon = self.target.dt_s, self.target.episode_steps
        margin = round(PUSH_MARGIN_S / dt)
        low, high = margin, max(margin + 1, horizon - margin - self.steps_per_push)
        edges = np.linspace(low, high, PUSHES_PER_EPISODE + 1)
        self.plan = [
            (
                int(self._rng.integers(int(a), max(int(a) + 1, int(b)))),
                float(self._rng.choice([-1, 1])),
            )
            for a, b in itertools.pairwise(edges)
        ]
        super().start(np_random, seed)

    def schedule(self) -> tuple[float, float] | None:
        for first, sign in self.plan:
            if first == self.step:
                return sign, self.impulse_ns
        return None


class ForwardPushes(ScheduledPushes):
    """:class:`ScheduledPushes` at the same times, every one forward (+x)."""

    direction = 1.0

    def start(self, np_random: np.random.Generator, seed: int | None) -> None:
        super().start(np_random, seed)
        self.plan = [(first, self.direction) for first, _ in self.plan]


class BackwardPushes(ForwardPushes):
    """:class:`ScheduledPushes` at the same times, every one backward (-x)."""

    direction = -1.0


class Payload(ModelScaling):
    def __init__(self, target: Target, magnitude: float) -> None:
        super().__init__(target, magnitude)
        added = (magnitude - 1.0) * float(target.nominal["body_mass"][target.trunk_body])
        self.weight_factor = (target.mass_kg + added) / target.mass_kg

    def apply(self, model: Any, x: float) -> None:
        model.body_mass[self.target.trunk_body] *= x
        model.body_inertia[self.target.trunk_body] *= x


class StringStiffness(ModelScaling):
    def apply(self, model: Any, x: float) -> None:
        model.tendon_stiffness[self.target.string_ids] *= x


class MotorStrength(ModelScaling):
    def apply(self, model: Any, x: float) -> None:
        model.actuator_gear[:] *= x


class JointDamping(ModelScaling):
    def apply(self, model: Any, x: float) -> None:
        t = self.target
        unit = t.mass_kg * t.gravity_mps2 * t.leg_length_m * t.time_unit_s
        model.dof_damping[t.leg_dofs] += x * unit


class FloorFriction(ModelScaling):
    def apply(self, model: Any, x: float) -> None:
        model.geom_friction[:, 0] *= x


class Slope(ModelScaling):
    def apply(self, model: Any, x: float) -> None:
        g = float(np.linalg.norm(self.target.nominal["gravity"]))
        angle = math.radians(x)
        model.opt.gravity[:] = (-g * math.sin(angle), 0.0, -g * math.cos(angle))


def _jitter_keywords(ticks: float) -> dict[str, Any]:
    """The ``latency_jitter`` family's env keywords at ``ticks`` (a whole number)."""
    if ticks != round(ticks):
        raise ValueError(f"latency_jitter={ticks!r} is not allowed; expected whole ticks, 0 to 3")
    return {"sensor_latency_s": JITTER_LATENCY_S, "sensor_latency_jitter_ticks": round(ticks)}


for _family in (
    Perturbation(
        "domain_randomization",
        "domain randomisation",
        "fraction f: friction, string stiffness, trunk mass x U[1-f, 1+f]",
        (),
        0.0,
        (0.0, 0.5),
        bind=DomainRandomization,
    ),
    Perturbation(
        "random_pushes",
        "random trunk pushes",
        "largest impulse [m sqrt(g L)]",
        (),
        0.0,
        (0.0, 1.0),
        bind=RandomPushes,
    ),
    Perturbation(
        "payload",
        "trunk payload",
        "x trunk mass",
        (0.5, 0.7, 1.0, 1.15, 1.3, 1.45, 1.6, 2.0, 2.5),
        1.0,
        (0.05, 20.0),
        bind=Payload,
    ),
    Perturbation(
        "string_stiffness",
        "string stiffness",
        "x string stiffness",
        (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0),
        1.0,
        (0.0, 20.0),
        bind=StringStiffness,
    ),
    Perturbation(
        "motor_strength",
        "motor strength",
        "x actuator gear",
        (0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0),
        1.0,
        (0.0, 5.0),
        bind=MotorStrength,
    ),
    Perturbation(
        "joint_damping",
        "joint damping",
        "+ m g L / sqrt(g/L) per leg joint",
        (0.0, 0.01, 0.02, 0.05, 0.075, 0.1, 0.2),
        0.0,
        (0.0, 10.0),
        bind=JointDamping,
    ),
    Perturbation(
        "floor_friction",
        "floor friction",
        "x sliding friction",
        (0.2, 0.3, 0.4, 0.5, 0.7, 0.85, 1.0),
        1.0,
        (0.0, 10.0),
        bind=FloorFriction,
    ),
    Perturbation(
        "latency",
        "sensing latency",
        "sensor_latency_s [s]",
        (0.0, 0.002, 0.004, 0.006, 0.008, 0.010, 0.015, 0.02),
        0.002,
        (0.0, 0.05),
        keywords=lambda x: {"sensor_latency_s": float(x)},
    ),
    Perturbation(
        "latency_jitter",
        f"latency jitter at {JITTER_LATENCY_S * 1000:g} ms",
        "+- ticks per reading",
        (0, 1, 2),
        0,
        (0, 3),
        keywords=lambda x: _jitter_keywords(x),
    ),
    Perturbation(
        "sensor_noise",
        "sensor noise",
        "sensor_noise_scale",
        (1.0, 2.0, 3.0, 5.0, 8.0, 10.0),
        1.0,
        (0.0, 10.0),
        keywords=lambda x: {"sensor_noise_scale": float(x)},
    ),
    Perturbation(
        "pushes",
        f"trunk pushes ({PUSHES_PER_EPISODE} per episode)",
        "impulse [m sqrt(g L)]",
        PUSH_IMPULSES,
        0.0,
        (0.0, 10.0),
        bind=ScheduledPushes,
    ),
    Perturbation(
        "pushes_forward",
        f"forward trunk pushes ({PUSHES_PER_EPISODE} per episode)",
        "impulse [m sqrt(g L)]",
        PUSH_IMPULSES,
        0.0,
        (0.0, 10.0),
        bind=ForwardPushes,
    ),
    Perturbation(
        "pushes_backward",
        f"backward trunk pushes ({PUSHES_PER_EPISODE} per episode)",
        "impulse [m sqrt(g L)]",
        PUSH_IMPULSES,
        0.0,
        (0.0, 10.0),
        bind=BackwardPushes,
    ),
    Perturbation(
        "slope",
        "floor slope",
        "slope [deg], + uphill",
        (-8.0, -6.0, -4.0, -2.0, 0.0, 2.0, 4.0, 6.0),
        0.0,
        (-30.0, 30.0),
        bind=Slope,
    ),
):
    register_perturbation(_family)
