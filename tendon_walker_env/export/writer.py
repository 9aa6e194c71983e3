"""Writing an export directory from a run's checkpoint (:func:`export_run`): the files
written into a temporary directory and moved into place, the manifest last.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium

from tendon_walker_env.export.arrays import PolicyArrays, policy_arrays
from tendon_walker_env.export.c_source import c_sources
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
    ONNX_OPSET,
    RESIDUAL_OUTPUT,
    SCHEMA,
    SCHEMA_VERSION,
    TRAINING_PERTURBATIONS,
    ExportError,
    layout_facts,
)
from tendon_walker_env.export.onnx_graph import onnx_model
from tendon_walker_env.runs.files import file_sha256
from tendon_walker_env.runs.layout import space_shape


def _json_value(value: Any) -> Any:
    """``value`` as JSON holds it (tuples as lists, nested)."""
    if isinstance(value, tuple | list):
        return [_json_value(v) for v in value]
    if isinstance(value, dict):
        return {k: _json_value(v) for k, v in value.items()}
    return value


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
    """The manifest of an export (see the module docstring).  Its ``env_kwargs`` are the
    run's with the :data:`TRAINING_PERTURBATIONS` at their defaults (the robot the controller
    side is built for is the nominal one); ``source["training_perturbations"]`` records the
    run's values."""
    from tendon_walker_env.config.env import EnvConfig, apply_overrides
    from tendon_walker_env.runs.metadata import git_state, package_versions

    trained = EnvConfig.from_kwargs(env_kwargs)
    defaults = EnvConfig().keywords()
    controller_side = apply_overrides(
        trained, {name: defaults[name] for name in TRAINING_PERTURBATIONS}
    )
    recorded = trained.keywords()
    source = {
        **source,
        "training_perturbations": {
            name: _json_value(recorded[name]) for name in TRAINING_PERTURBATIONS
        },
    }
    return {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "env_id": env_id,
        "env_kwargs": {k: _json_value(v) for k, v in controller_side.keywords().items()},
        **layout_facts(env),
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
            express; ``layout.RunDirError`` for a missing or corrupt run or checkpoint.
    """
    import onnx

    from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv
    from tendon_walker_env.evaluation.evaluator import check_layout
    from tendon_walker_env.runs.checkpoints import checkpoint_path, load_checkpoint
    from tendon_walker_env.runs.config_file import load_config
    from tendon_walker_env.runs.metadata import load_metadata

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
    config = load_config(run_dir)
    if config.env_kwargs.get("gait_actions"):
        raise ExportError(
            f"{run_dir} was trained with gait_actions=True; the export and its runtime "
            "carry actuator residuals only (train without gait actions to export)"
        )
    path = checkpoint_path(run_dir, checkpoint)
    loaded = load_checkpoint(path, config=config)
    check_layout(run_dir, config, loaded)
    metadata = load_metadata(run_dir)
    env = TendonWalkerEnv(**config.env_kwargs)
    try:
        if space_shape(env.observation_space) != space_shape(
            loaded.model.observation_space
        ) or space_shape(env.action_space) != space_shape(loaded.model.action_space):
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
            space = env.observation_space
            assert isinstance(space, gymnasium.spaces.Box)  # the env's is a Box
            bounds = (space.low, space.high)
            header, body = c_sources(arrays, label, bounds=bounds)
            (staging / C_HEADER_FILE).write_text(header)
            (staging / C_SOURCE_FILE).write_text(body)
            names = list(EXPORT_FILES)
            heldout = run_dir / "heldout" / HELDOUT_FILE
            if heldout.is_file():
                shutil.copyfile(heldout, staging / HELDOUT_FILE)
                names.append(HELDOUT_FILE)
            files = {name: file_sha256(staging / name) for name in names}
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
