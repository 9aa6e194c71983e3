"""Where the energy goes: the actuators' positive and negative work per leg joint and each
kind of string's stored and returned energy, in every step result, in the env's info
(episode sums) and in the episode metrics; both backends give the same bits."""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pytest

from tendon_walker_env import ENV_ID
from tendon_walker_env.config import ControllerConfig, WalkerConfig
from tendon_walker_env.config.goals import METRIC_GOALS
from tendon_walker_env.envs.tendon_walker import ENERGY_FLOW_INFO
from tendon_walker_env.evaluation.evaluator import Evaluation, make_env
from tendon_walker_env.sim import model as walker_model
from tendon_walker_env.sim import native
from tendon_walker_env.sim.simulation import Simulation, StepResult
from tendon_walker_env.tasks.metrics import EpisodeMetrics

JOINT_WORKS = tuple(f"{joint}_positive_work_j" for joint in walker_model.LEG_JOINTS)
JOINT_NEGATIVE_WORKS = tuple(f"{joint}_negative_work_j" for joint in walker_model.LEG_JOINTS)
STRING_FLOWS = tuple(
    f"{string.name}_{flow}_j" for string in walker_model.STRINGS for flow in ("stored", "returned")
)
FLOW_FIELDS = JOINT_WORKS + JOINT_NEGATIVE_WORKS + STRING_FLOWS
TICKS_PER_STEP = 10
"""Control ticks per step of the simulations here: the env's policy period at the defaults."""


def _simulation(backend: str = "native", **walker: object) -> Simulation:
    sim = Simulation(
        WalkerConfig(**walker),
        controller_cfg=ControllerConfig(backend=backend),
        ticks_per_step=TICKS_PER_STEP,
        residual_scale=0.2,
    )
    sim.reset(np.random.default_rng(0), 0.5)
    return sim


def _kind_energies_j(sim: Simulation) -> np.ndarray:
    """Each kind of string's elastic energy now (``model.string_energy_j`` of its tendons)."""
    kinds = np.array(walker_model.string_kinds())
    return np.array(
        [
            walker_model.string_energy_j(sim.model, sim.data, sim.string_ids[kinds == k])
            for k in range(len(walker_model.STRINGS))
        ]
    )


def test_the_flow_fields_follow_the_existing_step_results():
    """The existing results keep their places; the flow follows them."""
    assert StepResult._fields[: -len(FLOW_FIELDS)][-1] == "x_velocity_mps"
    assert StepResult._fields[-len(FLOW_FIELDS) :] == FLOW_FIELDS
    assert set(ENERGY_FLOW_INFO.values()) == set(FLOW_FIELDS)


@pytest.mark.parametrize("actuation", ["proximal", "direct"])
def test_each_actuator_belongs_to_the_joint_it_is_named_for(actuation):
    model = walker_model.build_model(WalkerConfig(actuation=actuation))
    joints = walker_model.actuator_joints(model)
    names = walker_model.actuator_names(actuation)
    assert [walker_model.LEG_JOINTS[j] for j in joints] == [n.split("_")[0] for n in names]


@pytest.mark.parametrize("mass_kg", [30.0, 0.5])
def test_the_joint_works_add_up_to_the_positive_work(mass_kg):
    """On a nominal walk, every step: hip + knee + ankle = positive_work_j (to rounding),
    each joint's work >= 0, and all three do work over the walk."""
    sim = _simulation(mass_kg=mass_kg)
    totals = np.zeros(3)
    for _ in range(150):
        result = sim.step(np.zeros(sim.action_size))
        assert sim.healthy(result)
        works = np.array([getattr(result, name) for name in JOINT_WORKS])
        assert np.all(works >= 0.0)
        assert works.sum() == pytest.approx(result.positive_work_j, rel=1e-12, abs=0.0)
        totals += works
    assert np.all(totals > 0.0)


@pytest.mark.parametrize("backend", ["native", "python"])
@pytest.mark.parametrize("mass_kg", [30.0, 0.5])
def test_positive_minus_negative_joint_work_is_the_net_work(backend, mass_kg):
    """On a nominal walk, every step: the joints' positive minus negative work, summed over
    the joints, is ``net_work_j`` and their sum is ``absolute_work_j`` (to rounding); each
    joint's negative work is >= 0, and every joint absorbs work over the walk."""
    sim = _simulation(backend, mass_kg=mass_kg)
    totals = np.zeros(3)
    for _ in range(150):
        result = sim.step(np.zeros(sim.action_size))
        assert sim.healthy(result)
        positive = np.array([getattr(result, name) for name in JOINT_WORKS])
        negative = np.array([getattr(result, name) for name in JOINT_NEGATIVE_WORKS])
        assert np.all(negative >= 0.0)
        net_j = float(np.sum(positive - negative))
        assert net_j == pytest.approx(result.net_work_j, rel=1e-9, abs=0.0)
        absolute_j = float(np.sum(positive + negative))
        assert absolute_j == pytest.approx(result.absolute_work_j, rel=1e-12, abs=0.0)
        totals += negative
    assert np.all(totals > 0.0)


@pytest.mark.parametrize("backend", ["native", "python"])
def test_stored_minus_returned_is_the_change_of_each_strings_energy(backend):
    """Over an episode of random residuals, each kind's stored minus returned energy is the
    change of its strings' energy (relative to the energy that flowed), and the kinds' energy
    adds up to ``string_energy_j``."""
    sim = _simulation(backend)
    rng = np.random.default_rng(1)
    start_j = _kind_energies_j(sim)
    stored, returned = np.zeros(3), np.zeros(3)
    for _ in range(200):
        result = sim.step(rng.uniform(-0.5, 0.5, sim.action_size))
        assert not result.diverged
        flows = np.array([getattr(result, name) for name in STRING_FLOWS]).reshape(3, 2)
        assert np.all(flows >= 0.0)
        stored += flows[:, 0]
        returned += flows[:, 1]
        assert _kind_energies_j(sim).sum() == pytest.approx(result.string_energy_j, rel=1e-12)
    change_j = _kind_energies_j(sim) - start_j
    assert np.all(stored[:2] > 1.0)  # the achilles strings and knee springs work every step
    for k in range(3):
        scale = max(stored[k], returned[k])
        assert stored[k] - returned[k] == pytest.approx(change_j[k], rel=1e-9, abs=1e-9 * scale)


def test_the_envs_episode_sums_are_conserved_and_add_up():
    """``info``: the joint works add up to ``actuator_positive_work``; each kind's stored
    minus returned work is the change of its strings' energy since the first step."""
    env = make_env(ENV_ID, {"accel_mps2": 0.7}, max_episode_steps=200)
    _, info = env.reset(seed=2)
    assert all(info[key] == 0.0 for key in ENERGY_FLOW_INFO)
    inner = env.unwrapped
    sim = inner._simulation
    start_j = _kind_energies_j(sim)
    rng = np.random.default_rng(2)
    for _ in range(200):
        *_, terminated, truncated, info = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape))
        assert not terminated
        joints = sum(info[f"{joint}_positive_work"] for joint in walker_model.LEG_JOINTS)
        assert joints == pytest.approx(info["actuator_positive_work"], rel=1e-12)
        absorbed = sum(info[f"{joint}_negative_work"] for joint in walker_model.LEG_JOINTS)
        assert joints + absorbed == pytest.approx(info["actuator_absolute_work"], rel=1e-12)
    change_j = _kind_energies_j(sim) - start_j
    for k, string in enumerate(walker_model.STRINGS):
        stored, returned = info[f"{string.name}_stored_work"], info[f"{string.name}_returned_work"]
        scale = max(stored, returned)
        assert stored - returned == pytest.approx(change_j[k], rel=1e-9, abs=1e-9 * scale)
    assert truncated
    # The episode metrics: the joints' costs of transport add up to the cost of transport.
    metrics = info["episode_metrics"]
    joints_cot = [metrics[f"cost_of_transport_{joint}"] for joint in walker_model.LEG_JOINTS]
    assert min(joints_cot) > 0.0
    assert sum(joints_cot) == pytest.approx(metrics["cost_of_transport"], rel=1e-12)
    assert metrics["cost_of_transport"] == info["cost_of_transport"]
    cycles = info["cycle_count"]
    assert cycles >= 2
    for string in walker_model.STRINGS:
        for flow in ("stored", "returned"):
            per_cycle = metrics[f"{string.name}_{flow}_j_per_cycle"]
            # Every increment of cycle_count is a completed cycle: the reset's count is 0.
            assert per_cycle == pytest.approx(info[f"{string.name}_{flow}_work"] / cycles)


@pytest.mark.parametrize("backend", ["native", "python"])
def test_without_strings_every_string_flow_is_zero(backend):
    sim = _simulation(backend, strings=False)
    rng = np.random.default_rng(3)
    for _ in range(50):
        result = sim.step(rng.uniform(-0.5, 0.5, sim.action_size))
        assert [getattr(result, name) for name in STRING_FLOWS] == [0.0] * len(STRING_FLOWS)
        assert result.hip_positive_work_j > 0.0


@pytest.mark.skipif(not native.available(), reason="the compiled controller is not built")
@pytest.mark.parametrize("walker", [{}, {"actuation": "direct", "mass_kg": 3.0}])
def test_both_backends_give_the_same_bits_for_every_flow(walker):
    """200 steps of nonzero random residuals: every flow field's bytes are the same."""
    sims = [_simulation(backend, **walker) for backend in ("python", "native")]
    rng = np.random.default_rng(4)
    absorbed = np.zeros(len(JOINT_NEGATIVE_WORKS))
    for step in range(200):
        action = rng.uniform(-1.0, 1.0, sims[0].action_size)
        reference, compiled = (sim.step(action) for sim in sims)
        for name in FLOW_FIELDS:
            a, b = getattr(reference, name), getattr(compiled, name)
            assert np.float64(a).tobytes() == np.float64(b).tobytes(), (step, name, a, b)
        absorbed += [getattr(reference, name) for name in JOINT_NEGATIVE_WORKS]
        if not sims[0].healthy(reference):
            break
    assert step > 50
    assert np.all(absorbed > 0.0)  # the negative works compared are not all zeros


@pytest.mark.skipif(not native.available(), reason="the compiled controller is not built")
@pytest.mark.parametrize("speed", [1e3, 1e12])
def test_a_diverged_step_gives_the_same_finite_flow_in_both_backends(speed):
    sims = [_simulation(backend) for backend in ("python", "native")]
    for sim in sims:
        sim.data.qvel[:] = speed
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy warning from non-finite lengths either
        reference, compiled = (sim.step(np.zeros(sim.action_size)) for sim in sims)
    assert reference.diverged and compiled.diverged
    for name in FLOW_FIELDS:
        a, b = getattr(reference, name), getattr(compiled, name)
        assert math.isfinite(a) and a >= 0.0
        assert np.float64(a).tobytes() == np.float64(b).tobytes(), (name, a, b)


def _fed_metrics(infos: list[dict]) -> dict[str, float]:
    metrics = EpisodeMetrics(dt_s=0.1, nominal_command=slice(0, 1), residual_scale=0.1)
    base = {
        "cycle_count": 0,
        "x_position": 0.0,
        "target_accel": 0.0,
        "target_velocity": 1.0,
        "root_x_velocity": 1.0,
        "tracking_rms": 0.0,
        "recovery_ratio": None,
        "recovery_ratio_cavagna": None,
        "cost_of_transport": None,
        "foot_contact": True,
    }
    metrics.reset(np.zeros(1), base)
    for info in infos:
        metrics.step(np.zeros(1), np.zeros(1), 0.0, False, {**base, **info})
    return metrics.summary()


def test_episode_flow_metrics_are_nan_without_a_value():
    """No cost of transport, no cycle or no info value: NaN; no positive work: 0."""
    flow = [m for m in METRIC_GOALS if m.startswith("cost_of_transport_") or "per_cycle" in m]
    assert len(flow) == 9
    sums = {key: 1.0 for key in ENERGY_FLOW_INFO}
    m = _fed_metrics([{**sums, "actuator_positive_work": 3.0}])
    assert all(math.isnan(m[name]) for name in flow)
    m = _fed_metrics([{"cost_of_transport": 0.5, "cycle_count": 1}])  # the keys missing
    assert all(math.isnan(m[name]) for name in flow)
    still = {**dict.fromkeys(ENERGY_FLOW_INFO, 0.0), "actuator_positive_work": 0.0}
    m = _fed_metrics([{**still, "cost_of_transport": 0.0, "cycle_count": 2}])
    assert all(m[name] == 0.0 for name in flow)


def test_an_evaluation_without_a_metric_ranks_below_every_one_with_it():
    """A record made with fewer metrics (an older run's best) scores -inf by a new one."""
    old = Evaluation(1, (0,), {"return": 1.0}, {"return": 0.0}, (), ())
    assert old.score("cost_of_transport_hip") == -math.inf
    new = Evaluation(2, (0,), {"cost_of_transport_hip": 0.3}, {}, (), ())
    assert new.score("cost_of_transport_hip") == -0.3


def test_the_elastic_bound_without_its_sums_or_a_complete_cycle_is_nan():
    """Without the joints' episode sums (an older info) or with one cycle boundary only:
    NaN; with no positive work over the complete cycles: 0."""
    sums = {key: 1.0 for key in ENERGY_FLOW_INFO}
    works = {**sums, "actuator_positive_work": 3.0}
    m = _fed_metrics([{**works, "cycle_count": 1}, {**works, "cycle_count": 1}])
    assert math.isnan(m["elastic_bound_share"])
    older = [{"actuator_positive_work": 3.0 * c, "cycle_count": c} for c in range(1, 4)]
    assert math.isnan(_fed_metrics(older)["elastic_bound_share"])
    still = {**dict.fromkeys(ENERGY_FLOW_INFO, 0.0), "actuator_positive_work": 0.0}
    m = _fed_metrics([{**still, "cycle_count": c} for c in range(1, 4)])
    assert m["elastic_bound_share"] == 0.0


def _elastic_bound_share(infos: list[dict]) -> float:
    """``elastic_bound_share`` recomputed from an episode's infos, reset's first."""
    ends = [
        info
        for before, info in itertools.pairwise(infos)
        if info["cycle_count"] > before["cycle_count"]
    ]
    bound_j = work_j = 0.0
    for start, end in itertools.pairwise(ends):
        work_j += end["actuator_positive_work"] - start["actuator_positive_work"]
        for joint in walker_model.LEG_JOINTS:
            positive, negative = (
                end[f"{joint}_{sign}_work"] - start[f"{joint}_{sign}_work"]
                for sign in ("positive", "negative")
            )
            bound_j += min(positive, negative)
    return bound_j / work_j


@pytest.mark.parametrize("mass_kg", [30.0, 0.5])
def test_the_elastic_bound_share_of_a_nominal_walk(mass_kg):
    """On a nominal episode it is in [0, 1] (it never exceeds the positive work it bounds)
    and equals its recomputation from the episode's infos; an episode that ends before its
    second cycle boundary has no complete cycle and gives NaN."""
    env = make_env(ENV_ID, {"mass_kg": mass_kg}, max_episode_steps=300)
    _, info = env.reset(seed=5)
    infos = [info]
    for _ in range(300):
        *_, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        assert not terminated
        infos.append(info)
    assert truncated
    assert infos[-1]["cycle_count"] >= 3
    share = info["episode_metrics"]["elastic_bound_share"]
    assert 0.0 < share < 1.0
    assert share == pytest.approx(_elastic_bound_share(infos), rel=1e-12)
    env = make_env(ENV_ID, {"mass_kg": mass_kg}, max_episode_steps=20)
    env.reset(seed=5)
    truncated = False
    while not truncated:
        *_, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        assert not terminated
    assert info["cycle_count"] <= 1
    assert math.isnan(info["episode_metrics"]["elastic_bound_share"])
