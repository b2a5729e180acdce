"""Laser→camera extrinsic: measured, PnP from correspondences, and board point-to-plane."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tests.core.calibration_scenes import (
    BOARD,
    FISHEYE,
    PINHOLE,
    TRUE_EXTRINSIC,
    board_pairs,
    project,
)

from lcfusion.core.calibration.extrinsic import (
    BoardPair,
    DegreesOfFreedom,
    extrinsic_from_board_pairs,
    extrinsic_from_correspondences,
    measured_extrinsic,
)
from lcfusion.core.geometry import project_points
from lcfusion.core.types import CameraModel, Transform3D
from lcfusion.errors import CalibrationError


def _rotation_error_deg(a: Transform3D, b: Transform3D) -> float:
    cos = (np.trace(a.rotation.T @ b.rotation) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, cos))))


def _laser_points(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    bearing = rng.uniform(-0.5, 0.5, n)
    rng_m = rng.uniform(1.5, 6.0, n)
    return np.c_[rng_m * np.cos(bearing), rng_m * np.sin(bearing), np.zeros(n)]


def test_measured_extrinsic_maps_laser_axes_to_optical_axes() -> None:
    extrinsic = measured_extrinsic([0.0, 0.0, 0.3])
    cam = extrinsic.laser_to_camera.apply(np.array([[2.0, 0.0, 0.0], [2.0, 1.0, 0.0]]))
    # Ahead → +z; left → −x; a laser point 0.3 m below the camera → +y (down).
    np.testing.assert_allclose(cam, [[0.0, 0.3, 2.0], [-1.0, 0.3, 2.0]], atol=1e-12)


def test_measured_pitch_down_moves_points_up_in_the_image() -> None:
    level = measured_extrinsic([0.0, 0.0, 0.0]).laser_to_camera
    pitched = measured_extrinsic([0.0, 0.0, 0.0], [0.0, 0.2, 0.0]).laser_to_camera
    point = np.array([[3.0, 0.0, 0.0]])
    assert pitched.apply(point)[0, 1] < level.apply(point)[0, 1] - 0.5


def test_measured_rejects_bad_values() -> None:
    with pytest.raises(CalibrationError, match="3 position values"):
        measured_extrinsic([0.0, 0.0])
    with pytest.raises(CalibrationError, match="finite"):
        measured_extrinsic([0.0, math.nan, 0.0])


@pytest.mark.parametrize("camera", [PINHOLE, FISHEYE], ids=["pinhole", "fisheye"])
def test_noise_free_pnp_is_exact(camera: CameraModel) -> None:
    laser = _laser_points(30)
    pixels = project(camera, TRUE_EXTRINSIC.apply(laser))
    result = extrinsic_from_correspondences(laser[:, :2], pixels, camera)
    found = result.extrinsic.laser_to_camera
    np.testing.assert_allclose(found.rotation, TRUE_EXTRINSIC.rotation, atol=1e-6)
    np.testing.assert_allclose(found.translation_m, TRUE_EXTRINSIC.translation_m, atol=1e-6)
    assert result.rmse_px < 1e-6
    assert result.n == 30


def test_noisy_pnp_is_within_bounds() -> None:
    laser = _laser_points(60, seed=2)
    rng = np.random.default_rng(3)
    pixels = project(PINHOLE, TRUE_EXTRINSIC.apply(laser)) + rng.normal(0.0, 1.0, (60, 2))
    result = extrinsic_from_correspondences(laser, pixels, PINHOLE)
    found = result.extrinsic.laser_to_camera
    assert np.linalg.norm(found.translation_m - TRUE_EXTRINSIC.translation_m) < 0.05
    assert _rotation_error_deg(found, TRUE_EXTRINSIC) < 0.5
    assert 1.0 < result.rmse_px < 1.7  # σ = 1 px per axis: about √2


def test_ransac_rejects_gross_outliers() -> None:
    laser = _laser_points(50, seed=5)
    pixels = project(PINHOLE, TRUE_EXTRINSIC.apply(laser))
    rng = np.random.default_rng(6)
    pixels += rng.normal(0.0, 0.5, pixels.shape)
    bad = np.arange(0, 50, 5)
    pixels[bad] += rng.uniform(40.0, 120.0, (len(bad), 2))
    plain = extrinsic_from_correspondences(laser, pixels, PINHOLE)
    robust = extrinsic_from_correspondences(laser, pixels, PINHOLE, ransac=True)
    assert set(np.flatnonzero(~robust.inliers)) == set(bad.tolist())
    err_robust = np.linalg.norm(
        robust.extrinsic.laser_to_camera.translation_m - TRUE_EXTRINSIC.translation_m
    )
    err_plain = np.linalg.norm(
        plain.extrinsic.laser_to_camera.translation_m - TRUE_EXTRINSIC.translation_m
    )
    assert err_robust < 0.03 < err_plain
    assert robust.rmse_px < 1.0


def test_initial_guess_is_refined_to_the_truth() -> None:
    laser = _laser_points(20)
    pixels = project(PINHOLE, TRUE_EXTRINSIC.apply(laser))
    rough = measured_extrinsic([0.0, 0.0, 0.2]).laser_to_camera
    result = extrinsic_from_correspondences(laser, pixels, PINHOLE, initial=rough)
    np.testing.assert_allclose(
        result.extrinsic.laser_to_camera.translation_m, TRUE_EXTRINSIC.translation_m, atol=1e-6
    )


def test_projection_of_the_result_matches_the_pixels() -> None:
    laser = _laser_points(15)
    pixels = project(PINHOLE, TRUE_EXTRINSIC.apply(laser))
    result = extrinsic_from_correspondences(laser, pixels, PINHOLE)
    cam = result.extrinsic.laser_to_camera.apply(laser)
    np.testing.assert_allclose(project_points(cam, PINHOLE).uv_px, pixels, atol=1e-6)


@pytest.mark.parametrize(
    ("laser", "pixels", "match"),
    [
        (np.zeros((3, 2)), np.zeros((3, 2)), "at least 4 laser↔pixel correspondences"),
        (np.zeros((5, 2)), np.zeros((4, 2)), "5 laser points but 4 pixels"),
        (np.zeros((5, 4)), np.zeros((5, 2)), r"\(N, 2\|3\) laser points"),
    ],
)
def test_bad_correspondence_shapes_raise(laser: np.ndarray, pixels: np.ndarray, match: str) -> None:
    with pytest.raises(CalibrationError, match=match):
        extrinsic_from_correspondences(laser, pixels, PINHOLE)


def test_nan_correspondence_raises() -> None:
    laser = _laser_points(8)
    pixels = project(PINHOLE, TRUE_EXTRINSIC.apply(laser))
    pixels[2, 0] = np.nan
    with pytest.raises(CalibrationError, match=r"correspondence\(s\) \[2\] contain NaN"):
        extrinsic_from_correspondences(laser, pixels, PINHOLE)


def test_colinear_laser_points_raise() -> None:
    laser = np.c_[np.linspace(1.0, 5.0, 10), np.zeros(10), np.zeros(10)]
    pixels = project(PINHOLE, TRUE_EXTRINSIC.apply(laser))
    with pytest.raises(CalibrationError, match="laser points are colinear"):
        extrinsic_from_correspondences(laser, pixels, PINHOLE)


# Board-based: boards yawed and pitched so their normals span 3-D.
TILTED = [(-0.5, 0.0), (0.4, 0.25), (0.0, -0.3), (0.6, -0.15), (-0.3, 0.3)]
VERTICAL = [(-0.5, 0.0), (0.4, 0.0), (0.0, 0.0), (0.6, 0.0), (-0.3, 0.0)]
ROUGH = measured_extrinsic([0.12, -0.05, 0.25], [0.0, 0.05, 0.15]).laser_to_camera


def test_noise_free_board_calibration_is_exact_from_a_rough_guess() -> None:
    result = extrinsic_from_board_pairs(board_pairs(TILTED), BOARD, PINHOLE, ROUGH)
    found = result.extrinsic.laser_to_camera
    assert result.dof is DegreesOfFreedom.FULL
    np.testing.assert_allclose(found.rotation, TRUE_EXTRINSIC.rotation, atol=1e-6)
    np.testing.assert_allclose(found.translation_m, TRUE_EXTRINSIC.translation_m, atol=1e-6)
    assert result.rmse_m < 1e-6
    assert result.rmse_px < 1e-4
    assert all(p.n_points >= 5 for p in result.pairs)
    assert result.warnings == ()


def test_noisy_board_calibration_is_within_bounds() -> None:
    pairs = board_pairs([*TILTED, (0.2, 0.35), (-0.6, -0.2)], noise_m=0.005, seed=4)
    result = extrinsic_from_board_pairs(pairs, BOARD, PINHOLE, ROUGH)
    found = result.extrinsic.laser_to_camera
    assert np.linalg.norm(found.translation_m - TRUE_EXTRINSIC.translation_m) < 0.02
    assert _rotation_error_deg(found, TRUE_EXTRINSIC) < 1.0
    assert 0.002 < result.rmse_m < 0.006


def test_vertical_boards_solve_in_plane_and_hold_the_rest() -> None:
    # The guess has the right height, roll and pitch but wrong x, y and yaw.
    truth = measured_extrinsic([0.05, 0.02, 0.3], [0.0, 0.1, 0.05]).laser_to_camera
    rough = measured_extrinsic([-0.05, 0.1, 0.3], [0.0, 0.1, -0.1]).laser_to_camera
    result = extrinsic_from_board_pairs(board_pairs(VERTICAL, truth), BOARD, PINHOLE, rough)
    assert result.dof is DegreesOfFreedom.IN_PLANE
    assert "held at the initial guess" in result.warnings[0]
    found = result.extrinsic.laser_to_camera
    np.testing.assert_allclose(found.rotation, truth.rotation, atol=1e-6)
    np.testing.assert_allclose(found.translation_m, truth.translation_m, atol=1e-6)


def test_full_dof_on_vertical_boards_is_refused() -> None:
    with pytest.raises(CalibrationError, match="do not span three dimensions"):
        extrinsic_from_board_pairs(
            board_pairs(VERTICAL), BOARD, PINHOLE, ROUGH, dof=DegreesOfFreedom.FULL
        )


def test_fewer_than_three_boards_raise() -> None:
    with pytest.raises(CalibrationError, match=r"at least 3 board poses .* got 2"):
        extrinsic_from_board_pairs(board_pairs(TILTED[:2]), BOARD, PINHOLE, ROUGH)


def test_parallel_boards_raise() -> None:
    with pytest.raises(CalibrationError, match="fewer than 2 non-parallel board poses"):
        extrinsic_from_board_pairs(
            board_pairs([(0.2, 0.0)] * 4), BOARD, PINHOLE, ROUGH, dof=DegreesOfFreedom.IN_PLANE
        )


def test_scan_missing_the_boards_raises() -> None:
    pairs = [
        BoardPair(p.name, p.board_pose, p.points_laser_m + np.array([5.0, 5.0, 0.0]))
        for p in board_pairs(TILTED)
    ]
    with pytest.raises(CalibrationError, match="laser points on the board, found 0"):
        extrinsic_from_board_pairs(pairs, BOARD, PINHOLE, ROUGH)


def test_nan_laser_points_raise() -> None:
    pairs = board_pairs(TILTED)
    points = pairs[1].points_laser_m.copy()
    points[0, 0] = np.nan
    pairs[1] = BoardPair("nan-pair", pairs[1].board_pose, points)
    with pytest.raises(CalibrationError, match="nan-pair: laser points contain NaN"):
        extrinsic_from_board_pairs(pairs, BOARD, PINHOLE, ROUGH)
