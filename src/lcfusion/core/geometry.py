"""Geometry: scan → Cartesian points, laser → camera transform, projection to pixels.

Frames are those of :mod:`lcfusion.core.types`: the laser frame (X forward, Y left, Z up),
the camera optical frame (Z forward, X right, Y down) and the thesis camera frame (laser axes,
shifted by the thesis' translation T).

Two projection conventions are supported (:class:`~lcfusion.core.types.ProjectionConvention`):

* ``OPTICAL`` — OpenCV's pinhole model with distortion, points in the optical frame:
  u = fx·x'' + cx, v = fy·y'' + cy with (x'', y'') the distorted (X/Z, Y/Z).
* ``THESIS`` — the thesis' equations 3.4–3.5, points in the thesis camera frame:
  px = W − (Y·fx/X + cx), py = H − (Z·fy/X + cy).

They are related exactly: with x_opt = −Y, y_opt = −Z, z_opt = X the optical model gives
u = cx − fx·Y/X, so px = u + (W − 2·cx) and py = v + (H − 2·cy). The thesis' model is the
standard one with its principal point reflected to (W − cx, H − cy); the two coincide when the
principal point is the image centre. Lens distortion, which the thesis' equations omit, is
applied to the optical coordinates before that shift.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from lcfusion.core.types import (
    BoolArray,
    CameraModel,
    DistortionModel,
    Extrinsic,
    FloatArray,
    IntArray,
    LaserPoints,
    LaserScan,
    ProjectionConvention,
)

__all__ = [
    "CORNER_SCALE_RANGE",
    "MIN_DEPTH_M",
    "Projection",
    "arc_lengths",
    "beam_table",
    "corner_distortion_scale",
    "distortion_valid_radius",
    "is_undistorted_pinhole",
    "laser_to_camera",
    "optical_from_thesis",
    "pinhole_intrinsics",
    "project_points",
    "project_undistorted",
    "scan_arrays",
    "scan_to_points",
    "undistorted_rows",
    "valid_beam_mask",
]

#: Points closer than this to the camera plane (metres along the viewing axis) count as behind.
MIN_DEPTH_M = 1e-6


def valid_beam_mask(scan: LaserScan) -> BoolArray:
    """(N,) bool: beams whose range is finite and inside [range_min_m, range_max_m]."""
    r = scan.ranges_m
    # range_min/max are finite (LaserScan checks), so NaN and ±inf fail one comparison.
    mask: BoolArray = (r >= scan.range_min_m) & (r <= scan.range_max_m)
    return mask


@lru_cache(maxsize=32)
def beam_table(
    angle_min_rad: float, angle_increment_rad: float, n_beams: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Bearing (radians), cosine and sine of every beam of a scan geometry (read-only).

    Computed as ``angle_min + increment · index`` exactly as :meth:`LaserScan.bearings_rad`,
    so gathering from the table is bit-identical to computing per scan. Cached per geometry.
    """
    bearings = angle_min_rad + angle_increment_rad * np.arange(n_beams, dtype=np.float64)
    table = (bearings, np.cos(bearings), np.sin(bearings))
    for array in table:
        array.setflags(write=False)
    return table


def scan_arrays(
    scan: LaserScan, z_m: float = 0.0
) -> tuple[FloatArray, IntArray, FloatArray, FloatArray]:
    """The valid returns of a scan as plain arrays: (xyz_m (N, 3), beam_index, ranges, bearings).

    The same values as :func:`scan_to_points` without building a :class:`LaserPoints`; the
    cosines and sines of the beam bearings are cached per scan geometry.
    """
    r = scan.ranges_m
    index = valid_beam_mask(scan).nonzero()[0]
    bearings_all, cos_all, sin_all = beam_table(
        scan.angle_min_rad, scan.angle_increment_rad, r.size
    )
    ranges = r[index]
    xyz = np.empty((index.size, 3), dtype=np.float64)
    xyz[:, 0] = ranges * cos_all[index]
    xyz[:, 1] = ranges * sin_all[index]
    xyz[:, 2] = z_m
    return xyz, index, ranges, bearings_all[index]


def scan_to_points(scan: LaserScan, z_m: float = 0.0) -> LaserPoints:
    """Convert a scan to Cartesian points in the laser frame (metres).

    x = r·cos θ, y = r·sin θ, z = ``z_m`` (the height of the scan plane in the laser frame:
    0 for a frame at the laser, the laser's mounting height for a frame on the floor).
    Invalid beams (NaN, ±inf, outside [range_min, range_max]) are dropped; each kept point
    remembers its beam index.
    """
    xyz, index, ranges, bearings = scan_arrays(scan, z_m)
    return LaserPoints(xyz, index, ranges, bearings, frame=scan.frame_id or "laser")


def laser_to_camera(points_laser_m: FloatArray, extrinsic: Extrinsic) -> FloatArray:
    """Move (N, 3) laser-frame points (metres) into the extrinsic's camera frame.

    For an ``OPTICAL`` extrinsic the result is in the camera optical frame; for a ``THESIS``
    one it is in the thesis camera frame (laser axes, translated by T).
    """
    return extrinsic.laser_to_camera.apply(points_laser_m)


def optical_from_thesis(points_thesis_m: FloatArray) -> FloatArray:
    """Re-express thesis-camera-frame points (X fwd, Y left, Z up) in the optical frame."""
    pts = np.asarray(points_thesis_m, dtype=np.float64).reshape(-1, 3)
    return np.stack([-pts[:, 1], -pts[:, 2], pts[:, 0]], axis=1)


@dataclass(frozen=True, eq=False)
class Projection:
    """Pixels of projected points and why some of them are not usable.

    Attributes:
        uv_px: (N, 2) pixel coordinates (u right, v down); NaN for points behind the camera
            or beyond the range where the distortion model is one-to-one.
        depth_m: (N,) distance along the viewing axis (optical Z, or thesis X), metres.
        in_front: (N,) True where the point is in front of the camera and the distortion model
            is valid for its direction.
        in_image: (N,) True where ``in_front`` and the pixel lies inside the image
            (−0.5 ≤ u < W − 0.5, −0.5 ≤ v < H − 0.5, pixel centres at integers).
    """

    uv_px: FloatArray
    depth_m: FloatArray
    in_front: BoolArray
    in_image: BoolArray


@lru_cache(maxsize=64)
def _valid_radius_cached(model: DistortionModel, coefficients: tuple[float, ...]) -> float:
    if model is DistortionModel.EQUIDISTANT:
        # θ_d(θ) = θ(1 + k1θ² + k2θ⁴ + k3θ⁶ + k4θ⁸) for θ = atan(r) in [0, π/2).
        theta = np.linspace(0.0, np.pi / 2 - 1e-6, 20001)
        k1, k2, k3, k4 = coefficients
        t2 = theta * theta
        distorted = theta * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
        folds = np.flatnonzero(np.diff(distorted) <= 0.0)
        return float(np.tan(theta[folds[0]])) if folds.size else float("inf")
    k = list(coefficients) + [0.0] * (14 - len(coefficients))
    k1, k2, _p1, _p2, k3, k4, k5, k6 = k[:8]
    r = np.linspace(0.0, 20.0, 40001)
    r2 = r * r
    numerator = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    denominator = 1 + r2 * (k4 + r2 * (k5 + r2 * k6))
    with np.errstate(divide="ignore", invalid="ignore"):
        distorted = r * numerator / denominator
    bad = np.flatnonzero((np.diff(distorted) <= 0.0) | ~np.isfinite(distorted[1:]))
    return float(r[bad[0]]) if bad.size else float("inf")


#: The radial distortion scales a real lens gives its image's corners (1 = none): a strong
#: barrel or pincushion lens stays well inside it, a typo such as k1 = 50 does not.
CORNER_SCALE_RANGE = (0.2, 5.0)


def corner_distortion_scale(camera: CameraModel) -> float:
    """How much the radial distortion scales the normalised radius at the image's farthest
    corner: r_distorted / r (1 for no distortion; the corner taken as if undistorted).

    Pinhole models use OpenCV's rational radial factor, ``equidistant`` θ_d / tan θ.
    """
    (fx, fy, cx, cy) = (camera.fx, camera.fy, camera.cx, camera.cy)
    w, h = camera.width_px, camera.height_px
    r = max(math.hypot((u - cx) / fx, (v - cy) / fy) for u in (0.0, w) for v in (0.0, h))
    if r == 0.0 or not any(float(c) for c in camera.distortion):
        return 1.0
    if camera.distortion_model is DistortionModel.EQUIDISTANT:
        k1, k2, k3, k4 = (float(c) for c in camera.distortion)
        theta = math.atan(r)
        t2 = theta * theta
        return theta * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))) / r
    k = [float(c) for c in camera.distortion] + [0.0] * (8 - camera.distortion.size)
    r2 = r * r
    numerator = 1 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]))
    denominator = 1 + r2 * (k[5] + r2 * (k[6] + r2 * k[7]))
    return numerator / denominator if denominator != 0.0 else math.inf


def distortion_valid_radius(camera: CameraModel) -> float:
    """Largest normalised image radius √((X/Z)² + (Y/Z)²) where the distortion is one-to-one.

    Beyond it OpenCV's polynomial folds back and would map points far outside the field of
    view into the image; :func:`project_points` flags such points instead of wrapping them.
    Returns ``inf`` for a camera without distortion.
    """
    coefficients = tuple(float(c) for c in camera.distortion)
    if not any(coefficients):
        return float("inf")
    return _valid_radius_cached(camera.distortion_model, coefficients)


@lru_cache(maxsize=64)
def _pinhole_constants(camera: CameraModel) -> tuple[tuple[float, ...], tuple[float, ...] | None]:
    """(fx, fy, cx, cy) and the 8 distortion coefficients (``None`` when all zero).

    Cached per camera object (cameras are immutable and hash by identity).
    """
    k = [float(c) for c in camera.distortion] + [0.0] * (8 - camera.distortion.size)
    intrinsics = (camera.fx, camera.fy, camera.cx, camera.cy)
    return intrinsics, (tuple(k) if any(k) else None)


def _distort_pinhole(points_m: FloatArray, camera: CameraModel) -> FloatArray:
    """OpenCV's ``projectPoints`` (zero rvec/tvec, up to 8 coefficients) in numpy, pixels.

    Every operation is OpenCV's, in OpenCV's order (x = X·(1/Z), its cdist and icdist2
    polynomials, then xd·fx + cx), so the pixels are bit-for-bit those of ``cv2.projectPoints``
    (tested) at a fraction of its per-call cost.
    """
    (fx, fy, cx, cy), k = _pinhole_constants(camera)
    inverse_z = 1.0 / points_m[:, 2]
    x = points_m[:, 0] * inverse_z
    y = points_m[:, 1] * inverse_z
    uv = np.empty((points_m.shape[0], 2))
    if k is not None:
        r2 = x * x + y * y
        r4 = r2 * r2
        r6 = r4 * r2
        a1 = 2 * x * y
        cdist = 1 + k[0] * r2 + k[1] * r4 + k[4] * r6
        icdist2 = 1.0 / (1 + k[5] * r2 + k[6] * r4 + k[7] * r6)
        x, y = (
            x * cdist * icdist2 + k[2] * a1 + k[3] * (r2 + 2 * x * x),
            y * cdist * icdist2 + k[2] * (r2 + 2 * y * y) + k[3] * a1,
        )
    uv[:, 0] = x * fx + cx
    uv[:, 1] = y * fy + cy
    return uv


def _project_optical(
    points_optical_m: FloatArray, camera: CameraModel, shift_px: FloatArray | None = None
) -> Projection:
    pts = np.asarray(points_optical_m, dtype=np.float64).reshape(-1, 3)
    n = pts.shape[0]
    depth = pts[:, 2].copy()
    uv = np.full((n, 2), np.nan)
    front = depth > MIN_DEPTH_M
    if np.any(front):
        limit = distortion_valid_radius(camera)
        if limit < float("inf"):
            normalised = pts[front, :2] / depth[front, None]
            radius = np.hypot(normalised[:, 0], normalised[:, 1])
            front[np.flatnonzero(front)[radius >= limit]] = False
        good = pts[front]
        if good.shape[0]:
            if camera.distortion_model is DistortionModel.EQUIDISTANT:
                projected, _ = cv2.fisheye.projectPoints(
                    good.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), camera.K, camera.distortion
                )
                uv[front] = projected.reshape(-1, 2)
            elif camera.distortion.size > 8:
                # Thin-prism and tilt models: left to OpenCV.
                projected, _ = cv2.projectPoints(
                    good.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), camera.K, camera.distortion
                )
                uv[front] = projected.reshape(-1, 2)
            else:
                uv[front] = _distort_pinhole(good, camera)
    if shift_px is not None:
        uv += shift_px
    return Projection(uv, depth, front, _inside_image(uv, front, camera))


def _inside_image(uv: FloatArray, front: BoolArray, camera: CameraModel) -> BoolArray:
    with np.errstate(invalid="ignore"):
        inside: BoolArray = (
            front
            & (uv[:, 0] >= -0.5)
            & (uv[:, 0] < camera.width_px - 0.5)
            & (uv[:, 1] >= -0.5)
            & (uv[:, 1] < camera.height_px - 0.5)
        )
    return inside


def pinhole_intrinsics(camera: CameraModel) -> tuple[float, ...]:
    """(fx, fy, cx, cy) of a camera, pixels, as Python floats (cached per camera)."""
    return _pinhole_constants(camera)[0]


def is_undistorted_pinhole(camera: CameraModel) -> bool:
    """True for a pinhole camera whose distortion coefficients are all zero."""
    _, k = _pinhole_constants(camera)
    return (
        k is None
        and camera.distortion.size <= 8
        and camera.distortion_model is not DistortionModel.EQUIDISTANT
    )


def _undistorted_axis(
    lateral: FloatArray, inverse_z: FloatArray, focal: float, centre: float, out: FloatArray
) -> FloatArray:
    """One pixel coordinate in project_points' order: x = X·(1/Z), then x·f + c (into ``out``)."""
    np.multiply(lateral, inverse_z, out=out)
    out *= focal
    out += centre
    return out


def _depth_and_inverse(
    points_camera_m: FloatArray, convention: ProjectionConvention
) -> tuple[FloatArray, BoolArray, FloatArray]:
    """Depth along the viewing axis, in-front mask and 1/depth of camera-frame points.

    Points not in front get a finite, meaningless 1/MIN_DEPTH_M instead of a division by 0.
    """
    depth = points_camera_m[:, 0 if convention == ProjectionConvention.THESIS else 2]
    front: BoolArray = depth > MIN_DEPTH_M
    return depth, front, 1.0 / np.maximum(depth, MIN_DEPTH_M)


def project_undistorted(
    points_camera_m: FloatArray, camera: CameraModel, convention: ProjectionConvention
) -> tuple[FloatArray, FloatArray, BoolArray, BoolArray] | None:
    """:func:`project_points` for a camera without distortion, as plain arrays; else ``None``.

    Returns (uv_px (N, 2), depth_m (N,), in_front (N,), in_image (N,)): for points in front
    the pixels are bit-for-bit those of :func:`project_points` (the same operations in the
    same order); for the others they are meaningless (not NaN) and must be masked with
    ``in_front``. The hot path of :func:`lcfusion.core.clustering.localise`: no
    :class:`Projection` and no (N, 3) optical copy.
    """
    if not is_undistorted_pinhole(camera):
        return None  # distorted, fisheye, or thin-prism/tilt sized: left to project_points
    pts = points_camera_m
    fx, fy, cx, cy = _pinhole_constants(camera)[0]
    depth, front, inverse_z = _depth_and_inverse(pts, convention)
    uv: FloatArray = np.empty((pts.shape[0], 2))
    if convention == ProjectionConvention.THESIS:  # str enum: "thesis" compares equal too
        # Optical frame (−Y, −Z, X); the thesis' principal point is reflected (W − cx, H − cy).
        u = _undistorted_axis(np.negative(pts[:, 1]), inverse_z, fx, cx, uv[:, 0])
        v = _undistorted_axis(np.negative(pts[:, 2]), inverse_z, fy, cy, uv[:, 1])
        u += camera.width_px - 2.0 * cx
        v += camera.height_px - 2.0 * cy
    else:
        u = _undistorted_axis(pts[:, 0], inverse_z, fx, cx, uv[:, 0])
        v = _undistorted_axis(pts[:, 1], inverse_z, fy, cy, uv[:, 1])
    inside: BoolArray = u >= -0.5
    inside &= u < camera.width_px - 0.5
    inside &= v >= -0.5
    inside &= v < camera.height_px - 0.5
    inside &= front
    return uv, depth, front, inside


def undistorted_rows(
    points_camera_m: FloatArray, camera: CameraModel, convention: ProjectionConvention
) -> tuple[FloatArray, BoolArray] | None:
    """Image rows (pixels) and in-front mask of camera-frame points, or ``None`` if distorted.

    The rows of :func:`project_undistorted` (bit-for-bit, meaningless where not in front)
    without computing the columns: what a floor line needs.
    """
    if not is_undistorted_pinhole(camera):
        return None
    _, fy, _, cy = _pinhole_constants(camera)[0]
    _, front, inverse_z = _depth_and_inverse(points_camera_m, convention)
    if convention == ProjectionConvention.THESIS:
        rows = np.negative(points_camera_m[:, 2])
        _undistorted_axis(rows, inverse_z, fy, cy, rows)
        rows += camera.height_px - 2.0 * cy
    else:
        rows = _undistorted_axis(
            points_camera_m[:, 1], inverse_z, fy, cy, np.empty(points_camera_m.shape[0])
        )
    return rows, front


def project_points(
    points_camera_m: FloatArray,
    camera: CameraModel,
    convention: ProjectionConvention = ProjectionConvention.OPTICAL,
) -> Projection:
    """Project (N, 3) camera-frame points (metres) to pixels.

    ``convention`` names the frame of ``points_camera_m`` and the equations used (see the
    module docstring). Points behind the camera, or in directions where the distortion model
    folds back, get NaN pixels and ``in_front = False``; points outside the image get
    ``in_image = False``. Nothing is wrapped or clipped.
    """
    convention = ProjectionConvention(convention)
    if convention is ProjectionConvention.OPTICAL:
        return _project_optical(points_camera_m, camera)
    shift = np.array([camera.width_px - 2.0 * camera.cx, camera.height_px - 2.0 * camera.cy])
    return _project_optical(optical_from_thesis(points_camera_m), camera, shift)


def arc_lengths(points_xy: FloatArray) -> FloatArray:
    """(K,) distance along the planar polyline ``points_xy`` (K, 2) from its first point to
    each, in the points' unit (0 for the first)."""
    steps = np.hypot(*np.diff(np.asarray(points_xy, dtype=np.float64), axis=0).T)
    return np.asarray(np.concatenate([[0.0], np.cumsum(steps)]), dtype=np.float64)
