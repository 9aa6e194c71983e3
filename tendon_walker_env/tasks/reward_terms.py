"""The reward's terms: one function per term, in one registry.

A term is a :class:`RewardTerm`: a name, a function of the step's
:class:`RewardInputs`, its weight and its scale (the value it gets when neither is given),
the scale's unit and a sentence saying what the scale means.  Each term's value lies in
[0, weight], so that every step the walker stays up is worth more than ending the episode;
the env sums the registered terms in registration order (:func:`reward_terms`), puts
each in ``info["reward_<name>"]``, and takes its weight and scale from the env keywords
``<name>_reward_weight`` and ``<name>_reward_scale`` (``EnvConfig.reward``).

A new term is one call, from any file imported before the env is made::

    from tendon_walker_env.tasks.reward_terms import RewardTerm, register_reward_term

    register_reward_term(RewardTerm(
        "upright", lambda x, weight, scale: weight * math.exp(-(x.trunk_pitch_rad / scale) ** 2),
        weight=0.5, scale=0.1, scale_unit="rad", doc="trunk pitch at which ... [rad]"))

The built-in terms (the env's docstring, "Rewards", is their spec) are registered below.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from tendon_walker_env.config.env import REWARD_TERM_DEFAULTS, REWARD_WEIGHT_MAX


@dataclass(slots=True)
class RewardInputs:
    """What one env step measured, for the terms (``tasks.reward.WalkReward`` fills it; a
    new one every step, read-only for the terms; not frozen, because a frozen dataclass
    costs a microsecond more to build on every env step).

    Attributes:
        tracking_rms_rad: RMS of the controller's joint tracking error at the end of the
            step [rad].
        speed_error_ratio: the windowed speed error over the speed tolerance sigma [-].
        gate: the efficiency gate exp(-speed_error_ratio^2) [-].
        cost_of_transport: the step's cost of transport over the averaged distance [-].
        recovery: min(RR, RR_C) of the last completed cycle, clipped to [0, 1] (0 before
            the first) [-].
        recovery_gate: the gate of that cycle's mean speed error [-].
        trunk_pitch_rad: the trunk's true pitch after the step [rad].
        forward_speed_mps: the root's displacement over the step divided by its duration [m/s].
        target_speed_mps: the task's target speed [m/s].
    """

    tracking_rms_rad: float
    speed_error_ratio: float
    gate: float
    cost_of_transport: float
    recovery: float
    recovery_gate: float
    trunk_pitch_rad: float
    forward_speed_mps: float
    target_speed_mps: float


TermFunction = Callable[[RewardInputs, float, float], float]
"""``value(inputs, weight, scale)``: the term's reward this step, in [0, weight]."""


@dataclass(frozen=True)
class RewardTerm:
    """One reward term (see the module docstring).

    Attributes:
        name: Its key: ``info["reward_<name>"]``, keywords ``<name>_reward_weight`` and
            ``<name>_reward_scale``; lowercase letters, digits and ``_``.
        value: ``value(inputs, weight, scale)``, the reward this step in [0, weight].
        weight: Default weight [-], in [0, 1000].
        scale: Default scale, > 0, in ``scale_unit``.
        scale_unit: The scale's unit (``"-"`` for none).
        doc: What the scale means, for the env's argument table.
    """

    name: str
    value: TermFunction
    weight: float
    scale: float
    scale_unit: str
    doc: str

    def __post_init__(self) -> None:
        if not self.name.isidentifier() or self.name != self.name.lower():
            raise ValueError(f"reward term name {self.name!r}: lowercase letters, digits, _")
        if not 0.0 <= self.weight <= REWARD_WEIGHT_MAX:
            raise ValueError(f"reward term {self.name}: weight {self.weight} not in [0, 1000]")
        if not (math.isfinite(self.scale) and self.scale > 0.0):
            raise ValueError(f"reward term {self.name}: scale {self.scale} is not > 0")


_TERMS: dict[str, RewardTerm] = {}


def register_reward_term(term: RewardTerm) -> RewardTerm:
    """Add ``term`` to the registry, after the terms registered before it; ``ValueError``
    if its name is taken.  Envs made afterwards have it."""
    if term.name in _TERMS:
        raise ValueError(f"a reward term named {term.name!r} is registered already")
    _TERMS[term.name] = term
    REWARD_TERM_DEFAULTS[term.name] = (term.weight, term.scale)
    return term


def unregister_reward_term(name: str) -> None:
    """Remove a term registered by :func:`register_reward_term` (tests, notebooks)."""
    if name in BUILTIN_TERMS:
        raise ValueError(f"{name!r} is a built-in reward term; set its weight to 0 instead")
    _TERMS.pop(name)
    REWARD_TERM_DEFAULTS.pop(name, None)


def reward_terms() -> tuple[RewardTerm, ...]:
    """Every registered term, in the order the reward sums them."""
    return tuple(_TERMS.values())


def reward_term(name: str) -> RewardTerm:
    """The term named ``name``; ``ValueError`` listing the registered ones."""
    if name not in _TERMS:
        raise ValueError(
            f"unknown reward term {name!r}; registered: {', '.join(_TERMS)} "
            "(tasks.reward_terms.register_reward_term adds one)"
        )
    return _TERMS[name]


def term_table() -> list[dict[str, object]]:
    """name, default weight, default scale and doc of every term, for the keyword table."""
    return [
        {"name": t.name, "weight": t.weight, "scale": t.scale, "doc": f"{t.doc} [{t.scale_unit}]"}
        for t in _TERMS.values()
    ]


# --------------------------------------------------------------------------- built-in terms
def tracking(x: RewardInputs, weight: float, scale: float) -> float:
    """weight exp(-(rms(q_ref - q) / scale)^2)."""
    return weight * math.exp(-((x.tracking_rms_rad / scale) ** 2))


def speed(x: RewardInputs, weight: float, scale: float) -> float:
    """weight / (1 + (e / sigma)^2); sigma (this term's scale) is applied by the reward."""
    error = x.speed_error_ratio
    return weight / (1.0 + error * error)


def cost_of_transport(x: RewardInputs, weight: float, scale: float) -> float:
    """weight g exp(-c / scale)."""
    return weight * x.gate * math.exp(-x.cost_of_transport / scale)


def recovery(x: RewardInputs, weight: float, scale: float) -> float:
    """weight g_cycle clip(min(RR, RR_C), 0, 1)."""
    return weight * x.recovery_gate * x.recovery


def alive(x: RewardInputs, weight: float, scale: float) -> float:
    """weight, every step the walker stands."""
    return weight


SPEED_TERM = "speed"
"""The term whose scale is the task's speed tolerance sigma [sqrt(g L)], which also sets the
efficiency gate of the other terms."""

BUILTIN_TERMS = ("tracking", SPEED_TERM, "cost_of_transport", "recovery", "alive")
"""The built-in terms, in the order they are summed."""

for _term in (
    RewardTerm(
        "tracking",
        tracking,
        1.0,
        0.1,
        "rad",
        "joint tracking error at which the tracking term falls to 1/e of its weight",
    ),
    RewardTerm(
        SPEED_TERM,
        speed,
        1.0,
        0.1,
        "sqrt(g L)",
        "windowed speed error at which the speed term falls to half its weight and the "
        "efficiency gate to 1/e",
    ),
    RewardTerm(
        "cost_of_transport",
        cost_of_transport,
        1.0,
        1.0,
        "-",
        "cost of transport at which its term falls to 1/e of its gated weight",
    ),
    RewardTerm(
        "recovery",
        recovery,
        1.0,
        1.0,
        "-",
        "unused: the recovery ratio is its own scale",
    ),
    RewardTerm("alive", alive, 1.0, 1.0, "-", "unused: the alive reward is its weight"),
):
    register_reward_term(_term)
