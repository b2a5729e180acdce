"""Calibration: camera intrinsics (Zhang), the DLT, and the laser→camera extrinsic.

Pure maths on arrays (numpy, scipy, OpenCV); reading images and scans lives in
:mod:`lcfusion.adapters.formats.calibration_files`.

Who imports it: everyone (the calibration service, the file sets of
:mod:`lcfusion.adapters.formats`); it imports only the rest of ``lcfusion.core``.
"""

from __future__ import annotations

from lcfusion.core.calibration.dlt import (
    DltResult,
    calibrate_dlt,
    decompose_projection_matrix,
    dlt_projection_matrix,
    project_with_matrix,
)
from lcfusion.core.calibration.extrinsic import (
    LASER_AXES_TO_OPTICAL,
    BoardExtrinsicCalibration,
    BoardPair,
    BoardPairResult,
    DegreesOfFreedom,
    ExtrinsicCalibration,
    board_pose_from_corners,
    extrinsic_from_board_pairs,
    extrinsic_from_correspondences,
    measured_extrinsic,
    segment_board_points,
)
from lcfusion.core.calibration.zhang import (
    BoardDetection,
    BoardSpec,
    CameraCalibration,
    Coverage,
    Rejection,
    board_coverage,
    calibrate_camera,
    detect_board,
    parse_pattern,
)

__all__ = [
    "LASER_AXES_TO_OPTICAL",
    "BoardDetection",
    "BoardExtrinsicCalibration",
    "BoardPair",
    "BoardPairResult",
    "BoardSpec",
    "CameraCalibration",
    "Coverage",
    "DegreesOfFreedom",
    "DltResult",
    "ExtrinsicCalibration",
    "Rejection",
    "board_coverage",
    "board_pose_from_corners",
    "calibrate_camera",
    "calibrate_dlt",
    "decompose_projection_matrix",
    "detect_board",
    "dlt_projection_matrix",
    "extrinsic_from_board_pairs",
    "extrinsic_from_correspondences",
    "measured_extrinsic",
    "parse_pattern",
    "project_with_matrix",
    "segment_board_points",
]
