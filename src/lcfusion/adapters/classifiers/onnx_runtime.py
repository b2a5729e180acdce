"""ONNX Runtime classifier: runs any ImageNet-style ``.onnx`` image classifier.

The model must take one float32 NCHW input (3 channels) and return (N, n_classes) logits.
Its :class:`~lcfusion.core.preprocessing.ModelSpec` comes from, in order: the ``spec``
argument; the JSON that :mod:`.export` stores in the model's metadata under
:data:`SPEC_METADATA_KEY`; or, for a foreign 1000-class model, the standard ImageNet policy
(short side 256/224 of the model's input size, centre crop, ImageNet mean/std) with the
ImageNet label set.

onnxruntime is imported only in this module.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnxruntime as ort
from numpy.typing import NDArray

from lcfusion.adapters.classifiers.base import BatchClassifier
from lcfusion.adapters.classifiers.catalog import imagenet_labels
from lcfusion.core.preprocessing import Float32Array, ModelSpec, Preprocessing
from lcfusion.errors import ClassifierError

__all__ = ["DEFAULT_THREADS", "SPEC_METADATA_KEY", "OnnxClassifier", "spec_from_metadata"]

#: Metadata key under which lcfusion stores a model's spec (JSON) in an exported file.
SPEC_METADATA_KEY = "lcfusion.model_spec"
#: Default intra-op thread count of a session (the thesis' robot had 2 cores).
DEFAULT_THREADS = 2


def spec_from_metadata(text: str, source: str) -> ModelSpec:
    """Parse the JSON spec stored by the exporter; raises ClassifierError naming ``source``."""
    try:
        data = json.loads(text)
        labels = data["labels"]
        name = data["name"]
        preprocessing = data["preprocessing"]
        if not isinstance(labels, list) or not isinstance(preprocessing, dict):
            raise TypeError("labels must be a list and preprocessing an object")
    except (ValueError, KeyError, TypeError) as err:
        raise ClassifierError(f"malformed {SPEC_METADATA_KEY} metadata in {source}: {err}") from err
    return ModelSpec(
        name=str(name),
        labels=tuple(str(label) for label in labels),
        preprocessing=Preprocessing.from_dict(preprocessing),
    )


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


class OnnxClassifier(BatchClassifier):
    """An ONNX Runtime session behind the Classifier port.

    Args:
        path: the ``.onnx`` file.
        spec: name, labels and preprocessing; read from the file's metadata when omitted.
        preprocessing: replaces the spec's preprocessing (e.g. another resize policy).
        threads: intra-op threads of the session (default :data:`DEFAULT_THREADS`).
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
        if not path.is_file():
            raise ClassifierError(f"ONNX model {path} does not exist")
        threads = DEFAULT_THREADS if threads is None else threads
        if threads <= 0:
            raise ClassifierError(f"threads must be positive, got {threads}")
        providers, self._device = _providers(device)
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        try:
            self._session = ort.InferenceSession(str(path), options, providers=providers)
        except Exception as err:  # onnxruntime raises its own untyped Fail/InvalidProtobuf
            raise ClassifierError(f"cannot load ONNX model {path}: {err}") from err
        self._path = path
        self._threads = threads
        inputs = self._session.get_inputs()
        outputs = self._session.get_outputs()
        if len(inputs) != 1 or len(inputs[0].shape) != 4 or inputs[0].shape[1] not in (3, "3"):
            shapes = [(i.name, i.shape) for i in inputs]
            raise ClassifierError(
                f"ONNX model {path} must have one (N, 3, H, W) input, got {shapes}"
            )
        self._input_name = inputs[0].name
        self._output_name = outputs[0].name
        side = inputs[0].shape[2]
        n_out = outputs[0].shape[-1] if outputs[0].shape else None
        if spec is None:
            metadata = self._session.get_modelmeta().custom_metadata_map
            if SPEC_METADATA_KEY in metadata:
                spec = spec_from_metadata(metadata[SPEC_METADATA_KEY], str(path))
            elif n_out == 1000:
                size = side if isinstance(side, int) else 224
                # The usual ImageNet crop ratio: 224 of 256.
                spec = ModelSpec(
                    name=path.stem,
                    labels=imagenet_labels(),
                    preprocessing=Preprocessing.imagenet(round(size * 256 / 224), size),
                )
            else:
                raise ClassifierError(
                    f"ONNX model {path} has {n_out} outputs and no {SPEC_METADATA_KEY} "
                    "metadata; pass a ModelSpec with its labels"
                )
        if preprocessing is not None:
            spec = ModelSpec(spec.name, spec.labels, preprocessing)
        if isinstance(side, int) and side != spec.preprocessing.input_size:
            raise ClassifierError(
                f"ONNX model {path} takes {side}×{side} inputs but the preprocessing makes "
                f"{spec.preprocessing.input_size}×{spec.preprocessing.input_size}"
            )
        if isinstance(n_out, int) and n_out != spec.n_classes:
            raise ClassifierError(
                f"ONNX model {path} has {n_out} outputs but {spec.n_classes} labels"
            )
        super().__init__(spec)

    @property
    def backend(self) -> str:
        """Always ``"onnx"``."""
        return "onnx"

    @property
    def device(self) -> str:
        """``"cpu"`` or ``"cuda"``."""
        return self._device

    @property
    def path(self) -> Path:
        """The ``.onnx`` file this session runs."""
        return self._path

    @property
    def threads(self) -> int:
        """Intra-op threads of the session."""
        return self._threads

    def forward(self, batch: Float32Array) -> NDArray[np.floating]:
        """One ``session.run`` on the batch; returns (N, n_classes) logits."""
        (logits,) = self._session.run([self._output_name], {self._input_name: batch})
        result: NDArray[np.floating] = np.asarray(logits)
        return result
