"""A synthetic scene of two posters and what the pipeline found in it, shared by the tests."""

from __future__ import annotations

import numpy as np
import pytest
from tests.fakes import FakeClassifier

from lcfusion.adapters.sim.synthetic_scene import Poster, SyntheticScene, make_scene
from lcfusion.app.pipeline import DetectionPipeline, PipelineConfig
from lcfusion.core.frames import FrameResult
from lcfusion.core.types import Prediction

PHOTO = np.full((40, 40, 3), 200, np.uint8)


@pytest.fixture(scope="package")
def detected() -> tuple[SyntheticScene, FrameResult]:
    """Posters at 1.5 m left of ahead and 3 m right of ahead, both detected as ``poster``."""
    scene = make_scene(
        [Poster(PHOTO, 1.5, 0.2, 0.5, 0.5), Poster(PHOTO, 3.0, -0.2, 0.6, 0.6)],
        background=(0, 0, 0),
    )
    fake = FakeClassifier(lambda crop: Prediction((("poster", 0.9),)))
    pipeline = DetectionPipeline(
        fake, scene.camera, scene.extrinsic, PipelineConfig(selection="all")
    )
    result = pipeline.detect(scene.scan, scene.image)
    assert len(result.detections) == 2
    return scene, result
