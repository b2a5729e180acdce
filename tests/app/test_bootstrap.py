"""The composition root: one path to a pipeline for a new calibration."""

from __future__ import annotations

import dataclasses

import numpy as np
from tests.bag_scenes import CAMERA, EXTRINSIC
from tests.fakes import FakeClassifier, by_colour

from lcfusion.app.bootstrap import DetectorCache
from lcfusion.core.types import CameraModel, Extrinsic, Transform3D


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
