"""The composition root: builds classifiers, calibrations and pipelines from settings.

Nothing else in lcfusion constructs a classifier or reads a calibration on its own; the
CLI, the bag runner, the ROS node and the examples all come through here, so a change of
default (model, backend, device) happens in one place.
"""

from __future__ import annotations

from pathlib import Path

from lcfusion.adapters.classifiers import load_classifier
from lcfusion.adapters.formats.camera_info import load_camera_info
from lcfusion.adapters.formats.extrinsic import load_extrinsic
from lcfusion.app.config import DetectorConfig, ModelConfig
from lcfusion.app.pipeline import DetectionPipeline
from lcfusion.core.ports import Classifier
from lcfusion.core.types import CameraModel, Extrinsic

__all__ = ["build_classifier", "build_pipeline", "load_calibration"]


def build_classifier(config: ModelConfig | None = None) -> Classifier:
    """The classifier ``config`` names (default: EfficientNet-Lite0, backend auto).

    Raises:
        ClassifierError: unknown model, missing or mismatched weights, unusable backend or
            device.
    """
    config = config if config is not None else ModelConfig()
    return load_classifier(
        config.name,
        device=config.device,
        backend=config.backend,
        threads=config.threads,
        weights=config.weights,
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
