"""Refined boxes on synthetic images whose object rectangle is known, and their guarantees."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tests.core.scenes import CAMERA, LASER_TO_OPTICAL, wall_segment_scan

from lcfusion.core.box_refinement import RefinementConfig, refine_box
from lcfusion.core.clustering import localise
from lcfusion.core.detection_metrics import box_iou
from lcfusion.core.geometry import laser_to_camera, project_points
from lcfusion.core.types import Cluster, UInt8Image

#: The scan plane's height above the floor, metres (the camera is 0.5 m above it).
LASER_HEIGHT_M = 0.3
WALL = (150, 150, 145)


def _cluster(distance_m: float, from_deg: float, to_deg: float) -> Cluster:
    scan = wall_segment_scan([(distance_m, from_deg, to_deg)])
    (cluster,) = localise(scan, LASER_TO_OPTICAL, CAMERA)
    return cluster


def _face_rect(
    distance_m: float, from_deg: float, to_deg: float, height_m: float
) -> tuple[int, int, int, int]:
    """Pixel rectangle (x1, y1 exclusive) of a flat face from the floor to ``height_m``."""
    y_left = distance_m * math.tan(math.radians(to_deg))
    y_right = distance_m * math.tan(math.radians(from_deg))
    corners = np.array(
        [
            [distance_m, y_left, height_m - LASER_HEIGHT_M],
            [distance_m, y_right, -LASER_HEIGHT_M],
        ]
    )
    uv = project_points(laser_to_camera(corners, LASER_TO_OPTICAL), CAMERA).uv_px
    x0, y0 = (math.floor(v + 0.5) for v in uv[0])
    x1, y1 = (math.floor(v + 0.5) for v in uv[1])
    return (
        max(x0, 0),
        max(y0, 0),
        min(x1, CAMERA.width_px),
        min(y1, CAMERA.height_px),
    )


def _scene(
    rect: tuple[int, int, int, int],
    colour: tuple[int, int, int] = (200, 60, 40),
    textured: bool = False,
    seed: int = 0,
) -> UInt8Image:
    """A wall above a floor, the object's rectangle painted on it."""
    rng = np.random.default_rng(seed)
    image = np.empty((CAMERA.height_px, CAMERA.width_px, 3), dtype=np.uint8)
    image[:] = WALL
    image[300:] = (90, 90, 95)  # the floor, a seam above the objects' bottoms
    noise = rng.integers(-4, 5, image.shape)
    image = np.clip(image.astype(np.int64) + noise, 0, 255).astype(np.uint8)
    x0, y0, x1, y1 = rect
    patch = np.empty((y1 - y0, x1 - x0, 3), dtype=np.int64)
    patch[:] = colour
    if textured:
        # Stripes and blotches inside the face: strong edges that are not its top.
        patch[::12] = (30, 30, 30)
        patch += rng.integers(-50, 51, patch.shape)
    image[y0:y1, x0:x1] = np.clip(patch, 0, 255).astype(np.uint8)
    return image


def _refined(cluster: Cluster, image: UInt8Image) -> tuple[int, int, int, int]:
    box = refine_box(cluster, image, CAMERA, LASER_TO_OPTICAL, LASER_HEIGHT_M)
    assert box is not None
    return box.x0, box.y0, box.x1, box.y1


@pytest.mark.parametrize(
    ("name", "colour", "textured", "height_m", "min_iou", "top_px"),
    [
        ("plain", (200, 60, 40), False, 0.9, 0.85, 15),
        ("textured", (180, 150, 60), True, 1.2, 0.85, 15),
        # Barely unlike the wall: the background cue is fooled by the floor seam behind the
        # object, the edge cue is not; their mean lands between.
        ("low contrast", (165, 160, 150), False, 0.7, 0.8, 25),
        ("short", (40, 90, 200), False, 0.5, 0.85, 15),
    ],
)
def test_the_refined_box_fits_a_known_object_rectangle(
    name: str,
    colour: tuple[int, int, int],
    textured: bool,
    height_m: float,
    min_iou: float,
    top_px: int,
) -> None:
    cluster = _cluster(3.0, -6.0, 6.0)
    rect = _face_rect(3.0, -6.0, 6.0, height_m)
    box = _refined(cluster, _scene(rect, colour, textured))
    assert box_iou(box, rect) >= min_iou, (name, box, rect)
    assert abs(box[1] - rect[1]) <= top_px, (name, box, rect)


def test_a_partly_out_of_view_object_is_boxed_up_to_the_image_edge() -> None:
    cluster = _cluster(2.0, 12.0, 40.0)  # from inside the view past its left edge
    rect = _face_rect(2.0, 12.0, 40.0, 1.0)
    assert rect[0] == 0
    box = _refined(cluster, _scene(rect))
    assert box[0] == 0
    assert box_iou(box, rect) >= 0.85


def test_an_object_touching_a_taller_one_gets_its_own_height() -> None:
    cluster = _cluster(3.0, -6.0, 6.0)
    rect = _face_rect(3.0, -6.0, 6.0, 0.8)
    neighbour = _face_rect(3.0, 6.0, 14.0, 1.6)  # right beside it, twice as tall
    image = _scene(neighbour, (40, 120, 60))
    x0, y0, x1, y1 = rect
    image[y0:y1, x0:x1] = (200, 60, 40)
    box = _refined(cluster, image)
    assert abs(box[1] - rect[1]) <= 15, (box, rect)
    assert box_iou(box, rect) >= 0.8


def test_without_any_image_evidence_the_box_reaches_the_highest_allowed_top() -> None:
    cluster = _cluster(3.0, -6.0, 6.0)
    flat = np.full((CAMERA.height_px, CAMERA.width_px, 3), 128, dtype=np.uint8)
    box = _refined(cluster, flat)
    tallest = _face_rect(3.0, -6.0, 6.0, RefinementConfig().max_object_height_m)
    assert abs(box[1] - tallest[1]) <= 2


def test_a_cluster_out_of_view_has_no_refined_box() -> None:
    behind = _cluster(2.0, -5.0, 5.0)
    behind = Cluster(**{**behind.__dict__, "pixel_span_u": None})
    assert refine_box(behind, _scene((0, 0, 1, 1)), CAMERA, LASER_TO_OPTICAL, 0.3) is None


@settings(max_examples=40, deadline=None)
@given(
    distance=st.floats(0.3, 6.0),
    centre_deg=st.floats(-40.0, 40.0),
    half_deg=st.floats(1.0, 15.0),
    laser_height=st.floats(0.02, 1.0),
    seed=st.integers(0, 10_000),
)
def test_the_box_lies_in_the_image_and_holds_the_projected_cluster(
    distance: float, centre_deg: float, half_deg: float, laser_height: float, seed: int
) -> None:
    """Any range and scan height, including a near object whose lowest allowed top is
    already above the image (no candidate top edge in view)."""
    cluster = _cluster(distance, centre_deg - half_deg, centre_deg + half_deg)
    rng = np.random.default_rng(seed)
    image = rng.integers(0, 256, (CAMERA.height_px, CAMERA.width_px, 3)).astype(np.uint8)
    box = refine_box(cluster, image, CAMERA, LASER_TO_OPTICAL, laser_height)
    if cluster.pixel_span_u is None:
        assert box is None
        return
    assert box is not None
    assert 0 <= box.x0 < box.x1 <= CAMERA.width_px
    assert 0 <= box.y0 < box.y1 <= CAMERA.height_px
    projection = project_points(cluster.points_camera_m, CAMERA)
    uv = projection.uv_px[projection.in_image]
    assert np.all(uv[:, 0] >= box.x0 - 0.5)
    assert np.all(uv[:, 0] <= box.x1 - 0.5)
    assert np.all(uv[:, 1] >= box.y0 - 0.5)
    assert np.all(uv[:, 1] <= box.y1 - 0.5)


def test_a_near_object_whose_every_top_is_above_the_image_is_boxed_to_the_image_top() -> None:
    # 1.2 m away, the lowest allowed top (1.6 m above the floor) is 0.8 m above the camera:
    # above the image's top edge, while the scan line is in view.
    cluster = _cluster(1.2, -10.0, 10.0)
    config = RefinementConfig(min_object_height_m=1.6, max_object_height_m=2.0)
    image = _scene(_face_rect(1.2, -10.0, 10.0, 1.9))
    box = refine_box(cluster, image, CAMERA, LASER_TO_OPTICAL, LASER_HEIGHT_M, config)
    assert box is not None
    assert box.y0 == 0


def test_the_height_limits_must_be_ordered() -> None:
    with pytest.raises(ValueError, match="max_object_height_m"):
        RefinementConfig(min_object_height_m=1.0, max_object_height_m=0.5)


def test_a_line_running_on_behind_the_object_is_not_taken_for_its_top() -> None:
    # A dark band across the whole wall high above the object (a wall's edge under the
    # ceiling, a shelf): the strongest high edge, but it runs on beside the object too.
    cluster = _cluster(3.0, -6.0, 6.0)
    rect = _face_rect(3.0, -6.0, 6.0, 0.6)
    image = _scene(rect)
    image[: rect[1] - 60] = (40, 40, 45)
    box = _refined(cluster, image)
    assert abs(box[1] - rect[1]) <= 4, (box, rect)


def test_the_top_lies_on_the_object_edge_row_not_up_to_a_candidate_spacing_above() -> None:
    cluster = _cluster(1.5, -12.0, 12.0)  # near: candidate tops ≈ 7 px apart
    rect = _face_rect(1.5, -12.0, 12.0, 0.8)
    edge_only = RefinementConfig(min_contrast=1.0)  # the background cue never answers
    box = refine_box(cluster, _scene(rect), CAMERA, LASER_TO_OPTICAL, LASER_HEIGHT_M, edge_only)
    assert box is not None
    assert abs(box.y0 - rect[1]) <= 2, (box, rect)


def test_an_object_taller_than_the_view_is_boxed_to_the_image_top() -> None:
    cluster = _cluster(1.2, -10.0, 10.0)
    rect = _face_rect(1.2, -10.0, 10.0, 1.9)
    assert rect[1] == 0
    image = _scene(rect, (180, 150, 60))
    # A poster with a horizon: a strong edge across the object inside it, not its top.
    image[: rect[3] // 2, rect[0] : rect[2]] = (40, 90, 200)
    box = _refined(cluster, image)
    assert box[1] == 0, (box, rect)
