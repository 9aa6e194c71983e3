"""Frozen, typed configuration, the one source of every default: the walker and its
controller (:mod:`.walk`), the env's keywords (:mod:`.env`), the settings a run records
(:mod:`.settings`), a training's (:mod:`.train`), the hyperparameter files it comes from
(:mod:`.hyperparameters`), the metrics a policy is judged by (:mod:`.goals`) and the typed loading
of YAML values (:mod:`.typed`).  The names below are the public ones.
"""

from tendon_walker_env.config.env import RENDER_MODES, EnvConfig, env_arguments_table
from tendon_walker_env.config.settings import (
    IMPLEMENTATION_FIELDS,
    SETTINGS_ADDED,
    settings_differences,
    settings_record,
)
from tendon_walker_env.config.walk import (
    ACCEL_RANGE_MPS2,
    ACTUATIONS,
    CONTROLLER_BACKENDS,
    HEALTHY_HEIGHT_FRACTION,
    HEALTHY_PITCH_RANGE_RAD,
    MASS_RANGE_KG,
    PRE_PUSH_OFF_GAINS,
    PRE_PUSH_OFF_GAIT,
    PROFILE_FIELDS,
    REFERENCE_TIMESTEP_S,
    SPEED_PROFILES,
    ControllerConfig,
    GaitConfig,
    ResolvedGait,
    SensorConfig,
    WalkerConfig,
)

__all__ = [
    "ACCEL_RANGE_MPS2",
    "ACTUATIONS",
    "CONTROLLER_BACKENDS",
    "HEALTHY_HEIGHT_FRACTION",
    "HEALTHY_PITCH_RANGE_RAD",
    "IMPLEMENTATION_FIELDS",
    "MASS_RANGE_KG",
    "PRE_PUSH_OFF_GAINS",
    "PRE_PUSH_OFF_GAIT",
    "PROFILE_FIELDS",
    "REFERENCE_TIMESTEP_S",
    "RENDER_MODES",
    "SETTINGS_ADDED",
    "SPEED_PROFILES",
    "ControllerConfig",
    "EnvConfig",
    "GaitConfig",
    "ResolvedGait",
    "SensorConfig",
    "WalkerConfig",
    "env_arguments_table",
    "settings_differences",
    "settings_record",
]
