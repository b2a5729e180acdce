"""ONNX Runtime classifier: runs any ImageNet-style ``.onnx`` image classifier.

The model must take one float32 NCHW input (3 channels) and return (N, n_classes) logits.
Its :class:`~lcfusion.core.preprocessing.ModelSpec` comes from, in order: the ``spec``
argument; the JSON that :mod:`.export` stores in the model's metadata under
:data:`~.onnx_file.SPEC_METADATA_KEY`; or, for a foreign 1000-class model, the standard
ImageNet policy (short side 256/224 of the model's input size, centre crop, ImageNet
mean/std) with the ImageNet label set (:func:`~.onnx_file.onnx_model_spec`, shared with
the OpenVINO backend).

onnxruntime is imported only in this module.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import onnxruntime as ort
from numpy.typing import NDArray

from lcfusion.adapters.classifiers.onnx_file import (
    SPEC_METADATA_KEY,
    Dims,
    OnnxFileClassifier,
    checked_threads,
    onnx_model_spec,
)
from lcfusion.core.preprocessing import Float32Array, ModelSpec, Preprocessing
from lcfusion.errors import ClassifierError

__all__ = ["OnnxClassifier"]


def _dims(shape: Sequence[object]) -> Dims:
    """ONNX Runtime's shape (ints, and strings or ``None`` for dynamic axes) as :data:`Dims`."""
    return [d if isinstance(d, int) else None for d in shape]


def _providers(device: str) -> tuple[list[str], str]:
    available = ort.get_available_providers()
    has_cuda = "CUDAExecutionProvider" in available
    if device == "auto":
        device = "cuda" if has_cuda else "cpu"
    if device == "cuda":
        if not has_cuda:
            raise ClassifierError(
                f"device 'cuda' was requested but ONNX Runtime has no CUDA provider "
                f"(available: {available})"
            )
        return ["CUDAExecutionProvider", "CPUExecutionProvider"], device
    if device == "cpu":
        return ["CPUExecutionProvider"], device
    raise ClassifierError(f"device must be 'auto', 'cpu' or 'cuda', got {device!r}")


class OnnxClassifier(OnnxFileClassifier):
    """An ONNX Runtime session behind the Classifier port.

    Args:
        path: the ``.onnx`` file.
        spec: name, labels and preprocessing; read from the file's metadata when omitted.
        preprocessing: replaces the spec's preprocessing (e.g. another resize policy).
        threads: intra-op threads of the session (default :data:`~.base.DEFAULT_THREADS`).
        device: ``"auto"``, ``"cpu"`` or ``"cuda"`` (needs onnxruntime-gpu).
    """

    def __init__(
        self,
        path: Path,
        spec: ModelSpec | None = None,
        threads: int | None = None,
        device: str = "auto",
        preprocessing: Preprocessing | None = None,
    ) -> None:
        threads = checked_threads(path, threads)
        providers, self._device = _providers(device)
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        try:
            self._session = ort.InferenceSession(str(path), options, providers=providers)
        except Exception as err:  # onnxruntime raises its own untyped Fail/InvalidProtobuf
            raise ClassifierError(f"cannot load ONNX model {path}: {err}") from err
        inputs = self._session.get_inputs()
        outputs = self._session.get_outputs()
        metadata = self._session.get_modelmeta().custom_metadata_map
        spec = onnx_model_spec(
            path,
            [(i.name, _dims(i.shape)) for i in inputs],
            _dims(outputs[0].shape or ()),
            metadata.get(SPEC_METADATA_KEY),
            spec,
            preprocessing,
        )
        self._input_name = inputs[0].name
        self._output_name = outputs[0].name
        super().__init__(spec, path, threads)

    @property
    def backend(self) -> str:
        """Always ``"onnx"``."""
        return "onnx"

    @property
    def device(self) -> str:
        """``"cpu"`` or ``"cuda"``."""
        return self._device

    def forward(self, batch: Float32Array) -> NDArray[np.floating]:
        """One ``session.run`` on the batch; returns (N, n_classes) logits."""
        (logits,) = self._session.run([self._output_name], {self._input_name: batch})
        result: NDArray[np.floating] = np.asarray(logits)
        return result
