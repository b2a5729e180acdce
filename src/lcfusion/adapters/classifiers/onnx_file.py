"""What every runtime that loads an ``.onnx`` classifier file shares (ONNX Runtime, OpenVINO).

An lcfusion export stores its :class:`~lcfusion.core.preprocessing.ModelSpec` (name, labels,
preprocessing) as JSON in the file's metadata under :data:`SPEC_METADATA_KEY`. A runtime
adapter reads the file's input and output shapes and that metadata its own way, then calls
:func:`onnx_model_spec`; it derives from :class:`OnnxFileClassifier` for the file and thread
checks. So every runtime accepts and rejects the same files with the same messages.

No inference engine is imported here.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from lcfusion.adapters.classifiers.base import DEFAULT_THREADS, BatchClassifier
from lcfusion.adapters.classifiers.catalog import imagenet_labels
from lcfusion.core.preprocessing import ModelSpec, Preprocessing
from lcfusion.errors import ClassifierError

__all__ = [
    "SPEC_METADATA_KEY",
    "Dims",
    "OnnxFileClassifier",
    "checked_threads",
    "onnx_model_spec",
    "spec_from_metadata",
    "spec_to_metadata",
]

#: Metadata key under which lcfusion stores a model's spec (JSON) in an exported file.
SPEC_METADATA_KEY = "lcfusion.model_spec"

#: A tensor shape as a runtime reports it: an int per static axis, ``None`` per dynamic one.
Dims = Sequence[int | None]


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
    threshold = data.get("unknown_threshold")
    if threshold is not None and not isinstance(threshold, int | float):
        raise ClassifierError(
            f"malformed {SPEC_METADATA_KEY} metadata in {source}: unknown_threshold must be "
            f"a number or null, got {threshold!r}"
        )
    return ModelSpec(
        name=str(name),
        labels=tuple(str(label) for label in labels),
        preprocessing=Preprocessing.from_dict(preprocessing),
        unknown_threshold=None if threshold is None else float(threshold),
    )


def spec_to_metadata(spec: ModelSpec) -> str:
    """The JSON that :func:`spec_from_metadata` reads back into ``spec``."""
    return json.dumps(
        {
            "name": spec.name,
            "labels": list(spec.labels),
            "preprocessing": spec.preprocessing.to_dict(),
            "unknown_threshold": spec.unknown_threshold,
        }
    )


def onnx_model_spec(
    path: Path,
    inputs: Sequence[tuple[str, Dims]],
    output: Dims,
    metadata: str | None,
    spec: ModelSpec | None = None,
    preprocessing: Preprocessing | None = None,
) -> ModelSpec:
    """The spec a classifier file runs with, checked against the file's tensor shapes.

    Args:
        path: the ``.onnx`` file (named in error messages).
        inputs: ``(name, dims)`` of every graph input; exactly one (N, 3, H, W) is accepted.
        output: dims of the logits output, (N, n_classes).
        metadata: the file's :data:`SPEC_METADATA_KEY` entry, or ``None`` when it has none.
        spec: a caller's spec, used instead of the metadata.
        preprocessing: replaces the spec's preprocessing.

    Returns:
        ``spec``; else the metadata's; else, for a 1000-class file, the standard ImageNet
        policy (short side 256/224 of the input side, centre crop, ImageNet mean/std) with
        the ImageNet labels. ``preprocessing`` replaces its policy when given.

    Raises:
        ClassifierError: not one (N, 3, H, W) input; no metadata and not 1000 classes;
            malformed metadata; an input side or class count the spec contradicts.
    """
    if len(inputs) != 1 or len(inputs[0][1]) != 4 or inputs[0][1][1] != 3:
        shapes = [(name, list(dims)) for name, dims in inputs]
        raise ClassifierError(f"ONNX model {path} must have one (N, 3, H, W) input, got {shapes}")
    side = inputs[0][1][2]
    n_out = output[-1] if output else None
    if spec is None:
        if metadata is not None:
            spec = spec_from_metadata(metadata, str(path))
        elif n_out == 1000:
            size = side if side is not None else 224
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
        spec = replace(spec, preprocessing=preprocessing)
    if side is not None and side != spec.preprocessing.input_size:
        raise ClassifierError(
            f"ONNX model {path} takes {side}×{side} inputs but the preprocessing makes "
            f"{spec.preprocessing.input_size}×{spec.preprocessing.input_size}"
        )
    if n_out is not None and n_out != spec.n_classes:
        raise ClassifierError(f"ONNX model {path} has {n_out} outputs but {spec.n_classes} labels")
    return spec


def checked_threads(path: Path, threads: int | None) -> int:
    """The thread count to run ``path`` with (default :data:`~.base.DEFAULT_THREADS`).

    Raises:
        ClassifierError: ``path`` is not a file, or ``threads`` is not positive.
    """
    if not path.is_file():
        raise ClassifierError(f"ONNX model {path} does not exist")
    threads = DEFAULT_THREADS if threads is None else threads
    if threads <= 0:
        raise ClassifierError(f"threads must be positive, got {threads}")
    return threads


class OnnxFileClassifier(BatchClassifier):
    """A :class:`BatchClassifier` running an ``.onnx`` file with a fixed thread count.

    Args:
        spec: the model's name, labels and preprocessing (see :func:`onnx_model_spec`).
        path: the ``.onnx`` file.
        threads: intra-op threads of the runtime (see :func:`checked_threads`).
    """

    def __init__(self, spec: ModelSpec, path: Path, threads: int) -> None:
        super().__init__(spec)
        self._path = path
        self._threads = threads

    @property
    def path(self) -> Path:
        """The ``.onnx`` file this classifier runs."""
        return self._path

    @property
    def threads(self) -> int:
        """Intra-op threads of the runtime."""
        return self._threads
