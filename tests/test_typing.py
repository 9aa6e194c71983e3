"""The package is typed: both controller backends satisfy ``sim.protocols.Controller``, and
``mypy tendon_walker_env`` (configured in pyproject.toml; CI runs it too) reports no error."""

from __future__ import annotations

import dataclasses
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from tendon_walker_env.config import GaitConfig, ResolvedGait, WalkerConfig
from tendon_walker_env.sim import model as walker_model
from tendon_walker_env.sim import native
from tendon_walker_env.sim.controller import STATE_OUTPUTS, NominalController
from tendon_walker_env.sim.protocols import Controller

ROOT = Path(__file__).resolve().parents[1]


def _protocol_members() -> set[str]:
    return {name for name in vars(Controller) if not name.startswith("_")}


def test_the_protocol_state_is_the_controllers_state_outputs():
    setup = set(native._SETUP_ATTRIBUTES) | {"sensors"}
    interface = {
        "reset",
        "update",
        "set_gait_command",
        "set_speed_profile",
        "export_state",
        "command_feedforward",
    }
    assert _protocol_members() == set(STATE_OUTPUTS) | setup | interface


def test_both_controllers_satisfy_the_protocol():
    walker = WalkerConfig()
    model = walker_model.build_model(walker)
    controllers = [NominalController(model, walker)]
    if native.available():
        controllers.append(native.NativeController(model, walker))
    for controller in controllers:
        assert isinstance(controller, Controller), type(controller).__name__
        missing = [name for name in _protocol_members() if not hasattr(controller, name)]
        assert not missing, (type(controller).__name__, missing)
        assert isinstance(controller.gait_cfg, ResolvedGait)


def test_a_resolved_gait_records_and_compares_as_the_gait_config_of_its_values():
    resolved = GaitConfig().resolved(0.7, 9.81)
    same = GaitConfig(**dataclasses.asdict(resolved))
    assert type(resolved) is ResolvedGait and resolved == same and same == resolved
    assert hash(resolved) == hash(same)
    assert list(dataclasses.asdict(resolved).items()) == list(dataclasses.asdict(same).items())
    assert isinstance(resolved.speed_mps, float)
    with pytest.raises(ValueError, match="speed_mps"):
        dataclasses.replace(resolved, speed_mps=None)


@pytest.mark.slow
def test_mypy_reports_no_error():
    if importlib.util.find_spec("mypy") is None:
        pytest.skip("mypy is not installed (pip install -e '.[dev]')")
    result = subprocess.run(
        [sys.executable, "-m", "mypy", "tendon_walker_env"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stdout + result.stderr
