"""Camera intrinsics by Zhang's method: chessboard corners → OpenCV ``calibrateCamera``.

The pipeline is the one ROS ``camera_calibration`` runs: ``findChessboardCorners``, then
``cornerSubPix`` with a search radius of half the smallest corner spacing (so the window never
reaches a neighbouring corner, whatever the board's size in the image), then
``calibrateCamera`` (pinhole, ``plumb_bob``: k1 k2 p1 p2 k3) or ``cv2.fisheye.calibrate``
(``equidistant``: k1..k4). The report adds what a person needs to judge the result: per-image
RMS reprojection error, the images rejected and why, and ROS's coverage measures (x, y, size,
skew) with warnings when they or the number of images are too low.

Frames: the board frame has its origin at the first inner corner, x along a row of the
pattern (``cols`` corners), y along a column (``rows`` corners), z into the board; metres.
Pixels follow OpenCV (u right, v down, (0, 0) the centre of the top-left pixel).

One concern, camera intrinsics by Zhang's method (board detection, calibration, report), so
the module is longer than most.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from lcfusion.core.types import CameraModel, DistortionModel, FloatArray, Transform3D, UInt8Image
from lcfusion.errors import CalibrationError

__all__ = [
    "BoardDetection",
    "BoardSpec",
    "CameraCalibration",
    "Coverage",
    "Rejection",
    "board_coverage",
    "calibrate_camera",
    "detect_board",
    "parse_pattern",
]

#: ROS camera_calibration's ranges of x, y, size and skew that count as full coverage.
COVERAGE_RANGES = (0.7, 0.7, 0.4, 0.5)
#: Fewer usable images than this gives a warning (OpenCV's and ROS's rule of thumb).
MIN_IMAGES_WARNING = 10
#: The fewest images a calibration is attempted with.
MIN_IMAGES = 3


@dataclass(frozen=True)
class BoardSpec:
    """A chessboard: ``cols`` × ``rows`` inner corners, squares of ``square_m`` metres."""

    cols: int
    rows: int
    square_m: float = 1.0

    def __post_init__(self) -> None:
        if self.cols < 2 or self.rows < 2:
            raise CalibrationError(
                f"a chessboard needs at least 2x2 inner corners, got {self.cols}x{self.rows}"
            )
        if not math.isfinite(self.square_m) or self.square_m <= 0.0:
            raise CalibrationError(f"square size must be positive, got {self.square_m}")

    @property
    def n_corners(self) -> int:
        """Number of inner corners."""
        return self.cols * self.rows

    @property
    def pattern_size(self) -> tuple[int, int]:
        """(cols, rows), the ``patternSize`` OpenCV expects."""
        return (self.cols, self.rows)

    def object_points(self) -> FloatArray:
        """(cols·rows, 3) corner positions in the board frame, metres, OpenCV's row-major order."""
        grid = np.mgrid[0 : self.cols, 0 : self.rows].T.reshape(-1, 2)
        points = np.zeros((self.n_corners, 3))
        points[:, :2] = grid * self.square_m
        return points

    def outline_indices(self) -> tuple[int, int, int, int]:
        """Indices of the four outer corners: first, end of first row, last, start of last row."""
        n = self.n_corners
        return (0, self.cols - 1, n - 1, n - self.cols)


def parse_pattern(text: str) -> tuple[int, int]:
    """Parse ``"9x6"`` (inner corners, columns × rows) into ``(9, 6)``."""
    parts = text.lower().replace("×", "x").split("x")
    try:
        cols, rows = (int(p) for p in parts)
    except ValueError as err:
        raise CalibrationError(
            f"pattern must be COLSxROWS inner corners such as 9x6, got {text!r}"
        ) from err
    if cols < 2 or rows < 2:
        raise CalibrationError(f"pattern needs at least 2x2 inner corners, got {text!r}")
    return cols, rows


@dataclass(frozen=True, eq=False)
class BoardDetection:
    """The chessboard found (or not) in one image.

    Attributes:
        name: the image's name (its file name in reports).
        image_size: (width, height) of the image, pixels.
        corners_px: (cols·rows, 2) sub-pixel corner positions, or ``None`` when not found.
        reason: why the board was not found (``None`` when it was).
    """

    name: str
    image_size: tuple[int, int]
    corners_px: FloatArray | None
    reason: str | None = None


def _subpix_radius(corners: FloatArray, board: BoardSpec) -> int:
    """Half the smallest spacing between neighbouring corners, rounded up (ROS's rule)."""
    grid = corners.reshape(board.rows, board.cols, 2)
    along_row = np.linalg.norm(np.diff(grid, axis=1), axis=2)
    along_col = np.linalg.norm(np.diff(grid, axis=0), axis=2)
    smallest = float(min(along_row.min(), along_col.min()))
    return max(1, math.ceil(0.5 * smallest))


def detect_board(
    image_gray: UInt8Image, board: BoardSpec, name: str = "image", subpix: bool = True
) -> BoardDetection:
    """Find the chessboard's inner corners in a grayscale uint8 image (H×W).

    ``subpix`` refines them with ``cornerSubPix`` (window radius: half the smallest corner
    spacing, criteria 30 iterations or 0.1 px, as ROS ``camera_calibration``).
    """
    gray = np.asarray(image_gray)
    if gray.ndim != 2 or gray.dtype != np.uint8:
        raise CalibrationError(
            f"{name}: detect_board needs a 2-D uint8 grayscale image, got shape {gray.shape} "
            f"and dtype {gray.dtype}"
        )
    size = (int(gray.shape[1]), int(gray.shape[0]))
    found, corners = cv2.findChessboardCorners(gray, board.pattern_size, None)
    if not found or corners is None or len(corners) != board.n_corners:
        return BoardDetection(
            name,
            size,
            None,
            f"no {board.cols}x{board.rows} chessboard found (board cut off, blurred or wrong "
            "pattern size)",
        )
    pts = np.asarray(corners, dtype=np.float32).reshape(-1, 1, 2)
    if subpix:
        radius = _subpix_radius(pts.reshape(-1, 2).astype(np.float64), board)
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.1)
        refined = cv2.cornerSubPix(gray, pts, (radius, radius), (-1, -1), criteria)
        pts = np.asarray(refined, dtype=np.float32).reshape(-1, 1, 2)
    return BoardDetection(name, size, pts.reshape(-1, 2).astype(np.float64))


@dataclass(frozen=True)
class Coverage:
    """ROS ``camera_calibration``'s progress measures, each in [0, 1] (1 = enough).

    ``x``, ``y``: spread of the board's centre across the image; ``size``: spread of its
    apparent size; ``skew``: spread of its tilt. Computed from every used view as ROS does
    (range of the per-view parameter divided by 0.7, 0.7, 0.4 and 0.5).
    """

    x: float
    y: float
    size: float
    skew: float

    def as_dict(self) -> dict[str, float]:
        """``{"x", "y", "size", "skew"}``."""
        return {"x": self.x, "y": self.y, "size": self.size, "skew": self.skew}


def _view_parameters(
    corners: FloatArray, board: BoardSpec, image_size: tuple[int, int]
) -> tuple[float, float, float, float]:
    """ROS's (x, y, size, skew) of one view (``calibrator.py``: get_parameters)."""
    width, height = image_size
    up_left, up_right, down_right, down_left = (corners[i] for i in board.outline_indices())
    a = up_right - up_left
    b = down_right - up_right
    c = down_left - down_right
    p, q = b + c, a + b
    area = abs(p[0] * q[1] - p[1] * q[0]) / 2.0
    ab, cb = up_left - up_right, down_right - up_right
    cos_angle = float(np.dot(ab, cb) / (np.linalg.norm(ab) * np.linalg.norm(cb)))
    angle = math.acos(max(-1.0, min(1.0, cos_angle)))
    skew = min(1.0, 2.0 * abs(math.pi / 2.0 - angle))
    border = math.sqrt(area)
    mean = corners.mean(axis=0)
    p_x = min(1.0, max(0.0, (float(mean[0]) - border / 2.0) / (width - border)))
    p_y = min(1.0, max(0.0, (float(mean[1]) - border / 2.0) / (height - border)))
    p_size = math.sqrt(area / (width * height))
    return p_x, p_y, p_size, skew


def board_coverage(
    corners_per_view: Sequence[FloatArray], board: BoardSpec, image_size: tuple[int, int]
) -> Coverage:
    """ROS-style coverage of the image by the board over all views (see :class:`Coverage`)."""
    params = np.array([_view_parameters(c, board, image_size) for c in corners_per_view])
    lows = np.array([params[:, 0].min(), params[:, 1].min(), 0.0, 0.0])  # ROS: no credit for small
    highs = params.max(axis=0)
    progress = np.minimum((highs - lows) / np.asarray(COVERAGE_RANGES), 1.0)
    return Coverage(*(float(v) for v in progress))


@dataclass(frozen=True)
class Rejection:
    """An image left out of a calibration and why."""

    file: str
    reason: str


@dataclass(frozen=True, eq=False)
class CameraCalibration:
    """The result of :func:`calibrate_camera`.

    Attributes:
        camera: the calibrated camera.
        rms_px: overall RMS reprojection error over every corner of every used image, pixels.
        per_image_rms_px: RMS reprojection error of each used image, pixels (same order as
            ``used``).
        used: names of the images that went into the calibration.
        rejected: images left out, with the reason.
        coverage: ROS-style coverage of the image by the board.
        board_poses: board → camera-optical transform of each used image.
        warnings: human-readable warnings (too few images, low coverage, size mismatch).
    """

    camera: CameraModel
    rms_px: float
    per_image_rms_px: tuple[float, ...]
    used: tuple[str, ...]
    rejected: tuple[Rejection, ...]
    coverage: Coverage
    board_poses: tuple[Transform3D, ...]
    warnings: tuple[str, ...] = field(default_factory=tuple)


def _reproject(
    object_points: FloatArray,
    rvec: FloatArray,
    tvec: FloatArray,
    K: FloatArray,
    dist: FloatArray,
    model: DistortionModel,
) -> FloatArray:
    if model is DistortionModel.EQUIDISTANT:
        projected, _ = cv2.fisheye.projectPoints(
            object_points.reshape(-1, 1, 3), rvec.reshape(3, 1), tvec.reshape(3, 1), K, dist
        )
    else:
        projected, _ = cv2.projectPoints(object_points, rvec, tvec, K, dist)
    result: FloatArray = np.asarray(projected, dtype=np.float64).reshape(-1, 2)
    return result


def _calibration_size(
    detections: Sequence[BoardDetection], size_tolerance_px: int
) -> tuple[tuple[int, int], list[str]]:
    sizes = Counter(d.image_size for d in detections)
    size = sizes.most_common(1)[0][0]
    warnings = []
    for d in detections:
        dw, dh = abs(d.image_size[0] - size[0]), abs(d.image_size[1] - size[1])
        if max(dw, dh) > size_tolerance_px:
            listing = ", ".join(f"{w}x{h}: {n}" for (w, h), n in sorted(sizes.items()))
            raise CalibrationError(
                f"images have different sizes ({listing}); {d.name} is "
                f"{d.image_size[0]}x{d.image_size[1]} but most are {size[0]}x{size[1]}. "
                "Calibrate each camera (and resolution) separately."
            )
        if (dw, dh) != (0, 0):
            warnings.append(
                f"{d.name} is {d.image_size[0]}x{d.image_size[1]}, calibrating at "
                f"{size[0]}x{size[1]} (within {size_tolerance_px} px)"
            )
    return size, warnings


def calibrate_camera(
    detections: Sequence[BoardDetection],
    board: BoardSpec,
    model: DistortionModel = DistortionModel.PLUMB_BOB,
    frame_id: str = "camera",
    size_tolerance_px: int = 1,
) -> CameraCalibration:
    """Calibrate a camera from chessboard detections (Zhang's method, via OpenCV).

    Images whose board was not found are reported as rejected. Images whose size differs from
    the most common size by at most ``size_tolerance_px`` (a cropping artefact, e.g. 1281×721
    among 1280×720) are used with a warning; a larger difference raises.

    Args:
        detections: one :class:`BoardDetection` per image (see :func:`detect_board`).
        board: the chessboard.
        model: ``PLUMB_BOB`` (k1 k2 p1 p2 k3) or ``EQUIDISTANT`` (fisheye, k1..k4).
        frame_id: the camera's optical frame name.
        size_tolerance_px: largest accepted difference in width or height, pixels.

    Raises:
        CalibrationError: fewer than 3 images with a board, images of different sizes,
            invalid corner coordinates, or OpenCV failing to converge.
    """
    if model is DistortionModel.RATIONAL_POLYNOMIAL:
        raise CalibrationError("calibrate_camera supports plumb_bob and equidistant models")
    rejected = [
        Rejection(d.name, d.reason or "no board") for d in detections if d.corners_px is None
    ]
    good = [d for d in detections if d.corners_px is not None]
    if len(good) < MIN_IMAGES:
        raise CalibrationError(
            f"need a chessboard in at least {MIN_IMAGES} images, found one in {len(good)} of "
            f"{len(detections)}"
            + (f" (rejected: {', '.join(r.file for r in rejected)})" if rejected else "")
        )
    size, warnings = _calibration_size(good, size_tolerance_px)
    corners: list[FloatArray] = []
    for d in good:
        assert d.corners_px is not None
        pts = np.asarray(d.corners_px, dtype=np.float64)
        if pts.shape != (board.n_corners, 2) or not np.all(np.isfinite(pts)):
            raise CalibrationError(
                f"{d.name}: corners must be {board.n_corners} finite (u, v) pairs, got shape "
                f"{pts.shape}" + ("" if np.all(np.isfinite(pts)) else " with NaN/inf")
            )
        corners.append(pts)
    objp = board.object_points()
    try:
        if model is DistortionModel.EQUIDISTANT:
            flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
            criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-9)
            _, K, dist, rvecs, tvecs = cv2.fisheye.calibrate(
                [objp.reshape(-1, 1, 3) for _ in corners],
                [c.reshape(-1, 1, 2) for c in corners],
                size,
                np.eye(3),
                np.zeros(4),
                flags=flags,
                criteria=criteria,
            )
        else:
            _, K, dist, rvecs, tvecs = cv2.calibrateCamera(
                [objp.astype(np.float32) for _ in corners],
                [c.astype(np.float32).reshape(-1, 1, 2) for c in corners],
                size,
                np.eye(3),
                np.zeros(5),
                # More iterations than OpenCV's default 30, so exact data converges exactly
                # (real data converges well before either limit).
                criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-15),
            )
    except cv2.error as err:
        raise CalibrationError(
            f"OpenCV could not calibrate from {len(corners)} images: {err.msg.strip()} "
            "(views too similar or the board too small?)"
        ) from err
    K_px: FloatArray = np.asarray(K, dtype=np.float64)
    dist_coeffs: FloatArray = np.asarray(dist, dtype=np.float64).reshape(-1)
    if not (np.all(np.isfinite(K_px)) and np.all(np.isfinite(dist_coeffs))):
        raise CalibrationError(
            f"calibration diverged: K={K_px.tolist()}, distortion={dist_coeffs.tolist()}"
        )
    camera = CameraModel(K_px, dist_coeffs, size[0], size[1], frame_id, model)
    sq_errors = []
    poses = []
    for c, rvec, tvec in zip(corners, rvecs, tvecs, strict=True):
        r = np.asarray(rvec, dtype=np.float64).reshape(3)
        t = np.asarray(tvec, dtype=np.float64).reshape(3)
        projected = _reproject(objp, r, t, K_px, dist_coeffs, model)
        sq_errors.append(np.sum((projected - c) ** 2, axis=1))
        rotation = np.asarray(cv2.Rodrigues(r)[0], dtype=np.float64)
        poses.append(Transform3D(rotation, t, "board", frame_id))
    per_image = tuple(float(math.sqrt(e.mean())) for e in sq_errors)
    rms = float(math.sqrt(np.concatenate(sq_errors).mean()))
    coverage = board_coverage(corners, board, size)
    if len(good) < MIN_IMAGES_WARNING:
        warnings.append(
            f"only {len(good)} usable images; use at least {MIN_IMAGES_WARNING} for a reliable "
            "calibration"
        )
    low = [f"{k} {v:.2f}" for k, v in coverage.as_dict().items() if v < 1.0]
    if low:
        warnings.append(
            "board coverage too low (" + ", ".join(low) + "; 1.00 is enough): move the board to "
            "the image edges, nearer and farther, and tilt it"
        )
    return CameraCalibration(
        camera,
        rms,
        per_image,
        tuple(d.name for d in good),
        tuple(rejected),
        coverage,
        tuple(poses),
        tuple(warnings),
    )
