"""The top-down cluster view: where clusters, labels and the laser land, and its cost."""

from __future__ import annotations

import time

import cv2
import numpy as np
from tests.adapters.render.conftest import SyntheticScene

from lcfusion.adapters.render import cluster_colour, draw_topdown
from lcfusion.core.frames import FrameResult
from lcfusion.core.types import LaserScan


def _pixels_of(picture: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    """(K, 2) (u, v) of the pixels exactly of ``colour``."""
    v, u = np.nonzero(np.all(picture == colour, axis=2))
    return np.column_stack([u, v])


def _laser_px(picture: np.ndarray) -> np.ndarray:
    """(u, v) of the laser: the centroid of the filled black triangle (text strokes are too
    thin to survive a 3×3 erosion)."""
    black = np.all(picture == 0, axis=2).astype(np.uint8)
    v, u = np.nonzero(cv2.erode(black, np.ones((3, 3), np.uint8)))
    assert 20 < u.size < 200
    return np.array([u.mean(), v.mean()])


def test_clusters_stand_in_their_colours_ahead_and_beside_the_laser(
    detected: tuple[SyntheticScene, FrameResult],
) -> None:
    scene, result = detected
    picture = draw_topdown(scene.scan, result.clusters, size_px=500)
    assert picture.shape == (500, 500, 3)
    assert picture.dtype == np.uint8
    near, far = result.clusters  # 1.5 m at +0.2 rad (left), 3 m at −0.2 rad (right)
    near_px = _pixels_of(picture, cluster_colour(near.label)).mean(axis=0)
    far_px = _pixels_of(picture, cluster_colour(far.label)).mean(axis=0)
    laser = _laser_px(picture)
    assert near_px[0] < laser[0] < far_px[0]  # Y left is to the left
    assert far_px[1] < near_px[1] < laser[1]  # X forward is up
    # Equal scale on both axes: pixel offsets from the laser are proportional to metres.
    metres = np.array([[-c.centroid_laser_m[1], c.centroid_laser_m[0]] for c in (near, far)])
    pixels = np.array([[p[0] - laser[0], laser[1] - p[1]] for p in (near_px, far_px)])
    ratio = pixels / metres
    np.testing.assert_allclose(ratio, ratio[0, 0], rtol=0.1)


def test_selected_clusters_are_circled_and_detections_labelled(
    detected: tuple[SyntheticScene, FrameResult],
) -> None:
    scene, result = detected
    plain = draw_topdown(scene.scan, result.clusters)
    chosen = draw_topdown(scene.scan, result.clusters, selected=[0])
    labelled = draw_topdown(scene.scan, result.clusters, detections=result.detections[:1])
    colour = cluster_colour(0)
    assert len(_pixels_of(chosen, colour)) > len(_pixels_of(plain, colour)) + 200  # the ring
    other = cluster_colour(1)
    assert len(_pixels_of(chosen, other)) == len(_pixels_of(plain, other))
    assert np.count_nonzero(np.any(labelled != plain, axis=2)) > 150  # ": poster (1.50 m)"
    titled = draw_topdown(scene.scan, result.clusters, title="another title")
    assert np.any(titled[:22] != plain[:22])
    assert np.array_equal(titled[30:], plain[30:])


def test_returns_outside_clusters_are_grey_and_a_grid_is_drawn() -> None:
    bearings = np.linspace(-np.pi, np.pi, 720, endpoint=False)
    ranges = np.full(bearings.size, 4.0)
    ranges[::7] = np.nan
    scan = LaserScan(1.0, "laser", -np.pi, 2 * np.pi / 720, 0.1, 30.0, ranges)
    picture = draw_topdown(scan, size_px=400)
    grey = _pixels_of(picture, (150, 150, 150))
    assert len(grey) > 600 * 3
    laser = _laser_px(picture)
    radii = np.hypot(*(grey - laser).T)
    assert radii.std() / radii.mean() < 0.03  # a ring around the laser: a 360° scan centred
    assert len(_pixels_of(picture, (228, 228, 228))) > 1000


def test_an_empty_scan_still_gives_a_picture() -> None:
    scan = LaserScan(0.0, "laser", -1.0, 0.5, 0.1, 10.0, np.full(5, np.nan))
    picture = draw_topdown(scan, size_px=200)
    assert picture.shape == (200, 200, 3)
    assert len(_pixels_of(picture, (0, 0, 0))) > 30  # the laser and the title


def test_a_picture_costs_a_few_milliseconds(
    detected: tuple[SyntheticScene, FrameResult],
) -> None:
    scene, result = detected
    draw_topdown(scene.scan, result.clusters)
    start = time.perf_counter()
    for _ in range(10):
        draw_topdown(scene.scan, result.clusters, selected=[0, 1], detections=result.detections)
    assert (time.perf_counter() - start) / 10 < 0.05
