"""Writing ROS 1 bags from lcfusion's core types with ``rosbags.rosbag1.Writer``.

The bags are standard ROS 1 (v2.0) bags with the Noetic message definitions embedded, so
``rosbag``, ``rqt_bag`` and :class:`~lcfusion.adapters.rosbag.reader.BagReader` read them.
Each ``write_*`` method takes the header stamp in seconds; the log (record) time defaults to
the stamp and can be set apart with ``log_time_s`` (to write out-of-order recordings).
"""

from __future__ import annotations

import math
from pathlib import Path
from types import TracebackType
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from rosbags.interfaces import Connection
from rosbags.rosbag1 import Writer, WriterError

from lcfusion.adapters.rosbag.convert import BAYER_CODES
from lcfusion.adapters.rosbag.reader import (
    CAMERA_INFO_TYPE,
    COMPRESSED_IMAGE_TYPE,
    IMAGE_TYPE,
    ODOMETRY_TYPE,
    SCAN_TYPE,
    TF_TYPES,
    ros1_typestore,
)
from lcfusion.core.types import CameraModel, LaserScan, Pose2D, Transform3D
from lcfusion.errors import BagError, ImageError

__all__ = ["BagWriter"]

_RGB_TO_BAYER_OFFSETS = {
    # (row, col) of R, then B, in the 2×2 tile of each ROS Bayer pattern.
    "bayer_rggb8": ((0, 0), (1, 1)),
    "bayer_bggr8": ((1, 1), (0, 0)),
    "bayer_gbrg8": ((1, 0), (0, 1)),
    "bayer_grbg8": ((0, 1), (1, 0)),
}


class BagWriter:
    """Writes a ROS 1 bag; use as a context manager (the bag is complete after :meth:`close`).

    Raises :class:`~lcfusion.errors.BagError` when the file exists or cannot be created.
    """

    def __init__(self, path: str | Path) -> None:
        """Create the bag at ``path`` (which must not exist yet)."""
        self.path = Path(path)
        self._store = ros1_typestore()
        try:
            self._writer = Writer(self.path)
            self._writer.open()
        except (WriterError, OSError) as err:
            raise BagError(f"cannot create bag {self.path}: {err}") from err
        self._connections: dict[tuple[str, str], Connection] = {}
        self._seq: dict[str, int] = {}

    def __enter__(self) -> BagWriter:
        """Return the open writer."""
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        """Close the bag, writing its index."""
        self.close()

    def close(self) -> None:
        """Write the index and close the file (idempotent)."""
        if self._writer.bio is not None:
            self._writer.close()

    # -- message building -------------------------------------------------------------------

    def _type(self, name: str) -> Any:
        return self._store.types[name]

    def _time(self, stamp_s: float) -> Any:
        if not math.isfinite(stamp_s) or stamp_s < 0.0:
            raise BagError(f"ROS 1 stamps must be finite and >= 0 s, got {stamp_s}")
        sec = math.floor(stamp_s)
        nanosec = min(round((stamp_s - sec) * 1e9), 999_999_999)
        return self._type("builtin_interfaces/msg/Time")(sec=int(sec), nanosec=int(nanosec))

    def _header(self, topic: str, stamp_s: float, frame_id: str) -> Any:
        seq = self._seq.get(topic, 0)
        self._seq[topic] = seq + 1
        return self._type("std_msgs/msg/Header")(
            seq=seq, stamp=self._time(stamp_s), frame_id=frame_id
        )

    def write_message(self, topic: str, msgtype: str, message: Any, log_time_s: float) -> None:
        """Serialise any message of ``msgtype`` (rosbags spelling) built with :attr:`types`."""
        key = (topic, msgtype)
        if key not in self._connections:
            self._connections[key] = self._writer.add_connection(
                topic, msgtype, typestore=self._store
            )
        data = self._store.serialize_ros1(message, msgtype)
        self._writer.write(self._connections[key], round(log_time_s * 1e9), data)

    @property
    def types(self) -> dict[str, Any]:
        """The typestore's message classes by rosbags type name (for :meth:`write_message`)."""
        return dict(self._store.types)

    # -- core types -------------------------------------------------------------------------

    def write_scan(
        self, scan: LaserScan, topic: str = "/scan", log_time_s: float | None = None
    ) -> None:
        """Write a :class:`LaserScan` as ``sensor_msgs/LaserScan`` (stamp = ``scan.stamp_s``)."""
        intensities = (
            np.zeros(0, np.float32)
            if scan.intensities is None
            else scan.intensities.astype(np.float32)
        )
        msg = self._type(SCAN_TYPE)(
            header=self._header(topic, scan.stamp_s, scan.frame_id),
            angle_min=float(scan.angle_min_rad),
            angle_max=float(scan.angle_max_rad),
            angle_increment=float(scan.angle_increment_rad),
            time_increment=0.0,
            scan_time=0.0,
            range_min=float(scan.range_min_m),
            range_max=float(scan.range_max_m),
            ranges=scan.ranges_m.astype(np.float32),
            intensities=intensities,
        )
        self.write_message(topic, SCAN_TYPE, msg, _log(scan.stamp_s, log_time_s))

    def write_image(
        self,
        image: NDArray[np.uint8] | NDArray[np.uint16],
        stamp_s: float,
        topic: str = "/camera/image_raw",
        frame_id: str = "camera_optical",
        encoding: str = "rgb8",
        log_time_s: float | None = None,
    ) -> None:
        """Write ``sensor_msgs/Image``.

        ``image`` is RGB (H, W, 3) uint8 for ``rgb8``/``bgr8``/``bayer_*`` (converted to the
        encoding, Bayer by sampling the mosaic), (H, W) uint8 for ``mono8``, and is written
        as-is with its own dtype for any other encoding (e.g. (H, W) uint16 for ``16UC1``).
        """
        array: NDArray[np.generic] = np.asarray(image)
        if encoding in ("rgb8", "bgr8", *BAYER_CODES) and (
            array.dtype != np.uint8 or array.ndim != 3 or array.shape[2] != 3
        ):
            raise ImageError(
                f"{encoding} needs an RGB uint8 (H, W, 3) image, got {array.dtype} {array.shape}"
            )
        if encoding == "bgr8":
            array = cv2.cvtColor(array.astype(np.uint8), cv2.COLOR_RGB2BGR)
        elif encoding in _RGB_TO_BAYER_OFFSETS:
            array = _mosaic(array.astype(np.uint8), encoding)
        height, width = array.shape[:2]
        data = np.ascontiguousarray(array).view(np.uint8).reshape(-1)
        msg = self._type(IMAGE_TYPE)(
            header=self._header(topic, stamp_s, frame_id),
            height=int(height),
            width=int(width),
            encoding=encoding,
            is_bigendian=0,
            step=int(data.size // height),
            data=data,
        )
        self.write_message(topic, IMAGE_TYPE, msg, _log(stamp_s, log_time_s))

    def write_compressed_image(
        self,
        image: NDArray[np.uint8] | bytes,
        stamp_s: float,
        topic: str = "/camera/image_raw/compressed",
        frame_id: str = "camera_optical",
        fmt: str = "jpeg",
        log_time_s: float | None = None,
    ) -> None:
        """Write ``sensor_msgs/CompressedImage``: an RGB (H, W, 3) array is encoded as ``fmt``
        (``jpeg`` or ``png``); ``bytes`` are written unchanged (to write corrupt payloads)."""
        if isinstance(image, bytes):
            data = np.frombuffer(image, dtype=np.uint8)
        else:
            ok, encoded = cv2.imencode(
                ".jpg" if fmt == "jpeg" else f".{fmt}", cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
            )
            if not ok:
                raise ImageError(f"OpenCV could not encode a {image.shape} image as {fmt}")
            data = encoded.reshape(-1)
        msg = self._type(COMPRESSED_IMAGE_TYPE)(
            header=self._header(topic, stamp_s, frame_id), format=fmt, data=data
        )
        self.write_message(topic, COMPRESSED_IMAGE_TYPE, msg, _log(stamp_s, log_time_s))

    def write_camera_info(
        self,
        camera: CameraModel,
        stamp_s: float,
        topic: str = "/camera/camera_info",
        log_time_s: float | None = None,
    ) -> None:
        """Write ``sensor_msgs/CameraInfo`` (K, D; R = I; P = [K | 0]) in ``camera.frame_id``."""
        p = np.zeros((3, 4))
        p[:, :3] = camera.K
        roi = self._type("sensor_msgs/msg/RegionOfInterest")(
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        msg = self._type(CAMERA_INFO_TYPE)(
            header=self._header(topic, stamp_s, camera.frame_id),
            height=camera.height_px,
            width=camera.width_px,
            distortion_model=camera.distortion_model.value,
            D=camera.distortion.astype(np.float64),
            K=camera.K.reshape(-1).astype(np.float64),
            R=np.eye(3).reshape(-1),
            P=p.reshape(-1),
            binning_x=0,
            binning_y=0,
            roi=roi,
        )
        self.write_message(topic, CAMERA_INFO_TYPE, msg, _log(stamp_s, log_time_s))

    def write_transform(
        self,
        child_to_parent: Transform3D,
        stamp_s: float,
        static: bool = False,
        log_time_s: float | None = None,
    ) -> None:
        """Write one TF edge on ``/tf`` (or ``/tf_static``): parent = ``child_to_parent.target``,
        child = ``child_to_parent.source`` (the transform maps child points into the parent)."""
        q = child_to_parent.as_quaternion()
        t = child_to_parent.translation_m
        geometry = "geometry_msgs/msg/"
        transform = self._type(geometry + "Transform")(
            translation=self._type(geometry + "Vector3")(x=t[0], y=t[1], z=t[2]),
            rotation=self._type(geometry + "Quaternion")(x=q[0], y=q[1], z=q[2], w=q[3]),
        )
        topic = "/tf_static" if static else "/tf"
        stamped = self._type(geometry + "TransformStamped")(
            header=self._header(topic, stamp_s, child_to_parent.target),
            child_frame_id=child_to_parent.source,
            transform=transform,
        )
        msg = self._type(TF_TYPES[0])(transforms=[stamped])
        self.write_message(topic, TF_TYPES[0], msg, _log(stamp_s, log_time_s))

    def write_odometry(
        self,
        pose: Pose2D,
        stamp_s: float,
        topic: str = "/odom",
        frame_id: str = "odom",
        child_frame_id: str = "base_link",
        log_time_s: float | None = None,
    ) -> None:
        """Write ``nav_msgs/Odometry`` with a planar pose (zero twist and covariances)."""
        geometry = "geometry_msgs/msg/"
        half = pose.theta_rad / 2.0
        pose_msg = self._type(geometry + "Pose")(
            position=self._type(geometry + "Point")(x=pose.x_m, y=pose.y_m, z=0.0),
            orientation=self._type(geometry + "Quaternion")(
                x=0.0, y=0.0, z=math.sin(half), w=math.cos(half)
            ),
        )
        zero3 = self._type(geometry + "Vector3")(x=0.0, y=0.0, z=0.0)
        msg = self._type(ODOMETRY_TYPE)(
            header=self._header(topic, stamp_s, frame_id),
            child_frame_id=child_frame_id,
            pose=self._type(geometry + "PoseWithCovariance")(
                pose=pose_msg, covariance=np.zeros(36)
            ),
            twist=self._type(geometry + "TwistWithCovariance")(
                twist=self._type(geometry + "Twist")(linear=zero3, angular=zero3),
                covariance=np.zeros(36),
            ),
        )
        self.write_message(topic, ODOMETRY_TYPE, msg, _log(stamp_s, log_time_s))


def _log(stamp_s: float, log_time_s: float | None) -> float:
    return stamp_s if log_time_s is None else log_time_s


def _mosaic(rgb: NDArray[np.uint8], encoding: str) -> NDArray[np.uint8]:
    """Sample an RGB image into the single-channel Bayer mosaic of ``encoding``."""
    (rr, rc), (br, bc) = _RGB_TO_BAYER_OFFSETS[encoding]
    out = rgb[:, :, 1].copy()
    out[rr::2, rc::2] = rgb[rr::2, rc::2, 0]
    out[br::2, bc::2] = rgb[br::2, bc::2, 2]
    return out
