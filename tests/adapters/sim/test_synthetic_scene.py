"""Synthetic scenes agree with themselves: scan, image and ground truth describe one world."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lcfusion.adapters.sim.synthetic_scene import Poster, SceneRig, make_scene
from lcfusion.core.geometry import laser_to_camera, project_points, scan_to_points
from lcfusion.errors import ScanError

RED = np.zeros((50, 50, 3), np.uint8)
RED[..., 0] = 255


def test_scan_hits_the_poster_at_its_distance_and_bearing() -> None:
    scene = make_scene([Poster(RED, 2.0, math.radians(10.0), 0.6, 0.8)])
    points = scan_to_points(scene.scan)
    assert len(points) > 10
    assert points.ranges_m.min() == pytest.approx(2.0, abs=1e-3)
    assert scene.truths[0].nearest_m == pytest.approx(points.ranges_m.min())
    # Every hit lies on the poster's line, perpendicular to the ray at 10°.
    normal = np.array([math.cos(math.radians(10.0)), math.sin(math.radians(10.0))])
    assert points.xyz_m[:, :2] @ normal == pytest.approx(np.full(len(points), 2.0))


def test_photo_is_painted_inside_its_truth_box_and_the_scan_projects_onto_it() -> None:
    scene = make_scene([Poster(RED, 2.0, 0.0, 0.6, 0.8)], background=(0, 0, 255))
    x0, y0, x1, y1 = scene.truths[0].box_xyxy
    inner = scene.image[y0 + 2 : y1 - 2, x0 + 2 : x1 - 2]
    assert np.all(inner == (255, 0, 0))
    assert np.all(scene.image[: max(y0 - 2, 0)] == (0, 0, 255))
    points = scan_to_points(scene.scan)
    uv = project_points(laser_to_camera(points.xyz_m, scene.extrinsic), scene.camera).uv_px
    assert np.all((uv[:, 0] >= x0 - 1) & (uv[:, 0] <= x1))
    assert np.all((uv[:, 1] > y0) & (uv[:, 1] < y1))


def test_nearer_poster_occludes_the_farther_one() -> None:
    blue = np.zeros_like(RED)
    blue[..., 2] = 255
    scene = make_scene([Poster(blue, 3.0, 0.0, 1.0, 1.0), Poster(RED, 1.5, 0.0, 0.3, 0.5)])
    x0, y0, x1, y1 = scene.truths[1].box_xyxy
    assert np.all(scene.image[(y0 + y1) // 2, x0 + 2 : x1 - 2] == (255, 0, 0))


def test_range_noise_is_seeded() -> None:
    posters = [Poster(RED, 2.0, 0.0, 0.6, 0.8)]
    first = make_scene(posters, range_noise_m=0.01, seed=3).scan.ranges_m
    again = make_scene(posters, range_noise_m=0.01, seed=3).scan.ranges_m
    clean = make_scene(posters).scan.ranges_m
    assert np.array_equal(first, again, equal_nan=True)
    assert not np.allclose(first, clean, equal_nan=True)


def test_poster_no_beam_hits_is_a_scan_error() -> None:
    rig = SceneRig(angle_min_rad=-0.5, n_beams=100)
    with pytest.raises(ScanError, match="no beam hits poster 0"):
        make_scene([Poster(RED, 2.0, math.radians(120.0), 0.5, 0.5)], rig)
