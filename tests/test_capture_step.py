"""The nominal controller's capture step: the capture point it measures, the window it holds
the foot in, and the backward step."""

import math

import mujoco
import numpy as np
import pytest

from tendon_walker_env.config import ControllerConfig, GaitConfig, SensorConfig, WalkerConfig
from tendon_walker_env.sim.controller import NominalController
from tendon_walker_env.sim.gait import TOUCHDOWN_LEG_FRACTION
from tendon_walker_env.sim.model import build_model
from tendon_walker_env.sim.simulation import initial_state


def _controller(mass_kg, **cfg):
    walker = WalkerConfig(mass_kg=mass_kg)
    model = build_model(walker)
    data = mujoco.MjData(model)
    gait = GaitConfig(
        speed_mps=0.75 * math.sqrt(walker.leg_length_m / 0.721), speed_profile="single"
    )
    controller = NominalController(
        model, walker, gait, SensorConfig(ideal=True), ControllerConfig(capture_step=True, **cfg)
    )
    initial_state(model, data, walker, gait, np.random.default_rng(0))
    controller.reset(data, np.random.default_rng(1))
    return controller, model, data


@pytest.mark.parametrize("mass_kg", [0.5, 30.0, 80.0])
def test_the_capture_point_of_a_glide_is_the_centre_of_mass_plus_v_times_sqrt_h_over_g(mass_kg):
    """Every body moving forward at v (the root's x rate alone): the capture point is the
    centre of mass's offset ahead of the hip plus v sqrt(h / g), h = 0.95 L, so its slope
    in v is a time that scales as sqrt(L) (dimensional similarity across walkers)."""
    controller, model, data = _controller(mass_kg)
    mujoco.mj_forward(model, data)
    trunk = model.body("trunk").id
    offset_m = data.subtree_com[trunk, 0] - data.qpos[0]
    leg_m = controller.leg_length_m
    expected_s = math.sqrt(TOUCHDOWN_LEG_FRACTION * leg_m / controller.gravity_mps2)
    points = []
    for speed_mps in (-1.0, 0.0, 0.5, 1.5):
        controller.sensors.q[:] = data.qpos[controller.sensors._qpos_adr]
        controller.sensors.qd[:] = 0.0
        controller.sensors.qd[0] = speed_mps * math.sqrt(leg_m)  # the same Froude number
        controller._measure_capture_point()
        points.append(controller.capture_point_m)
        assert controller.capture_point_m == pytest.approx(
            offset_m + speed_mps * math.sqrt(leg_m) * expected_s, abs=1e-12
        )
    slope_s = (points[-1] - points[0]) / (2.5 * math.sqrt(leg_m))
    assert slope_s / math.sqrt(leg_m) == pytest.approx(
        math.sqrt(TOUCHDOWN_LEG_FRACTION / controller.gravity_mps2), rel=1e-9
    )


def _walk(capture_step, shove_msqrtgl=0.0, seconds=4.0, **cfg):
    """The default walk at 0.75 m/s on one backend for ``seconds``, a backward shove of
    ``shove_msqrtgl`` m sqrt(g L) over 20 ms at 1 s; returns the root's trajectory, the ticks
    the window moved the foot and the steps that landed behind the stance foot."""
    walker = WalkerConfig(mass_kg=30)
    model = build_model(walker)
    data = mujoco.MjData(model)
    gait = GaitConfig(speed_mps=0.75, speed_profile="single")
    controller = NominalController(
        model, walker, gait, SensorConfig(), ControllerConfig(capture_step=capture_step, **cfg)
    )
    initial_state(model, data, walker, gait, np.random.default_rng(0), noise_scale=1.0)
    controller.reset(data, np.random.default_rng(1))
    trunk = model.body("trunk").id
    force_n = -shove_msqrtgl * 30.0 * math.sqrt(9.81 * walker.leg_length_m) / 0.02
    trajectory, active, backward = [], 0, 0
    for tick in range(round(seconds / controller.control_period_s)):
        shoving = 1.0 <= tick * controller.control_period_s < 1.02
        data.xfrc_applied[trunk, 0] = force_n if shoving else 0.0
        data.ctrl[:] = controller.update(data)
        mujoco.mj_step(model, data)
        trajectory.append(data.qpos.copy())
        active += controller.capture_active
        if controller.step_completed:
            new = controller.stance_side
            backward += controller._reach_m[new] > controller._reach_m[1 - new]
    return np.array(trajectory), active, backward


def test_a_walk_that_stays_in_the_window_is_the_walk_without_the_capture_step():
    """The window as wide as it goes: the foot never leaves it and the body never falls
    back past the stance foot, so every state is the gait's own, bit for bit."""
    plain, _, plain_backward = _walk(False)
    wide, active, backward = _walk(True, capture_behind_l=1.0, capture_ahead_l=1.0)
    assert active == 0 and backward == plain_backward == 0
    np.testing.assert_array_equal(wide, plain)


def test_a_backward_shove_brings_a_backward_step_only_with_the_capture_step():
    """0.5 m sqrt(g L) backward (40 N s at 30 kg, the body's speed down by 1.3 m/s): the
    capture step shortens the swing and lands it behind the stance foot; the gait alone
    never steps backward."""
    _, plain_active, plain_backward = _walk(False, 0.5)
    _, active, backward = _walk(True, 0.5)
    assert plain_active == 0 and plain_backward == 0
    assert active > 0 and backward >= 1


@pytest.mark.parametrize(
    ("field", "value"),
    [("capture_step", "yes"), ("capture_behind_l", -0.1), ("capture_ahead_l", 1.5)],
)
def test_bad_capture_settings_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        ControllerConfig(**{field: value})


def _script(name):
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "eval" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def test_the_figure_script_walks_both_and_writes_its_files(tmp_path):
    out = tmp_path / "capture"
    script = _script("capture_step")
    assert script.main(["--out", str(out), "--seconds", "2.5", "--at", "1.0"]) == 0
    text = (out / "capture_step.md").read_text()
    assert "- with the capture step:" in text and "- without it:" in text
    assert (out / "capture_step.png").stat().st_size > 10_000
    import csv

    with (out / "capture_step.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert {r["capture_step"] for r in rows} == {"True", "False"}
    with_step = [r for r in rows if r["capture_step"] == "True"]
    assert all(math.isfinite(float(r["capture_point_x_m"])) for r in with_step)


@pytest.mark.parametrize("flag", [["--impulse", "-1"], ["--speed", "nan"], ["--seconds", "0.1"]])
def test_the_figure_script_refuses_a_bad_flag_before_walking(tmp_path, capsys, flag):
    out = tmp_path / "never"
    with pytest.raises(SystemExit) as exit_info:
        _script("capture_step").main(["--out", str(out), *flag])
    assert exit_info.value.code == 2
    assert flag[0] in capsys.readouterr().err
    assert not out.exists()
