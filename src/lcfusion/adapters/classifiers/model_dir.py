"""Model directories: a classifier as ``model.onnx`` beside its ``model.json`` metadata.

``lcfusion finetune`` writes one; ``--model MODEL_DIR`` (and ``load_classifier(MODEL_DIR)``)
runs it through OpenVINO or ONNX Runtime. ``model.json`` holds what the network's outputs
mean and how crops become its inputs — the class names, the preprocessing, the open-set
threshold — plus where the model came from::

    {"format": 1, "model": "model.onnx", "name": "dock-pallet",
     "labels": ["dock", "pallet"], "preprocessing": {...}, "unknown_threshold": 0.62,
     "base": "efficientnet_lite0", "keep_imagenet": false, "unfrozen_blocks": 0}

The ``.onnx`` file carries the same spec in its own metadata, so the file alone also runs
(``--model MODEL_DIR/model.onnx``). No inference engine is imported here.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from lcfusion.adapters.classifiers.onnx_file import spec_from_metadata, spec_to_metadata
from lcfusion.core.preprocessing import ModelSpec
from lcfusion.errors import ClassifierError

__all__ = [
    "METADATA_FILE",
    "MODEL_DIR_FORMAT",
    "MODEL_FILE",
    "ModelDirectory",
    "read_model_dir",
    "write_model_metadata",
]

#: The network file of a model directory.
MODEL_FILE = "model.onnx"
#: The metadata file of a model directory.
METADATA_FILE = "model.json"
#: Version of the ``model.json`` layout.
MODEL_DIR_FORMAT = 1


@dataclass(frozen=True)
class ModelDirectory:
    """A model directory's contents.

    Attributes:
        onnx_path: the network file.
        spec: name, labels, preprocessing and open-set threshold.
        base: the model whose features it was trained on (e.g. ``"efficientnet_lite0"``).
        keep_imagenet: whether its labels start with the 1000 ImageNet classes.
        unfrozen_blocks: how many of the base's last stages were fine-tuned (0: its
            backbone is the base's, unchanged; ``lcfusion finetune --unfreeze-blocks``).
    """

    onnx_path: Path
    spec: ModelSpec
    base: str
    keep_imagenet: bool
    unfrozen_blocks: int = 0


def write_model_metadata(
    directory: Path, spec: ModelSpec, base: str, keep_imagenet: bool, unfrozen_blocks: int = 0
) -> Path:
    """Write ``directory/model.json`` for ``spec`` (atomically); returns its path."""
    data = json.loads(spec_to_metadata(spec))
    payload = {
        "format": MODEL_DIR_FORMAT,
        "model": MODEL_FILE,
        **data,
        "base": base,
        "keep_imagenet": keep_imagenet,
        "unfrozen_blocks": unfrozen_blocks,
    }
    path = directory / METADATA_FILE
    partial = path.with_name(f".{path.name}.partial")
    partial.write_text(json.dumps(payload, indent=1) + "\n", encoding="utf-8")
    partial.replace(path)
    return path


def read_model_dir(directory: Path) -> ModelDirectory:
    """Read a model directory written by :func:`write_model_metadata` and the exporter.

    Raises:
        ClassifierError: no ``model.json``, one that is not valid metadata (naming the field),
            another format version, or a missing network file.
    """
    meta_path = directory / METADATA_FILE
    if not meta_path.is_file():
        raise ClassifierError(
            f"model directory {directory} has no {METADATA_FILE} metadata "
            "(write one with lcfusion finetune, or pass an .onnx file)"
        )
    try:
        text = meta_path.read_text(encoding="utf-8")
        data = json.loads(text)
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise ClassifierError(f"cannot read {meta_path}: {err}") from err
    if not isinstance(data, dict):
        raise ClassifierError(f"{meta_path} must hold a JSON object, got {type(data).__name__}")
    if data.get("format") != MODEL_DIR_FORMAT:
        raise ClassifierError(
            f"{meta_path}: format must be {MODEL_DIR_FORMAT}, got {data.get('format')!r}"
        )
    model_name = data.get("model", MODEL_FILE)
    if not isinstance(model_name, str) or Path(model_name).name != model_name:
        raise ClassifierError(f"{meta_path}: model must be a file name, got {model_name!r}")
    onnx_path = directory / model_name
    if not onnx_path.is_file():
        raise ClassifierError(f"model directory {directory} has no network file {model_name}")
    unfrozen = data.get("unfrozen_blocks", 0)
    if not isinstance(unfrozen, int) or isinstance(unfrozen, bool) or unfrozen < 0:
        raise ClassifierError(
            f"{meta_path}: unfrozen_blocks must be a non-negative integer, got {unfrozen!r}"
        )
    spec = spec_from_metadata(text, str(meta_path))
    return ModelDirectory(
        onnx_path=onnx_path,
        spec=spec,
        base=str(data.get("base", "")),
        keep_imagenet=bool(data.get("keep_imagenet", False)),
        unfrozen_blocks=unfrozen,
    )
