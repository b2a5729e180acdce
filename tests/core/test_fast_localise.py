"""The vectorised localisation stages give the results of the straightforward ones.

``summarise_clusters`` is compared with a per-cluster loop (the first implementation, kept
here as the oracle) and the numpy projection with ``cv2.projectPoints`` itself.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from tests.core.scenes import CAMERA, LASER_TO_OPTICAL

from lcfusion.core.clustering import (
    ClusteringConfig,
    cluster_features,
    cluster_labels,
    summarise_clusters,
)
from lcfusion.core.geometry import (
    laser_to_camera,
    project_points,
    project_undistorted,
    scan_arrays,
    scan_to_points,
    undistorted_rows,
)
from lcfusion.core.types import (
    CameraModel,
    Cluster,
    Extrinsic,
    LaserPoints,
    LaserScan,
    ProjectionConvention,
)


def _reference_summary(
    points: LaserPoints,
    points_camera_m: np.ndarray,
    labels: np.ndarray,
    camera: CameraModel | None,
    convention: ProjectionConvention,
) -> list[Cluster]:
    projection = project_points(points_camera_m, camera, convention) if camera else None
    clusters: list[tuple[float, float, Cluster]] = []
    for label in np.unique(labels[labels >= 0]):
        member = np.flatnonzero(labels == label)
        bearings = points.bearings_rad[member]
        xyz = points.xyz_m[member]
        first, last = int(np.argmin(bearings)), int(np.argmax(bearings))
        span, row, depth = None, None, None
        if projection is not None:
            front = projection.in_front[member]
            if np.any(front):
                depth = float(np.median(projection.depth_m[member][front]))
            visible = projection.in_image[member]
            if np.any(visible):
                uv = projection.uv_px[member][visible]
                span = (float(uv[:, 0].min()), float(uv[:, 0].max()))
                row = float(np.median(uv[:, 1]))
        nearest = float(points.ranges_m[member].min())
        cluster = Cluster(
            -1,
            xyz,
            points_camera_m[member],
            points.beam_index[member],
            xyz.mean(axis=0),
            nearest,
            float(bearings[first]),
            float(bearings[last]),
            float(np.linalg.norm(xyz[last, :2] - xyz[first, :2])),
            span,
            row,
            depth,
        )
        clusters.append((nearest, float(bearings[first]), cluster))
    clusters.sort(key=lambda item: (item[0], item[1]))
    return [c for _, _, c in clusters]


def _assert_same(fast: list[Cluster], reference: list[Cluster]) -> None:
    assert [c.label for c in fast] == list(range(len(reference)))
    for a, b in zip(fast, reference, strict=True):
        np.testing.assert_array_equal(a.points_laser_m, b.points_laser_m)
        np.testing.assert_array_equal(a.points_camera_m, b.points_camera_m)
        np.testing.assert_array_equal(a.beam_index, b.beam_index)
        assert (a.nearest_m, a.bearing_min_rad, a.bearing_max_rad) == (
            b.nearest_m,
            b.bearing_min_rad,
            b.bearing_max_rad,
        )
        assert (a.pixel_span_u, a.pixel_v, a.depth_m) == (b.pixel_span_u, b.pixel_v, b.depth_m)
        # Summation order (reduceat, elementwise squares vs. BLAS dot): last-bit differences.
        np.testing.assert_allclose(a.centroid_laser_m, b.centroid_laser_m, rtol=1e-14, atol=1e-14)
        assert a.width_m == pytest.approx(b.width_m, rel=1e-14, abs=1e-14)


def _random_scan(rng: np.random.Generator, increment_sign: float) -> LaserScan:
    n = 361
    ranges = np.full(n, rng.uniform(2.0, 6.0)) + rng.normal(0.0, 0.01, n)
    for _ in range(6):
        lo = int(rng.integers(0, n))
        ranges[lo : lo + int(rng.integers(3, 30))] = rng.uniform(0.5, 5.0)
    ranges[rng.random(n) < 0.1] = np.nan
    increment = increment_sign * math.radians(0.5)
    return LaserScan(0.0, "laser", -increment_sign * math.pi / 2, increment, 0.02, 30.0, ranges)


DISTORTED = CameraModel.from_intrinsics(
    500.0, 510.0, 330.0, 235.0, 640, 480, distortion=(-0.12, 0.02, 0.001, -0.002, 0.003)
)


@pytest.mark.parametrize("seed", range(40))
def test_vectorised_summary_equals_the_per_cluster_loop(seed: int) -> None:
    rng = np.random.default_rng(seed)
    scan = _random_scan(rng, 1.0 if seed % 2 else -1.0)
    extrinsic = LASER_TO_OPTICAL if seed % 3 else Extrinsic.thesis()
    camera = (CAMERA, DISTORTED, None)[seed % 3]
    points = scan_to_points(scan)
    camera_xyz = laser_to_camera(points.xyz_m, extrinsic)
    features = cluster_features(points, camera_xyz, "thesis", extrinsic.convention)
    labels = cluster_labels(features, ClusteringConfig(eps_m=0.1, min_samples=1 + seed % 4))
    _assert_same(
        summarise_clusters(points, camera_xyz, labels, camera, extrinsic.convention),
        _reference_summary(points, camera_xyz, labels, camera, extrinsic.convention),
    )


def test_summary_handles_bearings_that_are_not_monotonic() -> None:
    rng = np.random.default_rng(7)
    points = scan_to_points(_random_scan(rng, 1.0))
    order = rng.permutation(len(points))
    shuffled = LaserPoints(
        points.xyz_m[order], points.beam_index[order], points.ranges_m[order],
        points.bearings_rad[order],
    )  # fmt: skip
    camera_xyz = laser_to_camera(shuffled.xyz_m, LASER_TO_OPTICAL)
    labels = rng.integers(-1, 6, len(points))
    _assert_same(
        summarise_clusters(shuffled, camera_xyz, labels, CAMERA),
        _reference_summary(shuffled, camera_xyz, labels, CAMERA, ProjectionConvention.OPTICAL),
    )


def test_summary_of_noise_only_is_empty() -> None:
    points = scan_to_points(_random_scan(np.random.default_rng(1), 1.0))
    assert summarise_clusters(points, points.xyz_m, np.full(len(points), -1)) == []


def test_cluster_arrays_are_read_only_views() -> None:
    points = scan_to_points(_random_scan(np.random.default_rng(2), 1.0))
    (cluster, *_) = summarise_clusters(points, points.xyz_m, np.zeros(len(points), np.int64))
    with pytest.raises(ValueError, match="read-only"):
        cluster.points_laser_m[0, 0] = 1.0


@pytest.mark.parametrize("n_coefficients", [0, 4, 5, 8])
def test_numpy_projection_is_bit_identical_to_opencv(n_coefficients: int) -> None:
    rng = np.random.default_rng(n_coefficients)
    for _ in range(50):
        distortion = rng.normal(0.0, 0.1, n_coefficients)
        camera = CameraModel.from_intrinsics(
            *rng.uniform([200, 200, 100, 100], [2000, 2000, 1000, 800]), 1920, 1080, distortion
        )
        # Directions inside the distortion model's one-to-one radius (checked separately).
        points = np.stack(
            [rng.uniform(-0.4, 0.4, 200), rng.uniform(-0.3, 0.3, 200), np.ones(200)], axis=1
        ) * rng.uniform(0.2, 20.0, (200, 1))
        projection = project_points(points, camera)
        expected, _ = cv2.projectPoints(
            points[projection.in_front].reshape(-1, 1, 3),
            np.zeros(3),
            np.zeros(3),
            camera.K,
            camera.distortion if n_coefficients else np.zeros(4),
        )
        np.testing.assert_array_equal(
            projection.uv_px[projection.in_front], expected.reshape(-1, 2)
        )


@pytest.mark.parametrize("convention", list(ProjectionConvention))
def test_undistorted_fast_projection_equals_project_points_in_front(
    convention: ProjectionConvention,
) -> None:
    rng = np.random.default_rng(3)
    points = rng.uniform(-4.0, 4.0, (500, 3))
    points[:5, 0] = points[:5, 2] = 0.0  # on the camera plane: behind for both conventions
    fast = project_undistorted(points, CAMERA, convention)
    assert fast is not None
    uv, depth, front, inside = fast
    reference = project_points(points, CAMERA, convention)
    np.testing.assert_array_equal(front, reference.in_front)
    np.testing.assert_array_equal(inside, reference.in_image)
    np.testing.assert_array_equal(depth, reference.depth_m)
    np.testing.assert_array_equal(uv[front], reference.uv_px[reference.in_front])
    assert project_undistorted(points, DISTORTED, convention) is None
    rows = undistorted_rows(points, CAMERA, convention)
    assert rows is not None
    np.testing.assert_array_equal(rows[1], front)
    np.testing.assert_array_equal(rows[0][front], reference.uv_px[reference.in_front, 1])
    assert undistorted_rows(points, DISTORTED, convention) is None


def test_scan_arrays_are_the_points_of_scan_to_points() -> None:
    scan = _random_scan(np.random.default_rng(5), -1.0)
    points = scan_to_points(scan, z_m=0.2)
    xyz, beams, ranges, bearings = scan_arrays(scan, z_m=0.2)
    np.testing.assert_array_equal(xyz, points.xyz_m)
    np.testing.assert_array_equal(beams, points.beam_index)
    np.testing.assert_array_equal(ranges, points.ranges_m)
    np.testing.assert_array_equal(bearings, points.bearings_rad)
    np.testing.assert_array_equal(bearings, scan.bearings_rad()[beams])
    np.testing.assert_array_equal(xyz[:, 0], ranges * np.cos(bearings))
