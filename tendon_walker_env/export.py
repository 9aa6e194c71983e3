"""Export of a trained residual policy to the hardware controller, and the controller side.

``export_run`` turns a checkpoint of a run directory (``training.run_dir``) into an export
directory holding what the robot's controller needs and nothing it would have to rebuild:

``policy.onnx``
    Input ``observation``: the env's raw observation, float64, shape (batch, n_obs).
    Outputs ``residual``: the residual in actuator units [N m for motors, N of cable tension],
    float64, (batch, nu); and ``action``: the same in action units, in [-1, 1].  The graph
    is, in order: the VecNormalize statistics, ``clip((obs - mean) / sqrt(var + epsilon),
    -clip_obs, clip_obs)`` in float64 (as ``VecNormalize.normalize_obs``); a cast to
    float32 (as SB3 does before its network); the actor's layers, giving the deterministic
    (mean) action; a cast to float64; the clip to [-1, 1] (SB3's ``predict`` and the env
    both clip); times the env's ``residual_per_action`` (``residual_scale`` x each
    actuator's limit).  Built from the weights with ``onnx.helper`` (MatMul, Add, Tanh or
    Relu), so no exporter and no torch are involved.
``policy.h`` / ``policy.c``
    The same function in C99 with no dependency beyond ``<math.h>``: ``int
    tw_policy_infer(const double *obs, double *residual)``, weights as static const arrays
    (exact hexadecimal literals), no allocation, no writable globals (reentrant).  The
    network runs in float, the precision it was trained and is run in by SB3, and the one a
    microcontroller FPU (Cortex-M4F, M7) executes in hardware; the normaliser and the
    scaling run in double, as VecNormalize and the env do, on 47 + 10 numbers.  Returns 0,
    or 1 + the index of the first non-finite observation element (then ``residual`` is not
    written).
``manifest.json``
    Schema ``SCHEMA`` version ``SCHEMA_VERSION``: the observation layout (every block's
    slice, unit, bounds, what it is and the MJCF names it comes from), the action layout
    (actuator names, units, ctrlrange, residual per action), the timing (physics timestep,
    controller tick, policy period in ticks), the sensor layout the runtime reads
    (``sensordata`` of the MJCF sensors), the nominal controller's, gait generator's, sensor
    and walker settings, the env keywords, the normaliser's settings, package versions, the
    source run and checkpoint (with its files' SHA-256), and the SHA-256 of every exported
    file.  ``load_export`` refuses a manifest of another schema or version, one with a
    missing or ill-typed entry, a file whose hash differs, an ONNX file that does not parse
    or whose input and outputs do not match the layout, and an observation or action size
    that disagrees between blocks, bounds and files.
``heldout.md``
    The run's held-out evaluation table (``RUN_DIR/heldout/heldout.md``), if it has one.

``ControllerRuntime`` is the controller-side loop: sensor readings (the model's
``sensordata`` vector) in, actuator commands out, composed of the nominal controller (its
compiled core when built, as in the env) and the exported residual (onnxruntime or the C
code through ctypes).  It imports neither stable_baselines3 nor torch.  ``run_closed_loop``
drives it against the simulated robot.
"""

from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import json
import math
import os
import shutil
import subprocess
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from tendon_walker_env.config import settings_differences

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
ACTIVATIONS = {"Tanh": "Tanh", "ReLU": "Relu"}
"""torch activation module -> ONNX operator, the activations the exporter supports."""
SENSOR_OVERRIDES = ("sensor_noise_scale", "sensor_latency_s")
"""Env keywords ``ControllerRuntime`` may change: on hardware the real encoders bring their
own noise (``sensor_noise_scale=0``) and the real latency replaces the modelled one."""
EXPORT_PACKAGES = (
    "tendon_walker_env",
    "stable-baselines3",
    "torch",
    "gymnasium",
    "mujoco",
    "numpy",
    "onnx",
    "onnxruntime",
)
"""Packages whose versions the manifest records."""

_EXPORT_FILES = (ONNX_FILE, C_HEADER_FILE, C_SOURCE_FILE)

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


# --------------------------------------------------------------------------- the network
@dataclass(frozen=True)
class Layer:
    """One dense layer ``y = activation(x @ weight.T + bias)`` of the actor (float32)."""

    weight: np.ndarray
    """(out, in) float32."""
    bias: np.ndarray
    """(out,) float32."""
    activation: str | None
    """ONNX operator (``Tanh``, ``Relu``) or None (the last layer)."""


@dataclass(frozen=True)
class PolicyArrays:
    """Everything the exported function computes with: normaliser, actor, scaling."""

    obs_mean: np.ndarray
    """(n_obs,) float64; zeros if the run did not normalise observations."""
    obs_std: np.ndarray
    """(n_obs,) float64: sqrt(var + epsilon); ones if the run did not normalise."""
    obs_clip: float
    """VecNormalize's clip_obs (inf if the run did not normalise)."""
    layers: tuple[Layer, ...]
    residual_per_action: np.ndarray
    """(nu,) float64 [N m or N]."""

    @property
    def obs_size(self) -> int:
        return int(self.obs_mean.shape[0])

    @property
    def action_size(self) -> int:
        return int(self.residual_per_action.shape[0])


def policy_arrays(policy: Any, statistics: Any, residual_per_action: np.ndarray) -> PolicyArrays:
    """The arrays of an SB3 ``ActorCriticPolicy`` with a flat Box observation and a Gaussian
    action, its ``VecNormalize`` statistics and the env's residual per action.

    Raises:
        ExportError: for a policy the exporter cannot express (another features extractor,
            squashed actions, an activation other than ``ACTIVATIONS``, non-finite weights).
    """
    import torch
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if not isinstance(policy.pi_features_extractor, FlattenExtractor):
        raise ExportError(
            f"the policy's features extractor is {type(policy.pi_features_extractor).__name__}; "
            "the exporter supports FlattenExtractor (MlpPolicy) only"
        )
    if policy.squash_output or not isinstance(policy.action_dist, DiagGaussianDistribution):
        raise ExportError(
            "the exporter supports an unsquashed diagonal Gaussian action (PPO MlpPolicy on "
            f"a Box), not {type(policy.action_dist).__name__} with squash_output="
            f"{policy.squash_output}"
        )
    modules = [*policy.mlp_extractor.policy_net, policy.action_net]
    layers: list[Layer] = []
    for module in modules:
        if isinstance(module, torch.nn.Linear):
            weight = module.weight.detach().cpu().numpy().astype(np.float32)
            bias = module.bias.detach().cpu().numpy().astype(np.float32)
            layers.append(Layer(weight, bias, None))
        elif type(module).__name__ in ACTIVATIONS and layers and layers[-1].activation is None:
            layers[-1] = dataclasses.replace(
                layers[-1], activation=ACTIVATIONS[type(module).__name__]
            )
        else:
            raise ExportError(
                f"the actor holds a {type(module).__name__} where the exporter expects Linear "
                f"layers each followed by at most one of {', '.join(ACTIVATIONS)}"
            )
    obs_size = int(np.prod(policy.observation_space.shape))
    if statistics.norm_obs:
        mean = np.asarray(statistics.obs_rms.mean, dtype=np.float64)
        std = np.sqrt(np.asarray(statistics.obs_rms.var, dtype=np.float64) + statistics.epsilon)
        clip = float(statistics.clip_obs)
    else:
        mean, std, clip = np.zeros(obs_size), np.ones(obs_size), math.inf
    arrays = PolicyArrays(mean, std, clip, tuple(layers), np.asarray(residual_per_action, float))
    sizes = [layers[0].weight.shape[1]] + [layer.weight.shape[0] for layer in layers]
    if sizes[0] != obs_size or sizes[-1] != arrays.action_size or mean.shape != (obs_size,):
        raise ExportError(
            f"the actor maps {sizes[0]} -> {sizes[-1]}, the statistics have {mean.shape[0]} "
            f"observations, the env {obs_size} observations and {arrays.action_size} actuators"
        )
    for name, values in (("observation mean", mean), ("observation std", std)):
        if not np.isfinite(values).all():
            raise ExportError(f"the {name} of the VecNormalize statistics is not finite")
    if not all(np.isfinite(la.weight).all() and np.isfinite(la.bias).all() for la in layers):
        raise ExportError("the actor has non-finite weights")
    return arrays


def onnx_model(arrays: PolicyArrays, doc: str = "") -> Any:
    """The ONNX graph of the module docstring (an ``onnx.ModelProto``, checked)."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    def constant(name: str, value: Any, dtype: type) -> Any:
        return numpy_helper.from_array(np.asarray(value, dtype=dtype), name)

    initializers = [
        constant("obs_mean", arrays.obs_mean, np.float64),
        constant("obs_std", arrays.obs_std, np.float64),
        constant("obs_clip_low", -arrays.obs_clip, np.float64),
        constant("obs_clip_high", arrays.obs_clip, np.float64),
        constant("action_low", -1.0, np.float64),
        constant("action_high", 1.0, np.float64),
        constant("residual_per_action", arrays.residual_per_action, np.float64),
    ]
    nodes = [
        helper.make_node("Sub", [OBSERVATION_INPUT, "obs_mean"], ["obs_centred"]),
        helper.make_node("Div", ["obs_centred", "obs_std"], ["obs_scaled"]),
        helper.make_node("Clip", ["obs_scaled", "obs_clip_low", "obs_clip_high"], ["obs_norm"]),
        helper.make_node("Cast", ["obs_norm"], ["layer0_in"], to=TensorProto.FLOAT),
    ]
    current = "layer0_in"
    for i, layer in enumerate(arrays.layers):
        initializers += [
            constant(f"layer{i}_weight", layer.weight.T, np.float32),
            constant(f"layer{i}_bias", layer.bias, np.float32),
        ]
        nodes += [
            helper.make_node("MatMul", [current, f"layer{i}_weight"], [f"layer{i}_matmul"]),
            helper.make_node("Add", [f"layer{i}_matmul", f"layer{i}_bias"], [f"layer{i}_out"]),
        ]
        current = f"layer{i}_out"
        if layer.activation is not None:
            nodes.append(helper.make_node(layer.activation, [current], [f"layer{i + 1}_in"]))
            current = f"layer{i + 1}_in"
    nodes += [
        helper.make_node("Cast", [current], ["mean_action"], to=TensorProto.DOUBLE),
        helper.make_node("Clip", ["mean_action", "action_low", "action_high"], [ACTION_OUTPUT]),
        helper.make_node("Mul", [ACTION_OUTPUT, "residual_per_action"], [RESIDUAL_OUTPUT]),
    ]
    graph = helper.make_graph(
        nodes,
        "tendon_walker_residual",
        [
            helper.make_tensor_value_info(
                OBSERVATION_INPUT, TensorProto.DOUBLE, ["batch", arrays.obs_size]
            )
        ],
        [
            helper.make_tensor_value_info(
                RESIDUAL_OUTPUT, TensorProto.DOUBLE, ["batch", arrays.action_size]
            ),
            helper.make_tensor_value_info(
                ACTION_OUTPUT, TensorProto.DOUBLE, ["batch", arrays.action_size]
            ),
        ],
        initializers,
    )
    model = helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid("", ONNX_OPSET)],
        producer_name=SCHEMA,
        doc_string=doc,
    )
    model.ir_version = ONNX_IR_VERSION
    onnx.checker.check_model(model, full_check=True)
    return model


def _c_array(ctype: str, name: str, values: np.ndarray, suffix: str, comment: str) -> str:
    """A static const C array of ``values`` as exact hexadecimal literals."""
    literals = [float(v).hex() + suffix for v in np.asarray(values).ravel()]
    rows = [", ".join(literals[i : i + 4]) for i in range(0, len(literals), 4)]
    body = ",\n    ".join(rows)
    return f"/* {comment} */\nstatic const {ctype} {name}[{len(literals)}] = {{\n    {body}\n}};\n"


_C_TANH = (
    "/* tanh(x) = sign(x) (1 - e^(-2|x|)) / (1 + e^(-2|x|)), within 1e-7 of tanh (9e-8 measured\n"
    " * over [-5, 5]); about twice as fast as glibc's tanhf, which took two thirds of the\n"
    " * inference time.  e^(-2|x|) only underflows (to 0, giving +-1), never overflows. */\n"
    "static float tanh_exp(float x) {\n"
    "    float t = expf(-2.0f * fabsf(x));\n"
    "    return copysignf((1.0f - t) / (1.0f + t), x);\n"
    "}\n\n"
)


def c_sources(arrays: PolicyArrays, source: str) -> tuple[str, str]:
    """``policy.h`` and ``policy.c`` (see the module docstring); ``source`` names the run and
    checkpoint in their header comments."""
    n_obs, nu = arrays.obs_size, arrays.action_size
    width = max([n_obs] + [layer.weight.shape[0] for layer in arrays.layers])
    generated = (
        f" * Generated by {SCHEMA} from {source}.\n"
        " * Do not edit: export again (python policies/export.py --run-dir ... --out ...).\n"
    )
    header = (
        "/* TendonWalker residual policy: raw observation in, residual in actuator units out.\n"
        f"{generated}"
        " *\n"
        " * C99, depends on <math.h> only (link with -lm), allocates nothing, writes no global\n"
        " * state (reentrant).  The network runs in float (its trained precision, single-\n"
        " * precision FPUs do it in hardware); the normaliser and the scaling run in double.\n"
        " * manifest.json gives the observation and actuator layouts.\n"
        " */\n"
        "#ifndef TW_POLICY_H\n#define TW_POLICY_H\n\n"
        f"#define TW_POLICY_OBS_SIZE {n_obs}\n#define TW_POLICY_ACTION_SIZE {nu}\n\n"
        '#ifdef __cplusplus\nextern "C" {\n#endif\n\n'
        "/* residual[TW_POLICY_ACTION_SIZE] [N m for motors, N for cables] of the raw\n"
        " * observation obs[TW_POLICY_OBS_SIZE]: normalised, clipped, the actor's mean action\n"
        " * clipped to [-1, 1], times the residual per action.  Add it to the nominal command\n"
        " * and clip the sum to the actuators' ctrlrange.  Returns 0, or 1 + the index of the\n"
        " * first non-finite observation element (then residual is not written). */\n"
        "int tw_policy_infer(const double *obs, double *residual);\n\n"
        "#ifdef __cplusplus\n}\n#endif\n\n#endif /* TW_POLICY_H */\n"
    )
    clip = float(arrays.obs_clip).hex() if math.isfinite(arrays.obs_clip) else "HUGE_VAL"
    parts = [
        f"/* TendonWalker residual policy (see policy.h).\n{generated} */\n",
        '#include <math.h>\n\n#include "policy.h"\n\n',
        f"#define WIDTH_MAX {width} /* the widest layer: the size of the two work buffers */\n\n",
        _c_array("double", "OBS_MEAN", arrays.obs_mean, "", "VecNormalize mean"),
        _c_array("double", "OBS_STD", arrays.obs_std, "", "sqrt(VecNormalize var + epsilon)"),
        f"static const double OBS_CLIP = {clip};\n\n",
    ]
    for i, layer in enumerate(arrays.layers):
        out, inp = layer.weight.shape
        parts.append(
            _c_array(
                "float",
                f"LAYER{i}_WEIGHT",
                layer.weight.T,
                "f",
                f"layer {i}: ({inp}, {out}), row-major (inputs x outputs)",
            )
        )
        parts.append(_c_array("float", f"LAYER{i}_BIAS", layer.bias, "f", f"layer {i} bias"))
    parts.append(
        _c_array(
            "double",
            "RESIDUAL_PER_ACTION",
            arrays.residual_per_action,
            "",
            "residual per unit of action [N m or N]",
        )
    )
    parts.append(
        "\n/* y = bias + x weight, weight row-major (n_in, n_out): the inner loop runs over the\n"
        " * outputs, whose sums are independent, so a compiler may vectorise it without\n"
        " * reordering any sum (each output adds its terms in input order). */\n"
        "static void dense(const float *weight, const float *bias, int n_in, int n_out,\n"
        "                  const float *x, float *y) {\n"
        "    for (int o = 0; o < n_out; o++) y[o] = bias[o];\n"
        "    for (int i = 0; i < n_in; i++) {\n"
        "        const float *row = weight + i * n_out;\n"
        "        const float xi = x[i];\n"
        "        for (int o = 0; o < n_out; o++) y[o] += row[o] * xi;\n"
        "    }\n"
        "}\n\n"
    )
    if any(layer.activation == "Tanh" for layer in arrays.layers):
        parts.append(_C_TANH)
    parts.append(
        "int tw_policy_infer(const double *obs, double *residual) {\n"
        "    float a[WIDTH_MAX], b[WIDTH_MAX];\n"
        "    for (int i = 0; i < TW_POLICY_OBS_SIZE; i++)\n"
        "        if (!isfinite(obs[i])) return 1 + i;\n"
        "    for (int i = 0; i < TW_POLICY_OBS_SIZE; i++) {\n"
        "        double z = (obs[i] - OBS_MEAN[i]) / OBS_STD[i];\n"
        "        z = z < -OBS_CLIP ? -OBS_CLIP : (z > OBS_CLIP ? OBS_CLIP : z);\n"
        "        a[i] = (float)z;\n"
        "    }\n"
    )
    buffers = ("a", "b")
    for i, layer in enumerate(arrays.layers):
        out, inp = layer.weight.shape
        x, y = buffers[i % 2], buffers[(i + 1) % 2]
        parts.append(f"    dense(LAYER{i}_WEIGHT, LAYER{i}_BIAS, {inp}, {out}, {x}, {y});\n")
        if layer.activation == "Tanh":
            parts.append(f"    for (int o = 0; o < {out}; o++) {y}[o] = tanh_exp({y}[o]);\n")
        elif layer.activation == "Relu":
            parts.append(
                f"    for (int o = 0; o < {out}; o++) {y}[o] = {y}[o] > 0.0f ? {y}[o] : 0.0f;\n"
            )
    last = buffers[len(arrays.layers) % 2]
    parts.append(
        "    for (int k = 0; k < TW_POLICY_ACTION_SIZE; k++) {\n"
        f"        double u = (double){last}[k];\n"
        "        u = u < -1.0 ? -1.0 : (u > 1.0 ? 1.0 : u);\n"
        "        residual[k] = u * RESIDUAL_PER_ACTION[k];\n"
        "    }\n"
        "    return 0;\n"
        "}\n"
    )
    return header, "".join(parts)


# --------------------------------------------------------------------------- the manifest
def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _block_sources(env: Any, source: str, size: int) -> list[str]:
    """One MJCF name (or ``"controller"``) per element of an observation block."""
    from tendon_walker_env.controller import LEG_JOINT_NAMES
    from tendon_walker_env.sensors import CONTACT_SWITCHES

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


def _layout_facts(env: Any) -> dict[str, Any]:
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


def build_manifest(
    env: Any,
    arrays: PolicyArrays,
    *,
    env_id: str,
    env_kwargs: Mapping[str, Any],
    statistics: Any,
    source: Mapping[str, Any],
    files: Mapping[str, str],
) -> dict[str, Any]:
    """The manifest of an export (see the module docstring)."""
    from tendon_walker_env.config import EnvConfig
    from tendon_walker_env.training.run_dir import git_state, package_versions

    return {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "env_id": env_id,
        "env_kwargs": dataclasses.asdict(EnvConfig(**env_kwargs)),
        **_layout_facts(env),
        "command": "clip(nominal_command + residual, ctrl_low, ctrl_high) every tick; the "
        "residual is recomputed from the observation every ticks_per_policy_step ticks",
        "normalizer": {
            "normalize_observations": bool(statistics.norm_obs),
            "epsilon": float(statistics.epsilon),
            "clip_obs": float(statistics.clip_obs),
            "formula": "clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)",
        },
        "network": {
            "layers": [
                {
                    "in": int(la.weight.shape[1]),
                    "out": int(la.weight.shape[0]),
                    "activation": la.activation,
                }
                for la in arrays.layers
            ],
            "precision": "float32 network, float64 normaliser and scaling",
        },
        "onnx": {
            "input": OBSERVATION_INPUT,
            "outputs": [RESIDUAL_OUTPUT, ACTION_OUTPUT],
            "opset": ONNX_OPSET,
        },
        "c": {"header": C_HEADER_FILE, "source": C_SOURCE_FILE, "function": "tw_policy_infer"},
        "settings": {
            **env.nominal_settings(),
            "controller_implementation": type(env.controller).__name__,
        },
        "source": dict(source),
        "exported_by": {"git": git_state(), "packages": package_versions(EXPORT_PACKAGES)},
        "sha256": dict(files),
    }


def export_run(
    run_dir: Path | str, out: Path | str, checkpoint: str | int = "best", *, overwrite: bool = False
) -> Path:
    """Export the checkpoint ``checkpoint`` (best, final or a step count) of ``run_dir`` into
    the directory ``out``; return ``out``.

    An ``out`` that holds an export is replaced only with ``overwrite`` (its other files, such
    as a README, are kept); an ``out`` that exists and is not an export directory, or is a
    file, is refused.  Files are written into a temporary directory and moved into place, the
    manifest last, so an interrupted export leaves the old export, or new files under the old
    manifest, which ``load_export`` refuses (hashes) and ``overwrite`` replaces; never a
    directory it accepts with mixed files.

    Raises:
        ExportError: for an ``out`` that cannot be written, a policy the exporter cannot
            express; ``run_dir.RunDirError`` for a missing or corrupt run or checkpoint.
    """
    import onnx

    from tendon_walker_env.env import TendonWalkerEnv
    from tendon_walker_env.training import run_dir as rd
    from tendon_walker_env.training.evaluation import check_layout

    run_dir, out = Path(run_dir), Path(out)
    if out.exists():
        if not out.is_dir():
            raise ExportError(f"--out {out} is a file, not a directory")
        if any(out.iterdir()) and not (out / MANIFEST_FILE).is_file():
            raise ExportError(
                f"--out {out} exists and is not an export directory (no {MANIFEST_FILE})"
            )
        if (out / MANIFEST_FILE).is_file() and not overwrite:
            raise ExportError(f"--out {out} holds an export; pass --overwrite to replace it")
    config = rd.load_config(run_dir)
    if config.env_kwargs.get("gait_actions"):
        raise ExportError(
            f"{run_dir} was trained with gait_actions=True; the export and its runtime "
            "carry actuator residuals only (train without gait actions to export)"
        )
    path = rd.checkpoint_path(run_dir, checkpoint)
    loaded = rd.load_checkpoint(path)
    check_layout(run_dir, config, loaded)
    metadata = rd.load_metadata(run_dir)
    env = TendonWalkerEnv(**config.env_kwargs)
    try:
        if tuple(env.observation_space.shape) != tuple(
            loaded.model.observation_space.shape
        ) or tuple(env.action_space.shape) != tuple(loaded.model.action_space.shape):
            raise ExportError(
                f"{path} takes observations {loaded.model.observation_space.shape} and gives "
                f"actions {loaded.model.action_space.shape}, but the run's env has "
                f"{env.observation_space.shape} and {env.action_space.shape}"
            )
        arrays = policy_arrays(loaded.model.policy, loaded.statistics, env.residual_per_action)
        label = f"{run_dir.name}, checkpoint {path.name} ({int(loaded.manifest['steps']):,} steps)"
        source = {
            "run_dir": str(run_dir),
            "checkpoint": path.name,
            "steps": int(loaded.manifest["steps"]),
            "checkpoint_sha256": dict(loaded.manifest["sha256"]),
            "run_git": metadata.get("git"),
            "run_packages": metadata.get("packages"),
        }
        out.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=out.parent, prefix=f".tmp-{out.name}-") as temp:
            staging = Path(temp)
            onnx.save_model(
                onnx_model(arrays, doc=f"TendonWalker residual policy: {label}"),
                staging / ONNX_FILE,
            )
            header, body = c_sources(arrays, label)
            (staging / C_HEADER_FILE).write_text(header)
            (staging / C_SOURCE_FILE).write_text(body)
            names = list(_EXPORT_FILES)
            heldout = run_dir / "heldout" / HELDOUT_FILE
            if heldout.is_file():
                shutil.copyfile(heldout, staging / HELDOUT_FILE)
                names.append(HELDOUT_FILE)
            files = {name: _sha256(staging / name) for name in names}
            manifest = build_manifest(
                env,
                arrays,
                env_id=config.env_id,
                env_kwargs=config.env_kwargs,
                statistics=loaded.statistics,
                source=source,
                files=files,
            )
            (staging / MANIFEST_FILE).write_text(
                json.dumps(manifest, indent=2, allow_nan=False) + "\n"
            )
            out.mkdir(exist_ok=True)
            for name in [*names, MANIFEST_FILE]:
                os.replace(staging / name, out / name)
            if HELDOUT_FILE not in names:
                (out / HELDOUT_FILE).unlink(missing_ok=True)
    finally:
        env.close()
    return out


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
    for name in _EXPORT_FILES:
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
        if _sha256(file) != digest:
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


# --------------------------------------------------------------------------- residual backends
class OnnxResidual:
    """The exported policy in onnxruntime (one thread, CPU).

    Calling it with one raw observation (n_obs,) returns the residual (nu,) [actuator units]
    (a reused buffer: copy to keep); ``run`` takes a batch and returns (residual, action).
    """

    def __init__(self, export: Export) -> None:
        import onnxruntime

        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = 1  # one observation at a time: threads only cost
        options.inter_op_num_threads = 1
        self._session = onnxruntime.InferenceSession(
            str(export.path / ONNX_FILE), options, providers=["CPUExecutionProvider"]
        )
        # Single observations go through buffers bound once (onnxruntime reads and writes
        # these numpy arrays in place): a quarter faster than session.run's feed dicts.
        self._obs = np.zeros((1, export.observation_size))
        self._residual = np.zeros((1, export.action_size))
        self._binding = self._session.io_binding()
        value = onnxruntime.OrtValue.ortvalue_from_numpy
        self._binding.bind_ortvalue_input(OBSERVATION_INPUT, value(self._obs))
        self._binding.bind_ortvalue_output(RESIDUAL_OUTPUT, value(self._residual))

    def run(self, observations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals and actions of a batch of raw observations (n, n_obs)."""
        obs = np.ascontiguousarray(observations, dtype=np.float64)
        residual, action = self._session.run(
            [RESIDUAL_OUTPUT, ACTION_OUTPUT], {OBSERVATION_INPUT: obs}
        )
        return residual, action

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        self._obs[0] = observation
        self._session.run_with_iobinding(self._binding)
        return self._residual[0]


def compile_c(export: Export, build_dir: Path | str, compiler: str = "cc") -> Path:
    """Compile the export's ``policy.c`` into a shared library in ``build_dir``; its path.

    Warnings are errors (``-Wall -Wextra -pedantic -Werror``), so generated code that a
    strict compiler questions fails here.  Raises ``ExportError`` without a compiler or if
    it fails.
    """
    found = shutil.which(compiler)
    if found is None:
        raise ExportError(f"no C compiler {compiler!r} on PATH; use backend='onnx'")
    library = Path(build_dir) / "libtw_policy.so"
    command = [
        found, "-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off",
        "-Wall", "-Wextra", "-pedantic", "-Werror",
        str(export.path / C_SOURCE_FILE), "-o", str(library), "-lm",
    ]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    if done.returncode != 0:
        raise ExportError(f"{' '.join(command)} failed:\n{done.stderr.strip()}")
    return library


class CResidual:
    """The export's C function through ctypes, compiled with ``compiler`` on construction.

    Calling it with one raw observation returns the residual (a reused buffer: copy to keep);
    a non-finite observation element raises ``ValueError`` naming it.
    """

    def __init__(self, export: Export, compiler: str = "cc") -> None:
        self._build = tempfile.TemporaryDirectory(prefix="tw_policy_")
        self._lib = ctypes.CDLL(str(compile_c(export, self._build.name, compiler)))
        self._infer = self._lib.tw_policy_infer
        self._infer.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        self._infer.restype = ctypes.c_int
        self._obs = np.zeros(export.observation_size)
        self._residual = np.zeros(export.action_size)
        self._obs_address = self._obs.ctypes.data
        self._residual_address = self._residual.ctypes.data

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        self._obs[:] = observation
        code = self._infer(self._obs_address, self._residual_address)
        if code:
            raise ValueError(f"observation element {code - 1} is {self._obs[code - 1]}, not finite")
        return self._residual


BACKENDS = ("onnx", "c")
"""``ControllerRuntime`` backends for the residual: onnxruntime, or the C code via ctypes."""


# --------------------------------------------------------------------------- the runtime
class ControllerRuntime:
    """The controller-side loop of an export: sensor readings in, actuator commands out.

    Every control tick, ``tick(sensordata)`` runs the nominal controller (the paper's Fig. 3
    a-d; its compiled core when built) on the readings and returns ``clip(nominal +
    residual, ctrl_low, ctrl_high)``; every ``ticks_per_policy_step`` ticks (and at
    ``reset``) it forms the observation from the controller's state and computes the next
    residual with the exported policy.  This is, tick for tick, what the env's ``step``
    does with the policy's action, so in simulation it reproduces the env's rollout.

    The controller side is the env of the manifest's keywords (``env_kwargs``), built but
    never stepped: its MuJoCo model serves the controller's inverse dynamics and its
    ``sensordata`` the readings, its ``observation()`` the observation.  The rebuilt layout
    (observation blocks and bounds, actuators, sensors, timing) must equal the manifest's.

    Args:
        export: An ``Export`` or an export directory (checked by ``load_export``).
        backend: ``"onnx"`` (onnxruntime) or ``"c"`` (the C code, compiled with ``cc``).
        sensor_overrides: Env keywords of ``SENSOR_OVERRIDES`` to change for hardware
            (e.g. ``sensor_noise_scale=0``: real encoders bring their own noise); the
            measurement pipeline (quantisation, latency, velocity filter) is the env's.

    Raises:
        ExportError: for a bad export, a layout this package no longer builds, walker, gait,
            sensor or controller settings other than the manifest's (the residual would
            correct another nominal walk; the sensors are not compared when overridden),
            ideal sensors (they read the true state), an unknown backend or override.
    """

    def __init__(
        self, export: Export | Path | str, backend: str = "onnx", **sensor_overrides: Any
    ) -> None:
        from tendon_walker_env.env import TendonWalkerEnv

        self.export = export if isinstance(export, Export) else load_export(export)
        manifest = self.export.manifest
        if backend not in BACKENDS:
            raise ExportError(f"backend={backend!r} is not allowed; expected one of {BACKENDS}")
        unknown = sorted(set(sensor_overrides) - set(SENSOR_OVERRIDES))
        if unknown:
            raise ExportError(f"cannot override {unknown}; allowed: {', '.join(SENSOR_OVERRIDES)}")
        kwargs = {
            key: tuple(value) if isinstance(value, list) else value
            for key, value in {**manifest["env_kwargs"], **sensor_overrides}.items()
        }
        self.env = TendonWalkerEnv(**kwargs)
        if self.env.sensor_config.ideal:
            self.env.close()
            raise ExportError(
                f"{self.export.path / MANIFEST_FILE}: ideal_sensors=True reads the true state "
                "every tick, which a robot does not have; export a run trained with the "
                "measurement system (ideal_sensors=False)"
            )
        facts = json.loads(json.dumps(_layout_facts(self.env)))
        for key, value in facts.items():
            if manifest[key] != value:
                self.env.close()
                raise ExportError(
                    f"{self.export.path / MANIFEST_FILE}: its {key!r} differs from what this "
                    "package builds from its env_kwargs; export the run again with this package"
                )
        current = self.env.nominal_settings()
        if sensor_overrides:  # the sensors were changed on purpose; the rest must agree
            del current["sensors"]
        differences = settings_differences(manifest["settings"], current)
        if differences:
            self.env.close()
            raise ExportError(
                f"{self.export.path / MANIFEST_FILE}: the residual corrects another nominal "
                f"walk than this package builds ({'; '.join(differences[:5])}); run it with the "
                "package version it was exported with, or train and export again"
            )
        self.controller = self.env.controller
        self._frame = self.env.data  # the readings go here; the controller reads nothing else
        self._residual_fn = (
            OnnxResidual(self.export) if backend == "onnx" else CResidual(self.export)
        )
        self.backend = backend
        self.ticks_per_policy_step = int(manifest["timing"]["ticks_per_policy_step"])
        self.ctrl_low = np.array([a["ctrl_low"] for a in manifest["actions"]])
        self.ctrl_high = np.array([a["ctrl_high"] for a in manifest["actions"]])
        self.sensordata_size = int(self.env.model.nsensordata)
        self.command = np.zeros(self.export.action_size)
        """The last command [actuator units] (reused by every tick)."""
        self.residual = np.zeros(self.export.action_size)
        """The residual in use [actuator units]."""
        self.observation = np.zeros(self.export.observation_size)
        """The observation the residual was computed from."""
        self.tick_count = 0

    def _readings(self, sensordata: np.ndarray) -> None:
        readings = np.asarray(sensordata, dtype=np.float64)
        if readings.shape != (self.sensordata_size,) or not np.isfinite(readings).all():
            raise ValueError(
                f"sensordata must be {self.sensordata_size} finite numbers in the manifest's "
                f"'sensors' order; got shape {readings.shape}"
                + ("" if readings.shape != (self.sensordata_size,) else " with non-finite values")
            )
        self._frame.sensordata[:] = readings

    def _policy_step(self) -> None:
        self.observation = self.env.observation()
        self.residual = np.array(self._residual_fn(self.observation))

    def reset(
        self, sensordata: np.ndarray, launch_qvel: np.ndarray, rng: np.random.Generator
    ) -> None:
        """Start a walk: the readings at the start, the known launch velocities (the model's
        dofs, the manifest's ``dofs`` order; the velocity estimator starts from them, as on
        the boom) and the generator of the modelled sensor noise and the speed profile's
        draws (the env draws both from its ``np_random``)."""
        self._readings(sensordata)
        qvel = np.asarray(launch_qvel, dtype=np.float64)
        if qvel.shape != self._frame.qvel.shape or not np.isfinite(qvel).all():
            raise ValueError(f"launch_qvel must be {self._frame.qvel.shape[0]} finite numbers")
        self._frame.qvel[:] = qvel
        self.controller.reset(self._frame, rng)
        self.tick_count = 0
        self._policy_step()

    def tick(self, sensordata: np.ndarray) -> np.ndarray:
        """One control tick: the readings in, the actuator command out (``command``, reused)."""
        self._readings(sensordata)
        nominal = self.controller.update(self._frame)
        # clip(nominal + residual) as the env's step does it, so the numbers are the same.
        np.add(nominal, self.residual, out=self.command)
        np.maximum(self.command, self.ctrl_low, out=self.command)
        np.minimum(self.command, self.ctrl_high, out=self.command)
        self.tick_count += 1
        if self.tick_count % self.ticks_per_policy_step == 0:
            self._policy_step()
        return self.command

    def close(self) -> None:
        self.env.close()


@dataclass(frozen=True)
class ClosedLoop:
    """A closed-loop run of a ``ControllerRuntime`` against the simulated robot."""

    observations: np.ndarray
    """(policy steps + 1, n_obs): at reset and after every policy step."""
    residuals: np.ndarray
    """(policy steps + 1, nu): the residual computed from each observation [actuator units]."""
    ticks: int
    fell: bool
    distance_m: float
    """Root x travelled [m]."""


def run_closed_loop(runtime: ControllerRuntime, seed: int, ticks: int) -> ClosedLoop:
    """``runtime`` driving the simulated robot for ``ticks`` control ticks or until it falls.

    The robot is a MuJoCo model of the manifest's walker, started as the env's
    ``reset(seed=seed)`` starts it (``simulation.initial_state`` with the env's reset noise,
    drawn from the generator gymnasium makes of ``seed``, which then feeds the runtime's
    sensor noise), stepped ``physics_steps_per_tick`` times per tick with the runtime's
    command.  A fall is the env's rule (hip height and trunk pitch), checked after every
    policy step.  Raises ``ValueError`` with ``domain_randomization`` (the robot here is
    the nominal one).
    """
    from tendon_walker_env import model as walker_model
    from tendon_walker_env.simulation import initial_state

    env = runtime.env
    config = env.config
    if config.domain_randomization:
        raise ValueError(
            "run_closed_loop simulates the nominal robot; domain_randomization must be 0"
        )
    model = walker_model.build_model(env.walker_config)
    data = mujoco.MjData(model)
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))  # gymnasium's
    initial_state(model, data, env.walker_config, env.gait_config, rng, config.reset_noise_scale)
    root = {name: int(model.joint(name).qposadr[0]) for name in walker_model.ROOT_JOINTS}
    hip_offset_m = float(model.body_pos[model.body("trunk").id, 2])
    low_m = config.healthy_height_fraction * env.walker_config.leg_length_m
    pitch_low, pitch_high = config.healthy_pitch_range_rad
    x_start = float(data.qpos[root["root_x"]])
    runtime.reset(data.sensordata, data.qvel, rng)
    observations, residuals = [runtime.observation], [runtime.residual]
    substeps, fell, done = env.physics_substeps, False, 0
    while done < ticks and not fell:
        data.ctrl[:] = runtime.tick(data.sensordata)
        for _ in range(substeps):
            mujoco.mj_step(model, data)
        done += 1
        if runtime.tick_count % runtime.ticks_per_policy_step == 0:
            observations.append(runtime.observation)
            residuals.append(runtime.residual)
            pitch = float(data.qpos[root["root_pitch"]])
            fell = not (
                np.isfinite(data.qpos).all()
                and data.qpos[root["root_z"]] + hip_offset_m >= low_m
                and pitch_low <= pitch <= pitch_high
            )
    return ClosedLoop(
        np.array(observations),
        np.array(residuals),
        done,
        fell,
        float(data.qpos[root["root_x"]]) - x_start,
    )
