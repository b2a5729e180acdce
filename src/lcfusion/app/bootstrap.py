"""The composition root: builds classifiers, calibrations and pipelines from settings.

Nothing else in lcfusion constructs a classifier or reads a calibration on its own; the
CLI, the bag runner, the ROS node and the examples all come through here, so a change of
default (model, backend, device) happens in one place.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from lcfusion.adapters.classifiers import BUILTIN_MODELS, load_classifier
from lcfusion.adapters.classifiers.catalog import builtin_spec
from lcfusion.adapters.formats.camera_info import load_camera_info
from lcfusion.adapters.formats.extrinsic import load_extrinsic
from lcfusion.app.config import DetectorConfig, ModelConfig
from lcfusion.app.pipeline import DetectionPipeline
from lcfusion.core.ports import Classifier
from lcfusion.core.preprocessing import Preprocessing
from lcfusion.core.types import CameraModel, Extrinsic
from lcfusion.errors import ConfigError

__all__ = ["build_classifier", "build_pipeline", "load_calibration", "model_preprocessing"]


def build_classifier(config: ModelConfig | None = None) -> Classifier:
    """The classifier ``config`` names (default: EfficientNet-Lite0, backend auto).

    Raises:
        ClassifierError: unknown model, missing or mismatched weights, unusable backend,
            device or precision (bf16 without OpenVINO or native bf16).
    """
    config = config if config is not None else ModelConfig()
    return load_classifier(
        config.name,
        device=config.device,
        backend=config.backend,
        precision=config.precision,
        threads=config.threads,
        weights=config.weights,
        preprocessing=model_preprocessing(config),
    )


def model_preprocessing(config: ModelConfig) -> Preprocessing | None:
    """The preprocessing ``config.input_size`` asks for, or ``None`` for the model's own.

    The built-in model's policy with the crop side ``input_size`` and the short side before
    the crop scaled in proportion (256/224 → round(input_size · 256 / 224)).

    Raises:
        ConfigError: ``input_size`` with a model that is not built in (an ``.onnx`` file's
            input size is fixed by the file).
    """
    if config.input_size is None:
        return None
    if config.name not in BUILTIN_MODELS:
        raise ConfigError(
            f"model.input_size applies to the built-in models {BUILTIN_MODELS}, "
            f"not to {config.name!r}"
        )
    default = builtin_spec(config.name).preprocessing
    scale = default.resize_size / default.input_size
    return dataclasses.replace(
        default, input_size=config.input_size, resize_size=round(config.input_size * scale)
    )


def load_calibration(
    camera_path: str | Path, extrinsic_path: str | Path
) -> tuple[CameraModel, Extrinsic]:
    """Read a ROS ``camera_info`` YAML and an extrinsic YAML.

    Raises:
        FormatError / CameraModelError: a missing or malformed file (named in the message).
    """
    return load_camera_info(camera_path), load_extrinsic(extrinsic_path)


def build_pipeline(
    camera: CameraModel,
    extrinsic: Extrinsic,
    config: DetectorConfig | None = None,
    classifier: Classifier | None = None,
) -> DetectionPipeline:
    """A :class:`DetectionPipeline` for one rig.

    Args:
        camera: the camera model.
        extrinsic: the laser→camera extrinsic.
        config: the detector settings (default :class:`DetectorConfig`).
        classifier: an already built classifier (shared between pipelines, or a fake in
            tests); built from ``config.model`` when ``None``.
    """
    config = config if config is not None else DetectorConfig()
    if classifier is None:
        classifier = build_classifier(config.model)
    return DetectionPipeline(classifier, camera, extrinsic, config.pipeline)
