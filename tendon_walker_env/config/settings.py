"""The settings a run directory and an export record (:func:`settings_record`), and how a
recorded set compares with this version's (:func:`settings_differences`): a checkpoint's
residual is only meaningful on top of the nominal controller these settings build.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from tendon_walker_env.config.walk import (
    STRING_NAMES,
    ControllerConfig,
    GaitConfig,
    SensorConfig,
    WalkerConfig,
)

IMPLEMENTATION_FIELDS = {"controller": ("backend",)}
"""Settings that choose how, not what, is computed (the compiled and the Python controller
walk bit for bit alike): left out of :func:`settings_record`."""


def settings_record(
    walker: WalkerConfig, gait: GaitConfig, sensors: SensorConfig, controller: ControllerConfig
) -> dict[str, dict[str, Any]]:
    """The resolved walker, gait, sensor and controller settings, JSON-ready (tuples as
    lists), as a run directory and an export record them: a checkpoint's residual is only
    meaningful on top of the nominal controller these settings build."""
    record = {}
    for name, cfg in (
        ("walker", walker),
        ("gait", gait),
        ("sensors", sensors),
        ("controller", controller),
    ):
        values = dataclasses.asdict(cfg)
        for key in IMPLEMENTATION_FIELDS.get(name, ()):
            values.pop(key)
        record[name] = {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}
    return record


SETTINGS_ADDED = {
    **{("walker", f"{s}_stiffness_mg_per_l"): None for s in STRING_NAMES},
    **{("walker", f"{s}_slack_l"): None for s in STRING_NAMES},
    ("gait", "swing_foot_pitch_rad"): -0.1,
    ("gait", "speed_levels"): 4,
    ("controller", "delay_compensation"): False,
    ("sensors", "compensated_latency_s"): None,
    ("controller", "max_lean_rad"): 0.25,
    ("controller", "pre_push_accel_g"): 0.0,
    ("controller", "pre_push_lead_ts"): 0.07,
    ("controller", "pre_push_cop"): 1.0,
    ("controller", "brake_guard"): False,
    ("controller", "speed_max_froude"): None,
    ("sensors", "latency_jitter_ticks"): 0,
    ("controller", "capture_step"): False,
    ("controller", "capture_behind_l"): 0.25,
    ("controller", "capture_ahead_l"): 0.25,
}
"""(group, field) -> the value a record without the field stands for (a record written by a
version that did not record it walks with this value): such a record agrees with a current
value equal to this one."""


SETTINGS_RENAMED = {
    ("walker", "tendons"): "strings",
    ("walker", "tendon_stiffness_scale"): "string_stiffness_scale",
    ("controller", "joint_td"): "joint_damping_ts",
    ("controller", "trunk_td"): "trunk_damping_ts",
}
"""(group, old field) -> the field's current name: a record made under the old name agrees
with the current one when their values do."""


def _current_names(group: str, stored: dict[str, Any]) -> dict[str, Any]:
    return {SETTINGS_RENAMED.get((group, key), key): value for key, value in stored.items()}


def settings_differences(recorded: Any, current: dict[str, dict[str, Any]]) -> list[str]:
    """``"group.field: recorded R, this version C"`` for every setting of ``current``
    (:func:`settings_record`) that ``recorded`` lacks or holds with another value; empty
    when they agree.  A field ``recorded`` lacks that :data:`SETTINGS_ADDED` lists agrees
    when its current value is the one listed there; a field recorded under an old name
    (:data:`SETTINGS_RENAMED`) is compared under its current one."""
    differences = []
    recorded = recorded if isinstance(recorded, dict) else {}
    for group, values in current.items():
        stored = recorded.get(group)
        stored = _current_names(group, stored) if isinstance(stored, dict) else {}
        for key, value in values.items():
            if key not in stored:
                if (group, key) in SETTINGS_ADDED and SETTINGS_ADDED[group, key] == value:
                    continue  # a record without the field: the walk of the listed value
                differences.append(f"{group}.{key}: not recorded, this version {value!r}")
            elif stored[key] != value:
                differences.append(
                    f"{group}.{key}: recorded {stored[key]!r}, this version {value!r}"
                )
        differences.extend(
            f"{group}.{key}: recorded {stored[key]!r}, unknown to this version"
            for key in sorted(set(stored) - set(values))
        )
    return differences
