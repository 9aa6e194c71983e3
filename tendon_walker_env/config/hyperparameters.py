"""The hyperparameter files a training config comes from.

Hyperparameter files are YAML mappings keyed by env id, as in rl-baselines3-zoo, but typed:
values are plain YAML scalars, lists and mappings (never Python source to ``eval``), checked
against the dataclasses below; an unknown key or a value of the wrong type raises
``ValueError`` naming the key, the value and what is allowed.  The dataclasses hold every
default; a file holds only the values that differ from them (tests/test_defaults.py fails
for a shipped file that repeats a default).  One entry::

    TendonWalker-v0:
      base: ppo                       # optional; this entry over that file's (a shipped
                                      # name, or a path relative to this file)
      total_timesteps: 1000000        # TrainConfig fields at the top level
      ppo:                            # PPOConfig: arguments of stable_baselines3.PPO
        learning_rate: 1.0e-4
      policy_kwargs:                  # PolicyConfig: SB3's policy_kwargs, typed
        net_arch: {pi: [128, 128], vf: [128, 128]}
      env_kwargs: {accel_mps2: 0.7}   # keywords of gymnasium.make(env_id, ...)
      mass_overrides:                 # optional; the first entry whose max_mass_kg >= the
        - max_mass_kg: 2.0            # run's mass is merged over the entry above
          env_kwargs: {speed_min_mps: 0.2, speed_max_mps: 0.9}
      variants:                       # optional; named alternatives, one of which a run
        stiff_hip:                    # may pick (train/ppo.py --variant NAME); a sweep
          env_kwargs: {hip_spring_stiffness_mg_per_l: 60.0}  # trains each of them

Precedence, lowest first: the dataclass defaults, the ``base`` file's entry (with its own
mass override), the file's entry, its mass override, the chosen variant, the command line.
A file's variants are its own (a ``base`` file's are not inherited); a variant holds entry
data as a mass override does, without ``base``, ``mass_overrides`` or ``variants``.
(PyYAML reads ``3e-4`` as a string; write ``3.0e-4``.  The error says so.)

The files the package ships (package data, :data:`HYPERPARAMETERS_DIR`) are named by their
stem: ``"ppo"`` (the benchmark, :data:`DEFAULT_HYPERPARAMETERS`), ``"fig5"`` (the Fig. 5
task), ``"robust"`` (the benchmark with sensing latency, delay compensation and domain
randomisation: the policy for a robot) and ``"strings"`` (the benchmark with the string
designs of the string study as variants); :func:`hyperparameter_file` turns a name or a
path into the file.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from tendon_walker_env import ENV_ID
from tendon_walker_env._validate import short_repr
from tendon_walker_env.config.env import EnvConfig
from tendon_walker_env.config.train import MASS_KEYWORD, TrainConfig
from tendon_walker_env.config.typed import check_type

HYPERPARAMETERS_DIR = Path(__file__).resolve().parent / "hyperparams"
"""The shipped hyperparameter files (package data): ``<name>.yml``, read by their name."""

DEFAULT_HYPERPARAMETERS = "ppo"
"""The shipped hyperparameter file ``train/ppo.py`` reads unless ``--hyperparams`` names
another: the benchmark's."""

HyperparameterSource = str | Path
"""A shipped file's name (``"fig5"``) or a path to a YAML file (``"runs/best.yml"``)."""


def shipped_hyperparameters() -> dict[str, Path]:
    """The shipped hyperparameter files by name (``{"fig5": .../fig5.yml, "ppo": ...}``)."""
    return {path.stem: path for path in sorted(HYPERPARAMETERS_DIR.glob("*.yml"))}


def hyperparameter_file(source: HyperparameterSource, relative_to: Path | None = None) -> Path:
    """The file ``source`` names: a shipped file for a string that is a bare name (no
    directory, no ``.yml`` or ``.yaml`` suffix: ``"fig5"``), else the path itself (a
    ``Path`` always is one; relative to ``relative_to`` if given, else to the working
    directory).  Raises ``ValueError`` for a name that is not shipped,
    listing the shipped ones; a path is not checked here (reading it is)."""
    text = str(source)
    path = Path(text)
    if isinstance(source, str) and path.name == text and path.suffix not in (".yml", ".yaml"):
        shipped = shipped_hyperparameters()
        if text not in shipped:
            raise ValueError(
                f"hyperparameters {text!r}: not a shipped file (shipped: "
                f"{', '.join(shipped)}); give a path to a .yml or .yaml file for another"
            )
        return shipped[text]
    return path if relative_to is None or path.is_absolute() else relative_to / path


MAX_YAML_BYTES = 1_000_000
"""The largest hyperparameter (or config) file read [bytes]; the shipped ones are < 5 kB."""


class NoAliasLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses anchors (``&name``) and aliases (``*name``): a file
    of a few hundred bytes of nested aliases expands to gigabytes (a "billion laughs")."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise yaml.composer.ComposerError(
                None,
                None,
                "YAML anchors and aliases (&name, *name) are not allowed; write the values out",
                event.start_mark,
            )
        return super().compose_node(parent, index)


def load_yaml(path: Path, what: str = "hyperparameter file") -> Any:
    """The data of the YAML file ``path``, read with :class:`NoAliasLoader` (plain data, no
    anchors or aliases, no Python tags) and at most :data:`MAX_YAML_BYTES`; ``ValueError``
    naming ``what`` and the file (one line, bounded) if it cannot be read or is not that."""
    path = Path(path)
    try:
        with path.open("rb") as handle:
            raw = handle.read(MAX_YAML_BYTES + 1)
    except OSError as err:
        raise ValueError(f"{what} {path}: cannot be read ({err.strerror})") from None
    if len(raw) > MAX_YAML_BYTES:
        raise ValueError(f"{what} {path}: larger than {MAX_YAML_BYTES:,} bytes; not a {what}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ValueError(f"{what} {path}: not UTF-8 text (byte {err.start})") from None
    try:
        return yaml.load(text, Loader=NoAliasLoader)
    except yaml.YAMLError as err:
        message = " ".join(str(err).split())
        raise ValueError(f"{what} {path}: invalid YAML ({message[:300]})") from None
    except RecursionError:
        raise ValueError(f"{what} {path}: nested too deeply") from None


VARIANTS_KEY = "variants"
"""The entry key of a file's named variants (see the module docstring)."""


def load_hyperparameters(
    source: HyperparameterSource, env_id: str, mass_kg: float, variant: str | None = None
) -> dict[str, Any]:
    """The entry for ``env_id`` of the file ``source`` names (:func:`hyperparameter_file`),
    over its ``base`` file's entry, with the mass overrides for ``mass_kg`` merged in, and
    the file's variant ``variant`` over them (None: no variant).

    Returns partial :class:`TrainConfig` data (checked by :meth:`TrainConfig.from_dict`
    later, once the command line is merged in).  Raises ``ValueError`` naming the file for a
    missing file, invalid YAML, a missing env id, a malformed ``mass_overrides``,
    ``variants`` or ``base``, a cycle of ``base`` files, or a variant the file does not have
    (listing the ones it has).
    """
    path = hyperparameter_file(source)
    entry = _load_entry(path, env_id, mass_kg, ())
    if variant is None:
        return entry
    variants = hyperparameter_variants(source, env_id)
    if variant not in variants:
        have = ", ".join(variants) if variants else "none"
        raise ValueError(f"hyperparameter file {path}: no variant {variant!r} (variants: {have})")
    return _merge(entry, variants[variant])


def hyperparameter_variants(source: HyperparameterSource, env_id: str) -> dict[str, dict]:
    """The named variants of the file ``source`` names, for ``env_id``, in file order (empty
    if it has none).  Each is entry data merged over the entry and its mass override.
    Raises ``ValueError`` naming the file and the variant for a malformed one."""
    path = hyperparameter_file(source)
    entry = _read_entry(path, env_id)
    variants = entry.get(VARIANTS_KEY, {})
    if not isinstance(variants, dict):
        raise ValueError(f"{path}: {env_id}.{VARIANTS_KEY} must be a mapping of name: entry data")
    out = {}
    for name, data in variants.items():
        where = f"{path}: {env_id}.{VARIANTS_KEY}.{name}"
        if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
            raise ValueError(f"{where}: a variant's name is letters, digits, '_' and '-'")
        if not isinstance(data, dict):
            raise ValueError(f"{where} must be a mapping (entry data, as a mass override)")
        for key in ("mass_overrides", "base", VARIANTS_KEY):
            if key in data:
                raise ValueError(f"{where}: {key} cannot be given in a variant")
        out[name] = dict(data)
    return out


def _read_entry(path: Path, env_id: str) -> dict[str, Any]:
    """The raw entry for ``env_id`` of the file ``path`` (a copy), checked to be one."""
    if not path.exists():
        hint = ""
        if path.stem in shipped_hyperparameters():
            hint = f"; the shipped file of that name is read by its name, {path.stem!r}"
        raise ValueError(f"hyperparameter file {path}: cannot be read (no such file){hint}")
    if not path.is_file():
        raise ValueError(f"hyperparameter file {path}: not a regular file")
    data = load_yaml(path)
    if not isinstance(data, dict) or env_id not in data:
        known = short_repr(list(data)) if isinstance(data, dict) else "none"
        raise ValueError(f"hyperparameter file {path}: no entry for {env_id!r} (entries: {known})")
    entry = data[env_id]
    if not isinstance(entry, dict):
        raise ValueError(f"hyperparameter file {path}: {env_id} must be a mapping")
    return dict(entry)


def _load_entry(path: Path, env_id: str, mass_kg: float, seen: tuple[Path, ...]) -> dict[str, Any]:
    entry = _read_entry(path, env_id)
    entry.pop(VARIANTS_KEY, None)  # a file's own, merged by load_hyperparameters
    base = entry.pop("base", None)
    entry = _mass_override(path, env_id, entry, mass_kg)
    if base is None:
        return entry
    if not isinstance(base, str):
        raise ValueError(f"{path}: {env_id}.base={short_repr(base)} must be a file name or a path")
    base_path = hyperparameter_file(base, relative_to=path.parent)
    chain = (*seen, path.resolve())
    if base_path.resolve() in chain:
        files = " -> ".join(str(p) for p in (*chain, base_path.resolve()))
        raise ValueError(f"{path}: {env_id}.base makes a cycle ({files})")
    return _merge(_load_entry(base_path, env_id, mass_kg, chain), entry)


def _mass_override(
    path: Path, env_id: str, entry: dict[str, Any], mass_kg: float
) -> dict[str, Any]:
    """``entry`` with its first mass override that covers ``mass_kg`` merged in."""
    overrides = entry.pop("mass_overrides", [])
    if not isinstance(overrides, list):
        raise ValueError(f"{path}: {env_id}.mass_overrides must be a list of mappings")
    for index, override in enumerate(overrides):
        where = f"{path}: {env_id}.mass_overrides[{index}]"
        if not isinstance(override, dict) or "max_mass_kg" not in override:
            raise ValueError(f"{where} must be a mapping with a max_mass_kg key")
        override = dict(override)
        limit = check_type(f"{where}.max_mass_kg", override.pop("max_mass_kg"), float)
        for key in ("mass_overrides", "base"):
            if key in override:
                raise ValueError(f"{where}: {key} cannot be given in a mass override")
        if mass_kg <= limit:
            return _merge(entry, override)
    return entry


def resolve_train_config(
    hyperparameters: HyperparameterSource = DEFAULT_HYPERPARAMETERS,
    *,
    env_id: str = ENV_ID,
    env_kwargs: Mapping[str, Any] | None = None,
    overrides: Mapping[str, Any] | None = None,
    variant: str | None = None,
) -> TrainConfig:
    """The run's config: the entry of the hyperparameter file ``hyperparameters`` names (a
    shipped name or a path, :func:`hyperparameter_file`; default the benchmark's) for the
    run's mass, with its variant ``variant`` (None: none), then ``env_kwargs`` over its
    ``env_kwargs`` and ``overrides`` (TrainConfig fields) over the rest.

    The mass that selects the file's mass override is ``env_kwargs``'s, else the entry's, else
    the env's default.  Raises ``ValueError`` naming the file and key of any bad value.
    """
    env_kwargs = dict(env_kwargs or {})
    entry_mass = _base_env_kwargs(hyperparameters, env_id).get(MASS_KEYWORD)
    mass = env_kwargs.get(MASS_KEYWORD, entry_mass)
    if mass is None:
        mass = EnvConfig().walker.mass_kg
    mass = check_type(MASS_KEYWORD, mass, float)
    data = load_hyperparameters(hyperparameters, env_id, mass, variant)
    data = _merge(data, {"env_id": env_id, "env_kwargs": env_kwargs, **(overrides or {})})
    where = f"{hyperparameters}: {env_id}" + (f" variant {variant}" if variant else "")
    return TrainConfig.from_dict(data, where=where)


def _base_env_kwargs(source: HyperparameterSource, env_id: str) -> dict[str, Any]:
    entry = load_hyperparameters(source, env_id, math.inf)  # no override below infinite mass
    kwargs = entry.get("env_kwargs") or {}
    return kwargs if isinstance(kwargs, dict) else {}


def _merge(base: Mapping[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    """``top`` over ``base``, mappings merged key by key."""
    merged = dict(base)
    for key, value in top.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = value
    return merged
