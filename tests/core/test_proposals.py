"""Box proposals: horizontal span from the laser, increasing heights, the floor rule, clamping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from pydantic import ValidationError
from tests.core.scenes import CAMERA, LASER_TO_OPTICAL, wall_segment_scan

from lcfusion.core.clustering import localise
from lcfusion.core.geometry import undistorted_rows
from lcfusion.core.proposals import ProposalConfig, floor_row, propose_boxes
from lcfusion.core.types import Cluster, Extrinsic, ProjectionConvention, Transform3D
from lcfusion.errors import ProposalError

HALF_SPAN_PX = 500.0 * math.tan(math.radians(5))


def _cluster(distance: float = 2.0) -> Cluster:
    (cluster,) = localise(wall_segment_scan([(distance, -5.0, 5.0)]), LASER_TO_OPTICAL, CAMERA)
    return cluster


def _cluster_of(points_laser_m: np.ndarray) -> Cluster:
    """A cluster of arbitrary laser-frame points (only the points matter to the floor row)."""
    return Cluster(
        label=0,
        points_laser_m=points_laser_m,
        points_camera_m=points_laser_m,
        beam_index=np.arange(len(points_laser_m)),
        centroid_laser_m=points_laser_m.mean(axis=0),
        nearest_m=1.0,
        bearing_min_rad=0.0,
        bearing_max_rad=0.1,
        width_m=0.1,
    )


def test_floor_line_is_the_projection_of_the_floor_below_the_object() -> None:
    # Camera 0.5 m above the laser, laser 0.3 m above the floor, object face 2 m ahead:
    # the floor is 0.8 m below the camera, v = cy + fy·0.8/2.
    assert floor_row(_cluster(), CAMERA, LASER_TO_OPTICAL, 0.3) == pytest.approx(240 + 500 * 0.4)


def test_three_boxes_grow_upward_from_the_floor_line() -> None:
    boxes = propose_boxes(_cluster(), CAMERA, LASER_TO_OPTICAL, ProposalConfig(margin_frac=0.0))
    assert len(boxes) == 3
    assert [b.index for b in boxes] == [0, 1, 2]
    assert {b.y1 for b in boxes} == {441}
    assert [b.height for b in boxes] == sorted(b.height for b in boxes)
    assert len({b.height for b in boxes}) == 3
    for box in boxes:
        assert box.x0 == math.floor(320 - HALF_SPAN_PX + 0.5)
        assert box.x1 == math.ceil(320 + HALF_SPAN_PX + 0.5)


def test_width_heights_are_multiples_of_the_box_width() -> None:
    config = ProposalConfig(heights=(1.0, 2.0), height_unit="width", margin_frac=0.0)
    low, high = propose_boxes(_cluster(), CAMERA, LASER_TO_OPTICAL, config)
    width = 2 * HALF_SPAN_PX
    assert low.height == pytest.approx(width, abs=2)
    assert high.height == pytest.approx(2 * width, abs=2)


def test_metric_heights_are_converted_with_the_object_depth() -> None:
    config = ProposalConfig(heights=(0.25, 0.5), height_unit="m")
    near = propose_boxes(_cluster(2.0), CAMERA, LASER_TO_OPTICAL, config)
    far = propose_boxes(_cluster(4.0), CAMERA, LASER_TO_OPTICAL, config)
    assert near[1].height == pytest.approx(500 * 0.5 / 2.0, abs=1.5)
    assert far[1].height == pytest.approx(500 * 0.5 / 4.0, abs=1.5)


def test_pixel_heights_are_taken_as_given() -> None:
    config = ProposalConfig(heights=(40.0, 80.0, 120.0), height_unit="px", anchor="scan_line")
    boxes = propose_boxes(_cluster(), CAMERA, LASER_TO_OPTICAL, config)
    centre = 240 + 500 * 0.5 / 2.0
    for box, height in zip(boxes, (40, 80, 120), strict=True):
        assert box.height == pytest.approx(height, abs=1.5)
        assert (box.y0 + box.y1) / 2 == pytest.approx(centre + 0.5, abs=1.0)


def test_boxes_are_clamped_to_the_image() -> None:
    config = ProposalConfig(heights=(100.0, 1000.0), height_unit="px")
    boxes = propose_boxes(_cluster(), CAMERA, LASER_TO_OPTICAL, config)
    assert boxes[1].y0 == 0
    assert all(0 <= b.x0 < b.x1 <= 640 and 0 <= b.y0 < b.y1 <= 480 for b in boxes)


def test_cluster_out_of_view_gets_no_boxes() -> None:
    clusters = localise(wall_segment_scan([(0.25, 70.0, 80.0)]), LASER_TO_OPTICAL, CAMERA)
    assert propose_boxes(clusters[0], CAMERA, LASER_TO_OPTICAL) == []


def test_metric_heights_without_depth_raise() -> None:
    from dataclasses import replace

    cluster = replace(_cluster(), depth_m=None)
    with pytest.raises(ProposalError, match="need the cluster's depth"):
        propose_boxes(cluster, CAMERA, LASER_TO_OPTICAL, ProposalConfig(height_unit="m"))


@pytest.mark.parametrize(
    ("heights", "message"),
    [((), "at least one box height"), ((1.0, -1.0), "positive"), ((2.0, 1.0), "increase")],
)
def test_invalid_heights_are_rejected(heights: tuple[float, ...], message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        ProposalConfig(heights=heights)


@settings(max_examples=200, deadline=None)
@given(
    points=arrays(
        np.float64,
        st.tuples(st.integers(1, 60), st.just(3)),
        elements=st.floats(-4.0, 6.0, allow_nan=False, allow_infinity=False),
    ),
    height=st.floats(0.0, 1.0),
    convention=st.sampled_from(["thesis", "optical"]),
)
def test_floor_row_of_small_and_large_clusters_is_the_max_of_the_projected_floor_rows(
    points: np.ndarray, height: float, convention: str
) -> None:
    # Up to 48 points the row is computed in Python floats, beyond in numpy: both must be
    # the largest row undistorted_rows gives the floor points in front, bit for bit.
    extrinsic = Extrinsic(
        Transform3D(np.eye(3), np.array([0.05, 0.015, 0.591])),
        ProjectionConvention(convention),
    )
    cluster = _cluster_of(points)
    offset = extrinsic.laser_to_camera.translation_m - height * np.array([0.0, 0.0, 1.0])
    result = undistorted_rows(points + offset, CAMERA, extrinsic.convention)
    assert result is not None
    rows, front = result
    expected = float(np.max(rows[front])) if front.any() else None
    assert floor_row(cluster, CAMERA, extrinsic, height) == expected
