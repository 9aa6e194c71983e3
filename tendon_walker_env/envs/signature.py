"""The env's call signature as ``help()`` and ``inspect.signature`` show it:
``TendonWalkerEnv(config=None, *, render_mode=None, <every flat keyword>=<default>, ...,
<section>=None, ...)``, generated from ``config.EnvConfig``'s sections and the registered
reward terms, since the constructor itself takes ``**overrides``."""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any

from tendon_walker_env.config.env import SECTIONS, EnvConfig, keyword_fields
from tendon_walker_env.tasks.reward_terms import reward_terms


def keyword_signature() -> inspect.Signature:
    """The signature (see the module docstring); keywords in the sections' order."""
    kw = inspect.Parameter.KEYWORD_ONLY
    params = [
        inspect.Parameter(
            "config", inspect.Parameter.POSITIONAL_OR_KEYWORD, default=None, annotation=EnvConfig
        ),
        inspect.Parameter("render_mode", kw, default=None, annotation="str | None"),
    ]
    for keyword, (section, name) in keyword_fields().items():
        field = next(f for f in dataclasses.fields(SECTIONS[section]) if f.name == name)
        annotation: Any = field.type
        params.append(inspect.Parameter(keyword, kw, default=field.default, annotation=annotation))
    for term in reward_terms():
        params.append(
            inspect.Parameter(
                f"{term.name}_reward_weight", kw, default=term.weight, annotation=float
            )
        )
        params.append(
            inspect.Parameter(f"{term.name}_reward_scale", kw, default=term.scale, annotation=float)
        )
    for section, cls in SECTIONS.items():
        params.append(
            inspect.Parameter(section, kw, default=None, annotation=f"{cls.__name__} | None")
        )
    return inspect.Signature(params, return_annotation=None)
