"""Refined boxes on rendered simulator frames, against the segmentation's ground-truth boxes.

The small room's wall meets the ceiling in a strong line above the objects, and one object
is taller than the view: the tops must find neither the line nor a cut below the image's top
edge (docs/detection.md, "Refined boxes")."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from tests.fakes import FakeClassifier, by_colour

from lcfusion.adapters.sim.scenario import Scenario
from lcfusion.adapters.sim.truth_frames import truth_frames
from lcfusion.app.pipeline import DetectionPipeline, PipelineConfig
from lcfusion.core.types import Detection, Pose2D

#: Three printed boxes of different heights, 1.6–2.6 m ahead of the first pose.
BOXES = [
    ("low", (2.2, 0.9), (0.5, 0.5, 0.4), "coffee"),
    ("mid", (2.6, -0.2), (0.5, 0.5, 0.8), "chelsea"),
    ("tall", (1.6, -1.2), (0.4, 0.4, 1.2), "astronaut"),
]
POSES = [
    Pose2D(0.0, 0.0, 0.0),
    Pose2D(0.0, 0.0, -0.35),
    Pose2D(0.3, 0.2, 0.2),
    Pose2D(-0.5, 0.0, 0.0),
    Pose2D(-0.5, 0.0, -0.4),
    Pose2D(-0.5, 0.0, 0.35),
]


def _scenario(empty_room: Callable[..., Scenario]) -> Scenario:
    objects = [
        {
            "name": name,
            "label": name,
            "position_m": list(position),
            "geometry": {"shape": "box", "size_m": list(size)},
            "texture": {"skimage": photo},
        }
        for name, position, size, photo in BOXES
    ]
    return empty_room(objects=objects)


def _matched(scenario: Scenario) -> list[tuple[Detection, tuple[int, int, int, int]]]:
    """Each refined detection with the truth box of the object its cluster lies on, for the
    objects at least 90 % in frame (the truth box is the part in the image) and unhidden."""
    pairs: list[tuple[Detection, tuple[int, int, int, int]]] = []
    pipeline: DetectionPipeline | None = None
    for item in truth_frames(scenario, POSES):
        frame = item.frame
        assert frame.image is not None
        assert frame.camera is not None
        assert frame.extrinsic is not None
        if pipeline is None:
            laser_height = {"laser_height_m": scenario.laser.height_m}
            settings = {"selection": "all", "proposals": laser_height}
            pipeline = DetectionPipeline(
                FakeClassifier(by_colour),
                frame.camera,
                frame.extrinsic,
                PipelineConfig.model_validate(settings),
            )
        result = pipeline.detect(frame.scan, frame.image)
        height, width = frame.image.shape[:2]
        for detection in result.detections:
            _check_bounds(detection, width, height)
            centroid = detection.cluster.centroid_laser_m[:2]
            for obj in item.truth.objects:
                near = np.hypot(*(centroid - np.asarray(obj.position_laser_m))) < 0.4
                whole = obj.in_frame_fraction >= 0.9 and obj.visible_fraction > 0.95
                if near and whole and obj.box_xyxy is not None:
                    pairs.append((detection, obj.box_xyxy))
    return pairs


def _check_bounds(detection: Detection, width: int, height: int) -> None:
    """The box lies in the image and holds the cluster's projected columns."""
    box = detection.box
    assert 0 <= box.x0 < box.x1 <= width
    assert 0 <= box.y0 < box.y1 <= height
    span = detection.cluster.pixel_span_u
    assert span is not None
    assert box.x0 <= max(span[0], 0.0) + 1
    assert box.x1 >= min(span[1], width - 1.0)


@pytest.mark.sim
@pytest.mark.usefixtures("can_render")
def test_on_rendered_frames_the_laser_gives_each_refined_box_its_sides_and_bottom(
    empty_room: Callable[..., Scenario],
) -> None:
    pairs = _matched(_scenario(empty_room))
    assert len(pairs) >= 10
    for detection, (x0, _, x1, y1) in pairs:
        box, margin = detection.box, 0.2 * (x1 - x0)
        assert detection.box not in detection.proposals  # the refined box is reported
        assert abs(box.y1 - y1) <= 3, (box, (x0, y1, x1))
        assert abs(box.x0 - x0) <= margin, (box, (x0, x1))
        assert abs(box.x1 - x1) <= margin, (box, (x0, x1))


@pytest.mark.sim
@pytest.mark.usefixtures("can_render")
def test_on_rendered_frames_the_refined_tops_meet_the_objects_tops(
    empty_room: Callable[..., Scenario],
) -> None:
    pairs = _matched(_scenario(empty_room))
    errors = np.array([abs(detection.box.y0 - y0) for detection, (_, y0, _, _) in pairs])
    assert np.median(errors) <= 3, errors
    assert np.mean(errors <= 8) >= 0.9, errors
    tall = [d.box.y0 for d, (_, y0, _, _) in pairs if y0 == 0]  # taller than the view
    assert tall, "the tall object is matched in some frame"
    assert all(top == 0 for top in tall), tall
