"""The strings as a design: each string's stiffness [m g / L] and slack [L] are walker and env
keywords; their defaults are the nominal strings bit for bit; a design scales with the mass
by dynamic similarity; the nominal controller's internal model has the design it is given."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

from tendon_walker_env import ENV_ID
from tendon_walker_env.analysis.scaling import STANDARD_GRAVITY_MPS2
from tendon_walker_env.config import WalkerConfig
from tendon_walker_env.sim import model as walker_model

DESIGN = {
    "achilles_stiffness_mg_per_l": 120.0,
    "knee_spring_stiffness_mg_per_l": 5.0,
    "hip_spring_stiffness_mg_per_l": 0.0,
    "achilles_slack_l": -0.01,
    "knee_spring_slack_l": 0.02,
    "hip_spring_slack_l": 0.0,
}


def _strings(model):
    ids = walker_model.string_ids(model)
    return model.tendon_stiffness[ids].copy(), model.tendon_lengthspring[ids, 1].copy()


def test_the_default_design_is_the_nominal_strings_bit_for_bit():
    nominal = {}
    for spec in walker_model.STRINGS:
        nominal[f"{spec.name}_stiffness_mg_per_l"] = spec.dimensionless_stiffness
        nominal[f"{spec.name}_slack_l"] = spec.slack_stretch
    for mass in (0.5, 30.0, 80.0):
        default = walker_model.build_model(WalkerConfig(mass_kg=mass))
        explicit = walker_model.build_model(WalkerConfig(mass_kg=mass, **nominal))
        for a, b in zip(_strings(default), _strings(explicit), strict=True):
            assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("mass_kg", [0.5, 30.0, 80.0])
def test_a_design_sets_each_string_and_keeps_its_units_at_every_mass(mass_kg):
    cfg = WalkerConfig(mass_kg=mass_kg, **DESIGN)
    model = walker_model.build_model(cfg)
    nominal = walker_model.build_model(WalkerConfig(mass_kg=mass_kg))
    stiffness, slack = _strings(model)
    _, nominal_slack = _strings(nominal)
    leg, weight = cfg.leg_length_m, mass_kg * STANDARD_GRAVITY_MPS2
    nominal_stretch = {s.name: s.slack_stretch for s in walker_model.STRINGS}
    for i, name in enumerate(walker_model.string_names()):
        string = name.rsplit("_", 1)[0]
        # k L / (m g) is the design's number at every mass (dynamic similarity).
        assert stiffness[i] * leg / weight == pytest.approx(DESIGN[f"{string}_stiffness_mg_per_l"])
        moved_l = DESIGN[f"{string}_slack_l"] - nominal_stretch[string]
        assert (slack[i] - nominal_slack[i]) / leg == pytest.approx(moved_l, abs=1e-12)


def test_the_env_keywords_build_the_design_and_the_controller_models_it():
    env = gymnasium.make(ENV_ID, **DESIGN, controller_backend="python").unwrapped
    assert env.walker_config == WalkerConfig(**DESIGN)
    ids = walker_model.string_ids(env.model)
    np.testing.assert_array_equal(
        env.controller.id_model.tendon_stiffness[ids], env.model.tendon_stiffness[ids]
    )
    assert env.nominal_settings()["walker"]["achilles_stiffness_mg_per_l"] == 120.0
    # The hip strings are off, the Achilles pretensioned: a different walk than the nominal.
    plain = gymnasium.make(ENV_ID, controller_backend="python").unwrapped
    assert not np.array_equal(_strings(env.model)[0], _strings(plain.model)[0])
    env.reset(seed=0)
    plain.reset(seed=0)
    zero = np.zeros(env.action_space.shape)
    for _ in range(20):
        info = env.step(zero)[-1]
        plain_info = plain.step(zero)[-1]
    assert info["x_position"] != plain_info["x_position"]


@pytest.mark.parametrize(
    ("keyword", "value"),
    [
        ("achilles_stiffness_mg_per_l", -1.0),
        ("hip_spring_slack_l", 0.5),
        ("knee_spring_slack_l", "0"),
    ],
)
def test_a_bad_design_is_refused_by_name(keyword, value):
    with pytest.raises(ValueError, match=keyword):
        gymnasium.make(ENV_ID, **{keyword: value})
