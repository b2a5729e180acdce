"""Geometry: scan → points, laser → camera, projection in both conventions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lcfusion.core.geometry import (
    CORNER_SCALE_RANGE,
    corner_distortion_scale,
    distortion_valid_radius,
    laser_to_camera,
    optical_from_thesis,
    project_points,
    scan_to_points,
)
from lcfusion.core.types import (
    CameraModel,
    DistortionModel,
    Extrinsic,
    LaserScan,
    ProjectionConvention,
    Transform3D,
)

CAMERA = CameraModel.from_intrinsics(500.0, 510.0, 300.0, 250.0, 640, 480)
#: Laser frame (X fwd, Y left, Z up) → optical frame (Z fwd, X right, Y down), camera 0.2 m up.
LASER_TO_OPTICAL = Extrinsic(
    Transform3D(np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]), [0.0, 0.2, 0.0])
)


def test_scan_to_points_uses_polar_formula_and_keeps_beam_index() -> None:
    scan = LaserScan(0.0, "laser", -math.pi / 2, math.pi / 2, 0.1, 10.0, np.array([2.0, 1.0, 3.0]))
    points = scan_to_points(scan, z_m=0.4)
    np.testing.assert_allclose(
        points.xyz_m, [[0.0, -2.0, 0.4], [1.0, 0.0, 0.4], [0.0, 3.0, 0.4]], atol=1e-12
    )
    np.testing.assert_array_equal(points.beam_index, [0, 1, 2])


def test_scan_to_points_drops_nan_inf_and_out_of_range_beams() -> None:
    ranges = np.array([1.0, np.nan, np.inf, -np.inf, 0.05, 12.0, 10.0, 0.1])
    scan = LaserScan(0.0, "laser", 0.0, 0.01, 0.1, 10.0, ranges)
    points = scan_to_points(scan)
    np.testing.assert_array_equal(points.beam_index, [0, 6, 7])
    np.testing.assert_allclose(points.ranges_m, [1.0, 10.0, 0.1])
    np.testing.assert_allclose(points.bearings_rad, [0.0, 0.06, 0.07])


def test_optical_projection_matches_pinhole_by_hand() -> None:
    projection = project_points(np.array([[0.5, -0.25, 2.0]]), CAMERA)
    np.testing.assert_allclose(projection.uv_px, [[300 + 500 * 0.25, 250 - 510 * 0.125]])
    assert projection.in_front.all()
    assert projection.in_image.all()
    assert projection.depth_m[0] == 2.0


def test_thesis_convention_implements_equations_3_4_and_3_5_exactly() -> None:
    X, Y, Z = 3.0, 0.4, -0.5
    projection = project_points(np.array([[X, Y, Z]]), CAMERA, ProjectionConvention.THESIS)
    px = 640 - (Y * 500.0 / X + 300.0)
    py = 480 - (Z * 510.0 / X + 250.0)
    np.testing.assert_allclose(projection.uv_px, [[px, py]])


def test_thesis_pixels_are_optical_pixels_shifted_by_the_reflected_principal_point() -> None:
    rng = np.random.default_rng(3)
    thesis_points = np.column_stack(
        [rng.uniform(1, 8, 50), rng.uniform(-2, 2, 50), rng.uniform(-1, 1, 50)]
    )
    thesis = project_points(thesis_points, CAMERA, ProjectionConvention.THESIS)
    optical = project_points(optical_from_thesis(thesis_points), CAMERA)
    shift = np.array([640 - 2 * 300.0, 480 - 2 * 250.0])
    np.testing.assert_allclose(thesis.uv_px - optical.uv_px, np.tile(shift, (50, 1)))
    centred = CameraModel.from_intrinsics(500.0, 510.0, 320.0, 240.0, 640, 480)
    np.testing.assert_allclose(
        project_points(thesis_points, centred, "thesis").uv_px,
        project_points(optical_from_thesis(thesis_points), centred).uv_px,
    )


def test_points_behind_the_camera_are_flagged_not_wrapped() -> None:
    projection = project_points(np.array([[0.1, 0.1, -2.0], [0.0, 0.0, 0.0]]), CAMERA)
    assert not projection.in_front.any()
    assert not projection.in_image.any()
    assert np.isnan(projection.uv_px).all()


def test_points_beyond_the_distortion_fold_are_flagged() -> None:
    # r_d = r(1 − 0.5 r²) peaks at r = √(2/3): a point at r = 1.5 would fold back near the centre.
    camera = CameraModel.from_intrinsics(
        500, 500, 320, 240, 640, 480, distortion=[-0.5, 0, 0, 0, 0]
    )
    assert distortion_valid_radius(camera) == pytest.approx(math.sqrt(2 / 3), abs=1e-3)
    projection = project_points(np.array([[1.5, 0.0, 1.0], [0.2, 0.0, 1.0]]), camera)
    assert projection.in_front.tolist() == [False, True]
    assert projection.in_image.tolist() == [False, True]


def test_fisheye_projection_uses_equidistant_model() -> None:
    camera = CameraModel(
        CAMERA.K, np.array([0.1, 0.0, 0.0, 0.0]), 640, 480, distortion_model="equidistant"
    )  # type: ignore[arg-type]
    x = 0.5
    theta = math.atan(x)
    theta_d = theta * (1 + 0.1 * theta**2)
    projection = project_points(np.array([[x, 0.0, 1.0]]), camera)
    np.testing.assert_allclose(projection.uv_px[0], [300 + 500 * theta_d, 250], atol=1e-9)


def test_laser_point_ahead_projects_to_the_principal_column() -> None:
    camera_points = laser_to_camera(np.array([[4.0, 0.0, 0.0]]), LASER_TO_OPTICAL)
    np.testing.assert_allclose(camera_points, [[0.0, 0.2, 4.0]])
    projection = project_points(camera_points, CAMERA)
    np.testing.assert_allclose(projection.uv_px, [[300.0, 250.0 + 510 * 0.05]])


@settings(max_examples=300, deadline=None)
@given(
    st.floats(-0.9, 0.9),
    st.floats(-0.9, 0.9),
    st.floats(0.2, 50.0),
    st.sampled_from(["optical", "thesis"]),
)
def test_points_inside_the_view_frustum_project_inside_the_image(
    a: float, b: float, depth: float, convention: str
) -> None:
    camera = CameraModel.from_intrinsics(
        600, 600, 330, 235, 640, 480, distortion=[-0.2, 0.05, 0, 0, 0]
    )
    # Aim at a pixel well inside the image, undistort it, and place the point on that ray.
    import cv2

    target = np.array([[[320 + a * 300, 240 + b * 220]]])
    ray = cv2.undistortPoints(target, camera.K, camera.distortion).reshape(2)
    optical = np.array([[ray[0] * depth, ray[1] * depth, depth]])
    if convention == "thesis":
        points = np.array([[optical[0, 2], -optical[0, 0], -optical[0, 1]]])
    else:
        points = optical
    projection = project_points(points, camera, convention)  # type: ignore[arg-type]
    assert projection.in_image.all()
    u, v = projection.uv_px[0]
    assert 0 <= u < 640
    assert 0 <= v < 480


def _camera_with(distortion: list[float], model: str = "plumb_bob") -> CameraModel:
    return CameraModel(
        np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]]),
        np.asarray(distortion, dtype=np.float64),
        640,
        480,
        distortion_model=DistortionModel(model),
    )


def test_corner_distortion_scale_is_the_radial_factor_at_the_farthest_corner() -> None:
    r = math.hypot(320 / 500, 240 / 500)  # 0.8
    assert corner_distortion_scale(_camera_with([])) == 1.0
    assert corner_distortion_scale(_camera_with([-0.3, 0.1, 0, 0, 0])) == pytest.approx(
        1 - 0.3 * r**2 + 0.1 * r**4
    )
    assert corner_distortion_scale(_camera_with([50, 0, 0, 0, 0])) == pytest.approx(33.0)
    rational = [20.0, 1.0, 0, 0, 0, 20.5, 2.0, 0]
    expected = (1 + 20 * r**2 + r**4) / (1 + 20.5 * r**2 + 2 * r**4)
    assert corner_distortion_scale(_camera_with(rational, "rational_polynomial")) == pytest.approx(
        expected
    )
    theta = math.atan(r)
    fisheye = corner_distortion_scale(_camera_with([0.1, 0, 0, 0], "equidistant"))
    assert fisheye == pytest.approx(theta * (1 + 0.1 * theta**2) / r)


def test_real_lenses_lie_inside_the_corner_scale_range_and_a_typo_outside() -> None:
    low, high = CORNER_SCALE_RANGE
    for distortion in ([-0.3, 0.1, 0, 0, 0], [0.11418155, 0.19343114, -0.0027, 0.0037, -1.0954]):
        assert low <= corner_distortion_scale(_camera_with(distortion)) <= high
    assert corner_distortion_scale(_camera_with([50, 0, 0, 0, 0])) > high


def test_arc_lengths_accumulate_the_polyline_from_its_first_point() -> None:
    from lcfusion.core.geometry import arc_lengths

    path = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 6.0], [3.0, 6.0]])
    np.testing.assert_allclose(arc_lengths(path), [0.0, 5.0, 7.0, 7.0])
    assert arc_lengths(path[:1]).tolist() == [0.0]
