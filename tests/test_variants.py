"""Named variants of a hyperparameter file: what a variant changes, how train/ppo.py and a
sweep pick them, and the errors for bad ones."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import yaml

from tendon_walker_env.config.hyperparameters import (
    hyperparameter_variants,
    load_hyperparameters,
    resolve_train_config,
)
from tendon_walker_env.training import sweep_spec

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "train"))
import ppo as ppo_cli

ENV_ID = "TendonWalker-v0"


def _file(tmp_path, entry) -> Path:
    path = tmp_path / "variants.yml"
    path.write_text(yaml.safe_dump({ENV_ID: entry}, sort_keys=False))
    return path


@pytest.fixture
def variants_file(tmp_path) -> Path:
    return _file(
        tmp_path,
        {
            "n_envs": 2,
            "env_kwargs": {"hold_cycles": 2, "residual_scale": 0.4},
            "mass_overrides": [{"max_mass_kg": 2.0, "env_kwargs": {"residual_scale": 0.3}}],
            "variants": {
                "plain": {},
                "stiff_hip": {"env_kwargs": {"hip_spring_stiffness_mg_per_l": 60.0}},
                "small_steps": {"env_kwargs": {"residual_scale": 0.2}, "n_envs": 4},
            },
        },
    )


def test_a_variant_goes_over_the_entry_and_its_mass_override_and_under_the_flags(variants_file):
    plain = resolve_train_config(variants_file)
    assert resolve_train_config(variants_file, variant="plain") == plain
    hip = resolve_train_config(variants_file, variant="stiff_hip")
    assert hip.env_kwargs["hip_spring_stiffness_mg_per_l"] == 60.0
    assert hip.replace(env_kwargs=plain.env_kwargs) == plain  # nothing else differs
    small = resolve_train_config(variants_file, env_kwargs={"mass_kg": 0.5}, variant="small_steps")
    assert small.env_kwargs["residual_scale"] == 0.2 and small.n_envs == 4  # over the override
    flagged = resolve_train_config(
        variants_file, env_kwargs={"residual_scale": 0.1}, variant="small_steps"
    )
    assert flagged.env_kwargs["residual_scale"] == 0.1  # the command line wins
    # Without a variant the file reads as if it had none.
    assert "variants" not in load_hyperparameters(variants_file, ENV_ID, 30.0)


def test_the_shipped_strings_file_differs_from_the_benchmark_in_the_strings_alone():
    benchmark = resolve_train_config("ppo", env_kwargs={"accel_mps2": 0.7})
    variants = hyperparameter_variants("strings", ENV_ID)
    assert {"none", "today"} <= set(variants)
    for name in variants:
        config = resolve_train_config("strings", env_kwargs={"accel_mps2": 0.7}, variant=name)
        changed = {
            key
            for key, value in config.env_kwargs.items()
            if value != benchmark.env_kwargs.get(key)
        }
        assert changed <= {"strings"} | {
            key for key in config.env_kwargs if key.endswith(("_stiffness_mg_per_l", "_slack_l"))
        }, (name, changed)
        assert config.replace(env_kwargs=benchmark.env_kwargs) == benchmark
    assert resolve_train_config("strings", variant="today") == resolve_train_config("ppo")
    assert resolve_train_config("strings", variant="none").env_kwargs["strings"] is False


@pytest.mark.parametrize(
    ("variants", "message"),
    [
        ([1, 2], "must be a mapping of name: entry data"),
        ({"a b": {}}, "a variant's name is letters"),
        ({"x": 3}, "must be a mapping (entry data"),
        ({"x": {"base": "ppo"}}, "base cannot be given in a variant"),
        ({"x": {"mass_overrides": []}}, "mass_overrides cannot be given in a variant"),
    ],
)
def test_a_malformed_variant_is_an_error_naming_it(tmp_path, variants, message):
    path = _file(tmp_path, {"variants": variants})
    with pytest.raises(ValueError) as error:
        resolve_train_config(path, variant="x")
    assert message in str(error.value)


def test_an_unknown_variant_lists_the_files_variants(variants_file, tmp_path):
    with pytest.raises(ValueError, match=r"no variant 'stiff' \(variants: plain, stiff_hip"):
        resolve_train_config(variants_file, variant="stiff")
    with pytest.raises(ValueError, match=r"variants: none\)"):
        resolve_train_config(_file(tmp_path, {}), variant="stiff")
    with pytest.raises(ValueError, match="unknown"):  # a variant's bad key, named
        resolve_train_config(_file(tmp_path, {"variants": {"x": {"nonsense": 1}}}), variant="x")


def test_train_ppo_trains_a_variant_and_refuses_it_with_resume(variants_file, tmp_path):
    args = ppo_cli.build_parser().parse_args(
        ["--hyperparams", str(variants_file), "--variant", "stiff_hip"]
    )
    config, _, _ = ppo_cli.resolve(args)
    assert config == resolve_train_config(variants_file, variant="stiff_hip")
    (tmp_path / "config.yaml").write_text("")  # resolve() refuses before reading it
    args = ppo_cli.build_parser().parse_args(["--resume", str(tmp_path), "--variant", "plain"])
    with pytest.raises(ValueError, match="--variant cannot be given"):
        ppo_cli.resolve(args)


def test_a_grid_over_variants_names_each_trial_by_its_variant_seed_by_seed(variants_file):
    spec = sweep_spec.SweepSpec(
        accels_mps2=(0.7,),
        masses_kg=(0.5, 30),
        seeds=2,
        hyperparams=str(variants_file),
        variants=("plain", "stiff_hip"),
    )
    configs = sweep_spec.trial_configs(spec)
    assert list(configs) == [
        f"{v}_accel0.7_mass{m}kg_seed{s}"
        for s in (0, 1)
        for v in ("plain", "stiff_hip")
        for m in ("0.5", "30")
    ]
    for name, config in configs.items():
        variant = sweep_spec.trial_variant(spec, name)
        assert name.startswith(variant + "_")
        expected = resolve_train_config(
            variants_file,
            env_kwargs={"accel_mps2": 0.7, "mass_kg": config.mass_kg},
            variant=variant,
        )
        assert config.env_kwargs == expected.env_kwargs
    with pytest.raises(ValueError, match="repeats a name"):
        sweep_spec.SweepSpec(hyperparams=str(variants_file), variants=("plain", "plain"))
    with pytest.raises(ValueError, match="one variant"):
        sweep_spec.SweepSpec(
            mode="search", hyperparams=str(variants_file), variants=("plain", "stiff_hip")
        )
    # The spec's record keeps the variants (a resumed sweep compares it).
    assert sweep_spec.SweepSpec.from_dict(spec.to_dict()) == spec
