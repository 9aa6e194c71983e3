"""A run's PPO built from its own :class:`TrainConfig`, and a checkpoint's weights loaded into
it as weights only.

A checkpoint's ``model.zip`` is Stable-Baselines3's zip: ``policy.pth`` (the policy's
``state_dict``), ``policy.optimizer.pth`` (Adam's), ``pytorch_variables.pth`` (none for
PPO) and ``data``, a JSON file whose non-JSON values (the spaces, the schedules, the episode
buffers) are cloudpickled.  ``PPO.load`` unpickles ``data``, so a model file from someone
else could run code; this module never reads ``data``.  It builds the PPO from the run's
config (the hyperparameters, ``policy_kwargs``, the schedules) and the spaces of the
checkpoint's statistics, and reads the two ``.pth`` entries with ``torch.load(...,
weights_only=True)``, which accepts tensors and plain containers only.  The step count and
the number of gradient updates come from the checkpoint's manifest.

Torch and SB3 are imported here at module level: import this module only to load or build a
model (``checkpoints.load_checkpoint`` does, inside the function).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.utils import LinearSchedule

from tendon_walker_env.config.train import PolicyConfig, TrainConfig

ACTIVATIONS = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "elu": torch.nn.ELU}
POLICY_ENTRY = "policy.pth"
OPTIMIZER_ENTRY = "policy.optimizer.pth"
MAX_ENTRY_BYTES = 1 << 30
"""A larger weights entry is refused before it is read (a policy here is well under 1 MB)."""


class WeightsError(ValueError):
    """A model file whose weights cannot be read as weights (the message says why)."""


@contextlib.contextmanager
def distribution_checks(on: bool) -> Iterator[None]:
    """Torch distributions built inside check their arguments (``on``) or not.

    Torch's default checks a Gaussian's mean and scale when it is built and every value whose
    log-probability it gives, on every policy call.  The values are the same without; it
    saves a tenth or more of a PPO minibatch's time at this network's size, and a
    non-finite action then reaches the env, whose ``step`` refuses it by name.  The previous
    setting is restored on exit.
    """
    previous = torch.distributions.Distribution._validate_args
    torch.distributions.Distribution.set_default_validate_args(on)
    try:
        yield
    finally:
        torch.distributions.Distribution.set_default_validate_args(previous)


def policy_kwargs(policy: PolicyConfig) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` of ``policy``."""
    kwargs: dict[str, Any] = {
        "log_std_init": policy.log_std_init,
        "net_arch": {"pi": list(policy.net_arch.pi), "vf": list(policy.net_arch.vf)},
        "activation_fn": ACTIVATIONS[policy.activation_fn],
        "ortho_init": policy.ortho_init,
    }
    if policy.fused_adam:
        kwargs["optimizer_kwargs"] = {"fused": True}
    return kwargs


def ppo_kwargs(config: TrainConfig) -> dict[str, Any]:
    """``config.ppo`` as ``stable_baselines3.PPO``'s keyword arguments (the step size a
    ``LinearSchedule`` when it decays)."""
    kwargs: dict[str, Any] = dataclasses.asdict(config.ppo)
    end = kwargs.pop("learning_rate_end")
    if end is not None:
        kwargs["learning_rate"] = LinearSchedule(kwargs["learning_rate"], end, 1.0)
    return kwargs


def make_ppo(config: TrainConfig, env: Any) -> PPO:
    """A new PPO on ``env`` with ``config``'s hyperparameters, seed and device, logging
    nowhere until it is given a logger (SB3's own default makes an empty ``/tmp/SB3-<time>``
    directory for every model that learns without one)."""
    model = PPO(
        "MlpPolicy",
        env,
        **ppo_kwargs(config),
        policy_kwargs=policy_kwargs(config.policy_kwargs),
        seed=config.seed,
        device=config.device,
        verbose=0,
    )
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def inference_ppo(
    config: TrainConfig, observation_space: Any, action_space: Any, *, device: str = "cpu"
) -> PPO:
    """A PPO of ``config`` for these spaces without an env (for inference), set up as
    ``PPO.load`` sets one up (its ``_setup_model``, the seed of the config)."""
    model = PPO(
        "MlpPolicy",
        None,  # type: ignore[arg-type]  # PPO.load builds its model without an env too
        **ppo_kwargs(config),
        policy_kwargs=policy_kwargs(config.policy_kwargs),
        seed=config.seed,
        device=device,
        verbose=0,
        _init_setup_model=False,
    )
    model.observation_space, model.action_space = observation_space, action_space
    model.n_envs = 1
    model._setup_model()
    return model


def _read_entry(model_file: Path, archive: zipfile.ZipFile, name: str, device: str) -> Any:
    try:
        info = archive.getinfo(name)
    except KeyError:
        raise WeightsError(f"{model_file} has no {name}") from None
    if info.file_size > MAX_ENTRY_BYTES:
        raise WeightsError(f"{model_file}: {name} is {info.file_size} bytes, more than allowed")
    try:
        raw = archive.read(name)
        return torch.load(io.BytesIO(raw), map_location=device, weights_only=True)
    except Exception as err:  # torch's weights-only unpickler refuses anything but weights
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise WeightsError(f"{model_file}: {name} is not weights only ({first})") from None


def load_weights(model: PPO, model_file: Path, *, optimizer: bool, device: str) -> None:
    """Load ``model_file``'s policy weights (and with ``optimizer`` Adam's state) into
    ``model``, as weights only; ``WeightsError`` naming the file otherwise."""
    model_file = Path(model_file)
    try:
        with zipfile.ZipFile(model_file) as archive:
            policy_state = _read_entry(model_file, archive, POLICY_ENTRY, device)
            optimizer_state = (
                _read_entry(model_file, archive, OPTIMIZER_ENTRY, device) if optimizer else None
            )
    except (zipfile.BadZipFile, OSError, EOFError) as err:
        raise WeightsError(f"{model_file} is not a model zip: {err}") from None
    if not isinstance(policy_state, dict):
        raise WeightsError(f"{model_file}: {POLICY_ENTRY} is not a state dict")
    try:
        model.policy.load_state_dict(policy_state, strict=True)
        if optimizer_state is not None:
            model.policy.optimizer.load_state_dict(optimizer_state)
    except (RuntimeError, ValueError, KeyError, TypeError) as err:
        first = str(err).strip().splitlines()[0]
        raise WeightsError(
            f"{model_file} does not hold this run's network (its config.yaml): {first}"
        ) from None
