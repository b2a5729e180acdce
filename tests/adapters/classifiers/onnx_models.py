"""Tiny hand-built ONNX classifiers whose outputs can be worked out by hand."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper

from lcfusion.adapters.classifiers.onnx_file import SPEC_METADATA_KEY
from lcfusion.core.preprocessing import Preprocessing, ResizePolicy

COLOURS = ("red", "green", "blue", "grey")
#: Stretch to 8×8, no normalisation: the network sees x/255.
IDENTITY_8 = Preprocessing(8, ResizePolicy.STRETCH, mean=(0, 0, 0), std=(1, 1, 1))


def mean_colour_model(
    path: Path,
    n_classes: int = 4,
    side: int | str = 8,
    metadata: str | None = None,
    batch: int | str = "batch",
    channels: int = 3,
) -> Path:
    """A tiny classifier: logits = mean over pixels of each channel, times W (C × n_classes).

    W's first three columns are the identity and the others 1/3, so a pure-red crop
    (1, 0, 0 after /255) gets logits (1, 0, 0, 1/3, …). ``batch`` fixes the batch axis
    (default dynamic); ``channels`` other than 3 makes a file no image classifier takes.
    """
    weights = np.full((channels, n_classes), 1.0 / 3.0, dtype=np.float32)
    weights[:, :3] = np.eye(channels, 3, dtype=np.float32)
    graph = helper.make_graph(
        [
            helper.make_node("ReduceMean", ["input"], ["means"], axes=[2, 3], keepdims=0),
            helper.make_node("MatMul", ["means", "W"], ["logits"]),
        ],
        "mean_colour",
        [helper.make_tensor_value_info("input", TensorProto.FLOAT, [batch, channels, side, side])],
        [helper.make_tensor_value_info("logits", TensorProto.FLOAT, [batch, n_classes])],
        [helper.make_tensor("W", TensorProto.FLOAT, weights.shape, weights.ravel())],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    if metadata is not None:
        entry = model.metadata_props.add()
        entry.key, entry.value = SPEC_METADATA_KEY, metadata
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def colour_metadata() -> str:
    return json.dumps(
        {"name": "colours", "labels": list(COLOURS), "preprocessing": IDENTITY_8.to_dict()}
    )
