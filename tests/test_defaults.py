"""Every default is written once: in the typed configs.

- A shipped hyperparameter file holds only overrides: no key whose value equals the default
  it overrides (the dataclass's, its ``base`` file's, or, in a mass override, the entry's).
- An ``EnvConfig`` field that mirrors a field of another config (``GaitConfig``,
  ``SensorConfig``, ``WalkerConfig``, ``ControllerConfig``) takes its default from that
  config's class attribute instead of writing a literal of its own.
- ``TendonWalkerEnv.__init__``'s keyword defaults are ``EnvConfig``'s class attributes, and
  each config docstring's "default X" agrees with the field's default.

Each check is a function of its input (a YAML entry, a source text, a docstring), run here on
the shipped files and classes and on a planted duplicate, which it must report.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import re
import textwrap
from collections.abc import Mapping
from typing import Any

import pytest
import yaml

from tendon_walker_env.config import env as env_config_module
from tendon_walker_env.config import hyperparameters as config_hyperparams
from tendon_walker_env.config.env import SECTIONS, EnvConfig
from tendon_walker_env.config.hyperparameters import hyperparameter_file, shipped_hyperparameters
from tendon_walker_env.config.train import NetArch, PolicyConfig, PPOConfig, TrainConfig
from tendon_walker_env.config.walk import ControllerConfig, GaitConfig, SensorConfig, WalkerConfig
from tendon_walker_env.envs import tendon_walker as env_module
from tendon_walker_env.tasks.reward_terms import reward_terms

ENV_ID = "TendonWalker-v0"
MIRRORED_CONFIGS = (GaitConfig, SensorConfig, WalkerConfig, ControllerConfig)


# --------------------------------------------------------------------------- the checks
def config_defaults() -> dict[str, Any]:
    """Every default a hyperparameter entry can override, as YAML would write it."""
    defaults = TrainConfig().to_dict()
    keywords = EnvConfig().keywords()
    for term in reward_terms():
        keywords[f"{term.name}_reward_weight"] = term.weight
        keywords[f"{term.name}_reward_scale"] = term.scale
    defaults["env_kwargs"] = {
        k: list(v) if isinstance(v, tuple) else v for k, v in keywords.items()
    }
    return defaults


def _same(value: Any, default: Any) -> bool:
    if isinstance(value, bool) or isinstance(default, bool):
        return type(value) is type(default) and value == default
    if isinstance(value, int | float) and isinstance(default, int | float):
        return math.isclose(value, default, rel_tol=0.0, abs_tol=0.0) or value == default
    if isinstance(value, list | tuple) and isinstance(default, list | tuple):
        return len(value) == len(default) and all(map(_same, value, default))
    if isinstance(value, Mapping) and isinstance(default, Mapping):
        return set(value) == set(default) and all(_same(value[k], default[k]) for k in value)
    return value == default


def repeated_values(entry: Mapping[str, Any], under: Mapping[str, Any], where: str) -> list[str]:
    """``"where.key: value repeats ..."`` for every leaf of ``entry`` equal to ``under``'s."""
    found = []
    for key, value in entry.items():
        if key not in under:
            continue
        here = f"{where}.{key}"
        if isinstance(value, Mapping) and isinstance(under[key], Mapping) and key != "net_arch":
            found += repeated_values(value, under[key], here)
        elif _same(value, under[key]):
            found.append(f"{here}: {value!r} repeats the value it overrides")
    return found


def _merge(base: Mapping[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for key, value in top.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def duplicated_in_file(text: str, name: str, base_entry: Mapping[str, Any] | None) -> list[str]:
    """Every value of the file ``text`` (its ``ENV_ID`` entry) that repeats what it overrides:
    the configs' default, or its ``base`` file's ``base_entry`` (at no mass override) over
    them; a mass override's values are compared with the entry's."""
    entry = dict(yaml.safe_load(text)[ENV_ID])
    entry.pop("base", None)
    overrides = entry.pop("mass_overrides", [])
    found = []
    if "mass_overrides" in yaml.safe_load(text)[ENV_ID] and not overrides:
        found.append(f"{name}.mass_overrides: [] repeats the default (none)")
    under = _merge(config_defaults(), base_entry or {})
    found += repeated_values(entry, under, name)
    resolved = _merge(under, entry)
    for index, override in enumerate(overrides):
        override = {k: v for k, v in override.items() if k != "max_mass_kg"}
        found += repeated_values(override, resolved, f"{name}.mass_overrides[{index}]")
    return found


def base_entry_of(text: str) -> dict[str, Any] | None:
    """The resolved entry (no mass override) of the file ``text``'s ``base``, if it has one."""
    base = yaml.safe_load(text)[ENV_ID].get("base")
    if base is None:
        return None
    return config_hyperparams.load_hyperparameters(hyperparameter_file(base), ENV_ID, math.inf)


def own_literal_defaults(source: str, class_name: str = "EnvConfig") -> list[str]:
    """Fields of ``class_name`` in ``source`` (``name: type = _field(default, doc)``) that
    mirror a field of a config in :data:`MIRRORED_CONFIGS` (same name) but do not take
    their default as ``ThatConfig.that_field``."""
    mirrors = {
        f.name: (cls.__name__, f.name) for cls in MIRRORED_CONFIGS for f in dataclasses.fields(cls)
    }
    (node,) = (
        n
        for n in ast.walk(ast.parse(source))
        if isinstance(n, ast.ClassDef) and n.name == class_name
    )
    found = []
    for item in node.body:
        if not isinstance(item, ast.AnnAssign) or not isinstance(item.target, ast.Name):
            continue
        name = item.target.id
        if name not in mirrors:
            continue
        owner, attribute = mirrors[name]
        value = item.value
        default = value.args[0] if isinstance(value, ast.Call) and value.args else value
        takes_it = (
            isinstance(default, ast.Attribute)
            and isinstance(default.value, ast.Name)
            and (default.value.id, default.attr) == (owner, attribute)
        )
        if not takes_it:
            found.append(
                f"{class_name}.{name}: default {ast.unparse(default)} is written here; "
                f"take it from {owner}.{attribute}"
            )
    return found


def signature_defaults_not_from(cls_source: str, function: str, config: str) -> list[str]:
    """Keyword-only parameters of ``function`` in ``cls_source`` whose default is not
    ``config.<the parameter's name>`` (``render_mode`` aside: not a config field)."""
    (node,) = (
        n
        for n in ast.walk(ast.parse(textwrap.dedent(cls_source)))
        if isinstance(n, ast.FunctionDef) and n.name == function
    )
    found = []
    for arg, default in zip(node.args.kwonlyargs, node.args.kw_defaults, strict=True):
        if arg.arg == "render_mode":
            continue
        ok = (
            isinstance(default, ast.Attribute)
            and isinstance(default.value, ast.Name)
            and (default.value.id, default.attr) == (config, arg.arg)
        )
        if not ok:
            shown = "none" if default is None else ast.unparse(default)
            found.append(f"{function}({arg.arg}=...): default {shown}, not {config}.{arg.arg}")
    return found


_DEFAULT_TEXT = re.compile(
    r"default\s+(?:is\s+)?(?P<value>None|True|False|on|off|-?\d[\d,]*(?:\.\d+)?(?:e-?\d+)?|"
    r"``\"[^\"]*\"``|\"[^\"]*\")(?!\w|\.\d)"
    r"|(?P<before>``\"[^\"]*\"``)\s*\(default\b",
    re.IGNORECASE,
)
"""``default X`` (a number, None, True/False, on/off or a quoted string) or ``"X"`` followed
by ``(default``: how the config docstrings state a field's default."""


def _docstring_value(text: str) -> Any:
    text = text.strip("`")
    if text in ("None", "True", "False"):
        return {"None": None, "True": True, "False": False}[text]
    if text in ("on", "off"):
        return text == "on"
    if text.startswith('"'):
        return text.strip('"')
    return float(text.replace(",", ""))


def docstring_default_mismatches(cls: type) -> list[str]:
    """Fields whose paragraph in ``cls``'s ``Attributes:`` section says ``default X`` (a
    number, None, True/False, on/off or a quoted string, the first such statement) where X
    is not the field's default."""
    doc = inspect.getdoc(cls) or ""
    if "Attributes:" not in doc:
        return []
    section = doc.split("Attributes:", 1)[1]
    names = {f.name: f for f in dataclasses.fields(cls)}
    paragraphs = re.split(r"\n(?=\s{4}\w[\w, ]*: )", "\n" + section)
    found = []
    for paragraph in paragraphs:
        match = re.match(r"\s{4}(\w+): (.*)", paragraph, re.S)
        if not match or match.group(1) not in names:
            continue
        field = names[match.group(1)]
        said = _DEFAULT_TEXT.search(" ".join(match.group(2).split()))
        if said is None:
            continue
        text = said.group("value") or said.group("before")
        if field.default is not dataclasses.MISSING:
            default = field.default
        elif field.default_factory is not dataclasses.MISSING:
            continue  # a nested config: its own docstring is checked
        stated = _docstring_value(text)
        if isinstance(default, str) or isinstance(stated, str):
            same = stated == default
        elif isinstance(default, bool) or default is None or isinstance(stated, bool):
            same = stated is default or (stated == default and type(default) is bool)
        else:
            same = math.isclose(float(stated), float(default), rel_tol=1e-9)
        if not same:
            found.append(
                f"{cls.__name__}.{field.name}: docstring says default {text}, the field's "
                f"default is {default!r}"
            )
    return found


# --------------------------------------------------------------------------- shipped
@pytest.mark.parametrize("name", sorted(shipped_hyperparameters()))
def test_a_shipped_hyperparameter_file_repeats_no_default(name):
    text = shipped_hyperparameters()[name].read_text()
    assert duplicated_in_file(text, name, base_entry_of(text)) == []


def test_the_shipped_files_are_the_benchmark_fig5_the_robots_strings_and_the_envelope():
    assert set(shipped_hyperparameters()) == {
        "ppo",
        "fig5",
        "robust",
        "strings",
        "general",
        "robot",
    }
    assert config_hyperparams.DEFAULT_HYPERPARAMETERS in shipped_hyperparameters()


@pytest.mark.parametrize("section", list(SECTIONS))
def test_env_config_takes_every_mirrored_default_from_its_config(section):
    cls = SECTIONS[section]
    source = inspect.getsource(env_config_module)
    assert own_literal_defaults(source, cls.__name__) == []
    # And the values agree.
    for f in dataclasses.fields(cls):
        for mirrored in MIRRORED_CONFIGS:
            if f.name in {g.name for g in dataclasses.fields(mirrored)}:
                assert f.default == getattr(mirrored, f.name), f.name


def test_the_env_signature_shows_the_sections_defaults():
    shown = {
        name: p.default
        for name, p in inspect.signature(env_module.TendonWalkerEnv).parameters.items()
    }
    for keyword, value in EnvConfig().keywords().items():
        assert shown[keyword] == value, keyword
    for term in reward_terms():
        assert shown[f"{term.name}_reward_weight"] == term.weight


@pytest.mark.parametrize(
    "cls",
    [
        WalkerConfig,
        GaitConfig,
        SensorConfig,
        ControllerConfig,
        TrainConfig,
        PPOConfig,
        PolicyConfig,
        NetArch,
    ],
)
def test_config_docstrings_state_the_fields_defaults(cls):
    assert docstring_default_mismatches(cls) == []


# --------------------------------------------------------------------------- planted
def test_a_yaml_that_repeats_a_default_fails():
    text = yaml.safe_dump(
        {
            ENV_ID: {
                "total_timesteps": 450_000,  # TrainConfig's default
                "n_envs": 4,
                "ppo": {"learning_rate": 1.0e-3, "n_steps": 512},  # the first is the default
                "policy_kwargs": {"net_arch": {"pi": [64, 64], "vf": [64, 64]}},  # default
                "env_kwargs": {"hold_cycles": 1, "residual_scale": 0.4},  # the first: default
                "mass_overrides": [{"max_mass_kg": 2.0, "env_kwargs": {"residual_scale": 0.4}}],
            }
        }
    )
    found = duplicated_in_file(text, "planted", None)
    assert len(found) == 5, found
    for key in (
        "planted.total_timesteps",
        "planted.ppo.learning_rate",
        "planted.policy_kwargs.net_arch",
        "planted.env_kwargs.hold_cycles",
        "planted.mass_overrides[0].env_kwargs.residual_scale",
    ):
        assert any(line.startswith(key + ":") for line in found), key


def test_a_yaml_that_repeats_its_base_fails():
    base = config_hyperparams.load_hyperparameters("ppo", ENV_ID, math.inf)
    text = yaml.safe_dump(
        {ENV_ID: {"base": "ppo", "env_kwargs": {"residual_scale": 0.4, "speed_mps": 0.6}}}
    )
    found = duplicated_in_file(text, "planted", base)
    assert found == ["planted.env_kwargs.residual_scale: 0.4 repeats the value it overrides"]
    assert duplicated_in_file(yaml.safe_dump({ENV_ID: {"mass_overrides": []}}), "p", None)


def test_a_mirrored_field_with_a_literal_default_fails():
    source = textwrap.dedent(
        """
        @dataclass(frozen=True, kw_only=True)
        class EnvConfig:
            mass_kg: float = _field(WalkerConfig.mass_kg, "mass")
            speed_profile: str = _field("alternating", "the profile")
            hold_cycles: int = _field(GaitConfig.speed_levels, "the wrong field")
            strings: bool = _field(False, "a mirror")
            residual_scale: float = _field(0.2, "the env's own")
        """
    )
    assert own_literal_defaults(source) == [
        "EnvConfig.speed_profile: default 'alternating' is written here; take it from "
        "GaitConfig.speed_profile",
        "EnvConfig.hold_cycles: default GaitConfig.speed_levels is written here; take it from "
        "GaitConfig.hold_cycles",
        "EnvConfig.strings: default False is written here; take it from WalkerConfig.strings",
    ]


def test_a_signature_with_its_own_default_fails():
    source = textwrap.dedent(
        """
        def __init__(self, *, mass_kg=EnvConfig.mass_kg, width=480, render_mode=None):
            pass
        """
    )
    assert signature_defaults_not_from(source, "__init__", "EnvConfig") == [
        "__init__(width=...): default 480, not EnvConfig.width"
    ]


def test_a_docstring_that_states_another_default_fails():
    @dataclass_with_doc
    class Planted:
        """Planted.

        Attributes:
            hold_cycles: Cycles held, in [1, 1000]; default 2 (a hold of 1-2 cycles).
            speed_profile: ``"single"`` (default) or ``"alternating"``.
            name: The name; default ``"levels"``.
            ideal: Ideal sensors; default False.
            rate: A rate [1/s]; default 3e-4.
        """

        hold_cycles: int = 1
        speed_profile: str = "alternating"
        name: str = "levels"
        ideal: bool = True
        rate: float = 3.0e-4

    assert docstring_default_mismatches(Planted) == [
        "Planted.hold_cycles: docstring says default 2, the field's default is 1",
        """Planted.speed_profile: docstring says default ``"single"``, the field's default """
        """is 'alternating'""",
        "Planted.ideal: docstring says default False, the field's default is True",
    ]


def dataclass_with_doc(cls: type) -> type:
    return dataclasses.dataclass(frozen=True, kw_only=True)(cls)
