"""Conversions from deserialised ROS 1 messages (as ``rosbags`` builds them) to core types.

Each function takes the message object that ``rosbags`` deserialised and returns an lcfusion
type, raising a typed :mod:`lcfusion.errors` exception naming the offending field when the
message cannot be converted. Field names are accepted in both ROS 1 (``K``, ``D``) and ROS 2
(``k``, ``d``) spelling, since ``AnyReader`` keeps the bag's own definitions.

Images are returned as RGB ``uint8`` arrays of shape (H, W, 3), the layout
:class:`~lcfusion.core.types.SensorFrame` and the classifiers expect.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from lcfusion.core.tf_tree import normalise_frame
from lcfusion.core.types import (
    CameraModel,
    DistortionModel,
    LaserScan,
    Pose2D,
    Transform3D,
    UInt8Image,
)
from lcfusion.errors import CameraModelError, ImageError, ScanError

__all__ = [
    "BAYER_CODES",
    "SUPPORTED_ENCODINGS",
    "StampedTransform",
    "camera_model_from_msg",
    "compressed_image_from_msg",
    "image_from_msg",
    "pose_from_odometry",
    "scan_from_msg",
    "stamp_of",
    "transforms_from_tf_msg",
]

#: ROS Bayer encodings → OpenCV demosaicing codes (RGB out). OpenCV names the pattern by the
#: second row's first two pixels, so ROS "rggb" is OpenCV "BG" (as cv_bridge maps them).
BAYER_CODES: dict[str, int] = {
    "bayer_rggb8": cv2.COLOR_BayerBG2RGB,
    "bayer_bggr8": cv2.COLOR_BayerRG2RGB,
    "bayer_gbrg8": cv2.COLOR_BayerGR2RGB,
    "bayer_grbg8": cv2.COLOR_BayerGB2RGB,
}

_CHANNELS = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1, "8UC1": 1, "8UC3": 3}

#: Every ``sensor_msgs/Image`` encoding :func:`image_from_msg` converts.
SUPPORTED_ENCODINGS: tuple[str, ...] = (*_CHANNELS, *BAYER_CODES)


def _field(msg: Any, *names: str) -> Any:
    for name in names:
        if hasattr(msg, name):
            return getattr(msg, name)
    raise AttributeError(f"message {type(msg).__name__} has none of the fields {names}")


def stamp_of(msg: Any) -> float:
    """The message's ``header.stamp`` in seconds."""
    stamp = msg.header.stamp
    nanos = _field(stamp, "nanosec", "nsec")
    return float(stamp.sec) + float(nanos) * 1e-9


def scan_from_msg(msg: Any) -> LaserScan:
    """``sensor_msgs/LaserScan`` → :class:`~lcfusion.core.types.LaserScan` (metres, radians).

    Raises :class:`~lcfusion.errors.ScanError` when the scan is malformed.
    """
    ranges = np.asarray(msg.ranges, dtype=np.float64)
    intensities = np.asarray(msg.intensities, dtype=np.float64)
    expected = msg.angle_min + (ranges.size - 1) * msg.angle_increment if ranges.size else 0.0
    # The header's angle_max is informative only; a mismatch by more than one beam is a sign
    # of a broken driver worth reporting rather than silently mis-placing every beam.
    if ranges.size and abs(expected - msg.angle_max) > 1.5 * abs(msg.angle_increment) + 1e-6:
        raise ScanError(
            f"LaserScan angle_max {msg.angle_max:.6f} rad disagrees with angle_min "
            f"{msg.angle_min:.6f} + ({ranges.size} - 1) x increment {msg.angle_increment:.6f}"
        )
    return LaserScan(
        stamp_s=stamp_of(msg),
        frame_id=normalise_frame(msg.header.frame_id),
        angle_min_rad=float(msg.angle_min),
        angle_increment_rad=float(msg.angle_increment),
        range_min_m=float(msg.range_min),
        range_max_m=float(msg.range_max),
        ranges_m=ranges,
        intensities=intensities if intensities.size else None,
    )


def image_from_msg(msg: Any) -> UInt8Image:
    """``sensor_msgs/Image`` → RGB uint8 (H, W, 3).

    Converts rgb8, bgr8, rgba8, bgra8, mono8 (and 8UC1/8UC3, read as mono/BGR) and the four
    8-bit Bayer patterns (demosaiced with OpenCV). Raises :class:`~lcfusion.errors.ImageError`
    for any other encoding (16UC1 depth, 32FC1, …) or when ``step``/``data`` disagree with
    the size.
    """
    encoding = str(msg.encoding)
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if encoding in BAYER_CODES:
        channels = 1
    elif encoding in _CHANNELS:
        channels = _CHANNELS[encoding]
    else:
        raise ImageError(
            f"unsupported image encoding '{encoding}' ({width}x{height}); lcfusion reads "
            f"{', '.join(SUPPORTED_ENCODINGS)} (depth images such as 16UC1 are not colour)"
        )
    if height <= 0 or width <= 0:
        raise ImageError(f"image has no pixels: {width}x{height} ({encoding})")
    data = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
    if step < width * channels or data.size < step * height:
        raise ImageError(
            f"{encoding} image {width}x{height} needs step >= {width * channels} and "
            f"{step * height} bytes, got step {step} and {data.size} bytes"
        )
    rows = data[: step * height].reshape(height, step)[:, : width * channels]
    pixels = rows.reshape(height, width, channels) if channels > 1 else rows.reshape(height, width)
    if encoding in BAYER_CODES:
        out = cv2.cvtColor(np.ascontiguousarray(pixels), BAYER_CODES[encoding])
    elif encoding in ("mono8", "8UC1"):
        out = cv2.cvtColor(np.ascontiguousarray(pixels), cv2.COLOR_GRAY2RGB)
    elif encoding in ("bgr8", "8UC3"):
        out = cv2.cvtColor(np.ascontiguousarray(pixels), cv2.COLOR_BGR2RGB)
    elif encoding == "bgra8":
        out = cv2.cvtColor(np.ascontiguousarray(pixels), cv2.COLOR_BGRA2RGB)
    elif encoding == "rgba8":
        out = np.ascontiguousarray(pixels[:, :, :3])
    else:
        out = np.ascontiguousarray(pixels)
    result: UInt8Image = np.asarray(out, dtype=np.uint8)
    return result


def compressed_image_from_msg(msg: Any) -> UInt8Image:
    """``sensor_msgs/CompressedImage`` (jpeg or png) → RGB uint8 (H, W, 3).

    Raises :class:`~lcfusion.errors.ImageError` when the payload does not decode or the format
    is a depth format (``compressedDepth``).
    """
    fmt = str(msg.format)
    if "compresseddepth" in fmt.lower().replace(" ", ""):
        raise ImageError(f"compressed depth images are not colour images (format '{fmt}')")
    data = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
    decoded = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if decoded is None:
        raise ImageError(
            f"compressed image (format '{fmt}', {data.size} bytes) could not be decoded"
        )
    result: UInt8Image = np.asarray(cv2.cvtColor(decoded, cv2.COLOR_BGR2RGB), dtype=np.uint8)
    return result


def camera_model_from_msg(msg: Any) -> CameraModel:
    """``sensor_msgs/CameraInfo`` → :class:`~lcfusion.core.types.CameraModel` (pixels).

    Uses K and D (not the rectified P). Raises :class:`~lcfusion.errors.CameraModelError` for
    an uncalibrated (all-zero K) message or an unknown distortion model.
    """
    k = np.asarray(_field(msg, "K", "k"), dtype=np.float64).reshape(3, 3)
    if not np.any(k):
        raise CameraModelError(
            f"camera_info of frame '{msg.header.frame_id}' is uncalibrated (K is all zeros)"
        )
    d = np.asarray(_field(msg, "D", "d"), dtype=np.float64).reshape(-1)
    name = str(msg.distortion_model) or DistortionModel.PLUMB_BOB.value
    try:
        model = DistortionModel(name)
    except ValueError as err:
        known = [m.value for m in DistortionModel]
        raise CameraModelError(
            f"unknown distortion_model '{name}', expected one of {known}"
        ) from err
    if not np.any(d) and model is not DistortionModel.EQUIDISTANT:
        d = np.zeros(0)
    return CameraModel(
        K=k,
        distortion=d,
        width_px=int(msg.width),
        height_px=int(msg.height),
        frame_id=normalise_frame(msg.header.frame_id),
        distortion_model=model,
    )


def _yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def pose_from_odometry(msg: Any) -> Pose2D:
    """``nav_msgs/Odometry`` → :class:`~lcfusion.core.types.Pose2D` (x, y in metres, yaw)."""
    pose = msg.pose.pose
    q = pose.orientation
    return Pose2D(
        float(pose.position.x),
        float(pose.position.y),
        _yaw_from_quaternion(float(q.x), float(q.y), float(q.z), float(q.w)),
    )


@dataclass(frozen=True)
class StampedTransform:
    """One TF edge: ``child_to_parent`` maps child-frame points into the parent frame."""

    parent: str
    child: str
    child_to_parent: Transform3D
    stamp_s: float


def transforms_from_tf_msg(msg: Any) -> list[StampedTransform]:
    """``tf2_msgs/TFMessage`` (or ``tf/tfMessage``) → its edges, frame names normalised.

    Raises :class:`~lcfusion.errors.TransformError` for a non-unit quaternion.
    """
    edges: list[StampedTransform] = []
    for item in msg.transforms:
        parent = normalise_frame(item.header.frame_id)
        child = normalise_frame(item.child_frame_id)
        t, r = item.transform.translation, item.transform.rotation
        transform = Transform3D.from_quaternion(
            (float(r.x), float(r.y), float(r.z), float(r.w)),
            (float(t.x), float(t.y), float(t.z)),
            source=child,
            target=parent,
        )
        edges.append(StampedTransform(parent, child, transform, stamp_of(item)))
    return edges
