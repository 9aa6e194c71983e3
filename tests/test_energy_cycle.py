"""Fig. 4 from the MuJoCo walker (``eval/energy_cycle.py --source nominal|policy``): the drawn
cycles are the env's own cycles and samples, their recovery ratios are energetics' on exactly
those samples (and the env's), and a bad flag is refused before any walk, writing nothing.
Short walks: one or two held-out seeds of the 80 kg push-off walk (about 0.3 s each)."""

from __future__ import annotations

import csv
import importlib.util
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import gymnasium
import mujoco
import numpy as np
import pytest

import tendon_walker_env
from tendon_walker_env.analysis import energetics
from tendon_walker_env.evaluation import energy_cycle
from tendon_walker_env.evaluation import evaluator as evaluation

if TYPE_CHECKING:
    from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "docs" / "runs" / "mass80_accel0.7_seed0"
WALKER: dict[str, Any] = {"mass_kg": 80.0, "pre_push_off": True}
SEEDS = evaluation.held_out_seeds(2)


def _script():
    spec = importlib.util.spec_from_file_location("energy_cycle_cli", ROOT / "eval/energy_cycle.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


CLI = _script()


def _summary(path: Path) -> list[dict[str, str]]:
    with (path / "energy_cycle_summary.csv").open() as handle:
        return list(csv.DictReader(handle))


def _walker() -> tuple[float, float]:
    """The walker's mass (the model's) and gravity [kg, m/s^2]."""
    env = gymnasium.make(tendon_walker_env.ENV_ID, **WALKER)
    model = cast("TendonWalkerEnv", env.unwrapped).model
    env.close()
    return mujoco.mj_getTotalmass(model), -model.opt.gravity[2]


@pytest.fixture(scope="module")
def drawn() -> tuple[energy_cycle.SteadyWalk, list[energy_cycle.DrawnCycle]]:
    return energy_cycle.draw_cycles(tendon_walker_env.ENV_ID, WALKER, 1.5, (0.71, -0.71), SEEDS)


def test_info_carries_the_com_sample_the_recovery_ratio_is_computed_from():
    env = gymnasium.make(tendon_walker_env.ENV_ID, **WALKER)
    inner = cast("TendonWalkerEnv", env.unwrapped)
    _, info = env.reset(seed=0)
    trunk = inner.model.body("trunk").id
    for _ in range(5):
        assert info["com_height"] == inner.data.subtree_com[trunk, 2]
        assert info["com_x_velocity"] == inner.data.subtree_linvel[trunk, 0]
        assert info["com_z_velocity"] == inner.data.subtree_linvel[trunk, 2]
        info = env.step(np.zeros(env.action_space.shape))[4]
    env.close()


def test_the_drawn_cycles_ratios_are_energetics_on_exactly_their_samples_and_the_envs(drawn):
    _, cycles = drawn
    mass, gravity = _walker()
    for cycle in cycles:
        energies = energetics.com_energies(
            cycle.com_height_m, cycle.com_vx_mps, cycle.com_vz_mps, mass, gravity
        )
        rr = energetics.recovery_ratio(energies.e_kv_j, energies.e_kf_j, energies.e_p_j)
        rc = energetics.recovery_ratio_cavagna(energies.e_kv_j, energies.e_kf_j, energies.e_p_j)
        assert cycle.recovery.recovery_ratio == pytest.approx(rr.recovery_ratio, rel=1e-12)
        assert cycle.cavagna.recovery_ratio == pytest.approx(rc.recovery_ratio, rel=1e-12)
        # The env computed its ratio for this cycle from the same samples.
        assert cycle.recovery.recovery_ratio == pytest.approx(cycle.cycle["recovery_ratio"])
        assert cycle.agrees_with_env
        # One sample per env step, boundary to boundary.
        steps = round(cycle.cycle["duration_s"] / (cycle.t_s[1] - cycle.t_s[0]))
        assert cycle.t_s.size == steps + 1 > 20


def test_the_drawn_cycle_is_the_commanded_one_or_the_next_closest_to_the_command(drawn):
    steady, cycles = drawn
    assert 0.7 < steady.cycle_s < 1.1 and abs(steady.speed_mps - 1.5) < 0.1  # the push-off walk
    for cycle in cycles:
        assert cycle.offset in range(energy_cycle.LAG_CYCLES + 1)
        assert len(cycle.candidate_accels_mps2) > 1
        misses = [abs(a - cycle.accel_mps2) for a in cycle.candidate_accels_mps2]
        assert abs(cycle.achieved_accel_mps2 - cycle.accel_mps2) == min(misses)
        assert math.copysign(1.0, cycle.achieved_accel_mps2) == math.copysign(1.0, cycle.accel_mps2)


def test_cli_nominal_writes_the_samples_its_summary_is_computed_from(tmp_path, capsys):
    out = tmp_path / "nominal"
    assert CLI.main(["--source", "nominal", "--seeds", "2", "--out", str(out)]) == 0
    assert "commanded v_in=1.5 m/s" in capsys.readouterr().out
    samples = np.genfromtxt(out / "energy_cycle.csv", delimiter=",", names=True)
    summary = _summary(out)
    assert [float(row["accel_mps2"]) for row in summary] == [0.71, -0.71]
    mass, _ = _walker()
    for row in summary:
        accel = float(row["accel_mps2"])
        cycle = samples[samples["accel_mps2"] == accel]
        rr = energetics.recovery_ratio(cycle["e_kv_j"], cycle["e_kf_j"], cycle["e_p_j"])
        rc = energetics.recovery_ratio_cavagna(cycle["e_kv_j"], cycle["e_kf_j"], cycle["e_p_j"])
        assert float(row["recovery_ratio"]) == pytest.approx(rr.recovery_ratio, rel=1e-9)
        assert float(row["recovery_ratio_cavagna"]) == pytest.approx(rc.recovery_ratio, rel=1e-9)
        assert float(row["env_recovery_ratio"]) == pytest.approx(rr.recovery_ratio, rel=1e-9)
        # E_kf at the cycle's start is 0.5 m v^2 of the recorded COM speed.
        assert cycle["e_kf_j"][0] == pytest.approx(0.5 * mass * cycle["com_vx_mps"][0] ** 2)
        # The accelerating cycle gains forward kinetic energy, the decelerating one loses it.
        change = cycle["e_kf_j"][-1] - cycle["e_kf_j"][0]
        assert np.sign(change) == np.sign(accel) == np.sign(float(row["e_kf_change_j"]))
        assert float(row["peak_string_j"]) == pytest.approx(cycle["e_string_j"].max())
        assert row["pre_push_off"] == "True"
    for name in ("energy_cycle.png", "energy_cycle_vs_analytic.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--run-dir", str(RUN)], "--run-dir is for --source policy"),
        (["--source", "policy"], "--source policy needs --run-dir"),
        (["--source", "policy", "--run-dir", str(ROOT / "no_such_run")], "--run-dir"),
        (["--source", "nominal", "--speed", "2.0"], "speed governor"),  # walked at 1.85 m/s
        (["--source", "nominal", "--speed", "3"], "not a walk"),
        (["--source", "nominal", "--env-kwargs", "speed_mps=1"], "the Fig. 4 walk sets"),
        (["--env-kwargs", "pre_push_off=false"], "--env-kwargs is for --source nominal"),
        (["--seeds", "2"], "--seeds is for"),
        (["--source", "nominal", "--seeds", "0"], "--seeds"),
    ],
)
def test_a_bad_flag_exits_2_naming_it_and_writes_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as done:
        CLI.main([*argv, "--out", str(out)])
    err = capsys.readouterr().err
    assert done.value.code == 2
    assert message in err.splitlines()[-1] and "Traceback" not in err
    assert not out.exists()


def test_a_walk_that_falls_before_the_cycle_exits_1_with_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["--source", "nominal", "--seeds", "1", "--out", str(out)]
    # The walker counts as fallen from its first steps: its hip is below 95 % of its leg.
    assert CLI.main([*argv, "--env-kwargs", "healthy_height_fraction=0.95"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "fell before the cycle" in err[0] and "allowed" in err[0]
    assert not out.exists()


def test_a_corrupt_run_directory_exits_2_naming_the_file(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text(RUN.joinpath("config.yaml").read_text())
    (run / "metadata.json").write_text("{")
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as done:
        CLI.main(["--source", "policy", "--run-dir", str(run), "--out", str(out)])
    assert done.value.code == 2
    assert "metadata.json" in capsys.readouterr().err.splitlines()[-1]
    assert not out.exists()


@pytest.mark.slow
def test_cli_policy_walks_the_runs_checkpoint_on_its_mass(tmp_path, capsys):
    out = tmp_path / "policy"
    argv = ["--source", "policy", "--run-dir", str(RUN), "--seeds", "1", "--speed", "1.0"]
    assert CLI.main([*argv, "--out", str(out)]) == 0
    summary = _summary(out)
    for row in summary:
        assert float(row["recovery_ratio"]) == pytest.approx(float(row["env_recovery_ratio"]))
        assert (row["run"], row["pre_push_off"]) == (str(RUN), "False")  # the run's own walk
    assert "MuJoCo walker" in capsys.readouterr().out
