"""Annotated detection images and top-down scan plots."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from tests.fakes import FakeClassifier

from lcfusion.adapters.render import annotate_detections, plot_scan_topdown
from lcfusion.adapters.synthetic_scene import Poster, SyntheticScene, make_scene
from lcfusion.app.pipeline import DetectionPipeline, FrameResult, PipelineConfig
from lcfusion.core.types import Prediction

PHOTO = np.full((40, 40, 3), 200, np.uint8)
FIRST_COLOUR = (230, 25, 75)


@pytest.fixture(scope="module")
def detected() -> tuple[SyntheticScene, FrameResult]:
    scene = make_scene(
        [Poster(PHOTO, 1.5, 0.2, 0.5, 0.5), Poster(PHOTO, 3.0, -0.2, 0.6, 0.6)],
        background=(0, 0, 0),
    )
    fake = FakeClassifier(lambda crop: Prediction((("poster", 0.9),)))
    pipeline = DetectionPipeline(
        fake, scene.camera, scene.extrinsic, PipelineConfig(selection="all")
    )
    return scene, pipeline.detect(scene.scan, scene.image)


def test_annotation_draws_the_chosen_box_and_leaves_the_input_untouched(
    detected: tuple[SyntheticScene, FrameResult],
) -> None:
    scene, result = detected
    before = scene.image.copy()
    annotated = annotate_detections(scene.image, result.detections)
    assert np.array_equal(scene.image, before)
    assert annotated.shape == scene.image.shape
    assert annotated.dtype == np.uint8
    box = result.detections[0].box
    left_edge = annotated[box.y0 + 10 : box.y1 - 10, box.x0]
    assert np.all(left_edge == FIRST_COLOUR)
    tag = annotated[max(box.y0 - 8, 0), box.x0 + 1]
    assert tuple(int(v) for v in tag) in {FIRST_COLOUR, (255, 255, 255)}


def test_annotation_without_proposals_paints_fewer_pixels(
    detected: tuple[SyntheticScene, FrameResult],
) -> None:
    scene, result = detected
    every_box = annotate_detections(scene.image, result.detections)
    chosen_only = annotate_detections(scene.image, result.detections, show_proposals=False)
    changed = np.count_nonzero(np.any(every_box != scene.image, axis=2))
    assert changed > np.count_nonzero(np.any(chosen_only != scene.image, axis=2))


def test_topdown_plot_is_written_as_a_png(
    detected: tuple[SyntheticScene, FrameResult], tmp_path: Path
) -> None:
    scene, result = detected
    path = plot_scan_topdown(
        scene.scan,
        result.clusters,
        tmp_path / "plots" / "topdown.png",
        highlight=[0],
        detections=result.detections,
        title="two posters",
    )
    picture = cv2.imread(str(path))
    assert picture is not None
    assert picture.shape == (600, 600, 3)
    assert np.count_nonzero(picture < 200) > 1000  # points, circles and labels were drawn
