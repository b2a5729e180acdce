"""The laser→camera extrinsic, three ways: measured, from correspondences (PnP), and from a
checkerboard seen by both sensors (point-to-plane least squares, Zhang & Pless 2004).

Every result is a :class:`~lcfusion.core.types.Transform3D` from the laser frame (X forward,
Y left, Z up; the scan plane is z = 0) to the camera optical frame (Z forward, X right, Y
down): ``X_cam = R·X_laser + t``, metres.

Board-based method. For pair *i* the board pose from the image (PnP on its corners) gives the
board plane in the camera frame, ``nᵢ·X = dᵢ``. The laser points ``p`` that hit the board must
lie on it: ``nᵢ·(R·p + t) − dᵢ = 0``. The extrinsic minimises the sum of these squared
point-to-plane distances over all pairs (Zhang & Pless, "Extrinsic calibration of a camera and
laser range finder", IROS 2004). With a planar scan, a motion of the laser perpendicular to
every board normal leaves the residuals unchanged: if all board normals lie in one plane
(typically vertical boards and a horizontal scan), the laser's height, roll and pitch are
unobservable and are held at the initial guess while its in-plane pose (x, y, yaw) is solved.

One concern, the laser→camera extrinsic (measured, PnP, board-based), so the module is
longer than most.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from lcfusion.core.calibration.zhang import BoardSpec
from lcfusion.core.geometry import project_points
from lcfusion.core.types import (
    BoolArray,
    CameraModel,
    DistortionModel,
    Extrinsic,
    FloatArray,
    Transform3D,
)
from lcfusion.errors import CalibrationError

__all__ = [
    "LASER_AXES_TO_OPTICAL",
    "BoardExtrinsicCalibration",
    "BoardPair",
    "BoardPairResult",
    "DegreesOfFreedom",
    "ExtrinsicCalibration",
    "board_pose_from_corners",
    "extrinsic_from_board_pairs",
    "extrinsic_from_correspondences",
    "measured_extrinsic",
    "segment_board_points",
]

#: Rotation taking laser-style axes (X fwd, Y left, Z up) to optical axes (Z fwd, X right, Y down).
LASER_AXES_TO_OPTICAL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
#: The fewest correspondences planar PnP accepts (laser points all lie in z = 0).
MIN_CORRESPONDENCES = 4
#: The fewest board poses the board-based method accepts.
MIN_BOARD_POSES = 3
#: Relative singular value below which a 2-D point set counts as colinear.
COLINEAR_RATIO = 1e-3
_NO_DISTORTION = np.zeros(5)


def measured_extrinsic(
    camera_position_m: Sequence[float], rpy_rad: Sequence[float] = (0.0, 0.0, 0.0)
) -> Extrinsic:
    """The extrinsic of a camera whose position and orientation were measured on the robot.

    Args:
        camera_position_m: the camera's optical centre in the laser frame (x fwd, y left,
            z up), metres.
        rpy_rad: roll, pitch, yaw of the camera body (X fwd, Y left, Z up) relative to the
            laser frame, radians (R = Rz(yaw)·Ry(pitch)·Rx(roll)); zero means looking along
            the laser's x axis. A positive pitch tilts the camera down.

    Returns the ``OPTICAL`` extrinsic ``X_cam = R·X_laser + t``. For the thesis'
    translation-only form use :meth:`Extrinsic.thesis`.
    """
    position = np.asarray(camera_position_m, dtype=np.float64).reshape(-1)
    angles = np.asarray(rpy_rad, dtype=np.float64).reshape(-1)
    if position.shape != (3,) or angles.shape != (3,):
        raise CalibrationError(
            f"a measured extrinsic needs 3 position values and 3 angles, got {position.size} "
            f"and {angles.size}"
        )
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(angles))):
        raise CalibrationError(
            f"measured position and angles must be finite, got {position.tolist()} and "
            f"{angles.tolist()}"
        )
    roll, pitch, yaw = (float(a) for a in angles)
    body_in_laser = Transform3D.from_rpy(roll, pitch, yaw, position, "camera_body", "laser")
    laser_to_body = body_in_laser.inverse()
    rotation = LASER_AXES_TO_OPTICAL @ laser_to_body.rotation
    translation = LASER_AXES_TO_OPTICAL @ laser_to_body.translation_m
    return Extrinsic(Transform3D(rotation, translation, "laser", "camera"))


@dataclass(frozen=True, eq=False)
class ExtrinsicCalibration:
    """An extrinsic estimated from laser↔pixel correspondences.

    Attributes:
        extrinsic: the laser → camera-optical extrinsic.
        rmse_px: RMS reprojection error over the inliers, pixels.
        n: number of correspondences used (inliers).
        inliers: (N,) which input correspondences were used.
        residuals_px: (N,) reprojection error of every input correspondence, pixels.
    """

    extrinsic: Extrinsic
    rmse_px: float
    n: int
    inliers: BoolArray
    residuals_px: FloatArray


def _check_not_colinear(points: FloatArray, what: str) -> None:
    spread = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    if spread[0] == 0.0 or spread[1] <= COLINEAR_RATIO * spread[0]:
        raise CalibrationError(
            f"the {what} are colinear (singular values {np.round(spread, 6).tolist()}): they "
            "cannot fix the rotation about their line; use points on at least two different "
            "objects or a bent target"
        )


def _normalised(pixels: FloatArray, camera: CameraModel) -> FloatArray:
    """Undistorted normalised image coordinates (x/z, y/z) of (N, 2) pixels."""
    pts = pixels.reshape(-1, 1, 2)
    if camera.distortion_model is DistortionModel.EQUIDISTANT:
        out = cv2.fisheye.undistortPoints(pts, camera.K, camera.distortion.reshape(4, 1))
    else:
        dist = camera.distortion if camera.distortion.size else np.zeros(5)
        out = cv2.undistortPoints(pts, camera.K, dist)
    result: FloatArray = np.asarray(out, dtype=np.float64).reshape(-1, 2)
    return result


def _pixel_residuals(
    params: FloatArray, points: FloatArray, pixels: FloatArray, camera: CameraModel
) -> FloatArray:
    rotation = Rotation.from_rotvec(params[:3]).as_matrix()
    cam = points @ rotation.T + params[3:6]
    projection = project_points(cam, camera)
    diff = projection.uv_px - pixels
    # Points the model cannot project (behind the camera) get a large, smooth penalty.
    bad = ~projection.in_front
    if bad.any():
        diff[bad] = 1e3 * (1.0 + np.abs(cam[bad, 2:3]))
    result: FloatArray = diff.reshape(-1)
    return result


def _as_pairs(points_laser_m: FloatArray, pixels: FloatArray) -> tuple[FloatArray, FloatArray]:
    pts = np.asarray(points_laser_m, dtype=np.float64)
    pix = np.asarray(pixels, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3) or pix.ndim != 2 or pix.shape[1] != 2:
        raise CalibrationError(
            f"need (N, 2|3) laser points and (N, 2) pixels, got {pts.shape} and {pix.shape}"
        )
    if pts.shape[0] != pix.shape[0]:
        raise CalibrationError(
            f"got {pts.shape[0]} laser points but {pix.shape[0]} pixels; they must pair up"
        )
    if pts.shape[0] < MIN_CORRESPONDENCES:
        raise CalibrationError(
            f"PnP needs at least {MIN_CORRESPONDENCES} laser↔pixel correspondences "
            f"(6 or more recommended), got {pts.shape[0]}"
        )
    bad = ~(np.all(np.isfinite(pts), axis=1) & np.all(np.isfinite(pix), axis=1))
    if bad.any():
        raise CalibrationError(f"correspondence(s) {np.flatnonzero(bad).tolist()} contain NaN/inf")
    if pts.shape[1] == 2:
        pts = np.c_[pts, np.zeros(len(pts))]
    return pts, pix


def extrinsic_from_correspondences(
    points_laser_m: FloatArray,
    pixels: FloatArray,
    camera: CameraModel,
    ransac: bool = False,
    ransac_threshold_px: float = 4.0,
    initial: Transform3D | None = None,
) -> ExtrinsicCalibration:
    """Solve the laser→camera transform from laser points ↔ pixels (PnP + LM refinement).

    The pixels are undistorted with the camera's model (pinhole or fisheye), PnP runs on the
    normalised coordinates (IPPE for the planar scan, or RANSAC with ``ransac``), and the pose
    is refined by Levenberg–Marquardt on the pixel reprojection error with the full model.

    Args:
        points_laser_m: (N, 2) or (N, 3) laser-frame points, metres (z = 0 if omitted).
        pixels: (N, 2) pixel of each point (u, v).
        camera: the calibrated camera (``plumb_bob``, ``rational_polynomial`` or ``equidistant``).
        ransac: reject outliers with RANSAC (threshold ``ransac_threshold_px``).
        ransac_threshold_px: RANSAC inlier threshold, pixels.
        initial: a starting transform (skips the closed-form PnP when given).

    Raises:
        CalibrationError: too few, mismatched or non-finite correspondences, colinear points,
            too few RANSAC inliers, or points behind the camera.
    """
    pts, pix = _as_pairs(points_laser_m, pixels)
    _check_not_colinear(pts[:, :2] if np.allclose(pts[:, 2], pts[0, 2]) else pts, "laser points")
    _check_not_colinear(pix, "pixels")
    normalised = _normalised(pix, camera)
    inliers = np.ones(len(pts), dtype=bool)
    identity = np.eye(3)
    if initial is not None:
        rvec = Rotation.from_matrix(initial.rotation).as_rotvec()
        tvec = initial.translation_m.copy()
    elif ransac:
        threshold = ransac_threshold_px / max(camera.fx, camera.fy)
        ok, rvec_cv, tvec_cv, idx = cv2.solvePnPRansac(
            pts,
            normalised,
            identity,
            _NO_DISTORTION,
            reprojectionError=threshold,
            iterationsCount=500,
            confidence=0.999,
            flags=cv2.SOLVEPNP_EPNP,
        )
        if not ok or idx is None or len(idx) < MIN_CORRESPONDENCES:
            raise CalibrationError(
                f"RANSAC found fewer than {MIN_CORRESPONDENCES} inliers within "
                f"{ransac_threshold_px} px among {len(pts)} correspondences"
            )
        inliers = np.zeros(len(pts), dtype=bool)
        inliers[np.asarray(idx).reshape(-1)] = True
        rvec = np.asarray(rvec_cv, dtype=np.float64).reshape(3)
        tvec = np.asarray(tvec_cv, dtype=np.float64).reshape(3)
    else:
        flags = cv2.SOLVEPNP_IPPE if np.allclose(pts[:, 2], 0.0) else cv2.SOLVEPNP_SQPNP
        n_solutions, rvecs, tvecs, errors = cv2.solvePnPGeneric(
            pts, normalised, identity, _NO_DISTORTION, flags=flags
        )
        if n_solutions == 0:
            raise CalibrationError("PnP found no solution for the correspondences")
        best = int(np.argmin(np.asarray(errors).reshape(-1)))
        rvec = np.asarray(rvecs[best], dtype=np.float64).reshape(3)
        tvec = np.asarray(tvecs[best], dtype=np.float64).reshape(3)
    start = np.concatenate([rvec, tvec])
    fit = least_squares(
        _pixel_residuals,
        start,
        method="lm",
        args=(pts[inliers], pix[inliers], camera),
        xtol=1e-14,
        ftol=1e-14,
        gtol=1e-14,
        max_nfev=2000,
    )
    rotation = Rotation.from_rotvec(fit.x[:3]).as_matrix()
    transform = Transform3D(rotation, fit.x[3:6], "laser", camera.frame_id)
    cam = transform.apply(pts)
    if np.any(cam[inliers, 2] <= 0.0):
        raise CalibrationError(
            "the solved pose puts laser points behind the camera; check that the pixels belong "
            "to the laser points (same order) and the camera model"
        )
    projection = project_points(cam, camera)
    residuals = np.linalg.norm(projection.uv_px - pix, axis=1)
    rmse = float(math.sqrt(np.mean(residuals[inliers] ** 2)))
    return ExtrinsicCalibration(Extrinsic(transform), rmse, int(inliers.sum()), inliers, residuals)


def board_pose_from_corners(
    corners_px: FloatArray, board: BoardSpec, camera: CameraModel
) -> Transform3D:
    """The board → camera-optical transform from its detected corners (PnP + refinement)."""
    corners = np.asarray(corners_px, dtype=np.float64)
    if corners.shape != (board.n_corners, 2) or not np.all(np.isfinite(corners)):
        raise CalibrationError(
            f"board corners must be {board.n_corners} finite (u, v) pairs, got {corners.shape}"
        )
    normalised = _normalised(corners, camera)
    objp = board.object_points()
    ok, rvec, tvec = cv2.solvePnP(
        objp, normalised, np.eye(3), _NO_DISTORTION, flags=cv2.SOLVEPNP_IPPE
    )
    if not ok:
        raise CalibrationError("PnP failed on the board corners")
    fit = least_squares(
        _pixel_residuals,
        np.concatenate([np.asarray(rvec).reshape(3), np.asarray(tvec).reshape(3)]),
        method="lm",
        args=(objp, corners, camera),
    )
    return Transform3D(
        Rotation.from_rotvec(fit.x[:3]).as_matrix(), fit.x[3:6], "board", camera.frame_id
    )


class DegreesOfFreedom(str, Enum):
    """Which part of the extrinsic the board-based method solves.

    ``FULL``: all six. ``IN_PLANE``: the laser's x, y and yaw in its own scan plane, with
    height, roll and pitch held at the initial guess. ``AUTO``: ``FULL`` when the board normals
    span three dimensions, ``IN_PLANE`` otherwise.
    """

    AUTO = "auto"
    FULL = "full"
    IN_PLANE = "in_plane"


@dataclass(frozen=True, eq=False)
class BoardPair:
    """One image + scan of a checkerboard.

    Attributes:
        name: a label for reports (e.g. the image's file name).
        board_pose: board → camera-optical transform from the image.
        points_laser_m: (M, 3) every valid scan point in the laser frame, metres (z = 0).
        corners_px: (cols·rows, 2) the detected corners (for overlays), or ``None``.
    """

    name: str
    board_pose: Transform3D
    points_laser_m: FloatArray
    corners_px: FloatArray | None = None

    def plane(self) -> tuple[FloatArray, float]:
        """The board plane in the camera frame as (unit normal n, offset d), n·X = d."""
        normal = self.board_pose.rotation[:, 2].copy()
        return normal, float(normal @ self.board_pose.translation_m)


@dataclass(frozen=True, eq=False)
class BoardPairResult:
    """How one pair fits the final extrinsic: board hits and point-to-plane RMS (metres)."""

    name: str
    n_points: int
    rms_m: float
    points_laser_m: FloatArray


@dataclass(frozen=True, eq=False)
class BoardExtrinsicCalibration:
    """The result of :func:`extrinsic_from_board_pairs`.

    Attributes:
        extrinsic: the laser → camera-optical extrinsic.
        rmse_m: RMS point-to-plane distance over all board hits, metres.
        rmse_px: RMS pixel distance between each projected board hit and the projection of its
            foot on the board plane, pixels.
        n: number of board hits used.
        pairs: per-pair hits and residuals.
        dof: the degrees of freedom actually solved.
        warnings: e.g. which parameters were held at the initial guess and why.
    """

    extrinsic: Extrinsic
    rmse_m: float
    rmse_px: float
    n: int
    pairs: tuple[BoardPairResult, ...]
    dof: DegreesOfFreedom
    warnings: tuple[str, ...] = field(default_factory=tuple)


def segment_board_points(
    pair: BoardPair,
    board: BoardSpec,
    laser_to_camera: Transform3D,
    window_m: float,
    margin_m: float = 0.5,
    inlier_m: float = 0.03,
) -> FloatArray:
    """The scan points of ``pair`` that hit its board, given an extrinsic estimate.

    The board plane is moved into the laser frame and cut with the scan plane (z = 0); points
    within ``window_m`` of that line and within the board's half-diagonal plus ``margin_m`` of
    its centre are candidates. A RANSAC line (tolerance ``inlier_m``) removes clutter, and the
    contiguous run of inliers nearest the board centre (gaps > 10 cm split runs) is returned.
    """
    points = np.asarray(pair.points_laser_m, dtype=np.float64).reshape(-1, 3)
    normal_c, offset_c = pair.plane()
    normal_l = laser_to_camera.rotation.T @ normal_c
    offset_l = offset_c - float(normal_c @ laser_to_camera.translation_m)
    in_plane = float(np.linalg.norm(normal_l[:2]))
    if in_plane < 0.2:  # the board is nearly parallel to the scan plane: no line of hits
        return np.zeros((0, 3))
    distance = (points[:, :2] @ normal_l[:2] - offset_l) / in_plane
    corners = board.object_points()
    centre_cam = pair.board_pose.apply(corners.mean(axis=0, keepdims=True))[0]
    centre_l = laser_to_camera.inverse().apply(centre_cam[None, :])[0]
    half = 0.5 * float(np.linalg.norm(corners[-1] - corners[0])) + margin_m
    near = np.linalg.norm(points[:, :2] - centre_l[:2], axis=1) <= half
    candidates = points[(np.abs(distance) <= window_m) & near]
    if len(candidates) < 2:
        return np.zeros((0, 3))
    kept: FloatArray = candidates[_ransac_line(candidates[:, :2], inlier_m)]
    if len(kept) < 2:
        return np.zeros((0, 3))
    direction = np.array([-normal_l[1], normal_l[0]]) / in_plane
    along = (kept[:, :2] - centre_l[:2]) @ direction
    order = np.argsort(along)
    runs = np.split(order, np.flatnonzero(np.diff(along[order]) > 0.10) + 1)
    best = min(runs, key=lambda run: float(np.min(np.abs(along[run]))))
    result: FloatArray = kept[np.sort(best)]
    return result


def _ransac_line(points_2d: FloatArray, tolerance_m: float, trials: int = 200) -> BoolArray:
    """Inliers of the best 2-point line (deterministic sampling), refit by total least squares."""
    n = len(points_2d)
    rng = np.random.default_rng(0)
    best = np.ones(n, dtype=bool)
    best_count = 0
    for _ in range(trials):
        i, j = rng.choice(n, size=2, replace=False)
        d = points_2d[j] - points_2d[i]
        length = float(np.linalg.norm(d))
        if length < 1e-9:
            continue
        normal = np.array([-d[1], d[0]]) / length
        mask = np.abs((points_2d - points_2d[i]) @ normal) <= tolerance_m
        if int(mask.sum()) > best_count:
            best, best_count = mask, int(mask.sum())
    centre = points_2d[best].mean(axis=0)
    _, _, vt = np.linalg.svd(points_2d[best] - centre)
    inliers: BoolArray = np.abs((points_2d - centre) @ vt[1]) <= tolerance_m
    return inliers


def _perturbed(initial: Transform3D, delta: FloatArray) -> Transform3D:
    """initial ∘ δ, with δ = (rotation vector, translation) a motion of the laser frame."""
    rotation_delta = Rotation.from_rotvec(delta[:3]).as_matrix()
    return Transform3D(
        initial.rotation @ rotation_delta,
        initial.rotation @ delta[3:6] + initial.translation_m,
        initial.source,
        initial.target,
    )


def _expand(params: FloatArray, dof: DegreesOfFreedom) -> FloatArray:
    if dof is DegreesOfFreedom.FULL:
        return params
    return np.array([0.0, 0.0, params[0], params[1], params[2], 0.0])


def _plane_residuals(
    params: FloatArray,
    dof: DegreesOfFreedom,
    initial: Transform3D,
    planes: Sequence[tuple[FloatArray, float]],
    hits: Sequence[FloatArray],
) -> FloatArray:
    transform = _perturbed(initial, _expand(params, dof))
    parts = [transform.apply(p) @ n - d for (n, d), p in zip(planes, hits, strict=True)]
    return np.concatenate(parts)


def _choose_dof(
    normals: FloatArray, requested: DegreesOfFreedom, min_angle_rad: float
) -> tuple[DegreesOfFreedom, str | None]:
    spread = np.linalg.svd(normals / math.sqrt(len(normals)), compute_uv=False)
    spans_3d = spread[2] >= math.sin(min_angle_rad)
    if requested is DegreesOfFreedom.FULL and not spans_3d:
        raise CalibrationError(
            "the board normals do not span three dimensions (all lie within "
            f"{math.degrees(math.asin(min(1.0, float(spread[2])))):.1f}° of one plane, e.g. "
            "vertical boards and a horizontal scan): the laser's height, roll and pitch are "
            "unobservable. Tilt the board up and down in some pairs, or solve dof=in_plane"
        )
    if requested is DegreesOfFreedom.IN_PLANE or not spans_3d:
        note = (
            "board normals nearly coplanar: laser height, roll and pitch held at the initial "
            "guess; x, y and yaw solved"
            if requested is DegreesOfFreedom.AUTO
            else "laser height, roll and pitch held at the initial guess (dof=in_plane)"
        )
        return DegreesOfFreedom.IN_PLANE, note
    return DegreesOfFreedom.FULL, None


def _check_not_parallel(normals: FloatArray, estimate: Transform3D, min_angle: float) -> None:
    """Refuse boards whose lines in the scan plane are all parallel (x/y/yaw unobservable)."""
    in_laser = normals @ estimate.rotation  # rows: Rᵀ·n, the normals in the laser frame
    directions = in_laser[:, :2] / np.linalg.norm(in_laser[:, :2], axis=1, keepdims=True)
    cross = np.abs(
        directions[:, None, 0] * directions[None, :, 1]
        - directions[:, None, 1] * directions[None, :, 0]
    )
    if float(cross.max()) < math.sin(min_angle):
        raise CalibrationError(
            f"fewer than 2 non-parallel board poses among {len(normals)} (all board lines in the "
            f"scan within {math.degrees(min_angle):.1f}° of each other): turn the board between "
            "captures"
        )


def _summarise(
    transform: Transform3D,
    used: Sequence[BoardPair],
    hits: Sequence[FloatArray],
    camera: CameraModel,
) -> tuple[tuple[BoardPairResult, ...], float, float]:
    """Per-pair results, RMS point-to-plane distance (m) and its pixel equivalent (px)."""
    results = []
    distances = []
    pixel_sq = []
    for pair, points in zip(used, hits, strict=True):
        normal, offset = pair.plane()
        cam = transform.apply(points)
        dist = cam @ normal - offset
        distances.append(dist)
        foot = cam - dist[:, None] * normal
        a, b = project_points(cam, camera), project_points(foot, camera)
        ok = a.in_front & b.in_front
        pixel_sq.append(np.sum((a.uv_px[ok] - b.uv_px[ok]) ** 2, axis=1))
        results.append(
            BoardPairResult(pair.name, len(points), float(math.sqrt(np.mean(dist**2))), points)
        )
    all_px = np.concatenate(pixel_sq)
    if all_px.size == 0:
        raise CalibrationError("every board hit projects behind the camera under the solution")
    rmse_m = float(math.sqrt(np.mean(np.concatenate(distances) ** 2)))
    return tuple(results), rmse_m, float(math.sqrt(np.mean(all_px)))


def extrinsic_from_board_pairs(
    pairs: Sequence[BoardPair],
    board: BoardSpec,
    camera: CameraModel,
    initial: Transform3D,
    dof: DegreesOfFreedom = DegreesOfFreedom.AUTO,
    search_window_m: float = 0.3,
    margin_m: float = 0.5,
    inlier_m: float = 0.03,
    min_hits: int = 5,
    min_angle_deg: float = 5.0,
    iterations: int = 6,
) -> BoardExtrinsicCalibration:
    """Solve the laser→camera extrinsic from checkerboard image + scan pairs (point-to-plane).

    Starting from the rough ``initial`` guess, the board hits are segmented in each scan
    (:func:`segment_board_points`, window shrinking from ``search_window_m`` to ``inlier_m``),
    the point-to-plane least squares is solved by Levenberg–Marquardt, and the two steps
    alternate until the set of hits stops changing.

    Args:
        pairs: the image + scan pairs (board pose from the image, all scan points).
        board: the chessboard (its size bounds where hits are searched).
        camera: the camera (for the pixel residual).
        initial: rough laser → camera-optical transform (e.g. from
            :func:`measured_extrinsic`); also the source of the held parameters in
            ``IN_PLANE`` mode.
        dof: which parameters to solve (see :class:`DegreesOfFreedom`).
        search_window_m: initial distance from the predicted board line to search, metres.
        margin_m: how far beyond the pattern (along the board) hits are searched, metres.
        inlier_m: final inlier distance to the board line, metres.
        min_hits: fewest board hits a pair must have to count.
        min_angle_deg: board normals closer than this to parallel (or to one plane) count as
            degenerate.
        iterations: most segment/solve rounds.

    Raises:
        CalibrationError: fewer than 3 pairs with ``min_hits`` board hits, fewer than 2
            non-parallel boards, normals spanning too few dimensions for ``dof=full``, or a
            rank-deficient solution.
    """
    if len(pairs) < MIN_BOARD_POSES:
        raise CalibrationError(
            f"need at least {MIN_BOARD_POSES} board poses (image + scan pairs), got {len(pairs)}"
        )
    for pair in pairs:
        if not np.all(np.isfinite(pair.points_laser_m)):
            raise CalibrationError(f"{pair.name}: laser points contain NaN/inf")
    min_angle = math.radians(min_angle_deg)
    current = initial
    # Shrink the search window from the rough guess's uncertainty to the inlier tolerance,
    # then polish at the final window until the set of hits settles.
    shrinking = np.geomspace(search_window_m, inlier_m, num=max(2, iterations)).tolist()
    windows = shrinking + [inlier_m] * 3
    previous: list[int] | None = None
    chosen = dof
    note: str | None = None
    hits: list[FloatArray] = []
    used: list[BoardPair] = []
    for index, window in enumerate(windows):
        segmented = [
            segment_board_points(p, board, current, float(window), margin_m, inlier_m)
            for p in pairs
        ]
        used = [p for p, h in zip(pairs, segmented, strict=True) if len(h) >= min_hits]
        hits = [h for h in segmented if len(h) >= min_hits]
        if len(used) < MIN_BOARD_POSES:
            counts = ", ".join(f"{p.name}: {len(h)}" for p, h in zip(pairs, segmented, strict=True))
            raise CalibrationError(
                f"need at least {MIN_BOARD_POSES} board poses with ≥ {min_hits} laser points on "
                f"the board, found {len(used)} (hits per pair: {counts}); check the initial "
                "guess, the board size and that the scan plane crosses the board"
            )
        normals = np.array([p.plane()[0] for p in used])
        _check_not_parallel(normals, current, min_angle)
        chosen, note = _choose_dof(normals, dof, min_angle)
        planes = [p.plane() for p in used]
        start = np.zeros(6 if chosen is DegreesOfFreedom.FULL else 3)
        fit = least_squares(
            _plane_residuals,
            start,
            method="lm",
            args=(chosen, current, planes, hits),
            xtol=1e-12,
            ftol=1e-12,
        )
        singular = np.linalg.svd(fit.jac, compute_uv=False)
        if not np.all(np.isfinite(fit.x)) or singular[-1] <= 1e-9 * singular[0]:
            raise CalibrationError(
                f"the board-based least squares is rank-deficient (Jacobian singular values "
                f"{np.round(singular, 9).tolist()}): the board poses do not constrain the "
                f"{chosen.value} extrinsic"
            )
        current = _perturbed(current, _expand(fit.x, chosen))
        signature = [len(h) for h in hits]
        if index >= len(shrinking) - 1 and signature == previous:
            break
        previous = signature
    results, rmse_m, rmse_px = _summarise(current, used, hits, camera)
    return BoardExtrinsicCalibration(
        Extrinsic(Transform3D(current.rotation, current.translation_m, "laser", camera.frame_id)),
        rmse_m,
        rmse_px,
        sum(r.n_points for r in results),
        results,
        chosen,
        (note,) if note else (),
    )
