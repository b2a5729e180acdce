"""The one ROS message layer (ROS 1 and 2): messages ↔ core types, live and in bags.

One concern, both directions, so the module is longer than most: every conversion between a
ROS message and a core type lives here, with one set of names and one set of checks, used by
the live node (:mod:`lcfusion.adapters.ros`) and by the bag adapter
(:mod:`lcfusion.adapters.rosbag`).

**Messages in** (``*_from_msg``) accept both kinds of message object lcfusion meets:

* rospy's (live ROS 1): ``header.stamp.secs/nsecs``, ``K``/``D``, ``uint8[]`` data as
  ``bytes``, arrays as tuples or lists;
* rosbags' (deserialised bags): ``header.stamp.sec/nanosec``, ``K``/``D`` in ROS 1 bags and
  ``k``/``d`` in ROS 2 definitions, arrays as numpy arrays.

Rules, the same on both paths: frame names are normalised (no leading ``/``,
:func:`~lcfusion.core.tf_tree.normalise_frame`); image encodings match case-insensitively; a
scan's ``angle_max`` must agree with ``angle_min + (n − 1)·angle_increment`` to within 1.5
beams; an all-zero ``K`` (an uncalibrated ``camera_info``) is rejected; an all-zero ``D`` means
no distortion (except for ``equidistant``, which always has four coefficients);
``compressedDepth`` payloads are rejected; an image's ``step`` and data length must cover its
size. Every failure is a typed :mod:`lcfusion.errors` exception naming the field and values.

**Messages out** (``*_to_msg``) are built once against :class:`MessageTypes`, a small factory
with one implementation over rospy's message classes
(:class:`~lcfusion.adapters.ros.environment.RospyTypes`) and one over a rosbags typestore
(:class:`~lcfusion.adapters.rosbag.typestore.TypestoreTypes`): rosbags needs numpy arrays and
every field, rospy lists or bytes; the factory hides that, the conversions do not repeat it.
The conversions build ROS 1 field names; ``TypestoreTypes(store, ros2=True)`` renames them to
ROS 2's (no ``header.seq``; CameraInfo's ``k``/``d``/``r``/``p``) for rosbag2 bags.

Frames: scans in the laser frame (REP 103), images RGB (H×W×3 uint8), odometry the planar pose
(x, y, yaw) of the child frame in the odometry frame, TF edges ``child → parent``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lcfusion.adapters.formats.image import encode_image_rgb
from lcfusion.adapters.formats.image_header import (
    HEADER_BYTES,
    check_pixel_limit,
    encoded_image_size,
)
from lcfusion.core.tf_tree import normalise_frame
from lcfusion.core.tracking import Track
from lcfusion.core.types import (
    CameraModel,
    Detection,
    DistortionModel,
    FloatArray,
    LaserScan,
    Pose2D,
    Transform3D,
    Twist,
    UInt8Image,
)
from lcfusion.errors import CameraModelError, EvaluationError, ImageError, RosError, ScanError

__all__ = [
    "SUPPORTED_ENCODINGS",
    "MessageTypes",
    "PositionLabels",
    "RosMessage",
    "StampedTransform",
    "camera_from_msg",
    "camera_to_msg",
    "compressed_image_from_msg",
    "compressed_image_size",
    "compressed_image_to_msg",
    "detections_to_markers",
    "image_from_msg",
    "image_to_msg",
    "odometry_from_msg",
    "odometry_to_msg",
    "positions_from_msg",
    "scan_from_msg",
    "scan_to_msg",
    "stamp_of",
    "tf_to_msg",
    "transform_from_msg",
    "transform_to_msg",
    "transforms_from_msg",
    "twist_to_msg",
]

#: A ROS message object (rospy's or rosbags'); neither library ships type hints for them.
RosMessage = Any

#: ROS Bayer encodings → the OpenCV demosaicing code (RGB out). OpenCV names a pattern by the
#: second row's second and third pixels, so ROS "rggb" is OpenCV "BG" (as cv_bridge maps them).
_BAYER_TO_RGB: dict[str, str] = {
    "bayer_rggb8": "COLOR_BayerBG2RGB",
    "bayer_bggr8": "COLOR_BayerRG2RGB",
    "bayer_gbrg8": "COLOR_BayerGR2RGB",
    "bayer_grbg8": "COLOR_BayerGB2RGB",
}
#: (row, column) of R, then of B, in the 2×2 tile of each Bayer pattern (for writing mosaics).
_BAYER_RED_BLUE: dict[str, tuple[tuple[int, int], tuple[int, int]]] = {
    "bayer_rggb8": ((0, 0), (1, 1)),
    "bayer_bggr8": ((1, 1), (0, 0)),
    "bayer_gbrg8": ((1, 0), (0, 1)),
    "bayer_grbg8": ((0, 1), (1, 0)),
}
_BAYER_ENCODINGS = tuple(_BAYER_TO_RGB)
#: Every ``sensor_msgs/Image`` encoding :func:`image_from_msg` converts, as ROS spells them
#: (matched case-insensitively; 8UC1/8UC3 are read as mono8/bgr8, as cv_bridge does).
SUPPORTED_ENCODINGS: tuple[str, ...] = (
    "rgb8",
    "bgr8",
    "rgba8",
    "bgra8",
    "mono8",
    "8UC1",
    "8UC3",
    *_BAYER_ENCODINGS,
)
_CHANNELS: dict[str, int] = {
    "rgb8": 3,
    "bgr8": 3,
    "rgba8": 4,
    "bgra8": 4,
    "mono8": 1,
    "8uc1": 1,
    "8uc3": 3,
    **dict.fromkeys(_BAYER_ENCODINGS, 1),
}
_BGR_ORDER = frozenset({"bgr8", "bgra8", "8uc3"})
#: Encodings :func:`image_to_msg` converts from an RGB (H, W, 3) array.
_FROM_RGB = frozenset({"rgb8", "bgr8", *_BAYER_ENCODINGS})
#: A scan's header angle_max may differ from the beams' last bearing by this many increments.
_ANGLE_MAX_TOLERANCE_BEAMS = 1.5

# visualization_msgs/Marker constants (from the message definition).
_MARKER_ARROW = 0
_MARKER_CYLINDER = 3
_MARKER_TEXT = 9
_MARKER_ADD = 0
#: Tracks are drawn in orange, detections in green.
_TRACK_COLOUR = (1.0, 0.55, 0.0, 0.9)
_MARKER_DELETEALL = 3


class MessageTypes(Protocol):
    """Builds the ROS 1 message objects of one library (rospy live, a rosbags typestore for bags).

    The conversions below pass every field, so the rosbags implementation (whose classes have
    no defaults) and the rospy one build the same message.
    """

    def new(self, msgtype: str, /, **fields: Any) -> RosMessage:
        """A message of ``msgtype`` (ROS 1 spelling, ``sensor_msgs/LaserScan``) with ``fields``."""
        ...

    def time(self, sec: int, nanosec: int) -> RosMessage:
        """A ROS time (``header.stamp``) of ``sec`` seconds and ``nanosec`` nanoseconds."""
        ...

    def duration(self, sec: int, nanosec: int) -> RosMessage:
        """A ROS duration of ``sec`` seconds and ``nanosec`` nanoseconds."""
        ...

    def array(self, values: ArrayLike, dtype: type[np.generic]) -> object:
        """The value of an array field of element type ``dtype`` (``uint8[]``, ``float32[]`` …)."""
        ...


# --- messages -> core types -------------------------------------------------------------------


def _field(msg: RosMessage, *names: str) -> Any:
    """The first of ``names`` that ``msg`` has (ROS 1 and ROS 2, rospy and rosbags spellings)."""
    for name in names:
        if hasattr(msg, name):
            return getattr(msg, name)
    raise AttributeError(f"message {type(msg).__name__} has none of the fields {names}")


def _octets(data: object) -> NDArray[np.uint8]:
    """A ``uint8[]`` field as a flat array: rospy gives ``bytes``, rosbags a numpy array."""
    if isinstance(data, bytes | bytearray | memoryview):
        return np.frombuffer(data, dtype=np.uint8)
    return np.asarray(data, dtype=np.uint8).reshape(-1)


def stamp_of(msg: RosMessage) -> float:
    """The ``header.stamp`` of a stamped message, seconds."""
    stamp = msg.header.stamp
    return float(_field(stamp, "sec", "secs")) + 1e-9 * float(_field(stamp, "nanosec", "nsecs"))


def scan_from_msg(msg: RosMessage) -> LaserScan:
    """``sensor_msgs/LaserScan`` → :class:`LaserScan` (laser frame, metres, radians).

    Raises:
        ScanError: ``angle_max`` disagrees with the beams, or the scan is malformed (no
            ranges, zero increment, bad limits).
    """
    ranges = np.asarray(msg.ranges, dtype=np.float64).reshape(-1)
    intensities = np.asarray(msg.intensities, dtype=np.float64).reshape(-1)
    angle_min, increment, angle_max = (
        float(msg.angle_min),
        float(msg.angle_increment),
        float(msg.angle_max),
    )
    # angle_max is informative only; a mismatch by more than a beam is a broken driver worth
    # reporting rather than silently mis-placing every beam.
    last = angle_min + (ranges.size - 1) * increment
    if ranges.size and abs(last - angle_max) > _ANGLE_MAX_TOLERANCE_BEAMS * abs(increment) + 1e-6:
        raise ScanError(
            f"LaserScan angle_max {angle_max:.6f} rad disagrees with angle_min "
            f"{angle_min:.6f} + ({ranges.size} - 1) x angle_increment {increment:.6f} "
            f"= {last:.6f} rad"
        )
    return LaserScan(
        stamp_s=stamp_of(msg),
        frame_id=normalise_frame(str(msg.header.frame_id)),
        angle_min_rad=angle_min,
        angle_increment_rad=increment,
        range_min_m=float(msg.range_min),
        range_max_m=float(msg.range_max),
        ranges_m=ranges,
        intensities=intensities if intensities.size else None,
    )


def image_from_msg(msg: RosMessage) -> UInt8Image:
    """``sensor_msgs/Image`` → RGB uint8 (H, W, 3), without cv_bridge.

    Converts :data:`SUPPORTED_ENCODINGS` (any letter case); Bayer mosaics are demosaiced with
    OpenCV. Row padding (``step`` > width · channels) is honoured.

    Raises:
        ImageError: another encoding (16UC1 depth, 32FC1 …), no pixels, or a ``step`` or data
            buffer too small for the size.
    """
    encoding = str(msg.encoding)
    key = encoding.lower()
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    channels = _CHANNELS.get(key)
    if channels is None:
        raise ImageError(
            f"unsupported image encoding '{encoding}' ({width}x{height}); lcfusion reads "
            f"{', '.join(SUPPORTED_ENCODINGS)} (depth images such as 16UC1 are not colour)"
        )
    if height <= 0 or width <= 0:
        raise ImageError(f"image has no pixels: {width}x{height} ({encoding})")
    data = _octets(msg.data)
    if step < width * channels or data.size < step * height:
        raise ImageError(
            f"{encoding} image {width}x{height} needs step >= {width * channels} and "
            f"{step * height} bytes, got step {step} and {data.size} bytes"
        )
    import cv2

    rows = data[: step * height].reshape(height, step)[:, : width * channels]
    pixels = np.ascontiguousarray(rows).reshape(height, width, channels)
    # OpenCV's conversions, not numpy's reversed views: a view copied into a contiguous array
    # costs ≈ 10× more on the bag runner's hot path, for the same pixels.
    if key in _BAYER_TO_RGB:
        rgb: UInt8Image = np.asarray(
            cv2.cvtColor(pixels[:, :, 0], getattr(cv2, _BAYER_TO_RGB[key])), dtype=np.uint8
        )
    elif channels == 1:
        rgb = np.asarray(cv2.cvtColor(pixels[:, :, 0], cv2.COLOR_GRAY2RGB), dtype=np.uint8)
    elif key in _BGR_ORDER:
        code = cv2.COLOR_BGR2RGB if channels == 3 else cv2.COLOR_BGRA2RGB
        rgb = np.asarray(cv2.cvtColor(pixels, code), dtype=np.uint8)
    elif channels == 4:
        rgb = np.asarray(cv2.cvtColor(pixels, cv2.COLOR_RGBA2RGB), dtype=np.uint8)
    else:
        rgb = pixels
    return rgb


def compressed_image_size(msg: RosMessage) -> tuple[int, int] | None:
    """``(width, height)`` of a ``sensor_msgs/CompressedImage`` from its payload's header
    (nothing decoded), or ``None`` when the header does not say."""
    return encoded_image_size(bytes(_octets(msg.data)[:HEADER_BYTES]))


def compressed_image_from_msg(msg: RosMessage) -> UInt8Image:
    """``sensor_msgs/CompressedImage`` (JPEG or PNG) → RGB uint8 (H, W, 3).

    Raises:
        ImageError: a depth payload (``compressedDepth``), one whose header claims more
            than :data:`~lcfusion.adapters.formats.image_header.MAX_IMAGE_PIXELS` pixels,
            or one that does not decode.
    """
    import cv2

    fmt = str(msg.format)
    if "compresseddepth" in fmt.lower().replace(" ", ""):
        raise ImageError(f"compressed depth images are not colour images (format '{fmt}')")
    data = _octets(msg.data)
    source = f"compressed image (format '{fmt}', {data.size} bytes) stamped {stamp_of(msg):.6f} s"
    check_pixel_limit(bytes(data[:HEADER_BYTES]), source)
    try:
        bgr = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    except cv2.error as err:
        raise ImageError(f"{source} could not be decoded: {err.msg.strip()}") from err
    if bgr is None:
        raise ImageError(f"{source} could not be decoded")
    return np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)


def camera_from_msg(msg: RosMessage) -> CameraModel:
    """``sensor_msgs/CameraInfo`` → :class:`CameraModel` (K and D; not the rectified P).

    Raises:
        CameraModelError: K without 9 values, an uncalibrated (all-zero) K, an unknown
            distortion model, or K/D that a camera model rejects.
    """
    frame = normalise_frame(str(msg.header.frame_id))
    k = np.asarray(_field(msg, "K", "k"), dtype=np.float64).reshape(-1)
    if k.size != 9:
        raise CameraModelError(f"camera_info of frame '{frame}' has {k.size} K values, not 9")
    if not np.any(k):
        raise CameraModelError(f"camera_info of frame '{frame}' is uncalibrated (K is all zeros)")
    name = str(msg.distortion_model) or DistortionModel.PLUMB_BOB.value
    try:
        model = DistortionModel(name)
    except ValueError as err:
        known = [m.value for m in DistortionModel]
        raise CameraModelError(
            f"camera_info of frame '{frame}' has unknown distortion_model '{name}', "
            f"expected one of {known}"
        ) from err
    d = np.asarray(_field(msg, "D", "d"), dtype=np.float64).reshape(-1)
    if not np.any(d) and model is not DistortionModel.EQUIDISTANT:
        d = np.zeros(0)
    return CameraModel(
        K=k.reshape(3, 3),
        distortion=d,
        width_px=int(msg.width),
        height_px=int(msg.height),
        frame_id=frame,
        distortion_model=model,
    )


def _yaw_from_quaternion(q: RosMessage) -> float:
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def odometry_from_msg(msg: RosMessage) -> tuple[Pose2D, Twist]:
    """``nav_msgs/Odometry`` → planar pose (x, y in m, yaw in rad; odometry frame) and twist."""
    pose = msg.pose.pose
    twist = msg.twist.twist
    return (
        Pose2D(
            float(pose.position.x), float(pose.position.y), _yaw_from_quaternion(pose.orientation)
        ),
        Twist(float(twist.linear.x), float(twist.angular.z)),
    )


@dataclass(frozen=True)
class StampedTransform:
    """One TF edge: ``child_to_parent`` maps child-frame points into the parent frame."""

    parent: str
    child: str
    child_to_parent: Transform3D
    stamp_s: float


def transform_from_msg(msg: RosMessage) -> StampedTransform:
    """``geometry_msgs/TransformStamped`` → its edge, frame names normalised.

    Raises:
        TransformError: a non-unit quaternion or non-finite values.
    """
    parent = normalise_frame(str(msg.header.frame_id))
    child = normalise_frame(str(msg.child_frame_id))
    t, r = msg.transform.translation, msg.transform.rotation
    transform = Transform3D.from_quaternion(
        (float(r.x), float(r.y), float(r.z), float(r.w)),
        (float(t.x), float(t.y), float(t.z)),
        source=child,
        target=parent,
    )
    return StampedTransform(parent, child, transform, stamp_of(msg))


def transforms_from_msg(msg: RosMessage) -> list[StampedTransform]:
    """``tf2_msgs/TFMessage`` (or ``tf/tfMessage``) → its edges, frame names normalised.

    Raises:
        TransformError: a non-unit quaternion or non-finite values.
    """
    return [transform_from_msg(item) for item in msg.transforms]


# --- core types -> messages -------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PositionLabels:
    """The labelled positions of one label message.

    Attributes:
        frame_id: the header's frame, normalised (no leading ``/``).
        positions_m: (M, 2) read-only (x, y) of each pose in ``frame_id``, metres; M may be 0.
    """

    frame_id: str
    positions_m: FloatArray


def positions_from_msg(msg: RosMessage) -> PositionLabels:
    """``geometry_msgs/PoseArray`` → the (x, y) of its poses (metres) and its header's frame.

    Raises:
        EvaluationError: a pose whose x or y is not finite.
    """
    frame = normalise_frame(str(msg.header.frame_id))
    positions = np.array(
        [(float(p.position.x), float(p.position.y)) for p in msg.poses], dtype=np.float64
    ).reshape(-1, 2)
    bad = ~np.all(np.isfinite(positions), axis=1)
    if bad.any():
        index = int(np.flatnonzero(bad)[0])
        raise EvaluationError(
            f"PoseArray in frame '{frame}' has a non-finite position at pose {index}: "
            f"(x, y) = {tuple(positions[index].tolist())}"
        )
    positions.setflags(write=False)
    return PositionLabels(frame, positions)


def _seconds(value_s: float) -> tuple[int, int]:
    """``value_s`` as ROS (seconds, nanoseconds), rounded to the nearest nanosecond."""
    if not math.isfinite(value_s) or value_s < 0.0:
        raise RosError(f"ROS stamps must be finite and >= 0 s, got {value_s}")
    sec = math.floor(value_s)
    return int(sec), int(min(round((value_s - sec) * 1e9), 999_999_999))


def _header(types: MessageTypes, stamp_s: float, frame_id: str, seq: int) -> RosMessage:
    return types.new(
        "std_msgs/Header", seq=seq, stamp=types.time(*_seconds(stamp_s)), frame_id=frame_id
    )


def _vector(types: MessageTypes, x: float, y: float, z: float) -> RosMessage:
    return types.new("geometry_msgs/Vector3", x=float(x), y=float(y), z=float(z))


def scan_to_msg(scan: LaserScan, types: MessageTypes, seq: int = 0) -> RosMessage:
    """A ``sensor_msgs/LaserScan`` of ``scan`` (float32 ranges; inverse of :func:`scan_from_msg`).

    ``seq`` is the header's sequence number (bags count per topic; rospy's publisher sets its
    own), here and in every ``*_to_msg`` below.

    Raises:
        RosError: a stamp ROS time cannot hold (negative or not finite).
    """
    intensities = np.zeros(0) if scan.intensities is None else scan.intensities
    return types.new(
        "sensor_msgs/LaserScan",
        header=_header(types, scan.stamp_s, scan.frame_id, seq),
        angle_min=float(scan.angle_min_rad),
        angle_max=float(scan.angle_max_rad),
        angle_increment=float(scan.angle_increment_rad),
        time_increment=0.0,
        scan_time=0.0,
        range_min=float(scan.range_min_m),
        range_max=float(scan.range_max_m),
        ranges=types.array(scan.ranges_m, np.float32),
        intensities=types.array(intensities, np.float32),
    )


def _mosaic(rgb: NDArray[np.uint8], encoding: str) -> NDArray[np.uint8]:
    """Sample an RGB image into the single-channel Bayer mosaic of ``encoding``."""
    (rr, rc), (br, bc) = _BAYER_RED_BLUE[encoding]
    out = rgb[:, :, 1].copy()
    out[rr::2, rc::2] = rgb[rr::2, rc::2, 0]
    out[br::2, bc::2] = rgb[br::2, bc::2, 2]
    return out


def image_to_msg(
    image: NDArray[np.uint8] | NDArray[np.uint16],
    stamp_s: float,
    frame_id: str,
    types: MessageTypes,
    encoding: str = "rgb8",
    seq: int = 0,
) -> RosMessage:
    """A ``sensor_msgs/Image`` of ``image`` in ``encoding`` (unpadded rows).

    ``image`` is RGB (H, W, 3) uint8 for ``rgb8``, ``bgr8`` and the Bayer encodings (converted
    to the encoding, Bayer by sampling the mosaic), and is written as it is, with its own
    dtype, for any other encoding (e.g. (H, W) uint8 for ``mono8``, uint16 for ``16UC1``).

    Raises:
        ImageError: an RGB encoding with another array, or an empty array.
        RosError: a stamp ROS time cannot hold.
    """
    array: NDArray[Any] = np.asarray(image)
    key = encoding.lower()
    if key in _FROM_RGB and (array.dtype != np.uint8 or array.ndim != 3 or array.shape[2] != 3):
        raise ImageError(
            f"{encoding} needs an RGB uint8 (H, W, 3) image, got {array.dtype} {array.shape}"
        )
    if array.ndim < 2 or array.size == 0:
        raise ImageError(f"an image needs H x W pixels, got shape {array.shape}")
    if key == "bgr8":
        import cv2

        array = cv2.cvtColor(array, cv2.COLOR_RGB2BGR)
    elif key in _BAYER_RED_BLUE:
        array = _mosaic(array, key)
    height, width = array.shape[:2]
    data = np.ascontiguousarray(array).view(np.uint8).reshape(-1)
    return types.new(
        "sensor_msgs/Image",
        header=_header(types, stamp_s, frame_id, seq),
        height=int(height),
        width=int(width),
        encoding=encoding,
        is_bigendian=0,
        step=int(data.size // height),
        data=types.array(data, np.uint8),
    )


def compressed_image_to_msg(
    image: NDArray[np.uint8] | bytes,
    stamp_s: float,
    frame_id: str,
    types: MessageTypes,
    fmt: str = "jpeg",
    seq: int = 0,
) -> RosMessage:
    """A ``sensor_msgs/CompressedImage``: an RGB (H, W, 3) array encoded as ``fmt`` (``jpeg``
    or ``png``), or ``bytes`` sent unchanged (to write corrupt payloads in tests).

    Raises:
        ImageError: ``fmt`` is neither ``jpeg`` nor ``png``, or OpenCV cannot encode the array.
        RosError: a stamp ROS time cannot hold.
    """
    if isinstance(image, bytes):
        data = np.frombuffer(image, dtype=np.uint8)
    elif fmt in ("jpeg", "png"):
        data = np.frombuffer(encode_image_rgb(image, "jpeg" if fmt == "jpeg" else "png"), np.uint8)
    else:
        raise ImageError(f"a CompressedImage is written as jpeg or png, not {fmt!r}")
    return types.new(
        "sensor_msgs/CompressedImage",
        header=_header(types, stamp_s, frame_id, seq),
        format=fmt,
        data=types.array(data, np.uint8),
    )


def camera_to_msg(
    camera: CameraModel, stamp_s: float, types: MessageTypes, seq: int = 0
) -> RosMessage:
    """A ``sensor_msgs/CameraInfo`` of ``camera`` in ``camera.frame_id`` (R = I, P = [K | 0]).

    Raises:
        RosError: a stamp ROS time cannot hold.
    """
    projection = np.zeros((3, 4))
    projection[:, :3] = camera.K
    roi = types.new(
        "sensor_msgs/RegionOfInterest", x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    return types.new(
        "sensor_msgs/CameraInfo",
        header=_header(types, stamp_s, camera.frame_id, seq),
        height=camera.height_px,
        width=camera.width_px,
        distortion_model=camera.distortion_model.value,
        D=types.array(camera.distortion, np.float64),
        K=types.array(camera.K.reshape(-1), np.float64),
        R=types.array(np.eye(3).reshape(-1), np.float64),
        P=types.array(projection.reshape(-1), np.float64),
        binning_x=0,
        binning_y=0,
        roi=roi,
    )


def _quaternion(types: MessageTypes, xyzw: Sequence[float] | NDArray[np.float64]) -> RosMessage:
    x, y, z, w = (float(v) for v in xyzw)
    return types.new("geometry_msgs/Quaternion", x=x, y=y, z=z, w=w)


def odometry_to_msg(
    pose: Pose2D,
    twist: Twist,
    stamp_s: float,
    types: MessageTypes,
    frame_id: str = "odom",
    child_frame_id: str = "base_link",
    seq: int = 0,
) -> RosMessage:
    """A ``nav_msgs/Odometry`` of a planar pose (metres, radians) and body twist (zero
    covariances).

    Raises:
        RosError: a stamp ROS time cannot hold.
    """
    half = pose.theta_rad / 2.0
    pose_msg = types.new(
        "geometry_msgs/Pose",
        position=types.new("geometry_msgs/Point", x=pose.x_m, y=pose.y_m, z=0.0),
        orientation=_quaternion(types, (0.0, 0.0, math.sin(half), math.cos(half))),
    )
    return types.new(
        "nav_msgs/Odometry",
        header=_header(types, stamp_s, frame_id, seq),
        child_frame_id=child_frame_id,
        pose=types.new(
            "geometry_msgs/PoseWithCovariance",
            pose=pose_msg,
            covariance=types.array(np.zeros(36), np.float64),
        ),
        twist=types.new(
            "geometry_msgs/TwistWithCovariance",
            twist=twist_to_msg(twist, types),
            covariance=types.array(np.zeros(36), np.float64),
        ),
    )


def twist_to_msg(command: Twist, types: MessageTypes) -> RosMessage:
    """A ``geometry_msgs/Twist``: linear.x in m/s, angular.z in rad/s, everything else zero."""
    return types.new(
        "geometry_msgs/Twist",
        linear=_vector(types, command.linear_mps, 0.0, 0.0),
        angular=_vector(types, 0.0, 0.0, command.angular_radps),
    )


def transform_to_msg(
    child_to_parent: Transform3D, stamp_s: float, types: MessageTypes, seq: int = 0
) -> RosMessage:
    """A ``geometry_msgs/TransformStamped`` of one TF edge: parent = ``child_to_parent.target``,
    child = ``child_to_parent.source`` (the transform maps child points into the parent).

    Raises:
        RosError: a stamp ROS time cannot hold.
    """
    t = child_to_parent.translation_m
    transform = types.new(
        "geometry_msgs/Transform",
        translation=_vector(types, t[0], t[1], t[2]),
        rotation=_quaternion(types, child_to_parent.as_quaternion()),
    )
    return types.new(
        "geometry_msgs/TransformStamped",
        header=_header(types, stamp_s, child_to_parent.target, seq),
        child_frame_id=child_to_parent.source,
        transform=transform,
    )


def tf_to_msg(transforms: Sequence[RosMessage], types: MessageTypes) -> RosMessage:
    """A ``tf2_msgs/TFMessage`` of ``TransformStamped`` messages (:func:`transform_to_msg`)."""
    return types.new("tf2_msgs/TFMessage", transforms=list(transforms))


def _marker(
    types: MessageTypes,
    header: RosMessage,
    action: int,
    marker_id: int = 0,
    kind: int = 0,
    position: tuple[float, float, float] = (0.0, 0.0, 0.0),
    scale: tuple[float, float, float] = (0.0, 0.0, 0.0),
    lifetime_s: float = 0.0,
    text: str = "",
    yaw_rad: float = 0.0,
    colour: tuple[float, float, float, float] = (0.1, 0.8, 0.2, 0.8),
) -> RosMessage:
    if action != _MARKER_ADD:
        colour = (0.0, 0.0, 0.0, 0.0)
    half = 0.5 * yaw_rad
    return types.new(
        "visualization_msgs/Marker",
        header=header,
        ns="lcfusion" if action == _MARKER_ADD else "",
        id=marker_id,
        type=kind,
        action=action,
        pose=types.new(
            "geometry_msgs/Pose",
            position=types.new("geometry_msgs/Point", x=position[0], y=position[1], z=position[2]),
            orientation=_quaternion(types, (0.0, 0.0, math.sin(half), math.cos(half))),
        ),
        scale=_vector(types, *scale),
        color=types.new("std_msgs/ColorRGBA", r=colour[0], g=colour[1], b=colour[2], a=colour[3]),
        lifetime=types.duration(*_seconds(lifetime_s)),
        frame_locked=False,
        points=[],
        colors=[],
        text=text,
        mesh_resource="",
        mesh_use_embedded_materials=False,
    )


def detections_to_markers(
    detections: Sequence[Detection],
    stamp_s: float,
    frame_id: str,
    types: MessageTypes,
    lifetime_s: float = 0.5,
    tracks: Sequence[Track] = (),
) -> RosMessage:
    """A ``visualization_msgs/MarkerArray`` for RViz: a cylinder and a label per detection,
    and a label and a velocity arrow per track.

    Each detection is drawn at ``distance_m`` along ``bearing_rad`` in ``frame_id`` (the laser
    frame), labelled ``"<label> <score> <distance> m"``. Each track is drawn in its own frame
    (``odom``, or the laser's) at its position: its text ``"#<id> <label> <confidence>"``
    above it, and an arrow from it along its velocity, one metre per m/s (none at rest). The
    first marker deletes the previous frame's markers.

    Raises:
        RosError: a stamp ROS time cannot hold.
    """
    header = _header(types, stamp_s, frame_id, 0)
    markers = [_marker(types, header, _MARKER_DELETEALL)]
    for index, detection in enumerate(detections):
        distance, bearing = float(detection.distance_m), float(detection.bearing_rad)
        x, y = distance * math.cos(bearing), distance * math.sin(bearing)
        label = f"{detection.label} {float(detection.score):.2f} {distance:.2f} m"
        markers += [
            _marker(
                types,
                header,
                _MARKER_ADD,
                2 * index,
                _MARKER_CYLINDER,
                (x, y, 0.0),
                (0.2, 0.2, 0.4),
                lifetime_s,
            ),
            _marker(
                types,
                header,
                _MARKER_ADD,
                2 * index + 1,
                _MARKER_TEXT,
                (x, y, 0.5),
                (0.0, 0.0, 0.15),
                lifetime_s,
                label,
            ),
        ]
    first_id = 2 * len(detections)
    for index, track in enumerate(tracks):
        track_header = _header(types, stamp_s, track.frame, 0)
        x, y = (float(v) for v in track.position_m)
        vx, vy = (float(v) for v in track.velocity_mps)
        text = f"#{track.id} {track.label or '?'} {track.label_confidence:.2f}"
        markers.append(
            _marker(
                types,
                track_header,
                _MARKER_ADD,
                first_id + 2 * index,
                _MARKER_TEXT,
                (x, y, 0.8),
                (0.0, 0.0, 0.15),
                lifetime_s,
                text,
                colour=_TRACK_COLOUR,
            )
        )
        speed = math.hypot(vx, vy)
        if speed > 0.0:
            markers.append(
                _marker(
                    types,
                    track_header,
                    _MARKER_ADD,
                    first_id + 2 * index + 1,
                    _MARKER_ARROW,
                    (x, y, 0.2),
                    (speed, 0.05, 0.05),
                    lifetime_s,
                    yaw_rad=math.atan2(vy, vx),
                    colour=_TRACK_COLOUR,
                )
            )
    return types.new("visualization_msgs/MarkerArray", markers=markers)
