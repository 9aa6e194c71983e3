"""The exported policy as an ONNX graph built from the weights with ``onnx.helper`` (no
exporter, no torch): normaliser in float64, the actor in float32, clip and scaling in
float64 (see :mod:`tendon_walker_env.export`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tendon_walker_env.export.arrays import PolicyArrays
from tendon_walker_env.export.manifest import (
    ACTION_OUTPUT,
    OBSERVATION_INPUT,
    ONNX_IR_VERSION,
    ONNX_OPSET,
    RESIDUAL_OUTPUT,
    SCHEMA,
)


def onnx_model(arrays: PolicyArrays, doc: str = "") -> Any:
    """The ONNX graph of the module docstring (an ``onnx.ModelProto``, checked)."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    def constant(name: str, value: Any, dtype: type) -> Any:
        return numpy_helper.from_array(np.asarray(value, dtype=dtype), name)

    initializers = [
        constant("obs_mean", arrays.obs_mean, np.float64),
        constant("obs_std", arrays.obs_std, np.float64),
        constant("obs_clip_low", -arrays.obs_clip, np.float64),
        constant("obs_clip_high", arrays.obs_clip, np.float64),
        constant("action_low", -1.0, np.float64),
        constant("action_high", 1.0, np.float64),
        constant("residual_per_action", arrays.residual_per_action, np.float64),
    ]
    nodes = [
        helper.make_node("Sub", [OBSERVATION_INPUT, "obs_mean"], ["obs_centred"]),
        helper.make_node("Div", ["obs_centred", "obs_std"], ["obs_scaled"]),
        helper.make_node("Clip", ["obs_scaled", "obs_clip_low", "obs_clip_high"], ["obs_norm"]),
        helper.make_node("Cast", ["obs_norm"], ["layer0_in"], to=TensorProto.FLOAT),
    ]
    current = "layer0_in"
    for i, layer in enumerate(arrays.layers):
        initializers += [
            constant(f"layer{i}_weight", layer.weight.T, np.float32),
            constant(f"layer{i}_bias", layer.bias, np.float32),
        ]
        nodes += [
            helper.make_node("MatMul", [current, f"layer{i}_weight"], [f"layer{i}_matmul"]),
            helper.make_node("Add", [f"layer{i}_matmul", f"layer{i}_bias"], [f"layer{i}_out"]),
        ]
        current = f"layer{i}_out"
        if layer.activation is not None:
            nodes.append(helper.make_node(layer.activation, [current], [f"layer{i + 1}_in"]))
            current = f"layer{i + 1}_in"
    nodes += [
        helper.make_node("Cast", [current], ["mean_action"], to=TensorProto.DOUBLE),
        helper.make_node("Clip", ["mean_action", "action_low", "action_high"], [ACTION_OUTPUT]),
        helper.make_node("Mul", [ACTION_OUTPUT, "residual_per_action"], [RESIDUAL_OUTPUT]),
    ]
    graph = helper.make_graph(
        nodes,
        "tendon_walker_residual",
        [
            helper.make_tensor_value_info(
                OBSERVATION_INPUT, TensorProto.DOUBLE, ["batch", arrays.obs_size]
            )
        ],
        [
            helper.make_tensor_value_info(
                RESIDUAL_OUTPUT, TensorProto.DOUBLE, ["batch", arrays.action_size]
            ),
            helper.make_tensor_value_info(
                ACTION_OUTPUT, TensorProto.DOUBLE, ["batch", arrays.action_size]
            ),
        ],
        initializers,
    )
    model = helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid("", ONNX_OPSET)],
        producer_name=SCHEMA,
        doc_string=doc,
    )
    model.ir_version = ONNX_IR_VERSION
    onnx.checker.check_model(model, full_check=True)
    return model
