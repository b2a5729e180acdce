"""The part every classifier backend shares: preprocess, one forward pass, softmax, top-k.

A backend only supplies :meth:`BatchClassifier.forward` (float32 NCHW batch → logits); the
crop handling and the post-processing are identical across torch, ONNX Runtime and OpenVINO,
so their outputs differ only by what the networks compute (and at which precision).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from lcfusion.core.open_set import open_set_predictions
from lcfusion.core.preprocessing import (
    Float32Array,
    ModelSpec,
    preprocess_batch,
    softmax,
    top_k_predictions,
)
from lcfusion.core.types import Prediction, UInt8Image
from lcfusion.errors import ClassifierError

__all__ = ["DEFAULT_THREADS", "PRECISIONS", "BatchClassifier"]

#: Default intra-op thread count of the ONNX Runtime and OpenVINO backends (the thesis'
#: robot had 2 cores).
DEFAULT_THREADS = 2
#: Accepted values of a classifier's ``precision`` setting (``"bf16"``, ``"int8"``: OpenVINO
#: only; ``"int8"`` runs the model quantised by :mod:`.openvino_int8`).
PRECISIONS: tuple[str, ...] = ("auto", "f32", "bf16", "int8")


class BatchClassifier(ABC):
    """Implements the :class:`~lcfusion.core.ports.Classifier` port over a batch forward pass.

    Attributes:
        forward_calls: how many forward passes have run (one per non-empty ``classify``).
    """

    def __init__(self, spec: ModelSpec) -> None:
        self._spec = spec
        self.forward_calls = 0

    @property
    def name(self) -> str:
        """The model name of the spec, e.g. ``"efficientnet_lite0"``."""
        return self._spec.name

    @property
    def labels(self) -> Sequence[str]:
        """The class names, indexed by output unit."""
        return self._spec.labels

    @property
    def spec(self) -> ModelSpec:
        """The model's name, labels and preprocessing."""
        return self._spec

    @property
    @abstractmethod
    def backend(self) -> str:
        """The inference engine: ``"torch"``, ``"onnx"`` (ONNX Runtime) or ``"openvino"``."""

    @property
    @abstractmethod
    def device(self) -> str:
        """Where the network runs: ``"cpu"`` or ``"cuda"``."""

    @property
    def precision(self) -> str:
        """Arithmetic of the forward pass: ``"f32"`` (a backend running bf16 overrides this)."""
        return "f32"

    @abstractmethod
    def forward(self, batch: Float32Array) -> NDArray[np.floating]:
        """Run the network once on a float32 NCHW batch; returns (N, n_classes) logits."""

    def probabilities(self, crops: Sequence[UInt8Image]) -> NDArray[np.float64]:
        """(N, n_classes) softmax probabilities of RGB uint8 crops, from one forward pass."""
        if len(crops) == 0:
            return np.zeros((0, self._spec.n_classes), dtype=np.float64)
        batch = preprocess_batch(crops, self._spec.preprocessing)
        self.forward_calls += 1
        logits = self.forward(batch)
        expected = (len(crops), self._spec.n_classes)
        if logits.shape != expected:
            raise ClassifierError(
                f"{self.backend} model {self.name!r} returned shape {logits.shape}, "
                f"expected {expected} (batch, classes)"
            )
        return softmax(logits, axis=1)

    def classify(self, crops: Sequence[UInt8Image], top_k: int = 5) -> list[Prediction]:
        """Classify every crop in one batch; ``len(result) == len(crops)``.

        A spec with an ``unknown_threshold`` answers ``unknown`` below it
        (:func:`~lcfusion.core.open_set.open_set_predictions`).
        """
        probabilities = self.probabilities(crops)
        threshold = self._spec.unknown_threshold
        if threshold is not None:
            return open_set_predictions(probabilities, self._spec.labels, top_k, threshold)
        return top_k_predictions(probabilities, self._spec.labels, top_k)
