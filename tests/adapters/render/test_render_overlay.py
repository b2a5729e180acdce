"""Drawing on camera images: the scan overlay, detection boxes, cluster spans, the caption."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from tests.adapters.render.conftest import SyntheticScene

from lcfusion.adapters.render import (
    CAPTION_HEIGHT_PX,
    annotate_detections,
    cluster_colour,
    draw_caption,
    draw_projected_scan,
    draw_scan_overlay,
    project_scan,
    range_colours,
)
from lcfusion.core.frames import FrameResult
from lcfusion.core.types import BoxProposal, CameraModel, Extrinsic, LaserScan, Transform3D

GREY = 90
#: laser (X fwd, Y left, Z up) → camera optical (X right, Y down, Z fwd), same origin.
LASER_TO_OPTICAL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def _grey(width: int = 120, height: int = 90) -> np.ndarray:
    return np.full((height, width, 3), GREY, np.uint8)


def _rgb(image: np.ndarray, u: int, v: int) -> tuple[int, ...]:
    return tuple(int(c) for c in image[v, u])


def _colour(range_m: float, near: float, far: float) -> tuple[int, ...]:
    return tuple(int(c) for c in range_colours(np.array([range_m]), near, far)[0])


def test_points_take_their_range_colour_on_a_fixed_scale_with_a_black_rim() -> None:
    image = _grey()
    uv = np.array([[20.0, 30.0], [70.0, 50.0], [np.nan, 10.0], [500.0, 10.0]])
    ranges = np.array([1.0, 6.0, 2.0, 2.0])
    drawn = draw_scan_overlay(image, uv, ranges, (0.0, 8.0), radius_px=3, legend=False)
    assert np.all(image == GREY)
    assert _rgb(drawn, 20, 30) == _colour(1.0, 0.0, 8.0)
    assert _rgb(drawn, 70, 50) == _colour(6.0, 0.0, 8.0)
    assert sum(_rgb(drawn, 20, 34)) < 3 * GREY / 2  # the dark rim, one pixel beyond the dot
    assert _rgb(drawn, 20, 37) == (GREY,) * 3
    changed = np.any(drawn != GREY, axis=2)
    assert changed[:, :60].sum() == changed[:, 60:].sum()  # two equal dots, nothing else


def test_the_automatic_scale_spans_the_drawn_points_and_the_legend_shows_it() -> None:
    image = _grey(300, 200)
    uv = np.array([[150.0, 40.0], [250.0, 40.0]])
    drawn = draw_scan_overlay(image, uv, np.array([2.0, 5.0]))
    turbo = range_colours(np.array([0.0, 1.0]), 0.0, 1.0)
    assert _rgb(drawn, 150, 40) == tuple(int(c) for c in turbo[0])
    assert _rgb(drawn, 250, 40) == tuple(int(c) for c in turbo[1])
    bar_row = drawn[200 - 36 + 5, 10:138]
    assert np.array_equal(bar_row[0], turbo[0])
    assert np.array_equal(bar_row[-1], turbo[1])
    assert np.all(draw_scan_overlay(image, uv[:0], np.zeros(0)) == GREY)


def test_projected_scan_lands_where_the_pinhole_model_puts_it() -> None:
    camera = CameraModel(
        np.array([[100.0, 0.0, 60.0], [0.0, 100.0, 45.0], [0.0, 0.0, 1.0]]), np.zeros(5), 120, 90
    )
    extrinsic = Extrinsic(Transform3D(LASER_TO_OPTICAL, np.zeros(3)))
    bearing = 0.3
    scan = LaserScan(0.0, "laser", -bearing, bearing, 0.1, 10.0, np.array([2.0, 3.0, 4.0]))
    uv, ranges = project_scan(scan, camera, extrinsic)
    # Beam i at bearing b: optical (−r sin b, 0, r cos b), so u = cx − fx·tan b, v = cy.
    expected_u = 60.0 - 100.0 * np.tan(np.array([-bearing, 0.0, bearing]))
    np.testing.assert_allclose(uv, np.column_stack([expected_u, np.full(3, 45.0)]), atol=1e-9)
    np.testing.assert_array_equal(ranges, [2.0, 3.0, 4.0])
    drawn = draw_projected_scan(_grey(), scan, camera, extrinsic, (0.0, 8.0), 2, False)
    for u, range_m in zip(expected_u, ranges, strict=True):
        assert _rgb(drawn, round(u), 45) == _colour(range_m, 0.0, 8.0)
    v, u = np.nonzero(np.any(drawn != GREY, axis=2))
    gaps = np.hypot(u[:, None] - expected_u[None, :], v[:, None] - 45.0).min(axis=1)
    assert gaps.max() < 4.5  # nothing drawn but the three dots (radius 2, rim, antialiasing)


def test_detection_boxes_are_drawn_at_their_coordinates_in_their_cluster_colour(
    detected: tuple[SyntheticScene, FrameResult],
) -> None:
    scene, result = detected
    before = scene.image.copy()
    drawn = annotate_detections(scene.image, result.detections)
    assert np.array_equal(scene.image, before)
    for detection in result.detections:
        box, colour = detection.box, cluster_colour(detection.cluster.label)
        rows = slice(box.y0 + 10, box.y1 - 10)
        for column in (box.x0, box.x1 - 1):
            assert np.all(drawn[rows, column] == colour)
        assert np.all(drawn[box.y1 - 1, box.x0 + 10 : box.x1 - 10] == colour)
        inside = (slice(box.y0 + 3, box.y1 - 3), slice(box.x0 + 3, box.x1 - 3))
        assert np.array_equal(drawn[inside], scene.image[inside])
        tag = drawn[box.y0 - 12 : box.y0, box.x0 : box.x0 + 40]
        assert np.any(np.all(tag == colour, axis=2))  # the label's band
        assert np.any(np.all(tag > 200, axis=2))  # its white text


def test_proposals_are_thin_boxes_that_can_be_left_out(
    detected: tuple[SyntheticScene, FrameResult],
) -> None:
    scene, result = detected
    detection = result.detections[0]
    tallest = detection.proposals[-1]
    assert tallest.y0 < detection.box.y0 - 20
    colour = cluster_colour(detection.cluster.label)
    with_all = annotate_detections(scene.image, [detection])
    chosen_only = annotate_detections(scene.image, [detection], show_proposals=False)
    top = with_all[tallest.y0 - 1 : tallest.y0 + 2, tallest.x0 + 20]
    assert [tuple(int(c) for c in px) for px in top] == [(0, 0, 0), colour, (0, 0, 0)]
    assert np.all(chosen_only[tallest.y0, tallest.x0 + 20] == 0)


def test_cluster_spans_are_lines_across_their_pixel_span(
    detected: tuple[SyntheticScene, FrameResult],
) -> None:
    scene, result = detected
    drawn = annotate_detections(scene.image, [], clusters=result.clusters)
    for cluster in result.clusters:
        assert cluster.pixel_span_u is not None
        assert cluster.pixel_v is not None
        u0, u1 = (round(u) for u in cluster.pixel_span_u)
        line = drawn[round(cluster.pixel_v), u0 + 1 : u1]
        assert np.all(line == cluster_colour(cluster.label))
    assert np.array_equal(annotate_detections(scene.image, []), scene.image)


def test_the_caption_is_white_text_on_a_black_band_along_the_top() -> None:
    image = _grey(200, 60)
    drawn = draw_caption(image, "t = 1.0 s")
    band = drawn[:CAPTION_HEIGHT_PX]
    assert np.count_nonzero(np.all(band > 200, axis=2)) > 20
    assert np.all(drawn[:, 120:][:CAPTION_HEIGHT_PX] == 0)
    assert np.all(drawn[CAPTION_HEIGHT_PX + 1 :] == GREY)


def test_a_label_at_the_right_edge_moves_left_to_stay_in_the_image(
    detected: tuple[SyntheticScene, FrameResult],
) -> None:
    scene, result = detected
    width = scene.image.shape[1]
    edge = replace(result.detections[0], box=BoxProposal(width - 40, 200, width, 300), proposals=())
    drawn = annotate_detections(scene.image, [edge])
    band = np.all(drawn[185:200] == cluster_colour(edge.cluster.label), axis=2)
    columns = np.flatnonzero(band.any(axis=0))
    assert columns.min() < width - 150  # the band starts well left of the box
    assert columns.max() == width - 1
