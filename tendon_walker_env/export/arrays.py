"""The numbers an exported policy computes with (:class:`PolicyArrays`): the normaliser's
statistics, the actor's dense layers and the residual scaling, taken from an SB3 policy.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tendon_walker_env.export.manifest import ExportError

ACTIVATIONS = {"Tanh": "Tanh", "ReLU": "Relu"}
"""torch activation module -> ONNX operator, the activations the exporter supports."""


# --------------------------------------------------------------------------- the network
@dataclass(frozen=True)
class Layer:
    """One dense layer ``y = activation(x @ weight.T + bias)`` of the actor (float32)."""

    weight: np.ndarray
    """(out, in) float32."""
    bias: np.ndarray
    """(out,) float32."""
    activation: str | None
    """ONNX operator (``Tanh``, ``Relu``) or None (the last layer)."""


@dataclass(frozen=True)
class PolicyArrays:
    """Everything the exported function computes with: normaliser, actor, scaling."""

    obs_mean: np.ndarray
    """(n_obs,) float64; zeros if the run did not normalise observations."""
    obs_std: np.ndarray
    """(n_obs,) float64: sqrt(var + epsilon); ones if the run did not normalise."""
    obs_clip: float
    """VecNormalize's clip_obs (inf if the run did not normalise)."""
    layers: tuple[Layer, ...]
    residual_per_action: np.ndarray
    """(nu,) float64 [N m or N]."""

    @property
    def obs_size(self) -> int:
        return int(self.obs_mean.shape[0])

    @property
    def action_size(self) -> int:
        return int(self.residual_per_action.shape[0])


def policy_arrays(policy: Any, statistics: Any, residual_per_action: np.ndarray) -> PolicyArrays:
    """The arrays of an SB3 ``ActorCriticPolicy`` with a flat Box observation and a Gaussian
    action, its ``VecNormalize`` statistics and the env's residual per action.

    Raises:
        ExportError: for a policy the exporter cannot express (another features extractor,
            squashed actions, an activation other than ``ACTIVATIONS``, non-finite weights).
    """
    import torch
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if not isinstance(policy.pi_features_extractor, FlattenExtractor):
        raise ExportError(
            f"the policy's features extractor is {type(policy.pi_features_extractor).__name__}; "
            "the exporter supports FlattenExtractor (MlpPolicy) only"
        )
    if policy.squash_output or not isinstance(policy.action_dist, DiagGaussianDistribution):
        raise ExportError(
            "the exporter supports an unsquashed diagonal Gaussian action (PPO MlpPolicy on "
            f"a Box), not {type(policy.action_dist).__name__} with squash_output="
            f"{policy.squash_output}"
        )
    modules = [*policy.mlp_extractor.policy_net, policy.action_net]
    layers: list[Layer] = []
    for module in modules:
        if isinstance(module, torch.nn.Linear):
            weight = module.weight.detach().cpu().numpy().astype(np.float32)
            bias = module.bias.detach().cpu().numpy().astype(np.float32)
            layers.append(Layer(weight, bias, None))
        elif type(module).__name__ in ACTIVATIONS and layers and layers[-1].activation is None:
            layers[-1] = dataclasses.replace(
                layers[-1], activation=ACTIVATIONS[type(module).__name__]
            )
        else:
            raise ExportError(
                f"the actor holds a {type(module).__name__} where the exporter expects Linear "
                f"layers each followed by at most one of {', '.join(ACTIVATIONS)}"
            )
    obs_size = int(np.prod(policy.observation_space.shape))
    if statistics.norm_obs:
        mean = np.asarray(statistics.obs_rms.mean, dtype=np.float64)
        std = np.sqrt(np.asarray(statistics.obs_rms.var, dtype=np.float64) + statistics.epsilon)
        clip = float(statistics.clip_obs)
    else:
        mean, std, clip = np.zeros(obs_size), np.ones(obs_size), math.inf
    arrays = PolicyArrays(mean, std, clip, tuple(layers), np.asarray(residual_per_action, float))
    sizes = [layers[0].weight.shape[1]] + [layer.weight.shape[0] for layer in layers]
    if sizes[0] != obs_size or sizes[-1] != arrays.action_size or mean.shape != (obs_size,):
        raise ExportError(
            f"the actor maps {sizes[0]} -> {sizes[-1]}, the statistics have {mean.shape[0]} "
            f"observations, the env {obs_size} observations and {arrays.action_size} actuators"
        )
    for name, values in (("observation mean", mean), ("observation std", std)):
        if not np.isfinite(values).all():
            raise ExportError(f"the {name} of the VecNormalize statistics is not finite")
    if not all(np.isfinite(la.weight).all() and np.isfinite(la.bias).all() for la in layers):
        raise ExportError("the actor has non-finite weights")
    return arrays
