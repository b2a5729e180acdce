"""Zhang calibration: exact on synthetic corners, bounded with noise, ROS coverage, typed errors."""

from __future__ import annotations

import numpy as np
import pytest
from tests.core.calibration_scenes import (
    BOARD,
    FISHEYE,
    PINHOLE,
    board_views,
    detections,
    render_board,
)

from lcfusion.core.calibration.zhang import (
    BoardDetection,
    BoardSpec,
    board_coverage,
    calibrate_camera,
    detect_board,
    parse_pattern,
)
from lcfusion.core.types import DistortionModel
from lcfusion.errors import CalibrationError


def test_object_points_follow_opencv_order() -> None:
    points = BoardSpec(3, 2, 0.5).object_points()
    np.testing.assert_array_equal(
        points[:, :2], [[0, 0], [0.5, 0], [1.0, 0], [0, 0.5], [0.5, 0.5], [1.0, 0.5]]
    )
    assert BoardSpec(3, 2).outline_indices() == (0, 2, 5, 3)


def test_noise_free_pinhole_calibration_is_exact() -> None:
    views = board_views(PINHOLE)
    result = calibrate_camera(detections(PINHOLE, views), BOARD, frame_id="cam")
    # OpenCV's calibrateCamera takes float32 corners (≈ 3e-5 px resolution at u ≈ 600): that
    # quantisation, not the solver, bounds the exactness of k1..k3 (≈ 1e-5).
    np.testing.assert_allclose(result.camera.K, PINHOLE.K, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(result.camera.distortion, PINHOLE.distortion, atol=2e-5)
    assert result.rms_px < 1e-4
    assert len(result.per_image_rms_px) == len(views)
    pose, _ = views[3]
    np.testing.assert_allclose(result.board_poses[3].translation_m, pose.translation_m, atol=1e-6)


def test_noise_free_fisheye_calibration_is_exact() -> None:
    views = board_views(FISHEYE, distance_m=0.35)
    result = calibrate_camera(
        detections(FISHEYE, views), BOARD, DistortionModel.EQUIDISTANT, "fish"
    )
    assert result.camera.distortion_model is DistortionModel.EQUIDISTANT
    np.testing.assert_allclose(result.camera.K, FISHEYE.K, rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(result.camera.distortion, FISHEYE.distortion, atol=1e-6)
    assert result.rms_px < 1e-6


def test_noisy_corners_give_bounded_errors() -> None:
    views = board_views(PINHOLE, n_views=20, seed=3)
    result = calibrate_camera(detections(PINHOLE, views, noise_px=0.3), BOARD)
    assert abs(result.camera.fx / PINHOLE.fx - 1) < 0.01
    assert abs(result.camera.fy / PINHOLE.fy - 1) < 0.01
    assert abs(result.camera.cx - PINHOLE.cx) < 3.0
    assert abs(result.camera.cy - PINHOLE.cy) < 3.0
    # Per-point RMS of 2-D noise σ per axis is σ·√2, a little less (parameters absorb some).
    assert 0.38 < result.rms_px < 0.43


def test_detects_and_refines_corners_of_a_rendered_board() -> None:
    pose, truth = board_views(PINHOLE.__class__.from_intrinsics(520, 520, 320, 240, 640, 480), 1)[0]
    camera = PINHOLE.__class__.from_intrinsics(520, 520, 320, 240, 640, 480)
    image = render_board(BOARD, pose, camera)
    found = detect_board(image, BOARD, "synthetic")
    assert found.corners_px is not None
    assert found.image_size == (640, 480)
    error = np.linalg.norm(found.corners_px - truth, axis=1)
    assert error.max() < 0.15
    raw = detect_board(image, BOARD, "synthetic", subpix=False)
    assert raw.corners_px is not None
    assert np.linalg.norm(raw.corners_px - truth, axis=1).mean() > error.mean()


def test_missing_board_is_reported_not_raised() -> None:
    blank = np.full((480, 640), 200, np.uint8)
    found = detect_board(blank, BOARD, "blank.png")
    assert found.corners_px is None
    assert found.reason is not None
    assert "no 9x6 chessboard found" in found.reason


def test_rejected_images_are_named_in_the_report() -> None:
    views = board_views(PINHOLE)
    dets = [*detections(PINHOLE, views), BoardDetection("cut.png", (640, 480), None, "cut off")]
    result = calibrate_camera(dets, BOARD)
    assert [(r.file, r.reason) for r in result.rejected] == [("cut.png", "cut off")]
    assert "cut.png" not in result.used


def test_coverage_matches_ros_formula_for_one_centred_view() -> None:
    # A square board of side 100 px centred in a 400x400 image.
    board = BoardSpec(2, 2)
    corners = np.array([[150.0, 150.0], [250.0, 150.0], [150.0, 250.0], [250.0, 250.0]])
    coverage = board_coverage([corners], board, (400, 400))
    # One view: x and y have no spread; size = sqrt(area / image area) = 0.25 → 0.25 / 0.4.
    assert coverage.x == 0.0
    assert coverage.y == 0.0
    assert coverage.size == pytest.approx(0.25 / 0.4)
    assert coverage.skew == pytest.approx(0.0, abs=1e-12)


def test_few_images_and_low_coverage_warn() -> None:
    views = board_views(PINHOLE, n_views=5)
    result = calibrate_camera(detections(PINHOLE, views), BOARD)
    assert any("only 5 usable images" in w for w in result.warnings)


def test_too_few_boards_raise() -> None:
    views = board_views(PINHOLE, n_views=2)
    with pytest.raises(CalibrationError, match="at least 3 images, found one in 2 of 3"):
        calibrate_camera(
            [*detections(PINHOLE, views), BoardDetection("x.png", (640, 480), None, "none")],
            BOARD,
        )


def test_mismatched_image_sizes_raise() -> None:
    dets = detections(PINHOLE, board_views(PINHOLE, n_views=4))
    odd = BoardDetection("big.png", (1280, 960), dets[0].corners_px)
    with pytest.raises(CalibrationError, match=r"different sizes .*big.png is 1280x960"):
        calibrate_camera([*dets, odd], BOARD)


def test_one_pixel_size_difference_is_a_warning() -> None:
    dets = detections(PINHOLE, board_views(PINHOLE, n_views=6))
    odd = BoardDetection("crop.png", (641, 481), dets[0].corners_px)
    result = calibrate_camera([*dets, odd], BOARD)
    assert "crop.png" in result.used
    assert any("crop.png is 641x481" in w for w in result.warnings)


def test_nan_corners_raise() -> None:
    dets = detections(PINHOLE, board_views(PINHOLE, n_views=4))
    bad = dets[1].corners_px.copy()  # type: ignore[union-attr]
    bad[5] = np.nan
    dets[1] = BoardDetection("nan.png", (640, 480), bad)
    with pytest.raises(CalibrationError, match=r"nan\.png: corners must be 54 finite"):
        calibrate_camera(dets, BOARD)


@pytest.mark.parametrize(
    ("text", "expected"), [("9x6", (9, 6)), ("8X11", (8, 11)), ("7×5", (7, 5))]
)
def test_parse_pattern(text: str, expected: tuple[int, int]) -> None:
    assert parse_pattern(text) == expected


@pytest.mark.parametrize("text", ["9", "9x", "axb", "1x6", "9x6x2"])
def test_parse_pattern_rejects_bad_text(text: str) -> None:
    with pytest.raises(CalibrationError, match="pattern"):
        parse_pattern(text)


def test_bad_board_and_image_inputs_raise() -> None:
    with pytest.raises(CalibrationError, match="at least 2x2"):
        BoardSpec(1, 5)
    with pytest.raises(CalibrationError, match="square size must be positive"):
        BoardSpec(9, 6, 0.0)
    with pytest.raises(CalibrationError, match="2-D uint8 grayscale"):
        detect_board(np.zeros((10, 10, 3), np.uint8), BOARD)
