"""Export of a trained residual policy to the hardware controller, and the controller side.

``export_run`` turns a checkpoint of a run directory (``runs.checkpoints``) into an export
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
    The same function in C99 with no dependency beyond ``<math.h>``, ``<stdint.h>`` and
    ``<string.h>``: ``int
    tw_policy_infer(const double *obs, double *residual)``, weights as static const arrays
    (exact hexadecimal literals), no allocation, no writable globals (reentrant).  The
    network runs in float, the precision it was trained and is run in by SB3, and the one a
    microcontroller FPU (Cortex-M4F, M7) executes in hardware; the normaliser and the
    scaling run in double, as VecNormalize and the env do, on 47 + 10 numbers.  Returns 0,
    or 1 + the index of the first non-finite observation element (a bit test on the
    IEEE-754 representation, which ``-ffast-math`` does not remove), or, in sources
    generated with the observation bounds, -(1 + the index) of the first element outside
    them (then ``residual`` is not written; ``export.c_source`` documents the codes).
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
drives it against the simulated robot.  The runtime is total (``export.runtime``): both
backends refuse the same observations with one ``ObservationError``, and sensor readings
outside physical bounds (``sensor_bounds``) are refused by name, never turned into a NaN
command.
"""

from tendon_walker_env.export.arrays import ACTIVATIONS, Layer, PolicyArrays, policy_arrays
from tendon_walker_env.export.c_source import c_sources, compile_c
from tendon_walker_env.export.manifest import (
    ACTION_OUTPUT,
    C_HEADER_FILE,
    C_SOURCE_FILE,
    EXPORT_FILES,
    EXPORT_PACKAGES,
    HELDOUT_FILE,
    MANIFEST_FILE,
    OBSERVATION_INPUT,
    ONNX_FILE,
    ONNX_IR_VERSION,
    ONNX_OPSET,
    RESIDUAL_OUTPUT,
    SCHEMA,
    SCHEMA_VERSION,
    SENSOR_OVERRIDES,
    Export,
    ExportError,
    action_layout,
    layout_facts,
    load_export,
    observation_layout,
    sensor_layout,
    validate_manifest,
)
from tendon_walker_env.export.onnx_graph import onnx_model
from tendon_walker_env.export.runtime import (
    BACKENDS,
    WALK_DURATION_S,
    Bounds,
    ClosedLoop,
    ControllerRuntime,
    CResidual,
    ObservationCheck,
    ObservationError,
    OnnxResidual,
    launch_velocity_bounds,
    run_closed_loop,
    sensor_bounds,
)
from tendon_walker_env.export.writer import build_manifest, export_run

__all__ = [
    "ACTION_OUTPUT",
    "ACTIVATIONS",
    "BACKENDS",
    "C_HEADER_FILE",
    "C_SOURCE_FILE",
    "EXPORT_FILES",
    "EXPORT_PACKAGES",
    "HELDOUT_FILE",
    "MANIFEST_FILE",
    "OBSERVATION_INPUT",
    "ONNX_FILE",
    "ONNX_IR_VERSION",
    "ONNX_OPSET",
    "RESIDUAL_OUTPUT",
    "SCHEMA",
    "SCHEMA_VERSION",
    "SENSOR_OVERRIDES",
    "WALK_DURATION_S",
    "Bounds",
    "CResidual",
    "ClosedLoop",
    "ControllerRuntime",
    "Export",
    "ExportError",
    "Layer",
    "ObservationCheck",
    "ObservationError",
    "OnnxResidual",
    "PolicyArrays",
    "action_layout",
    "build_manifest",
    "c_sources",
    "compile_c",
    "export_run",
    "launch_velocity_bounds",
    "layout_facts",
    "load_export",
    "observation_layout",
    "onnx_model",
    "policy_arrays",
    "run_closed_loop",
    "sensor_bounds",
    "sensor_layout",
    "validate_manifest",
]
