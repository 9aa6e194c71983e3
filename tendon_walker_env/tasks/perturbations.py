"""One registry of perturbations: everything that makes an episode's robot or its
disturbances differ from the model the controller was tuned on.

A perturbation *family* is a :class:`Perturbation`: a name, what a magnitude means, the
magnitudes the robustness evaluation sweeps (empty for a family only training uses), the
magnitudes allowed, and either

- ``bind``: a function ``bind(target, magnitude) -> Active`` that returns the family's
  hooks for one env (:class:`Active`: what it does at reset and around each step), or
- ``keywords``: a function ``keywords(magnitude) -> dict`` of env keywords (a family that
  is an env setting, such as the sensing latency).

The env applies, in this order, the families its keywords name: ``domain_randomization``
(when > 0), ``random_pushes`` (``push_impulse_msqrtgl`` > 0) and each (name, magnitude) of
``perturbations``.  Every family is one call of :func:`register_perturbation`, from any file
imported before the env is made; the built-in ones are in :mod:`.families`.

At each reset the env (1) restores every model field of :data:`MODEL_FIELDS` to its
nominal value, (2) calls each family's :meth:`Active.randomize` with the env's
``np_random`` (before the initial state is drawn), (3) builds the initial state and
observation, (4) calls each family's :meth:`Active.start` (after which the model is what
the episode walks on).  Around every env step it puts the sum of the families'
:meth:`Active.force_n` on the trunk (horizontal, through ``xfrc_applied``), takes it off
after the step, and calls :meth:`Active.advance`.  The controller's configs are never
touched: the plant differs, the controller's model does not.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

MODEL_FIELDS = (
    "geom_friction",
    "tendon_stiffness",
    "body_mass",
    "body_inertia",
    "actuator_gear",
    "dof_damping",
)
"""The ``mujoco.MjModel`` arrays a family may change (and ``opt.gravity``): restored to
their nominal values at every reset, before any family acts."""


@dataclass
class Target:
    """What a family acts on, in one env (the env fills it once).

    Attributes:
        model, data: The env's ``mujoco.MjModel`` and ``mujoco.MjData``.
        nominal: Each of :data:`MODEL_FIELDS` and ``"gravity"`` as the model was built.
        trunk_body: Body id of the trunk.
        string_ids: Tendon ids of the elastic strings.
        leg_dofs: Dof addresses of the six leg joints.
        mass_kg, gravity_mps2, leg_length_m: The walker's (the units m sqrt(g L) and
            sqrt(L/g) come from them).
        dt_s: Simulated time per env step [s].
        episode_steps: The episode length the env is run for [env steps].
    """

    model: Any
    data: Any
    nominal: Mapping[str, np.ndarray]
    trunk_body: int
    string_ids: np.ndarray
    leg_dofs: np.ndarray
    mass_kg: float
    gravity_mps2: float
    leg_length_m: float
    dt_s: float
    episode_steps: int

    @property
    def momentum_unit_ns(self) -> float:
        """m sqrt(g L) [N s]: the unit of a push."""
        return self.mass_kg * math.sqrt(self.gravity_mps2 * self.leg_length_m)

    @property
    def time_unit_s(self) -> float:
        """sqrt(L/g) [s]."""
        return math.sqrt(self.leg_length_m / self.gravity_mps2)


class Active:
    """A family bound to one env at one magnitude: no-op hooks to override."""

    weight_factor: float = 1.0
    """The perturbed walker's weight over the nominal one (a payload adds weight): the
    cost of transport of the actual robot is the env's divided by this."""

    def randomize(self, np_random: np.random.Generator) -> None:
        """At reset, before the initial state is drawn (draws come from ``np_random``)."""

    def start(self, np_random: np.random.Generator, seed: int | None) -> None:
        """At reset, after the initial state; ``seed`` is the reset's seed (None: none)."""

    def force_n(self) -> float:
        """The horizontal force on the trunk during the next env step [N]."""
        return 0.0

    def advance(self) -> None:
        """After each env step."""


@dataclass(frozen=True)
class Perturbation:
    """One family (see the module docstring).

    Attributes:
        name: Its key (``perturbations=...``, ``--families``).
        label: Panel title and table name.
        unit: What a magnitude means.
        magnitudes: The robustness sweep, ascending and distinct, with ``unperturbed``
            among them; empty: not swept.
        unperturbed: The magnitude that changes nothing.
        limits: (low, high), the magnitudes it accepts.
        bind: ``bind(target, magnitude) -> Active`` (a family acting on the env), or None.
        keywords: ``keywords(magnitude) -> env keywords`` (a family that is an env
            setting), or None.
    """

    name: str
    label: str
    unit: str
    magnitudes: tuple[float, ...]
    unperturbed: float
    limits: tuple[float, float]
    bind: Callable[[Target, float], Active] | None = None
    keywords: Callable[[float], dict[str, Any]] | None = field(default=None)

    def __post_init__(self) -> None:
        if (self.bind is None) == (self.keywords is None):
            raise ValueError(f"{self.name}: give exactly one of bind and keywords")
        if self.magnitudes:
            if self.unperturbed not in self.magnitudes:
                raise ValueError(f"{self.name}: the magnitudes must include {self.unperturbed}")
            if list(self.magnitudes) != sorted(set(self.magnitudes)):
                raise ValueError(f"{self.name}: magnitudes must be distinct and ascending")
        low, high = self.limits
        if not low <= self.unperturbed <= high:
            raise ValueError(f"{self.name}: the unperturbed value is outside its limits")

    def check(self, magnitude: float) -> float:
        """``magnitude`` as a float; ``ValueError`` naming the family unless it is finite
        and within :attr:`limits`."""
        value = float(magnitude)
        if not math.isfinite(value):
            raise ValueError(f"{self.name}: magnitude {magnitude} is not finite")
        low, high = self.limits
        if not low <= value <= high:
            raise ValueError(f"{self.name}: magnitude {value:g} is outside [{low:g}, {high:g}]")
        return value


_FAMILIES: dict[str, Perturbation] = {}


def register_perturbation(family: Perturbation) -> Perturbation:
    """Add ``family`` after those registered before it; ``ValueError`` if the name is
    taken.  Envs made (and robustness sweeps started) afterwards have it."""
    if family.name in _FAMILIES:
        raise ValueError(f"a perturbation named {family.name!r} is registered already")
    _FAMILIES[family.name] = family
    return family


def unregister_perturbation(name: str) -> None:
    """Remove a family registered by :func:`register_perturbation` (tests, notebooks)."""
    _FAMILIES.pop(name)


def perturbations() -> dict[str, Perturbation]:
    """Every registered family by name, in registration order."""
    return dict(_FAMILIES)


def perturbation(name: str) -> Perturbation:
    """The family named ``name``; ``ValueError`` listing the registered ones."""
    if name not in _FAMILIES:
        raise ValueError(
            f"unknown perturbation {name!r}; expected one of {', '.join(_FAMILIES)} "
            "(tasks.perturbations.register_perturbation adds one)"
        )
    return _FAMILIES[name]


def swept() -> dict[str, Perturbation]:
    """The families the robustness evaluation sweeps (those with magnitudes)."""
    return {name: f for name, f in _FAMILIES.items() if f.magnitudes}


# --------------------------------------------------------------------------- shared parts
PUSH_DURATION_S = 0.02
"""Duration of one push [s] (rounded to whole env steps, at least one)."""


class TrunkPushes(Active):
    """Horizontal pushes on the trunk, each an impulse held as a constant force over
    :data:`PUSH_DURATION_S` (whole env steps, at least one).  When each push starts, its
    sign and its impulse come from :meth:`schedule` (overridden by each push family): at
    every env step without a push running, it returns (sign, impulse [N s]) to start one,
    or None."""

    def __init__(self, target: Target) -> None:
        self.steps_per_push = max(1, round(PUSH_DURATION_S / target.dt_s))
        self.duration_s = self.steps_per_push * target.dt_s
        self._steps_left = 0
        self._force_n = 0.0
        self.step = 0
        """Env steps since the reset."""

    def schedule(self) -> tuple[float, float] | None:
        """(sign, impulse [N s]) of a push that starts with the next step, or None."""
        return None

    def _next(self) -> None:
        if self._steps_left == 0:
            push = self.schedule()
            if push is not None:
                sign, impulse_ns = push
                self._force_n = sign * impulse_ns / self.duration_s
                self._steps_left = self.steps_per_push

    def start(self, np_random: np.random.Generator, seed: int | None) -> None:
        self._steps_left, self._force_n, self.step = 0, 0.0, 0
        self._next()

    def force_n(self) -> float:
        return self._force_n if self._steps_left > 0 else 0.0

    def advance(self) -> None:
        self.step += 1
        if self._steps_left > 0:
            self._steps_left -= 1
        self._next()


class ModelScaling(Active):
    """A family that changes the MuJoCo model once per episode, in :meth:`apply` (after
    the initial state is drawn on the nominal model)."""

    def __init__(self, target: Target, magnitude: float) -> None:
        self.target, self.magnitude = target, magnitude

    def apply(self, model: Any, x: float) -> None:
        """Change ``model`` for magnitude ``x`` (its fields hold their nominal values, or
        the domain randomisation's)."""
        raise NotImplementedError

    def start(self, np_random: np.random.Generator, seed: int | None) -> None:
        self.apply(self.target.model, self.magnitude)
