"""OpenVINO classifier: runs an ImageNet-style ``.onnx`` classifier on OpenVINO's CPU plugin.

The same files as :class:`~lcfusion.adapters.classifiers.onnx_runtime.OnnxClassifier`, with
the same spec resolution (:func:`~.onnx_file.onnx_model_spec`; OpenVINO's ONNX reader keeps
the file's metadata under ``rt_info["framework"]``). Each batch size gets its own compiled
model with static shapes (≈ 0.1 s to compile, on first use; the :data:`SHAPE_CACHE` most
recently used are kept): on this project's 2-core machine a batch of 14 crops took ≈ 56 ms
that way against ≈ 65 ms through one model with a dynamic batch axis.

Precision (``precision``): ``"f32"``; ``"bf16"`` (most layers take bfloat16 inputs and
weights, 8 bits of mantissa, and accumulate in f32), which needs a CPU with native bf16
arithmetic (AVX512-BF16 or AMX: OpenVINO lists ``"BF16"`` in the CPU's
``OPTIMIZATION_CAPABILITIES``); or ``"auto"``, which is :data:`AUTO_PRECISION` (f32). The
precision OpenVINO compiled for is read back and reported by
:attr:`OpenVinoClassifier.precision`.

bf16 is opt-in because it changes answers: on 1119 real crops it ran the all-objects batch
≈ 2.2× faster than f32 but gave another top-1 label than f32 on 13 % of them, and changed the
detections of 27 of 168 frames of the default demo mission (``bench/precision.py``,
``docs/performance.md``, "OpenVINO / bf16").

openvino is imported only in this module.
"""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path

import numpy as np
import openvino as ov
from numpy.typing import NDArray

from lcfusion.adapters.classifiers.base import PRECISIONS
from lcfusion.adapters.classifiers.onnx_file import (
    SPEC_METADATA_KEY,
    Dims,
    OnnxFileClassifier,
    checked_threads,
    onnx_model_spec,
)
from lcfusion.core.preprocessing import Float32Array, ModelSpec, Preprocessing
from lcfusion.errors import ClassifierError

__all__ = ["AUTO_PRECISION", "SHAPE_CACHE", "OpenVinoClassifier", "cpu_has_native_bf16"]

#: Compiled models (one per batch size) kept, most recently used first.
SHAPE_CACHE = 6

#: What ``precision="auto"`` runs: f32 (bf16 changes too many answers; module docstring).
AUTO_PRECISION = "f32"


def cpu_has_native_bf16(core: ov.Core | None = None) -> bool:
    """True when OpenVINO's CPU plugin lists ``"BF16"`` among the CPU's capabilities."""
    core = ov.Core() if core is None else core
    return "BF16" in core.get_property("CPU", "OPTIMIZATION_CAPABILITIES")


def _dims(shape: ov.PartialShape) -> Dims:
    """An OpenVINO partial shape as :data:`Dims` (``None`` for a dynamic axis)."""
    return [d.get_length() if d.is_static else None for d in shape]


def _resolve_precision(precision: str, core: ov.Core) -> str:
    """The precision to compile for: ``"f32"`` or ``"bf16"``; checks the CPU can do bf16."""
    if precision not in PRECISIONS:
        raise ClassifierError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    if precision == "auto":
        return AUTO_PRECISION
    if precision == "bf16" and not cpu_has_native_bf16(core):
        raise ClassifierError(
            "precision 'bf16' needs a CPU with native bf16 arithmetic (AVX512-BF16 or AMX), "
            "which OpenVINO does not report here; use 'f32' or 'auto'"
        )
    return precision


class OpenVinoClassifier(OnnxFileClassifier):
    """An OpenVINO compiled model (CPU plugin, latency hint) behind the Classifier port.

    Args:
        path: the ``.onnx`` file.
        spec: name, labels and preprocessing; read from the file's metadata when omitted.
        threads: inference threads (``INFERENCE_NUM_THREADS``, default
            :data:`~.base.DEFAULT_THREADS`).
        device: ``"auto"`` or ``"cpu"`` (both the CPU plugin).
        precision: ``"auto"``, ``"f32"`` or ``"bf16"`` (see the module docstring).
        preprocessing: replaces the spec's preprocessing (e.g. another resize policy).

    Raises:
        ClassifierError: a missing or unreadable file, a file that is not a classifier of
            one (N, 3, H, W) input, bad ``threads``, ``device`` or ``precision``, bf16 on a
            CPU without it, or a model the CPU plugin cannot compile.
    """

    def __init__(
        self,
        path: Path,
        spec: ModelSpec | None = None,
        threads: int | None = None,
        device: str = "auto",
        precision: str = "auto",
        preprocessing: Preprocessing | None = None,
    ) -> None:
        threads = checked_threads(path, threads)
        if device not in ("auto", "cpu"):
            raise ClassifierError(
                f"device must be 'auto' or 'cpu' with the OpenVINO backend, got {device!r}"
            )
        core = ov.Core()
        wanted = _resolve_precision(precision, core)
        try:
            model = core.read_model(str(path))
        except Exception as err:  # OpenVINO raises untyped RuntimeErrors for bad files
            raise ClassifierError(f"cannot load ONNX model {path}: {err}") from err
        key = ["framework", SPEC_METADATA_KEY]
        metadata = model.get_rt_info(key).astype(str) if model.has_rt_info(key) else None
        spec = onnx_model_spec(
            path,
            [(i.get_any_name(), _dims(i.partial_shape)) for i in model.inputs],
            _dims(model.output(0).partial_shape),
            metadata,
            spec,
            preprocessing,
        )
        self._core, self._model, self._path_text = core, model, str(path)
        self._side = (spec.preprocessing.input_size,) * 2
        self._config = {
            "INFERENCE_NUM_THREADS": threads,
            "INFERENCE_PRECISION_HINT": wanted,
            "PERFORMANCE_HINT": "LATENCY",
        }
        self._requests: OrderedDict[int, ov.InferRequest] = OrderedDict()
        compiled = self._compile(1)  # at load time: a model OpenVINO cannot run fails here
        compiled_for = compiled.get_property("INFERENCE_PRECISION_HINT")
        self._precision = str(compiled_for.get_type_name())
        super().__init__(spec, path, threads)

    def _compile(self, batch_size: int) -> ov.CompiledModel:
        """Compile the model for ``batch_size`` crops (static shapes) and cache its request."""
        model = self._model.clone()
        try:
            model.reshape(ov.PartialShape([batch_size, 3, *self._side]))
            compiled = self._core.compile_model(model, "CPU", self._config)
        except Exception as err:  # shape inference or unsupported operators surface here
            raise ClassifierError(
                f"OpenVINO cannot compile ONNX model {self._path_text} for a batch of "
                f"{batch_size}: {err}"
            ) from err
        self._requests[batch_size] = compiled.create_infer_request()
        while len(self._requests) > SHAPE_CACHE:
            self._requests.popitem(last=False)
        return compiled

    @property
    def backend(self) -> str:
        """Always ``"openvino"``."""
        return "openvino"

    @property
    def device(self) -> str:
        """Always ``"cpu"``."""
        return "cpu"

    @property
    def compiled_batch_sizes(self) -> tuple[int, ...]:
        """Batch sizes with a compiled model at hand, least recently used first."""
        return tuple(self._requests)

    @property
    def precision(self) -> str:
        """The inference precision OpenVINO compiled the model for: ``"f32"`` or ``"bf16"``."""
        return self._precision

    def forward(self, batch: Float32Array) -> NDArray[np.floating]:
        """One synchronous inference on the batch; returns (N, n_classes) logits (a copy)."""
        size = batch.shape[0]
        request = self._requests.get(size)
        if request is None:
            self._compile(size)
            request = self._requests[size]
        else:
            self._requests.move_to_end(size)
        outputs = request.infer({0: batch})
        result: NDArray[np.floating] = np.array(outputs[0])
        return result
