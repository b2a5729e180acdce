"""Calibration use cases: files in, calibrations and their JSON reports out.

Wires the pure maths of :mod:`lcfusion.core.calibration` to the files read by
:mod:`lcfusion.adapters` (images, PCD scans, camera_info and extrinsic YAML). The records
returned here are what ``lcfusion calibrate ... --json`` prints (see ``docs/calibration.md``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lcfusion.adapters.formats.calibration_files import (
    detect_boards_in_files,
    load_board_pairs,
    load_correspondences,
)
from lcfusion.adapters.formats.image import load_image_rgb
from lcfusion.adapters.formats.scan_file import load_scan
from lcfusion.adapters.render import draw_scan_overlay
from lcfusion.core.calibration.extrinsic import (
    BoardExtrinsicCalibration,
    DegreesOfFreedom,
    ExtrinsicCalibration,
    extrinsic_from_board_pairs,
    extrinsic_from_correspondences,
)
from lcfusion.core.calibration.zhang import (
    BoardSpec,
    CameraCalibration,
    Rejection,
    calibrate_camera,
)
from lcfusion.core.geometry import laser_to_camera, project_points, scan_to_points
from lcfusion.core.types import (
    CameraModel,
    DistortionModel,
    Extrinsic,
    ProjectionConvention,
    Transform3D,
    UInt8Image,
)
from lcfusion.errors import CalibrationError, ImageError

__all__ = [
    "OverlayCheck",
    "board_extrinsic_record",
    "calibrate_camera_files",
    "camera_record",
    "check_overlay",
    "correspondence_extrinsic_record",
    "extrinsic_from_board_folder",
    "extrinsic_from_pair_file",
    "extrinsic_record",
]

MODELS = {"pinhole": DistortionModel.PLUMB_BOB, "fisheye": DistortionModel.EQUIDISTANT}


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def calibrate_camera_files(
    images: Sequence[str | Path],
    board: BoardSpec,
    model: str = "pinhole",
    frame_id: str = "camera",
) -> CameraCalibration:
    """Detect the board in each image file and calibrate (Zhang's method).

    Raises:
        CalibrationError: unknown model, no images, too few boards, mismatched sizes.
    """
    if model not in MODELS:
        raise CalibrationError(f"unknown camera model {model!r}; use one of {sorted(MODELS)}")
    if not images:
        raise CalibrationError("no calibration images given")
    detections = detect_boards_in_files(images, board)
    return calibrate_camera(detections, board, MODELS[model], frame_id)


def camera_record(result: CameraCalibration) -> dict[str, object]:
    """The ``calibrate camera --json`` record."""
    camera = result.camera
    return {
        "fx": camera.fx,
        "fy": camera.fy,
        "cx": camera.cx,
        "cy": camera.cy,
        "distortion": [float(v) for v in camera.distortion],
        "distortion_model": camera.distortion_model.value,
        "rms_px": result.rms_px,
        "image_size": [camera.width_px, camera.height_px],
        "used": list(result.used),
        "rejected": [{"file": r.file, "reason": r.reason} for r in result.rejected],
        "per_image_rms_px": dict(zip(result.used, result.per_image_rms_px, strict=True)),
        "coverage": result.coverage.as_dict(),
        "warnings": list(result.warnings),
    }


def extrinsic_record(extrinsic: Extrinsic) -> dict[str, object]:
    """``translation`` and ``rotation`` (x, y, z, w) of an extrinsic, plus its convention."""
    transform = extrinsic.laser_to_camera
    return {
        "translation": [float(v) for v in transform.translation_m],
        "rotation": [float(v) for v in transform.as_quaternion()],
        "convention": extrinsic.convention.value,
    }


def extrinsic_from_pair_file(
    pairs_file: str | Path,
    camera: CameraModel,
    ransac: bool = False,
    ransac_threshold_px: float = 4.0,
) -> ExtrinsicCalibration:
    """Solve the extrinsic from a ``x_laser y_laser u v`` table (PnP, optional RANSAC)."""
    laser, pixels = load_correspondences(pairs_file)
    return extrinsic_from_correspondences(laser, pixels, camera, ransac, ransac_threshold_px)


def correspondence_extrinsic_record(result: ExtrinsicCalibration) -> dict[str, object]:
    """The ``calibrate extrinsic --pairs ... --json`` record."""
    return {
        **extrinsic_record(result.extrinsic),
        "rmse_px": result.rmse_px,
        "n": result.n,
        "method": "pnp",
        "outliers": np.flatnonzero(~result.inliers).tolist(),
    }


def extrinsic_from_board_folder(
    directory: str | Path,
    board: BoardSpec,
    camera: CameraModel,
    initial: Transform3D,
    dof: DegreesOfFreedom = DegreesOfFreedom.AUTO,
) -> tuple[BoardExtrinsicCalibration, list[Rejection]]:
    """Solve the extrinsic from a folder of checkerboard image + scan pairs."""
    pairs, rejected = load_board_pairs(directory, board, camera)
    if len(pairs) < 3:
        reasons = "; ".join(f"{r.file}: {r.reason}" for r in rejected) or "none"
        raise CalibrationError(
            f"need at least 3 image + scan pairs with a detected {board.cols}x{board.rows} board "
            f"in {directory}, got {len(pairs)} (rejected: {reasons})"
        )
    return extrinsic_from_board_pairs(pairs, board, camera, initial, dof), rejected


def board_extrinsic_record(
    result: BoardExtrinsicCalibration, rejected: Sequence[Rejection] = ()
) -> dict[str, object]:
    """The ``calibrate extrinsic --board-pairs ... --json`` record."""
    return {
        **extrinsic_record(result.extrinsic),
        "rmse_px": result.rmse_px,
        "n": result.n,
        "method": "board",
        "rmse_m": result.rmse_m,
        "dof": result.dof.value,
        "pairs": [{"name": p.name, "n": p.n_points, "rms_m": p.rms_m} for p in result.pairs],
        "rejected": [{"file": r.file, "reason": r.reason} for r in rejected],
        "warnings": list(result.warnings),
    }


@dataclass(frozen=True, eq=False)
class OverlayCheck:
    """The result of :func:`check_overlay`: the annotated image and what was projected."""

    image: UInt8Image
    n_points: int
    n_in_front: int
    n_in_image: int
    range_min_m: float | None
    range_max_m: float | None


def check_overlay(
    scan_path: str | Path, image_path: str | Path, camera: CameraModel, extrinsic: Extrinsic
) -> OverlayCheck:
    """Project a scan onto its image with a calibration and draw it (coloured by range).

    Raises:
        ImageError: the image cannot be read or its size differs from the camera's.
        FormatError: the scan cannot be read.
    """
    scan = load_scan(scan_path)
    image = load_image_rgb(image_path)
    if image.shape[:2] != (camera.height_px, camera.width_px):
        raise ImageError(
            f"image {image_path} is {image.shape[1]}x{image.shape[0]} but the camera is "
            f"{camera.width_px}x{camera.height_px}"
        )
    points = scan_to_points(scan)
    cam = laser_to_camera(points.xyz_m, extrinsic)
    convention = (
        ProjectionConvention.THESIS
        if extrinsic.convention is ProjectionConvention.THESIS
        else ProjectionConvention.OPTICAL
    )
    projection = project_points(cam, camera, convention)
    visible = projection.in_image
    overlay = draw_scan_overlay(image, projection.uv_px[visible], points.ranges_m[visible])
    ranges = points.ranges_m[visible]
    return OverlayCheck(
        overlay,
        len(points),
        int(projection.in_front.sum()),
        int(visible.sum()),
        _finite_or_none(float(ranges.min())) if ranges.size else None,
        _finite_or_none(float(ranges.max())) if ranges.size else None,
    )
