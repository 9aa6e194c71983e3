"""The export directory's manifest: its schema, the observation, action, timing and sensor
layouts it records, writing it (:func:`build_manifest`) and reading an export back with
every check (:func:`load_export`, :class:`Export`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from tendon_walker_env.runs.files import file_sha256
from tendon_walker_env.runs.metadata import CORE_PACKAGES

SCHEMA = "tendon_walker_env.export"
SCHEMA_VERSION = 1
ONNX_FILE = "policy.onnx"
C_HEADER_FILE = "policy.h"
C_SOURCE_FILE = "policy.c"
MANIFEST_FILE = "manifest.json"
HELDOUT_FILE = "heldout.md"
OBSERVATION_INPUT = "observation"
RESIDUAL_OUTPUT = "residual"
ACTION_OUTPUT = "action"
ONNX_OPSET = 17
ONNX_IR_VERSION = 8
"""IR version of the ONNX file: the lowest that carries opset 17, so older runtimes load it."""
SENSOR_OVERRIDES = ("sensor_noise_scale", "sensor_latency_s", "compensated_latency_s")
"""Env keywords ``ControllerRuntime`` may change: on hardware the real encoders bring their
own noise (``sensor_noise_scale=0``), the real latency replaces the modelled one
(``sensor_latency_s=0``: the readings are late already) and a delay-compensated controller
predicts over the robot's measured latency (``compensated_latency_s``)."""
TRAINING_PERTURBATIONS = ("domain_randomization", "push_impulse_msqrtgl", "perturbations")
"""Env keywords that perturb the simulated robot during training, not the controller: the
manifest's ``env_kwargs`` hold them at the env's defaults (the controller side is built for
the nominal robot) and ``source["training_perturbations"]`` the run's values."""
EXPORT_PACKAGES = (*CORE_PACKAGES, "onnx", "onnxruntime")
"""Packages whose versions the manifest records."""

EXPORT_FILES = (ONNX_FILE, C_HEADER_FILE, C_SOURCE_FILE)

# What every observation block is and where it comes from: (unit, description, source).  The
# source is a function of the env giving one MJCF name (or "controller") per element.
_OBSERVATION_BLOCKS: dict[str, tuple[str, str, str]] = {
    "joint_angles": ("rad", "leg joint angles, measured (encoders)", "joint_sensors"),
    "joint_velocities": ("rad/s", "leg joint velocities, estimated", "joints"),
    "trunk_pitch": ("rad", "trunk pitch, measured (boom encoder)", "root_pitch_pos"),
    "trunk_pitch_rate": ("rad/s", "trunk pitch rate (gyro)", "trunk_gyro"),
    "forward_speed": ("m/s", "forward speed, estimated (boom x encoder)", "root_x_pos"),
    "hip_height": ("m", "hip height (boom z encoder + trunk body height)", "root_z_pos"),
    "phase_sin_cos": ("-", "sin, cos of 2 pi x the gait cycle's phase", "controller"),
    "stance_side": ("-", "stance side, -1 left, +1 right", "controller"),
    "target_speed": ("m/s", "target forward speed", "controller"),
    "target_accel": ("m/s^2", "target forward acceleration", "controller"),
    "joint_references": ("rad", "joint reference angles q_ref", "joints"),
    "tracking_errors": ("rad", "tracking errors q_ref - q", "joints"),
    "foot_switches": ("0 or 1", "foot switches heel/toe left, heel/toe right", "touch"),
    "nominal_command": ("-", "nominal command / actuator limit", "actuators"),
}


class ExportError(ValueError):
    """An export that cannot be written, or an export directory that is missing, corrupt or
    does not match this package; the message names the file or entry."""


# --------------------------------------------------------------------------- the manifest
def _block_sources(env: Any, source: str, size: int) -> list[str]:
    """One MJCF name (or ``"controller"``) per element of an observation block."""
    from tendon_walker_env.sim.controller import LEG_JOINT_NAMES
    from tendon_walker_env.sim.sensors import CONTACT_SWITCHES

    names = {
        "joint_sensors": [f"{joint}_pos" for joint in LEG_JOINT_NAMES],
        "joints": list(LEG_JOINT_NAMES),
        "touch": [f"{switch}_touch" for switch in CONTACT_SWITCHES],
        "actuators": list(env.actuator_names),
    }.get(source, [source] * size)
    if len(names) != size:
        raise ExportError(
            f"observation source {source!r} has {len(names)} names for {size} elements"
        )
    return names


def observation_layout(env: Any) -> list[dict[str, Any]]:
    """Every block of the env's ``observation_structure``, in order: name, start, stop, unit,
    description, MJCF names (one per element), low and high bounds."""
    low, high = env.observation_space.low, env.observation_space.high
    blocks = []
    for name, block in env.observation_structure.items():
        if name not in _OBSERVATION_BLOCKS:
            raise ExportError(
                f"observation block {name!r} of the env has no unit and source in "
                "tendon_walker_env.export._OBSERVATION_BLOCKS; add it there"
            )
        unit, description, source = _OBSERVATION_BLOCKS[name]
        size = block.stop - block.start
        blocks.append(
            {
                "name": name,
                "start": block.start,
                "stop": block.stop,
                "unit": unit,
                "description": description,
                "mjcf": _block_sources(env, source, size),
                "low": low[block].tolist(),
                "high": high[block].tolist(),
            }
        )
    return blocks


def action_layout(env: Any) -> list[dict[str, Any]]:
    """Every actuator, in model order: name, unit, ctrlrange and residual per unit of action."""
    m = env.model
    actuators = []
    for i, name in enumerate(env.actuator_names):
        joint = int(m.actuator_trntype[i]) == int(mujoco.mjtTrn.mjTRN_JOINT)
        actuators.append(
            {
                "name": name,
                "unit": "N m" if joint else "N",
                "kind": "joint motor" if joint else "cable (tension, pulls only)",
                "ctrl_low": float(m.actuator_ctrlrange[i, 0]),
                "ctrl_high": float(m.actuator_ctrlrange[i, 1]),
                "residual_per_action": float(env.residual_per_action[i]),
            }
        )
    return actuators


def sensor_layout(model: mujoco.MjModel) -> list[dict[str, Any]]:
    """The MJCF sensors in ``sensordata`` order: name, address, dimension, MuJoCo type."""
    return [
        {
            "name": model.sensor(i).name,
            "adr": int(model.sensor_adr[i]),
            "dim": int(model.sensor_dim[i]),
            "type": mujoco.mjtSensor(int(model.sensor_type[i])).name,
        }
        for i in range(model.nsensor)
    ]


def layout_facts(env: Any) -> dict[str, Any]:
    """What a runtime must find again in the env it rebuilds from the manifest."""
    return {
        "observation_size": int(env.observation_space.shape[0]),
        "observation": observation_layout(env),
        "actions": action_layout(env),
        "sensors": sensor_layout(env.model),
        "dofs": [env.model.joint(j).name for j in env.model.dof_jntid],
        "timing": {
            "physics_timestep_s": float(env.model.opt.timestep),
            "physics_steps_per_tick": int(env.physics_substeps),
            "tick_period_s": float(env.physics_substeps * env.model.opt.timestep),
            "ticks_per_policy_step": int(env.ticks_per_step),
            "policy_period_s": float(env.dt),
        },
    }


# --------------------------------------------------------------------------- loading
@dataclass(frozen=True)
class Export:
    """A checked export directory: its path and manifest."""

    path: Path
    manifest: dict[str, Any]

    @property
    def observation_size(self) -> int:
        return int(self.manifest["observation_size"])

    @property
    def action_size(self) -> int:
        return len(self.manifest["actions"])

    @property
    def residual_per_action(self) -> np.ndarray:
        return np.array([a["residual_per_action"] for a in self.manifest["actions"]])


_REQUIRED: dict[str, type | tuple[type, ...]] = {
    "schema": str,
    "schema_version": int,
    "env_id": str,
    "env_kwargs": dict,
    "observation_size": int,
    "observation": list,
    "actions": list,
    "sensors": list,
    "dofs": list,
    "timing": dict,
    "normalizer": dict,
    "network": dict,
    "onnx": dict,
    "settings": dict,
    "source": dict,
    "exported_by": dict,
    "sha256": dict,
}
_BLOCK_KEYS = {
    "name": str,
    "start": int,
    "stop": int,
    "unit": str,
    "mjcf": list,
    "low": list,
    "high": list,
}
_ACTION_KEYS = {
    "name": str,
    "unit": str,
    "ctrl_low": float,
    "ctrl_high": float,
    "residual_per_action": float,
}
_TIMING_KEYS = {
    "physics_timestep_s": float,
    "physics_steps_per_tick": int,
    "tick_period_s": float,
    "ticks_per_policy_step": int,
    "policy_period_s": float,
}


def _check_entries(where: str, entry: Any, keys: Mapping[str, type | tuple[type, ...]]) -> None:
    if not isinstance(entry, dict):
        raise ExportError(f"{where} is a {type(entry).__name__}, not an object")
    for key, kind in keys.items():
        if key not in entry:
            raise ExportError(f"{where} lacks {key!r}")
        value = entry[key]
        allowed = (int, float) if kind is float else kind
        if isinstance(value, bool) or not isinstance(value, allowed):
            raise ExportError(
                f"{where}[{key!r}] is {value!r}; expected {getattr(kind, '__name__', kind)}"
            )


def validate_manifest(manifest: Any, where: str = MANIFEST_FILE) -> None:
    """Raise ``ExportError`` naming the entry unless ``manifest`` is a manifest of this
    schema and version whose layout is consistent (sizes, slices, bounds)."""
    if not isinstance(manifest, dict):
        raise ExportError(f"{where} holds a {type(manifest).__name__}, not an object")
    if manifest.get("schema") != SCHEMA:
        raise ExportError(f"{where} is not a {SCHEMA} manifest (schema {manifest.get('schema')!r})")
    if manifest.get("schema_version") != SCHEMA_VERSION:
        raise ExportError(
            f"{where} has schema version {manifest.get('schema_version')!r}; this package reads "
            f"version {SCHEMA_VERSION}: export again with this package"
        )
    _check_entries(where, manifest, _REQUIRED)
    _check_entries(f"{where} timing", manifest["timing"], _TIMING_KEYS)
    size, start = manifest["observation_size"], 0
    for i, block in enumerate(manifest["observation"]):
        _check_entries(f"{where} observation[{i}]", block, _BLOCK_KEYS)
        width = block["stop"] - block["start"]
        if (
            block["start"] != start
            or width < 1
            or not (len(block["mjcf"]) == len(block["low"]) == len(block["high"]) == width)
        ):
            raise ExportError(
                f"{where} observation block {block['name']!r} [{block['start']}, {block['stop']}) "
                f"does not follow the previous block (at {start}) or its names and bounds are "
                "not one per element"
            )
        start = block["stop"]
    if start != size:
        raise ExportError(
            f"{where}: the observation blocks cover {start} elements, observation_size is {size}"
        )
    if not manifest["actions"]:
        raise ExportError(f"{where} lists no actuators")
    for i, actuator in enumerate(manifest["actions"]):
        _check_entries(f"{where} actions[{i}]", actuator, _ACTION_KEYS)
    for name in EXPORT_FILES:
        if not isinstance(manifest["sha256"].get(name), str):
            raise ExportError(f"{where} has no SHA-256 for {name}")


def load_export(directory: Path | str) -> Export:
    """The export in ``directory``, checked: manifest schema and layout (``validate_manifest``),
    every listed file's SHA-256, and the ONNX graph's input and outputs against the layout.

    Raises:
        ExportError: naming the file and what is wrong.
    """
    import onnx

    directory = Path(directory)
    path = directory / MANIFEST_FILE
    if not path.is_file():
        raise ExportError(f"{directory} is not an export directory: {MANIFEST_FILE} is missing")
    try:
        manifest = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ExportError(f"{path} cannot be read: {err}") from None
    validate_manifest(manifest, str(path))
    for name, digest in manifest["sha256"].items():
        file = directory / name
        if not file.is_file():
            raise ExportError(f"{file} is missing (listed in {path})")
        if file_sha256(file) != digest:
            raise ExportError(
                f"{file} does not match {path} (SHA-256 differs): the file was changed, "
                "truncated or belongs to another export"
            )
    onnx_path = directory / ONNX_FILE
    try:
        model = onnx.load_model(onnx_path)
        onnx.checker.check_model(model)
    except Exception as err:  # onnx raises DecodeError, ValidationError, ... on a bad file
        raise ExportError(f"{onnx_path} is not a valid ONNX model: {err}") from None
    shapes = {
        value.name: [d.dim_value or d.dim_param for d in value.type.tensor_type.shape.dim]
        for value in [*model.graph.input, *model.graph.output]
    }
    expected = {
        OBSERVATION_INPUT: ["batch", manifest["observation_size"]],
        RESIDUAL_OUTPUT: ["batch", len(manifest["actions"])],
        ACTION_OUTPUT: ["batch", len(manifest["actions"])],
    }
    if shapes != expected:
        raise ExportError(
            f"{onnx_path} has inputs and outputs {shapes}; {path} describes {expected}"
        )
    return Export(directory, manifest)
