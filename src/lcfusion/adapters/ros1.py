"""Live ROS 1: sensor topics in, detections and velocity commands out, through rospy.

This is the only module of lcfusion that imports ``rospy`` (and the ROS message packages,
``tf2_ros``); it does so lazily, inside the functions and classes that need them, so that
``import lcfusion.adapters.ros1`` works on a machine without ROS.

**Install path.** ROS 1 comes from Debian's own packages (``scripts/install-ros.sh``), built
for Debian's system ``python3``. rospy and the message packages are pure Python, so
:func:`import_rospy` makes them importable from the project's virtual environment by appending
Debian's ``dist-packages`` directory (``/usr/lib/python3/dist-packages``, or
``$LCFUSION_ROS_DIST_PACKAGES``) to the *end* of ``sys.path``: the venv's own numpy, PyYAML …
keep precedence. Images are converted with numpy (and OpenCV for compressed and Bayer images),
never ``cv_bridge``, which Debian builds against numpy 1.

**Ports.** :class:`RosSensorSource` (``SensorSource``), :class:`RosRobotBase` (``RobotBase``),
:class:`RosClock` (``Clock``) and :class:`RosDetectionSink` (``DetectionSink``) let the
application's detection and mission loops run unchanged on a live robot. Scans and images are
paired with the core :class:`~lcfusion.core.sync.StreamSynchronizer`, exactly as bag
processing pairs them (not ``message_filters``).

Frames: scans stay in the laser frame (REP 103), images are delivered RGB (H×W×3 uint8),
odometry is the planar pose (x, y, yaw) of the odometry message's child frame in its parent
frame.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import sys
import threading
import time
import warnings
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lcfusion.core.sync import Pair, StreamSynchronizer, SyncConfig, SyncReport
from lcfusion.core.types import (
    CameraModel,
    DistortionModel,
    Extrinsic,
    LaserScan,
    Pose2D,
    ProjectionConvention,
    SensorFrame,
    Transform3D,
    Twist,
    UInt8Image,
)
from lcfusion.errors import CameraModelError, ImageError, RosError, ScanError

__all__ = [
    "DEBIAN_DIST_PACKAGES",
    "INSTALL_HINT",
    "RosClock",
    "RosDetectionSink",
    "RosMessage",
    "RosRobotBase",
    "RosSensorSource",
    "RosSettings",
    "RosTopics",
    "camera_from_msg",
    "camera_to_msg",
    "compressed_image_from_msg",
    "detections_to_markers",
    "image_from_msg",
    "image_to_msg",
    "import_rospy",
    "init_node",
    "lookup_extrinsic",
    "odometry_from_msg",
    "odometry_to_msg",
    "read_private_params",
    "resolve_extrinsic",
    "ros_available",
    "scan_from_msg",
    "scan_to_msg",
    "stamp_of",
    "twist_to_msg",
]

#: Where Debian installs ROS 1's Python packages for its system ``python3``.
DEBIAN_DIST_PACKAGES = Path("/usr/lib/python3/dist-packages")
#: The one-line fix printed whenever ROS 1 is missing.
INSTALL_HINT = "install ROS 1 with scripts/install-ros.sh"

#: A rospy message instance (``sensor_msgs.msg.LaserScan`` …); rospy ships no type hints.
RosMessage = Any


def _dist_packages() -> Path:
    return Path(os.environ.get("LCFUSION_ROS_DIST_PACKAGES", str(DEBIAN_DIST_PACKAGES)))


def import_rospy() -> Any:
    """Import and return :mod:`rospy`, appending Debian's dist-packages to ``sys.path`` if needed.

    Raises:
        RosError: rospy is importable neither from the environment nor from Debian's
            dist-packages directory; the message says how to install it.
    """
    try:
        return importlib.import_module("rospy")
    except ImportError:
        pass
    directory = str(_dist_packages())
    if directory not in sys.path:
        sys.path.append(directory)
        importlib.invalidate_caches()
    try:
        return importlib.import_module("rospy")
    except ImportError as err:
        msg = f"rospy is not importable (also looked in {directory}): {err}; {INSTALL_HINT}"
        raise RosError(msg) from err


def ros_available() -> bool:
    """Whether rospy can be imported (after the Debian dist-packages fallback)."""
    try:
        import_rospy()
    except RosError:
        return False
    return True


def _module(name: str) -> Any:
    import_rospy()
    return importlib.import_module(name)


def stamp_of(msg: RosMessage) -> float:
    """The ``header.stamp`` of a stamped message, seconds."""
    stamp = msg.header.stamp
    return float(stamp.secs) + 1e-9 * float(stamp.nsecs)


def _header(stamp_s: float, frame_id: str) -> Any:
    rospy = import_rospy()
    std_msgs = _module("std_msgs.msg")
    return std_msgs.Header(stamp=rospy.Time.from_sec(stamp_s), frame_id=frame_id)


# --- messages -> core types -------------------------------------------------------------------


def scan_from_msg(msg: RosMessage) -> LaserScan:
    """Convert a ``sensor_msgs/LaserScan`` (laser frame, metres, radians) to a core scan.

    Raises:
        ScanError: the message is malformed (empty ranges, zero increment, bad limits).
    """
    intensities = np.asarray(msg.intensities, dtype=np.float64) if msg.intensities else None
    return LaserScan(
        stamp_s=stamp_of(msg),
        frame_id=str(msg.header.frame_id),
        angle_min_rad=float(msg.angle_min),
        angle_increment_rad=float(msg.angle_increment),
        range_min_m=float(msg.range_min),
        range_max_m=float(msg.range_max),
        ranges_m=np.asarray(msg.ranges, dtype=np.float64),
        intensities=intensities,
    )


#: ROS Bayer encodings and the OpenCV conversion that cv_bridge uses for each (OpenCV names a
#: pattern by the second row's second and third pixels, hence the apparent mismatch).
_BAYER_TO_RGB: dict[str, str] = {
    "bayer_rggb8": "COLOR_BayerBG2RGB",
    "bayer_bggr8": "COLOR_BayerRG2RGB",
    "bayer_gbrg8": "COLOR_BayerGR2RGB",
    "bayer_grbg8": "COLOR_BayerGB2RGB",
}
_CHANNELS: dict[str, int] = {
    "rgb8": 3,
    "bgr8": 3,
    "rgba8": 4,
    "bgra8": 4,
    "mono8": 1,
    "8uc1": 1,
    "8uc3": 3,
    **dict.fromkeys(_BAYER_TO_RGB, 1),
}


def image_from_msg(msg: RosMessage) -> UInt8Image:
    """Convert a ``sensor_msgs/Image`` to an RGB uint8 array (H×W×3), without cv_bridge.

    Supported encodings: rgb8, bgr8, rgba8, bgra8, mono8 (and 8UC1/8UC3, read as mono8/bgr8),
    bayer_{rggb,bggr,gbrg,grbg}8. Row padding (``step`` > width·channels) is honoured.

    Raises:
        ImageError: unsupported encoding (16-bit depth images among them) or a data buffer
            shorter than ``step · height``.
    """
    encoding = str(msg.encoding).lower()
    channels = _CHANNELS.get(encoding)
    if channels is None:
        msg_text = (
            f"unsupported image encoding '{msg.encoding}' on a {msg.width}x{msg.height} image; "
            f"supported: {', '.join(sorted(_CHANNELS))}"
        )
        raise ImageError(msg_text)
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if height <= 0 or width <= 0 or step < width * channels or data.size < step * height:
        msg_text = (
            f"image buffer does not match its header: {width}x{height} {msg.encoding} with "
            f"step {step} needs {step * height} bytes (step >= {width * channels}), "
            f"got {data.size}"
        )
        raise ImageError(msg_text)
    pixels = data[: step * height].reshape(height, step)[:, : width * channels]
    pixels = pixels.reshape(height, width, channels)
    if encoding in _BAYER_TO_RGB:
        import cv2

        code = getattr(cv2, _BAYER_TO_RGB[encoding])
        rgb: UInt8Image = np.asarray(cv2.cvtColor(pixels[:, :, 0], code), dtype=np.uint8)
    elif channels == 1:
        rgb = np.repeat(pixels, 3, axis=2)
    elif encoding in ("bgr8", "bgra8", "8uc3"):
        rgb = pixels[:, :, 2::-1]
    else:
        rgb = pixels[:, :, :3]
    return np.ascontiguousarray(rgb)


def compressed_image_from_msg(msg: RosMessage) -> UInt8Image:
    """Decode a ``sensor_msgs/CompressedImage`` (JPEG or PNG) to an RGB uint8 array (H×W×3).

    Raises:
        ImageError: the payload cannot be decoded.
    """
    import cv2

    buffer = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    bgr = cv2.imdecode(buffer, cv2.IMREAD_COLOR) if buffer.size else None
    if bgr is None:
        msg_text = (
            f"cannot decode compressed image (format '{msg.format}', {buffer.size} bytes) "
            f"stamped {stamp_of(msg):.6f} s"
        )
        raise ImageError(msg_text)
    return np.ascontiguousarray(np.asarray(bgr, dtype=np.uint8)[:, :, ::-1])


def camera_from_msg(msg: RosMessage) -> CameraModel:
    """Convert a ``sensor_msgs/CameraInfo`` to a camera model (K and D; frame = header frame).

    Raises:
        CameraModelError: unknown distortion model, or K/D that a camera model rejects.
    """
    model_name = str(msg.distortion_model) or DistortionModel.PLUMB_BOB.value
    try:
        model = DistortionModel(model_name)
    except ValueError as err:
        known = ", ".join(m.value for m in DistortionModel)
        msg_text = f"camera_info distortion_model '{model_name}' is not one of {known}"
        raise CameraModelError(msg_text) from err
    return CameraModel(
        K=np.asarray(msg.K, dtype=np.float64).reshape(3, 3),
        distortion=np.asarray(msg.D, dtype=np.float64),
        width_px=int(msg.width),
        height_px=int(msg.height),
        frame_id=str(msg.header.frame_id),
        distortion_model=model,
    )


def _yaw_from_quaternion(q: RosMessage) -> float:
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def odometry_from_msg(msg: RosMessage) -> tuple[Pose2D, Twist]:
    """Planar pose (x, y in m, yaw in rad; odometry frame) and body twist of a nav_msgs/Odometry."""
    pose = msg.pose.pose
    twist = msg.twist.twist
    return (
        Pose2D(
            float(pose.position.x), float(pose.position.y), _yaw_from_quaternion(pose.orientation)
        ),
        Twist(float(twist.linear.x), float(twist.angular.z)),
    )


def _transform_from_msg(msg: RosMessage, source: str, target: str) -> Transform3D:
    t = msg.transform
    return Transform3D.from_quaternion(
        (t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w),
        (t.translation.x, t.translation.y, t.translation.z),
        source,
        target,
    )


# --- core types -> messages -------------------------------------------------------------------


def scan_to_msg(scan: LaserScan) -> RosMessage:
    """A ``sensor_msgs/LaserScan`` carrying ``scan`` (inverse of :func:`scan_from_msg`)."""
    sensor_msgs = _module("sensor_msgs.msg")
    return sensor_msgs.LaserScan(
        header=_header(scan.stamp_s, scan.frame_id),
        angle_min=scan.angle_min_rad,
        angle_max=scan.angle_max_rad,
        angle_increment=scan.angle_increment_rad,
        range_min=scan.range_min_m,
        range_max=scan.range_max_m,
        ranges=scan.ranges_m.tolist(),
        intensities=[] if scan.intensities is None else scan.intensities.tolist(),
    )


def image_to_msg(rgb: UInt8Image, stamp_s: float, frame_id: str) -> RosMessage:
    """An ``rgb8`` ``sensor_msgs/Image`` of an RGB uint8 array (H×W×3)."""
    array = np.ascontiguousarray(rgb, dtype=np.uint8)
    if array.ndim != 3 or array.shape[2] != 3:
        raise ImageError(f"image_to_msg needs an H×W×3 RGB array, got shape {array.shape}")
    sensor_msgs = _module("sensor_msgs.msg")
    return sensor_msgs.Image(
        header=_header(stamp_s, frame_id),
        height=array.shape[0],
        width=array.shape[1],
        encoding="rgb8",
        is_bigendian=0,
        step=array.shape[1] * 3,
        data=array.tobytes(),
    )


def camera_to_msg(camera: CameraModel, stamp_s: float) -> RosMessage:
    """A ``sensor_msgs/CameraInfo`` of ``camera`` (P = [K | 0], R = I)."""
    sensor_msgs = _module("sensor_msgs.msg")
    projection = np.zeros((3, 4))
    projection[:, :3] = camera.K
    return sensor_msgs.CameraInfo(
        header=_header(stamp_s, camera.frame_id),
        height=camera.height_px,
        width=camera.width_px,
        distortion_model=camera.distortion_model.value,
        D=camera.distortion.tolist(),
        K=camera.K.reshape(-1).tolist(),
        R=np.eye(3).reshape(-1).tolist(),
        P=projection.reshape(-1).tolist(),
    )


def odometry_to_msg(
    pose: Pose2D, twist: Twist, stamp_s: float, frame_id: str = "odom", child: str = "base_link"
) -> RosMessage:
    """A ``nav_msgs/Odometry`` of a planar pose (metres, radians) and body twist."""
    nav_msgs = _module("nav_msgs.msg")
    odom = nav_msgs.Odometry(header=_header(stamp_s, frame_id), child_frame_id=child)
    odom.pose.pose.position.x = pose.x_m
    odom.pose.pose.position.y = pose.y_m
    odom.pose.pose.orientation.z = math.sin(pose.theta_rad / 2.0)
    odom.pose.pose.orientation.w = math.cos(pose.theta_rad / 2.0)
    odom.twist.twist.linear.x = twist.linear_mps
    odom.twist.twist.angular.z = twist.angular_radps
    return odom


def twist_to_msg(command: Twist) -> RosMessage:
    """A ``geometry_msgs/Twist``: linear.x in m/s, angular.z in rad/s, everything else zero."""
    geometry_msgs = _module("geometry_msgs.msg")
    msg = geometry_msgs.Twist()
    msg.linear.x = float(command.linear_mps)
    msg.angular.z = float(command.angular_radps)
    return msg


def detections_to_markers(
    record: dict[str, object], frame_id: str, lifetime_s: float = 0.5
) -> RosMessage:
    """A ``visualization_msgs/MarkerArray`` for RViz: one cylinder and one label per detection.

    Each detection of ``record["detections"]`` (the ``detect --json`` schema) is drawn at
    ``distance_m`` along ``bearing_rad`` in ``frame_id`` (the laser frame). The first marker
    deletes the previous frame's markers.
    """
    rospy = import_rospy()
    visualization_msgs = _module("visualization_msgs.msg")
    raw_stamp = record.get("stamp", 0.0)
    stamp = rospy.Time.from_sec(float(raw_stamp) if isinstance(raw_stamp, int | float) else 0.0)
    markers = [visualization_msgs.Marker(action=visualization_msgs.Marker.DELETEALL)]
    detections = record.get("detections", [])
    if not isinstance(detections, list):
        raise RosError(f"record['detections'] must be a list, got {type(detections).__name__}")
    for index, detection in enumerate(detections):
        distance = float(detection["distance_m"])
        bearing = float(detection["bearing_rad"])
        x, y = distance * math.cos(bearing), distance * math.sin(bearing)
        for kind, marker_id in (("cylinder", 2 * index), ("text", 2 * index + 1)):
            marker = visualization_msgs.Marker()
            marker.header.frame_id = frame_id
            marker.header.stamp = stamp
            marker.ns = "lcfusion"
            marker.id = marker_id
            marker.action = visualization_msgs.Marker.ADD
            marker.lifetime = rospy.Duration.from_sec(lifetime_s)
            marker.pose.position.x = x
            marker.pose.position.y = y
            marker.pose.orientation.w = 1.0
            marker.color.r, marker.color.g, marker.color.b, marker.color.a = 0.1, 0.8, 0.2, 0.8
            if kind == "cylinder":
                marker.type = visualization_msgs.Marker.CYLINDER
                marker.scale.x = marker.scale.y = 0.2
                marker.scale.z = 0.4
            else:
                marker.type = visualization_msgs.Marker.TEXT_VIEW_FACING
                marker.pose.position.z = 0.5
                marker.scale.z = 0.15
                marker.text = (
                    f"{detection['label']} {float(detection['score']):.2f} {distance:.2f} m"
                )
            markers.append(marker)
    return visualization_msgs.MarkerArray(markers=markers)


# --- configuration ----------------------------------------------------------------------------


class RosTopics(BaseModel):
    """Topic names the node uses (defaults fit a Pioneer 3-DX with RosAria)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    scan: str = "/scan"
    image: str = "/camera/image_raw"
    camera_info: str = "/camera/camera_info"
    odom: str = "/RosAria/pose"
    cmd_vel: str = "/RosAria/cmd_vel"
    detections: str = "~detections"
    markers: str = "~markers"
    annotated_image: str = "~image_annotated"


class RosSettings(BaseModel):
    """Everything ROS-specific the node needs; read from ``~`` params or a YAML file.

    Attributes:
        topics: topic names.
        image_transport: ``raw`` (``sensor_msgs/Image``) or ``compressed``
            (``sensor_msgs/CompressedImage``); ``auto`` picks compressed when the image topic
            ends in ``/compressed``.
        slop_s: scan/image pairing tolerance, seconds (core sync).
        image_offset_s: offset added to image stamps to bring them onto the scan clock, seconds.
        max_delay_s: tolerated out-of-order arrival, seconds (core sync).
        laser_frame: the laser's TF frame (``""``: the scan's ``header.frame_id``).
        camera_frame: the camera optical TF frame (``""``: the camera_info ``header.frame_id``).
        extrinsic_yaml: path of an extrinsic YAML; empty means look the transform up in TF.
        wait_timeout_s: how long to wait for the first camera_info / TF transform, seconds.
        frame_timeout_s: how long :meth:`RosSensorSource.read` waits for a new scan before it
            hands back the newest (stale) one, so the mission's watchdog can stop the robot.
        command_timeout_s: the robot base publishes zero velocity when no command was sent
            for this long, seconds (a second watchdog, in case the loop itself stalls).
        annotate: publish the annotated image.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    topics: RosTopics = RosTopics()
    image_transport: Literal["auto", "raw", "compressed"] = "auto"
    slop_s: float = Field(0.05, gt=0.0)
    image_offset_s: float = 0.0
    max_delay_s: float = Field(0.0, ge=0.0)
    laser_frame: str = ""
    camera_frame: str = ""
    extrinsic_yaml: str = ""
    wait_timeout_s: float = Field(10.0, gt=0.0)
    frame_timeout_s: float = Field(0.1, gt=0.0)
    command_timeout_s: float = Field(0.5, gt=0.0)
    annotate: bool = True

    def sync_config(self) -> SyncConfig:
        """The core synchroniser's configuration."""
        return SyncConfig(
            slop_s=self.slop_s, offset_s=self.image_offset_s, max_delay_s=self.max_delay_s
        )

    def compressed(self) -> bool:
        """Whether the image topic carries ``sensor_msgs/CompressedImage``."""
        if self.image_transport == "auto":
            return self.topics.image.rstrip("/").endswith("/compressed")
        return self.image_transport == "compressed"


def read_private_params() -> dict[str, object]:
    """The node's private (``~``) ROS parameters as a nested dict (``{}`` when none are set)."""
    rospy = import_rospy()
    prefix = rospy.resolve_name("~")
    params: dict[str, object] = {}
    for name in rospy.get_param_names():
        if name.startswith(prefix.rstrip("/") + "/"):
            key = name[len(prefix.rstrip("/")) + 1 :]
            params[key] = rospy.get_param(name)
    nested: dict[str, object] = {}
    for key, value in params.items():
        node = nested
        *parents, leaf = key.split("/")
        for parent in parents:
            child = node.setdefault(parent, {})
            assert isinstance(child, dict)
            node = child
        node[leaf] = value
    return nested


def init_node(name: str, argv: Sequence[str] | None = None) -> None:
    """Register this process with the ROS master as node ``name`` (``__name:=`` remaps apply).

    rospy's own signal handlers are disabled: the caller owns SIGINT, so that the last thing a
    mission publishes is a zero velocity (see :meth:`RosRobotBase.stop`).

    Raises:
        RosError: no ROS master answers at ``$ROS_MASTER_URI`` within ``wait_timeout_s``.
    """
    rospy = import_rospy()
    rosgraph = _module("rosgraph")
    uri = rosgraph.get_master_uri()
    if not rosgraph.is_master_online(uri):
        raise RosError(f"no ROS master at ROS_MASTER_URI={uri}; start one with roscore")
    rospy.init_node(name, argv=list(argv) if argv is not None else None, disable_signals=True)


# --- extrinsic --------------------------------------------------------------------------------


def lookup_extrinsic(laser_frame: str, camera_frame: str, timeout_s: float) -> Extrinsic:
    """The laser→camera-optical extrinsic from TF (``tf2_ros``), waiting up to ``timeout_s``.

    TF's ``lookup_transform(camera, laser)`` maps laser-frame points into the camera frame,
    which is exactly :class:`Extrinsic`'s ``X_cam = R·X_laser + t`` (optical convention).

    Raises:
        RosError: the transform is not available within the timeout.
    """
    rospy = import_rospy()
    tf2_ros = _module("tf2_ros")
    buffer = tf2_ros.Buffer()
    listener = tf2_ros.TransformListener(buffer)
    try:
        msg = buffer.lookup_transform(
            camera_frame, laser_frame, rospy.Time(0), rospy.Duration.from_sec(timeout_s)
        )
    except (
        tf2_ros.LookupException,
        tf2_ros.ConnectivityException,
        tf2_ros.ExtrapolationException,
    ) as err:
        msg_text = (
            f"no TF transform from '{laser_frame}' to '{camera_frame}' within {timeout_s} s: {err}"
        )
        raise RosError(msg_text) from err
    finally:
        listener.unregister()
    return Extrinsic(
        _transform_from_msg(msg, laser_frame, camera_frame), ProjectionConvention.OPTICAL
    )


def resolve_extrinsic(settings: RosSettings, laser_frame: str, camera_frame: str) -> Extrinsic:
    """The extrinsic from ``settings.extrinsic_yaml`` when set, else from TF.

    ``settings.laser_frame`` / ``settings.camera_frame`` override the frame names taken from
    the messages (``laser_frame`` from the scan header, ``camera_frame`` from camera_info).

    Raises:
        FormatError: the YAML file is missing or malformed.
        RosError: the TF transform is not available within ``settings.wait_timeout_s``.
    """
    if settings.extrinsic_yaml:
        from lcfusion.adapters.formats.extrinsic import load_extrinsic

        return load_extrinsic(settings.extrinsic_yaml)
    return lookup_extrinsic(
        settings.laser_frame or laser_frame,
        settings.camera_frame or camera_frame,
        settings.wait_timeout_s,
    )


# --- ports ------------------------------------------------------------------------------------


class RosClock:
    """The :class:`~lcfusion.core.ports.Clock` of a ROS node: ROS time (sim time if enabled)."""

    def now(self) -> float:
        """ROS time, seconds (``/clock`` when ``use_sim_time`` is set, else wall time)."""
        return float(import_rospy().get_time())

    def sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` of ROS time; returns early (without raising) on shutdown."""
        rospy = import_rospy()
        try:
            rospy.sleep(seconds)
        except rospy.ROSInterruptException:
            return


@dataclass(frozen=True)
class _Odometry:
    pose: Pose2D
    twist: Twist
    stamp_s: float


class RosSensorSource:
    """A :class:`~lcfusion.core.ports.SensorSource` over live scan, image, camera and odom topics.

    Two ways to deliver frames (``mode``):

    * ``"pairs"`` (detection): one frame per scan/image pair made by the core synchroniser,
      in stamp order, the newest first when the consumer falls behind (older pairs are
      dropped and counted in :attr:`frames_skipped`). Frames without a partner image are
      never delivered.
    * ``"scans"`` (mission): one frame per scan, as soon as it arrives, so the controller
      reacts at the laser's rate. The newest pair not yet delivered rides along in
      ``extras["pair"]`` (a :class:`SensorFrame` of the paired scan and image), so the
      detector still sees the scan that was really taken with the image.

    Every frame carries the newest odometry pose and twist (``pose``/``twist``) and, in
    ``extras``, ``"odom_stamp_s"`` (seconds) and ``"arrival_s"`` (wall time, ``time.time()``,
    when its scan arrived). With ``odom_timeout_s`` set, a frame whose newest odometry is
    older than that (relative to the scan's stamp, seconds) carries ``pose=None``, which the
    navigation controller's watchdog treats as missing odometry: the robot stops. When no new
    frame arrives within ``settings.frame_timeout_s``, :meth:`read` hands back the newest frame
    again (``mode="scans"`` only), its stamps unchanged, so the mission's watchdog sees the
    data go stale and stops the robot.
    :meth:`read` returns ``None`` once ROS shuts down or :meth:`close` is called.

    Messages that cannot be converted (a bad encoding, a malformed scan) are dropped and
    counted in :attr:`errors` by exception class name; the last message is in
    :attr:`last_error`.
    """

    def __init__(
        self,
        settings: RosSettings,
        mode: Literal["pairs", "scans"] = "pairs",
        with_image: bool = True,
        odom_timeout_s: float | None = None,
    ) -> None:
        """Subscribe to the topics of ``settings`` (``init_node`` must have been called)."""
        rospy = import_rospy()
        sensor_msgs = _module("sensor_msgs.msg")
        nav_msgs = _module("nav_msgs.msg")
        self._settings = settings
        self._mode = mode
        self._with_image = with_image
        self._odom_timeout_s = odom_timeout_s
        self._sync: StreamSynchronizer[tuple[LaserScan, float], tuple[UInt8Image, float]] = (
            StreamSynchronizer(settings.sync_config())
        )
        self._cond = threading.Condition()
        self._pairs: deque[SensorFrame] = deque()
        self._scan_frames: deque[SensorFrame] = deque(maxlen=1)
        self._newest: SensorFrame | None = None
        self._odom: _Odometry | None = None
        self._camera: CameraModel | None = None
        self._closed = False
        self._stop_requested = False
        self.frames_skipped = 0
        self.errors: dict[str, int] = {}
        self.last_error = ""
        topics = settings.topics
        # A scan subscriber's queue of 1 would drop scans while a callback runs; keep a few.
        self._subscribers = [
            rospy.Subscriber(topics.scan, sensor_msgs.LaserScan, self._on_scan, queue_size=5),
            rospy.Subscriber(topics.odom, nav_msgs.Odometry, self._on_odom, queue_size=5),
        ]
        if with_image:
            image_type = sensor_msgs.CompressedImage if settings.compressed() else sensor_msgs.Image
            self._decode: Callable[[RosMessage], UInt8Image] = (
                compressed_image_from_msg if settings.compressed() else image_from_msg
            )
            self._subscribers += [
                # buff_size: a raw VGA image is ~1 MB; rospy's default 64 kB buffer adds latency.
                rospy.Subscriber(
                    topics.image, image_type, self._on_image, queue_size=2, buff_size=2**24
                ),
                rospy.Subscriber(
                    topics.camera_info, sensor_msgs.CameraInfo, self._on_camera_info, queue_size=1
                ),
            ]

    @property
    def sync_report(self) -> SyncReport:
        """The synchroniser's counts: scans/images seen, paired, dropped (and why)."""
        with self._cond:
            return self._sync.report

    @property
    def camera(self) -> CameraModel | None:
        """The newest camera model from ``camera_info``, or ``None`` before the first one."""
        with self._cond:
            return self._camera

    def wait_for_camera(self, timeout_s: float | None = None) -> CameraModel | None:
        """Block until a ``camera_info`` arrived; returns its camera model.

        Returns ``None`` when :meth:`request_stop` or :meth:`close` ends the wait (checked
        every ``settings.frame_timeout_s``).

        Raises:
            RosError: none arrived within ``timeout_s`` (default ``settings.wait_timeout_s``).
        """
        timeout = self._settings.wait_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._camera is None:
                if self._closed or self._stop_requested:
                    return None
                left = deadline - time.monotonic()
                if left <= 0.0:
                    msg_text = (
                        f"no camera_info on {self._settings.topics.camera_info} within {timeout} s"
                    )
                    raise RosError(msg_text)
                self._cond.wait(min(left, self._settings.frame_timeout_s))
            return self._camera

    def _count_error(self, err: Exception) -> None:
        name = type(err).__name__
        with self._cond:
            self.errors[name] = self.errors.get(name, 0) + 1
            self.last_error = str(err)

    def _fresh_odom(self, stamp_s: float, extras: dict[str, object]) -> _Odometry | None:
        """The newest odometry unless it is older than ``odom_timeout_s`` at ``stamp_s``."""
        odom = self._odom
        if odom is None:
            return None
        extras["odom_stamp_s"] = odom.stamp_s
        if self._odom_timeout_s is not None and stamp_s - odom.stamp_s > self._odom_timeout_s:
            return None
        return odom

    def _frame(self, scan: LaserScan, arrival_s: float, pair: Pair[Any, Any] | None) -> SensorFrame:
        extras: dict[str, object] = {"arrival_s": arrival_s}
        odom = self._fresh_odom(scan.stamp_s, extras)
        image: UInt8Image | None = None
        image_stamp: float | None = None
        if pair is not None:
            image, image_stamp = pair.image[0], pair.image_stamp_s
        return SensorFrame(
            stamp_s=scan.stamp_s,
            scan=scan,
            image=image,
            image_stamp_s=image_stamp,
            pose=None if odom is None else odom.pose,
            twist=None if odom is None else odom.twist,
            extras=extras,
        )

    def _accept_pairs(
        self, pairs: list[Pair[tuple[LaserScan, float], tuple[UInt8Image, float]]]
    ) -> None:
        for pair in pairs:
            scan, arrival = pair.scan
            frame = self._frame(scan, arrival, pair)
            if self._mode == "pairs":
                self._pairs.append(frame)
            else:
                self._pairs.clear()
                self._pairs.append(frame)

    def _on_scan(self, msg: RosMessage) -> None:
        arrival = time.time()
        try:
            scan = scan_from_msg(msg)
        except ScanError as err:
            self._count_error(err)
            return
        with self._cond:
            if self._with_image:
                self._accept_pairs(self._sync.push_scan(scan.stamp_s, (scan, arrival)))
            if self._mode == "scans":
                self._scan_frames.append(self._frame(scan, arrival, None))
            self._cond.notify_all()

    def _on_image(self, msg: RosMessage) -> None:
        try:
            image = self._decode(msg)
        except ImageError as err:
            self._count_error(err)
            return
        stamp = stamp_of(msg)
        with self._cond:
            camera = self._camera
            if camera is not None and image.shape[:2] != (camera.height_px, camera.width_px):
                self.errors["ImageError"] = self.errors.get("ImageError", 0) + 1
                self.last_error = (
                    f"image {image.shape[1]}x{image.shape[0]} stamped {stamp:.6f} s disagrees "
                    f"with camera_info {camera.width_px}x{camera.height_px}"
                )
                return
            self._accept_pairs(self._sync.push_image(stamp, (image, time.time())))
            self._cond.notify_all()

    def _on_camera_info(self, msg: RosMessage) -> None:
        try:
            camera = camera_from_msg(msg)
        except CameraModelError as err:
            self._count_error(err)
            return
        with self._cond:
            self._camera = camera
            self._cond.notify_all()

    def _on_odom(self, msg: RosMessage) -> None:
        pose, twist = odometry_from_msg(msg)
        with self._cond:
            self._odom = _Odometry(pose, twist, stamp_of(msg))

    def _take(self) -> SensorFrame | None:
        if self._mode == "pairs":
            if not self._pairs:
                return None
            # Keep latency bounded: if the consumer fell behind, jump to the newest pair.
            self.frames_skipped += len(self._pairs) - 1
            frame = self._pairs[-1]
            self._pairs.clear()
            return frame
        if not self._scan_frames:
            return None
        frame = self._scan_frames.popleft()
        if self._pairs:
            pair = self._pairs.popleft()
            frame = SensorFrame(
                frame.stamp_s,
                frame.scan,
                frame.image,
                frame.image_stamp_s,
                frame.pose,
                frame.twist,
                {**frame.extras, "pair": pair},
            )
        return frame

    def read(self) -> SensorFrame | None:
        """The next frame (see the class docstring), or ``None`` after shutdown or close."""
        rospy = import_rospy()
        while True:
            with self._cond:
                self._cond.wait_for(
                    lambda: (
                        self._closed
                        or bool(self._pairs if self._mode == "pairs" else self._scan_frames)
                    ),
                    self._settings.frame_timeout_s,
                )
                if self._closed or self._stop_requested or rospy.is_shutdown():
                    return None
                frame = self._take()
                if frame is not None:
                    self._newest = frame
                    return frame
                if self._mode == "scans" and self._newest is not None:
                    stale = self._newest
                    # The stale frame repeats the scan only: its pair was already delivered.
                    extras = {k: v for k, v in stale.extras.items() if k != "pair"}
                    extras["stale"] = True
                    odom = self._fresh_odom(stale.stamp_s, extras)
                    return SensorFrame(
                        stale.stamp_s,
                        stale.scan,
                        None,
                        None,
                        None if odom is None else odom.pose,
                        None if odom is None else odom.twist,
                        extras,
                    )

    def request_stop(self) -> None:
        """Make :meth:`read` return ``None`` within ``frame_timeout_s``; safe in a signal handler.

        Takes no lock (a signal handler may interrupt a thread that holds one): it only sets a
        flag that :meth:`read` checks every ``frame_timeout_s``.
        """
        self._stop_requested = True

    def close(self) -> None:
        """Unsubscribe from every topic; a pending :meth:`read` returns ``None``."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        for subscriber in self._subscribers:
            subscriber.unregister()


class RosRobotBase:
    """A :class:`~lcfusion.core.ports.RobotBase` publishing ``geometry_msgs/Twist`` on cmd_vel.

    The publisher is synchronous (no queue), so a command, and in particular the final zero
    velocity of :meth:`stop`, is on the wire when :meth:`send` returns. A timer publishes zero
    velocity whenever no command was sent for ``settings.command_timeout_s`` — a second
    watchdog behind the controller's, for a loop that stalls (a slow classifier, a hung
    callback). Limits are the controller's job; this class sends what it is given.
    """

    def __init__(self, settings: RosSettings) -> None:
        """Advertise ``settings.topics.cmd_vel`` (``init_node`` must have been called)."""
        rospy = import_rospy()
        geometry_msgs = _module("geometry_msgs.msg")
        with warnings.catch_warnings():
            # rospy warns when queue_size is omitted; synchronous publishing is deliberate here.
            warnings.simplefilter("ignore", SyntaxWarning)
            self._publisher = rospy.Publisher(settings.topics.cmd_vel, geometry_msgs.Twist)
        self._lock = threading.Lock()
        self._timeout_s = settings.command_timeout_s
        self._last_send = time.monotonic()
        self._last = Twist()
        self._stopped = False
        self._timer = rospy.Timer(rospy.Duration.from_sec(self._timeout_s / 2.0), self._on_timer)

    @property
    def last_command(self) -> Twist:
        """The last command published."""
        with self._lock:
            return self._last

    def send(self, command: Twist) -> None:
        """Publish ``command`` (m/s forward, rad/s CCW); ignored after :meth:`stop`."""
        with self._lock:
            if self._stopped:
                return
            self._publish(command)

    def _publish(self, command: Twist) -> None:
        self._publisher.publish(twist_to_msg(command))
        self._last = command
        self._last_send = time.monotonic()

    def _on_timer(self, _event: object) -> None:
        with self._lock:
            idle = time.monotonic() - self._last_send
            moving = self._last != Twist()
            if not self._stopped and moving and idle > self._timeout_s:
                self._publish(Twist())

    def stop(self) -> None:
        """Publish zero velocity as the final command and refuse any later ones."""
        self._timer.shutdown()
        with self._lock:
            self._stopped = True
            self._publish(Twist())

    def wait_for_subscribers(self, count: int, timeout_s: float) -> bool:
        """Wait until ``count`` subscribers are connected; ``False`` on timeout."""
        deadline = time.monotonic() + timeout_s
        while self._publisher.get_num_connections() < count:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True


class RosDetectionSink:
    """A :class:`~lcfusion.core.ports.DetectionSink` publishing each record to ROS topics.

    ``write`` publishes the record as ``std_msgs/String`` JSON on ``topics.detections`` (the
    ``detect --json`` schema plus ``stamp``) and as a ``visualization_msgs/MarkerArray`` on
    ``topics.markers`` (markers in ``marker_frame``, the laser frame). :meth:`publish_image`
    publishes an annotated RGB image on ``topics.annotated_image``.
    """

    def __init__(self, settings: RosSettings, marker_frame: str = "laser") -> None:
        """Advertise the output topics (``init_node`` must have been called)."""
        rospy = import_rospy()
        std_msgs = _module("std_msgs.msg")
        sensor_msgs = _module("sensor_msgs.msg")
        visualization_msgs = _module("visualization_msgs.msg")
        topics = settings.topics
        self.marker_frame = marker_frame
        self._json = rospy.Publisher(topics.detections, std_msgs.String, queue_size=10)
        self._markers = rospy.Publisher(
            topics.markers, visualization_msgs.MarkerArray, queue_size=2
        )
        self._image = rospy.Publisher(topics.annotated_image, sensor_msgs.Image, queue_size=2)
        self.written = 0

    def write(self, record: dict[str, object]) -> None:
        """Publish one record (JSON-ready dict with ``stamp`` and ``detections``)."""
        std_msgs = _module("std_msgs.msg")
        self._json.publish(std_msgs.String(data=json.dumps(record)))
        self._markers.publish(detections_to_markers(record, self.marker_frame))
        self.written += 1

    def wants_image(self) -> bool:
        """Whether anyone subscribes to the annotated image (drawing it is not free)."""
        return bool(self._image.get_num_connections() > 0)

    def publish_image(self, rgb: UInt8Image, stamp_s: float, frame_id: str) -> None:
        """Publish an annotated RGB image (H×W×3 uint8) stamped ``stamp_s`` in ``frame_id``."""
        self._image.publish(image_to_msg(rgb, stamp_s, frame_id))

    def close(self) -> None:
        """Unadvertise the output topics."""
        for publisher in (self._json, self._markers, self._image):
            publisher.unregister()
