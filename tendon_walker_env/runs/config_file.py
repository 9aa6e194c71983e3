"""``config.yaml``: the run's resolved :class:`TrainConfig`, every hyperparameter and every
env keyword, written when the run is created (:func:`dump_config`) and read back as plain
data without aliases (:func:`load_config`).  A key added to the config after a run was
written reads as the value that run had (:data:`CONFIG_KEYS_ADDED`), not today's default.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from tendon_walker_env.config.hyperparameters import NoAliasLoader
from tendon_walker_env.config.train import TrainConfig
from tendon_walker_env.runs.files import MAX_JSON_BYTES
from tendon_walker_env.runs.layout import CONFIG_FILE, RunDirError, check_run_dir


def dump_config(config: TrainConfig) -> str:
    """``config.yaml``'s text."""
    header = "# Resolved training configuration: every hyperparameter and env keyword.\n"
    return header + yaml.safe_dump(config.to_dict(), sort_keys=False)


CONFIG_KEYS_ADDED: dict[tuple[str, str], Any] = {
    ("policy_kwargs", "fused_adam"): False,
    ("ppo", "learning_rate_end"): None,
}
"""(section, key) -> the value a ``config.yaml`` without the key means (not the current
default)."""


def _with_added_keys(data: dict[str, Any]) -> dict[str, Any]:
    data = dict(data)
    for (section, key), value in CONFIG_KEYS_ADDED.items():
        part = data.get(section)
        if isinstance(part, dict) and key not in part:
            data[section] = {**part, key: value}
    return data


def load_config(run_dir: Path) -> TrainConfig:
    """The run's :class:`TrainConfig`; ``RunDirError`` naming the file if absent or invalid."""
    path = Path(run_dir) / CONFIG_FILE
    check_run_dir(run_dir)
    try:
        raw = path.read_bytes()
        if len(raw) > MAX_JSON_BYTES:
            raise RunDirError(f"{path} is larger than {MAX_JSON_BYTES} bytes")
        data = yaml.load(raw.decode("utf-8"), Loader=NoAliasLoader)  # plain data, no aliases
        if not isinstance(data, dict):
            raise RunDirError(
                f"{path} is not a valid training configuration: it holds a "
                f"{type(data).__name__}, not a mapping"
            )
        return TrainConfig.from_dict(_with_added_keys(data), where=str(path))
    except UnicodeDecodeError as err:
        raise RunDirError(f"{path} is not UTF-8 text (byte {err.start})") from None
    except OSError as err:
        raise RunDirError(f"{path} cannot be read: {err.strerror or err}") from None
    except RunDirError:
        raise
    except (yaml.YAMLError, ValueError, TypeError, RecursionError) as err:
        text = str(err)
        text = text if len(text) <= 500 else text[:500] + " ..."
        raise RunDirError(f"{path} is not a valid training configuration: {text}") from None
