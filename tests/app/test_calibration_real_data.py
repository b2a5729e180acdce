"""Acceptance on real data: the Udacity chessboard photos and the ACFR camera + 2D-lidar pairs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tests.core.calibration_scenes import ACFR_STATED

from lcfusion.adapters.formats.calibration_files import load_board_pairs
from lcfusion.app.calibration import calibrate_camera_files, extrinsic_from_board_folder
from lcfusion.core.calibration.extrinsic import (
    BoardPair,
    DegreesOfFreedom,
    extrinsic_from_board_pairs,
    measured_extrinsic,
    segment_board_points,
)
from lcfusion.core.calibration.zhang import BoardSpec, CameraCalibration
from lcfusion.core.geometry import project_points

#: Published Udacity intrinsics (efimiap/CarND-AdvancedLaneLines-P4, see SOURCE.md).
UDACITY_K = {"fx": 1157.7793, "fy": 1152.82291, "cx": 667.111054, "cy": 386.128938}
ACFR_BOARD = BoardSpec(8, 11, 0.019)


@pytest.fixture(scope="module")
def udacity(shared_data: Path) -> CameraCalibration:
    images = sorted((shared_data / "checkerboard" / "udacity_camera_cal").glob("*.jpg"))
    if len(images) != 20:
        pytest.skip("Udacity calibration images not found")
    return calibrate_camera_files(images, BoardSpec(9, 6, 1.0))


@pytest.fixture(scope="module")
def acfr_dir(shared_data: Path) -> Path:
    folder = shared_data / "laser_camera" / "acfr_rpg_camera_2d_lidar"
    if not folder.is_dir():
        pytest.skip("ACFR laser-camera data not found")
    return folder


@pytest.fixture(scope="module")
def acfr_pairs(acfr_dir: Path) -> list[BoardPair]:
    pairs, rejected = load_board_pairs(acfr_dir, ACFR_BOARD, ACFR_STATED)
    assert rejected == []
    return pairs


@pytest.mark.slow  # corner detection on 20 photos: ≈ 5 s
def test_udacity_reproduces_the_published_intrinsics(udacity: CameraCalibration) -> None:
    camera = udacity.camera
    assert abs(camera.fx / UDACITY_K["fx"] - 1) < 0.01
    assert abs(camera.fy / UDACITY_K["fy"] - 1) < 0.01
    assert abs(camera.cx - UDACITY_K["cx"]) < 10.0
    assert abs(camera.cy - UDACITY_K["cy"]) < 10.0
    assert udacity.rms_px <= 1.2
    assert (camera.width_px, camera.height_px) == (1280, 720)


@pytest.mark.slow
def test_udacity_names_the_three_cut_off_boards(udacity: CameraCalibration) -> None:
    assert sorted(r.file for r in udacity.rejected) == [
        "calibration1.jpg",
        "calibration4.jpg",
        "calibration5.jpg",
    ]
    assert all("no 9x6 chessboard found" in r.reason for r in udacity.rejected)
    assert len(udacity.used) == 17
    # The two 1281x721 photos are used, with a warning each.
    assert sum("1281x721" in w for w in udacity.warnings) == 2
    assert udacity.coverage.as_dict() == {"x": 1.0, "y": 1.0, "size": 1.0, "skew": 1.0}


def test_acfr_own_intrinsics_compared_with_the_stated_ones(acfr_dir: Path) -> None:
    own = calibrate_camera_files(sorted((acfr_dir / "images").glob("*.png")), ACFR_BOARD)
    assert own.rms_px < 0.3
    # Five near-frontal views pin f only to a few percent (measured: fx 506.3 vs 519.3).
    assert abs(own.camera.fx / ACFR_STATED.fx - 1) < 0.05
    assert abs(own.camera.cx - ACFR_STATED.cx) < 10.0
    assert any("only 5 usable images" in w for w in own.warnings)
    assert any("coverage too low" in w for w in own.warnings)


@pytest.mark.parametrize(
    ("position", "rpy"),
    [((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), ((0.2, 0.1, 0.0), (0.0, 0.0, 0.2))],
    ids=["co-located", "20cm-11deg-off"],
)
def test_acfr_board_extrinsic_converges_from_a_rough_guess(
    acfr_dir: Path, position: tuple[float, float, float], rpy: tuple[float, float, float]
) -> None:
    initial = measured_extrinsic(position, rpy).laser_to_camera
    result, rejected = extrinsic_from_board_folder(acfr_dir, ACFR_BOARD, ACFR_STATED, initial)
    assert rejected == []
    # Vertical boards, horizontal scan: x, y, yaw solved; height, roll, pitch held.
    assert result.dof is DegreesOfFreedom.IN_PLANE
    camera_in_laser = result.extrinsic.laser_to_camera.inverse()
    np.testing.assert_allclose(camera_in_laser.translation_m[:2], [0.0863, -0.0153], atol=2e-3)
    assert result.rmse_m < 0.006
    assert all(p.n_points >= 30 for p in result.pairs)


def test_acfr_leave_one_out_board_hits_project_onto_the_board(
    acfr_pairs: list[BoardPair],
) -> None:
    """Calibrate on 4 pairs; on the 5th the laser's board hits lie on the image's board plane
    and project across the detected board polygon (the hits span the physical board, which is
    wider than its pattern), with those inside the polygon's columns inside the polygon.

    The polygon test is horizontal evidence only: the scan's height is unobservable with
    vertical boards and is held at the camera's (the guess), which lies within the pattern."""
    initial = measured_extrinsic([0.0, 0.0, 0.0]).laser_to_camera
    for k, held in enumerate(acfr_pairs):
        train = [p for i, p in enumerate(acfr_pairs) if i != k]
        result = extrinsic_from_board_pairs(train, ACFR_BOARD, ACFR_STATED, initial)
        transform = result.extrinsic.laser_to_camera
        hits = segment_board_points(held, ACFR_BOARD, transform, 0.03)
        assert len(hits) >= 30, held.name
        normal, offset = held.plane()
        residual_m = transform.apply(hits) @ normal - offset
        assert float(np.sqrt(np.mean(residual_m**2))) < 0.01, held.name
        assert held.corners_px is not None
        polygon = held.corners_px[list(ACFR_BOARD.outline_indices())]
        uv = project_points(transform.apply(hits), ACFR_STATED).uv_px
        assert uv[:, 0].min() < polygon[:, 0].min()
        assert uv[:, 0].max() > polygon[:, 0].max()
        within_columns = (uv[:, 0] > polygon[:, 0].min()) & (uv[:, 0] < polygon[:, 0].max())
        assert within_columns.sum() >= 10, held.name
        assert all(_inside(polygon, point) for point in uv[within_columns]), held.name


def _inside(polygon: np.ndarray, point: np.ndarray, tolerance_px: float = 1.0) -> bool:
    """Inside the polygon of the outer inner corners, or within ``tolerance_px`` of its edge."""
    import cv2

    contour = polygon.reshape(-1, 1, 2).astype(np.float32)
    signed = cv2.pointPolygonTest(contour, (float(point[0]), float(point[1])), True)
    return bool(signed >= -tolerance_px)
