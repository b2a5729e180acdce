"""The composition root: one path to a pipeline for a new calibration."""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest
from tests.bag_scenes import CAMERA, EXTRINSIC
from tests.fakes import FakeClassifier, by_colour

from lcfusion.app import bootstrap
from lcfusion.app.bootstrap import DetectorCache
from lcfusion.app.config import ModelConfig
from lcfusion.core.types import CameraModel, Extrinsic, Transform3D
from lcfusion.errors import ClassifierError


def test_detector_cache_keeps_the_pipeline_while_the_calibration_is_unchanged() -> None:
    cache = DetectorCache(classifier=FakeClassifier(by_colour))
    first = cache.detector_for(CAMERA, EXTRINSIC)
    same_values = CameraModel(
        K=CAMERA.K.copy(),
        distortion=CAMERA.distortion.copy(),
        width_px=CAMERA.width_px,
        height_px=CAMERA.height_px,
        frame_id=CAMERA.frame_id,
    )
    assert cache.detector_for(same_values, EXTRINSIC) is first
    assert cache.builds == 1


def test_detector_cache_rebuilds_for_a_new_camera_or_extrinsic_sharing_the_classifier() -> None:
    classifier = FakeClassifier(by_colour)
    cache = DetectorCache(classifier=classifier)
    first = cache.detector_for(CAMERA, EXTRINSIC)
    zoomed = dataclasses.replace(CAMERA, K=CAMERA.K * np.array([[2.0], [2.0], [1.0]]))
    second = cache.detector_for(zoomed, EXTRINSIC)
    assert second is not first
    assert second.camera is zoomed
    shifted = Extrinsic(
        Transform3D(
            EXTRINSIC.laser_to_camera.rotation,
            EXTRINSIC.laser_to_camera.translation_m + 0.01,
            "laser",
            "camera_optical",
        )
    )
    third = cache.detector_for(zoomed, shifted)
    assert third is not second
    assert third.extrinsic is shifted
    assert cache.builds == 3
    assert first.classifier is second.classifier is third.classifier is classifier


def test_the_background_build_hands_over_the_classifier_built_on_another_thread(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    built: list[tuple[ModelConfig, str]] = []
    classifier = FakeClassifier(by_colour)

    def build(config: ModelConfig) -> FakeClassifier:
        built.append((config, threading.current_thread().name))
        return classifier

    monkeypatch.setattr(bootstrap, "build_classifier", build)
    config = ModelConfig(threads=1)
    assert bootstrap.build_classifier_in_background(config).result(timeout=10) is classifier
    assert built == [(config, "lcfusion-classifier")]


def test_the_background_builds_error_reaches_the_caller(monkeypatch: pytest.MonkeyPatch) -> None:
    def build(config: ModelConfig) -> FakeClassifier:
        raise ClassifierError(f"no such model {config.name!r}")

    monkeypatch.setattr(bootstrap, "build_classifier", build)
    future = bootstrap.build_classifier_in_background(ModelConfig(name="missing.onnx"))
    with pytest.raises(ClassifierError, match=r"missing\.onnx"):
        future.result(timeout=10)
