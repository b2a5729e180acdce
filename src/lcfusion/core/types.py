"""Core value types of lcfusion: scans, points, cameras, transforms, clusters, boxes, detections.

All types are frozen dataclasses holding numpy arrays. Names carry their units and frames:

* **laser frame** — X forward, Y left, Z up (REP 103), metres; bearings in radians,
  counter-clockwise from X.
* **camera optical frame** — Z forward, X right, Y down (REP 103 ``*_optical``), metres.
* **thesis camera frame** — the laser frame shifted by a translation only (X forward, Y left,
  Z up), as used by the reference thesis' projection equations.
* **pixels** — u to the right, v down; OpenCV's convention (pixel (0, 0) is the centre of the
  top-left pixel).

Constructors validate shapes and values and raise the matching :mod:`lcfusion.errors` class.

One concern, the core value types and their validation, so the module is longer than most.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from lcfusion.errors import CameraModelError, ImageError, ScanError, TransformError

__all__ = [
    "MAX_BEAMS",
    "BoolArray",
    "BoxProposal",
    "CameraModel",
    "Cluster",
    "Detection",
    "DistortionModel",
    "Extrinsic",
    "FloatArray",
    "IntArray",
    "LaserPoints",
    "LaserScan",
    "Pose2D",
    "Prediction",
    "ProjectionConvention",
    "Transform3D",
    "Twist",
    "UInt8Image",
    "rgb_image",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
UInt8Image = NDArray[np.uint8]


def rgb_image(image: object, what: str) -> UInt8Image:
    """``image`` as an array, checked to be an RGB image (uint8, H×W×3).

    Raises:
        ImageError: it is not; the message names it as ``what`` (e.g. ``"crop 1"``).
    """
    array = np.asarray(image)
    if array.dtype != np.uint8 or array.ndim != 3 or array.shape[2] != 3:
        raise ImageError(
            f"{what} must be a uint8 H×W×3 RGB array, got dtype {array.dtype} and shape "
            f"{array.shape}"
        )
    checked: UInt8Image = array
    return checked


def _readonly(array: NDArray[np.generic]) -> NDArray[np.generic]:
    array.setflags(write=False)
    return array


#: The most beams a :class:`LaserScan` may have: far above any 2D laser (a few thousand), low
#: enough that a scan's arrays stay a few tens of MB.
MAX_BEAMS = 1_000_000


@dataclass(frozen=True, eq=False)
class LaserScan:
    """One planar laser scan, as ``sensor_msgs/LaserScan``.

    Beam ``i`` points at bearing ``angle_min_rad + i * angle_increment_rad`` in the laser
    frame. ``ranges_m`` may contain NaN, ±inf and out-of-limit values; they are dropped by
    :func:`lcfusion.core.geometry.scan_to_points`, never here.

    Attributes:
        stamp_s: acquisition time of the first beam, seconds (any epoch).
        frame_id: the laser's TF frame name.
        angle_min_rad: bearing of beam 0, radians.
        angle_increment_rad: bearing step between beams, radians, non-zero and finite.
        range_min_m: smallest valid range, metres.
        range_max_m: largest valid range, metres.
        ranges_m: (N,) float64 ranges, metres.
        intensities: optional (N,) float64 intensities (sensor units).
    """

    stamp_s: float
    frame_id: str
    angle_min_rad: float
    angle_increment_rad: float
    range_min_m: float
    range_max_m: float
    ranges_m: FloatArray
    intensities: FloatArray | None = None

    def __post_init__(self) -> None:
        ranges = np.asarray(self.ranges_m, dtype=np.float64).reshape(-1)
        if ranges.size == 0:
            raise ScanError("a LaserScan needs at least one range, got an empty ranges array")
        if ranges.size > MAX_BEAMS:
            raise ScanError(
                f"a LaserScan of {ranges.size} beams is more than lcfusion takes ({MAX_BEAMS}; "
                "a 2D laser has a few thousand)"
            )
        if np.ndim(self.ranges_m) != 1:
            raise ScanError(
                f"ranges_m must be one-dimensional, got shape {np.shape(self.ranges_m)}"
            )
        for name in ("angle_min_rad", "angle_increment_rad", "range_min_m", "range_max_m"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ScanError(f"{name} must be finite, got {value}")
        if self.angle_increment_rad == 0.0:
            raise ScanError("angle_increment_rad must be non-zero, got 0.0")
        if self.range_min_m < 0.0 or self.range_max_m <= self.range_min_m:
            raise ScanError(
                "need 0 <= range_min_m < range_max_m, got "
                f"range_min_m={self.range_min_m}, range_max_m={self.range_max_m}"
            )
        object.__setattr__(self, "ranges_m", _readonly(ranges.copy()))
        if self.intensities is not None:
            intensities = np.asarray(self.intensities, dtype=np.float64).reshape(-1)
            if intensities.size == 0:
                intensities_out: FloatArray | None = None
            elif intensities.shape != ranges.shape:
                raise ScanError(
                    f"intensities has {intensities.size} values but ranges_m has {ranges.size}"
                )
            else:
                intensities_out = intensities.copy()
                intensities_out.setflags(write=False)
            object.__setattr__(self, "intensities", intensities_out)

    @property
    def n_beams(self) -> int:
        """Number of beams in the scan."""
        return int(self.ranges_m.size)

    @property
    def angle_max_rad(self) -> float:
        """Bearing of the last beam, radians."""
        return self.angle_min_rad + (self.n_beams - 1) * self.angle_increment_rad

    def bearings_rad(self) -> FloatArray:
        """(N,) bearing of every beam in the laser frame, radians."""
        return self.angle_min_rad + self.angle_increment_rad * np.arange(
            self.n_beams, dtype=np.float64
        )


@dataclass(frozen=True, eq=False)
class LaserPoints:
    """The valid returns of one scan as Cartesian points.

    Attributes:
        xyz_m: (N, 3) float64 points, metres, in ``frame``.
        beam_index: (N,) int64 index of the beam each point came from, increasing.
        ranges_m: (N,) float64 measured range of each point, metres.
        bearings_rad: (N,) float64 bearing of each point in the laser frame, radians.
        frame: name of the frame ``xyz_m`` is expressed in.
    """

    xyz_m: FloatArray
    beam_index: IntArray
    ranges_m: FloatArray
    bearings_rad: FloatArray
    frame: str = "laser"

    def __post_init__(self) -> None:
        xyz = np.asarray(self.xyz_m, dtype=np.float64).reshape(-1, 3)
        n = xyz.shape[0]
        for name in ("beam_index", "ranges_m", "bearings_rad"):
            if np.asarray(getattr(self, name)).reshape(-1).size != n:
                raise ScanError(f"{name} must have {n} entries to match xyz_m")
        object.__setattr__(self, "xyz_m", _readonly(xyz))
        object.__setattr__(
            self, "beam_index", _readonly(np.asarray(self.beam_index, dtype=np.int64).reshape(-1))
        )
        object.__setattr__(
            self, "ranges_m", _readonly(np.asarray(self.ranges_m, dtype=np.float64).reshape(-1))
        )
        object.__setattr__(
            self,
            "bearings_rad",
            _readonly(np.asarray(self.bearings_rad, dtype=np.float64).reshape(-1)),
        )

    def __len__(self) -> int:
        return int(self.xyz_m.shape[0])


def _check_finite(name: str, array: FloatArray, error: type[Exception]) -> None:
    if not np.all(np.isfinite(array)):
        raise error(f"{name} must be finite, got {array.tolist()}")


@dataclass(frozen=True, eq=False)
class Transform3D:
    """A rigid transform ``p_target = R · p_source + t``.

    Attributes:
        rotation: (3, 3) orthonormal rotation matrix, det = +1.
        translation_m: (3,) translation, metres, expressed in the target frame.
        source: name of the frame points come from.
        target: name of the frame points go to.
        translation_only: derived, True when ``rotation`` is exactly the identity.
    """

    rotation: FloatArray
    translation_m: FloatArray
    source: str = "laser"
    target: str = "camera"
    #: True when ``rotation`` is exactly the identity (then ``apply`` only adds ``t``).
    translation_only: bool = field(init=False, repr=False)

    def __post_init__(self) -> None:
        rotation = np.asarray(self.rotation, dtype=np.float64)
        translation = np.asarray(self.translation_m, dtype=np.float64).reshape(-1)
        if rotation.shape != (3, 3):
            raise TransformError(f"rotation must be 3x3, got shape {rotation.shape}")
        if translation.shape != (3,):
            raise TransformError(f"translation_m must have 3 values, got {translation.size}")
        _check_finite("rotation", rotation, TransformError)
        _check_finite("translation_m", translation, TransformError)
        if (
            not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6)
            or np.linalg.det(rotation) < 0.0
        ):
            raise TransformError(
                f"rotation must be orthonormal with det +1, got {rotation.tolist()}"
            )
        object.__setattr__(self, "rotation", _readonly(rotation.copy()))
        object.__setattr__(self, "translation_m", _readonly(translation.copy()))
        object.__setattr__(self, "translation_only", bool((rotation == np.eye(3)).all()))

    @classmethod
    def identity(cls, source: str = "laser", target: str = "camera") -> Transform3D:
        """The identity transform between two frames."""
        return cls(np.eye(3), np.zeros(3), source, target)

    @classmethod
    def from_matrix(
        cls, matrix: FloatArray, source: str = "laser", target: str = "camera"
    ) -> Transform3D:
        """Build from a 4×4 homogeneous matrix (or a 3×4 ``[R | t]``)."""
        m = np.asarray(matrix, dtype=np.float64)
        if m.shape not in ((4, 4), (3, 4)):
            raise TransformError(f"matrix must be 4x4 or 3x4, got shape {m.shape}")
        if m.shape == (4, 4) and not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0]):
            raise TransformError(f"last row of a homogeneous matrix must be [0 0 0 1], got {m[3]}")
        return cls(m[:3, :3], m[:3, 3], source, target)

    @classmethod
    def from_quaternion(
        cls,
        quaternion_xyzw: Sequence[float] | FloatArray,
        translation_m: Sequence[float] | FloatArray,
        source: str = "laser",
        target: str = "camera",
    ) -> Transform3D:
        """Build from a unit quaternion (x, y, z, w — ROS order) and a translation in metres."""
        q = np.asarray(quaternion_xyzw, dtype=np.float64).reshape(-1)
        if q.shape != (4,):
            raise TransformError(f"quaternion must have 4 values (x, y, z, w), got {q.size}")
        _check_finite("quaternion", q, TransformError)
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > 1e-3:
            raise TransformError(f"quaternion must have unit norm, got norm {norm:.6f}")
        x, y, z, w = q / norm
        rotation = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        return cls(rotation, np.asarray(translation_m, dtype=np.float64), source, target)

    @classmethod
    def from_rpy(
        cls,
        roll_rad: float,
        pitch_rad: float,
        yaw_rad: float,
        translation_m: Sequence[float] | FloatArray,
        source: str = "laser",
        target: str = "camera",
    ) -> Transform3D:
        """Build from fixed-axis roll, pitch, yaw (R = Rz(yaw)·Ry(pitch)·Rx(roll), ROS/tf)."""
        cr, sr = math.cos(roll_rad), math.sin(roll_rad)
        cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
        cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
        rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
        rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
        return cls(rz @ ry @ rx, np.asarray(translation_m, dtype=np.float64), source, target)

    def as_matrix(self) -> FloatArray:
        """The 4×4 homogeneous matrix."""
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.translation_m
        return m

    def as_quaternion(self) -> FloatArray:
        """The rotation as a unit quaternion (x, y, z, w), with w ≥ 0."""
        r = self.rotation
        trace = float(np.trace(r))
        if trace > 0.0:
            s = math.sqrt(trace + 1.0) * 2.0
            q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4]
        elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
            s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2.0
            q = [s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
        elif r[1, 1] > r[2, 2]:
            s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2.0
            q = [(r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
        else:
            s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2.0
            q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4, (r[1, 0] - r[0, 1]) / s]
        quat = np.asarray(q, dtype=np.float64)
        quat /= np.linalg.norm(quat)
        return -quat if quat[3] < 0.0 else quat

    def inverse(self) -> Transform3D:
        """The transform from ``target`` back to ``source``."""
        rt = self.rotation.T
        return Transform3D(rt, -rt @ self.translation_m, self.target, self.source)

    def compose(self, first: Transform3D) -> Transform3D:
        """``self ∘ first``: apply ``first`` then ``self`` (first.target must be self.source)."""
        if first.target != self.source:
            raise TransformError(
                f"cannot compose: first maps into '{first.target}' but this transform starts "
                f"from '{self.source}'"
            )
        return Transform3D(
            self.rotation @ first.rotation,
            self.rotation @ first.translation_m + self.translation_m,
            first.source,
            self.target,
        )

    def apply(self, points_m: FloatArray) -> FloatArray:
        """Map (N, 3) points (metres) from ``source`` to ``target``.

        With an identity rotation only ``t`` is added: the same values as the product with
        the identity for finite points, at about half the cost.
        """
        pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 3)
        if self.translation_only:
            moved: FloatArray = pts + self.translation_m
            return moved
        result: FloatArray = pts @ self.rotation.T + self.translation_m
        return result


class ProjectionConvention(str, Enum):
    """How camera-frame points are turned into pixels.

    ``OPTICAL``: the standard pinhole model in the camera optical frame (Z forward, X right,
    Y down): u = fx·X/Z + cx, v = fy·Y/Z + cy (plus OpenCV distortion).

    ``THESIS``: the reference thesis' equations in a translation-only "camera" frame that keeps
    the laser axes (X forward, Y left, Z up): px = W − (Y·fx/X + cx), py = H − (Z·fy/X + cy).
    """

    OPTICAL = "optical"
    THESIS = "thesis"


@dataclass(frozen=True, eq=False)
class Extrinsic:
    """The laser→camera extrinsic together with the projection convention it is meant for.

    For ``OPTICAL`` the transform maps laser-frame points into the camera optical frame
    (X_cam = R·X_laser + t). For ``THESIS`` its rotation is the identity and its translation is
    the thesis' T (the reference robot: [0, 0.015, 0.591] m), giving thesis-camera-frame points.
    """

    laser_to_camera: Transform3D
    convention: ProjectionConvention = ProjectionConvention.OPTICAL

    @classmethod
    def thesis(cls, translation_m: Sequence[float] = (0.0, 0.015, 0.591)) -> Extrinsic:
        """The thesis' translation-only extrinsic (default: the reference robot's T)."""
        return cls(
            Transform3D(np.eye(3), np.asarray(translation_m, dtype=np.float64)),
            ProjectionConvention.THESIS,
        )


class DistortionModel(str, Enum):
    """Lens distortion model names, as ROS ``camera_info`` writes them."""

    PLUMB_BOB = "plumb_bob"
    RATIONAL_POLYNOMIAL = "rational_polynomial"
    EQUIDISTANT = "equidistant"


@dataclass(frozen=True, eq=False)
class CameraModel:
    """A calibrated pinhole camera.

    Attributes:
        K: (3, 3) intrinsic matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], pixels.
        distortion: OpenCV distortion coefficients (k1, k2, p1, p2[, k3[, k4, k5, k6]]) for
            ``plumb_bob``/``rational_polynomial``; (k1, k2, k3, k4) for ``equidistant``.
        width_px: image width, pixels.
        height_px: image height, pixels.
        frame_id: the camera's optical frame name.
        distortion_model: which model ``distortion`` follows.
    """

    K: FloatArray
    distortion: FloatArray
    width_px: int
    height_px: int
    frame_id: str = "camera"
    distortion_model: DistortionModel = DistortionModel.PLUMB_BOB

    def __post_init__(self) -> None:
        k = np.asarray(self.K, dtype=np.float64)
        if k.shape != (3, 3):
            raise CameraModelError(f"K must be 3x3, got shape {k.shape}")
        _check_finite("K", k, CameraModelError)
        if k[0, 0] <= 0.0 or k[1, 1] <= 0.0:
            raise CameraModelError(
                f"focal lengths must be positive, got fx={k[0, 0]}, fy={k[1, 1]}"
            )
        if not np.allclose(k[2], [0.0, 0.0, 1.0]):
            raise CameraModelError(f"last row of K must be [0 0 1], got {k[2].tolist()}")
        dist = np.asarray(self.distortion, dtype=np.float64).reshape(-1)
        _check_finite("distortion", dist, CameraModelError)
        model = DistortionModel(self.distortion_model)
        allowed = (4,) if model is DistortionModel.EQUIDISTANT else (0, 4, 5, 8, 12, 14)
        if dist.size not in allowed:
            raise CameraModelError(
                f"{model.value} distortion needs {allowed} coefficients, got {dist.size}"
            )
        if int(self.width_px) <= 0 or int(self.height_px) <= 0:
            raise CameraModelError(
                f"image size must be positive, got {self.width_px}x{self.height_px}"
            )
        object.__setattr__(self, "K", _readonly(k.copy()))
        object.__setattr__(self, "distortion", _readonly(dist.copy()))
        object.__setattr__(self, "width_px", int(self.width_px))
        object.__setattr__(self, "height_px", int(self.height_px))
        object.__setattr__(self, "distortion_model", model)

    @classmethod
    def from_intrinsics(
        cls,
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        width_px: int,
        height_px: int,
        distortion: Sequence[float] = (),
        frame_id: str = "camera",
    ) -> CameraModel:
        """Build from focal lengths and principal point (pixels)."""
        k = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        return cls(k, np.asarray(distortion, dtype=np.float64), width_px, height_px, frame_id)

    @property
    def fx(self) -> float:
        """Horizontal focal length, pixels."""
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        """Vertical focal length, pixels."""
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        """Principal point u, pixels."""
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        """Principal point v, pixels."""
        return float(self.K[1, 2])


@dataclass(frozen=True, eq=False)
class Cluster:
    """One object found in a scan: a DBSCAN cluster of laser points.

    Attributes:
        label: cluster id within its scan (0, 1, …, ordered by nearest distance).
        points_laser_m: (N, 3) points in the laser frame, metres.
        points_camera_m: (N, 3) the same points in the camera frame of the extrinsic, metres.
        beam_index: (N,) beam index of each point.
        centroid_laser_m: (3,) mean of ``points_laser_m``, metres.
        nearest_m: smallest measured range among the points, metres.
        bearing_min_rad: smallest bearing of the points, radians (laser frame).
        bearing_max_rad: largest bearing of the points, radians (laser frame).
        width_m: distance between the two angularly extreme points, metres.
        pixel_span_u: (u_min, u_max) horizontal pixel span of the projected in-view points, or
            ``None`` when no point projects into the image.
        pixel_v: median image row of the projected in-view points, or ``None``.
        depth_m: median depth of the points along the camera's viewing axis, metres (optical Z
            or thesis X).
    """

    label: int
    points_laser_m: FloatArray
    points_camera_m: FloatArray
    beam_index: IntArray
    centroid_laser_m: FloatArray
    nearest_m: float
    bearing_min_rad: float
    bearing_max_rad: float
    width_m: float
    pixel_span_u: tuple[float, float] | None = None
    pixel_v: float | None = None
    depth_m: float | None = None

    @property
    def n_points(self) -> int:
        """Number of points in the cluster."""
        return int(self.points_laser_m.shape[0])

    @property
    def bearing_rad(self) -> float:
        """Bearing of the centroid in the laser frame, radians."""
        return math.atan2(float(self.centroid_laser_m[1]), float(self.centroid_laser_m[0]))


@dataclass(frozen=True)
class BoxProposal:
    """An axis-aligned image box, pixel coordinates (x0, y0) top-left to (x1, y1) bottom-right.

    Coordinates are integers clamped to the image; x1/y1 are exclusive (NumPy slicing).
    ``cluster_label`` names the cluster it was proposed for, ``index`` its rank (0 = lowest).
    """

    x0: int
    y0: int
    x1: int
    y1: int
    cluster_label: int = 0
    index: int = 0

    @property
    def width(self) -> int:
        """Width in pixels."""
        return self.x1 - self.x0

    @property
    def height(self) -> int:
        """Height in pixels."""
        return self.y1 - self.y0

    def as_xyxy(self) -> list[int]:
        """[x0, y0, x1, y1] as plain ints."""
        return [self.x0, self.y0, self.x1, self.y1]


@dataclass(frozen=True)
class Prediction:
    """A classifier's top-k for one crop: ``(label, probability)`` pairs, best first.

    Probabilities are in [0, 1] (or percent in the thesis' tables: voting does not care about
    the scale as long as one scale is used throughout).
    """

    top_k: tuple[tuple[str, float], ...]

    @property
    def top1(self) -> tuple[str, float]:
        """The best (label, probability)."""
        return self.top_k[0]


@dataclass(frozen=True, eq=False)
class Detection:
    """A recognised object: the result of voting over one cluster's box proposals.

    Attributes:
        label: the winning class name.
        score: cumulative score (sum of probabilities) or the simple top-1 probability.
        box: the reported box: the voted proposal, or in ``proposals.mode: refined`` the box
            fitted to the object.
        proposals: every box proposed for the cluster, lowest first.
        distance_m: nearest range of the cluster, metres.
        bearing_rad: bearing of the cluster centroid in the laser frame, radians.
        cluster: the laser cluster the detection belongs to.
        scheme: the voting scheme that produced it (``"cumulative"`` or ``"simple"``).
        probability: the voted box's probability for ``label``.
        class_scores: every label's probabilities summed over the boxes' top-k, highest
            first (the cumulative tally, whatever ``scheme`` chose; a track's vote adds it
            up over the track's life), or empty.
        track_id: the id of the confirmed track the cluster belongs to, when the run tracks
            (``None`` otherwise, or while its track is tentative).
        track_label: that track's voted label (its detections' vote over its life), or
            ``None`` (no confirmed track, or no vote yet).
        voted_box: the proposal whose crop the vote chose (the crop the label comes from),
            where it differs from ``box``; ``None`` when ``box`` is that crop.
    """

    label: str
    score: float
    box: BoxProposal
    proposals: tuple[BoxProposal, ...]
    distance_m: float
    bearing_rad: float
    cluster: Cluster
    scheme: str
    probability: float
    class_scores: tuple[tuple[str, float], ...] = ()
    track_id: int | None = None
    track_label: str | None = None
    voted_box: BoxProposal | None = None

    @property
    def classified_box(self) -> BoxProposal:
        """The box of the crop the label comes from (the voted proposal)."""
        return self.box if self.voted_box is None else self.voted_box


@dataclass(frozen=True)
class Pose2D:
    """A planar pose in the world (odometry) frame: x, y in metres, theta in radians (CCW)."""

    x_m: float
    y_m: float
    theta_rad: float

    def as_transform(self, child: str, parent: str) -> Transform3D:
        """The pose as the transform ``child → parent`` (yaw about z, the plane at z = 0):
        e.g. ``base_link → odom`` for an odometry pose."""
        return Transform3D.from_rpy(
            0.0, 0.0, self.theta_rad, [self.x_m, self.y_m, 0.0], child, parent
        )

    @classmethod
    def from_transform(cls, transform: Transform3D) -> Pose2D:
        """The planar part of ``transform`` (child → parent): the child's x, y in the parent
        (metres) and its yaw about z (radians); the inverse of :meth:`as_transform`."""
        x, y, _ = (float(v) for v in transform.translation_m)
        rotation = transform.rotation
        return cls(x, y, math.atan2(float(rotation[1, 0]), float(rotation[0, 0])))


@dataclass(frozen=True)
class Twist:
    """A planar velocity command: linear (m/s, forward) and angular (rad/s, CCW)."""

    linear_mps: float = 0.0
    angular_radps: float = 0.0
