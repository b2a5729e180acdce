"""Writing ROS 1 or ROS 2 bags from lcfusion's core types with ``rosbags``.

:data:`BAG_FORMATS` names what :class:`BagWriter` writes:

* ``ros1``: a ROS 1 (v2.0) ``.bag`` file (``rosbags.rosbag1.Writer``) with the Noetic message
  definitions embedded, ``/tf_static`` latched (``latching=1``, so ``rosbag play`` publishes
  it latched), read by ``rosbag``, ``rqt_bag`` and
  :class:`~lcfusion.adapters.rosbag.reader.BagReader`;
* ``ros2-sqlite`` / ``ros2-mcap``: a rosbag2 folder (``rosbags.rosbag2.Writer``, metadata
  version 9) holding ``metadata.yaml`` and one ``<folder>.db3`` (SQLite) or ``<folder>.mcap``
  file, CDR-serialised with the ROS 2 Humble message definitions embedded; ``/tf_static`` is
  offered transient-local ("latched") as tf2's static broadcaster does.

Messages are built by the one message layer (:mod:`lcfusion.adapters.ros.messages`) over the
typestore of the format (:class:`~lcfusion.adapters.rosbag.typestore.TypestoreTypes` renames
the few ROS 1 fields ROS 2 spells differently). Each ``write_*`` method takes the header stamp
in seconds; the log (record) time defaults to the stamp and can be set apart with
``log_time_s`` (to write out-of-order recordings); a log time of 0 (a simulation's first
instant) is written as 1 ns, since ``rosbag play`` refuses index entries at time 0. ROS 1
header sequence numbers count per topic from 0 (ROS 2 headers have none).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from rosbags import rosbag1, rosbag2
from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin
from rosbags.typesys import Stores, get_typestore

from lcfusion.adapters.ros.messages import (
    camera_to_msg,
    compressed_image_to_msg,
    image_to_msg,
    odometry_to_msg,
    scan_to_msg,
    tf_to_msg,
    transform_to_msg,
)
from lcfusion.adapters.rosbag.reader import (
    CAMERA_INFO_TYPE,
    COMPRESSED_IMAGE_TYPE,
    IMAGE_TYPE,
    ODOMETRY_TYPE,
    SCAN_TYPE,
    TF_TYPES,
    ros1_typestore,
)
from lcfusion.adapters.rosbag.typestore import TypestoreTypes
from lcfusion.core.types import CameraModel, LaserScan, Pose2D, Transform3D, Twist
from lcfusion.errors import BagError

__all__ = ["BAG_FORMATS", "BagWriter"]

#: The bag formats :class:`BagWriter` writes: a ROS 1 ``.bag`` file, or a rosbag2 folder with
#: SQLite or MCAP storage.
BAG_FORMATS: tuple[str, ...] = ("ros1", "ros2-sqlite", "ros2-mcap")
_ROS2_STORAGE = {"ros2-sqlite": StoragePlugin.SQLITE3, "ros2-mcap": StoragePlugin.MCAP}
#: rosbags writes rosbag2 metadata versions 8 and 9 only; 9 is the newest.
_ROS2_VERSION: Literal[9] = 9
_NO_DURATION = QosTime(0, 0)  # rmw's "default" duration: no deadline, lifespan or lease
#: What tf2_ros' static broadcaster offers: keep last 1, reliable, transient local, so that
#: ``ros2 bag play`` serves the static transforms to subscribers that join late.
_LATCHED_QOS = Qos(
    history=QosHistory.KEEP_LAST,
    depth=1,
    reliability=QosReliability.RELIABLE,
    durability=QosDurability.TRANSIENT_LOCAL,
    deadline=_NO_DURATION,
    lifespan=_NO_DURATION,
    liveliness=QosLiveliness.AUTOMATIC,
    liveliness_lease_duration=_NO_DURATION,
    avoid_ros_namespace_conventions=False,
)
_LATCHED_TOPICS = frozenset({"/tf_static"})


class BagWriter:
    """Writes a ROS 1 or ROS 2 bag; use as a context manager (the bag is complete after
    :meth:`close`).

    Raises :class:`~lcfusion.errors.BagError` for a ``format`` not in :data:`BAG_FORMATS` and
    when the path exists or cannot be created; the ``write_*`` methods raise
    :class:`~lcfusion.errors.RosError` for a stamp a ROS time cannot hold (negative or not
    finite) and :class:`~lcfusion.errors.ImageError` for an image the encoding cannot take.
    """

    def __init__(self, path: str | Path, format: str = "ros1") -> None:
        """Create the bag at ``path`` (which must not exist yet): the ``.bag`` file for
        ``ros1``, the rosbag2 folder for ``ros2-sqlite`` and ``ros2-mcap``."""
        if format not in BAG_FORMATS:
            raise BagError(
                f"unknown bag format '{format}' for {path}, expected one of "
                f"{', '.join(BAG_FORMATS)}"
            )
        self.path = Path(path)
        self.format = format
        ros2 = format in _ROS2_STORAGE
        self._store = get_typestore(Stores.ROS2_HUMBLE) if ros2 else ros1_typestore()
        self.message_types = TypestoreTypes(self._store, ros2=ros2)
        self._writer: rosbag1.Writer | rosbag2.Writer
        try:
            if ros2:
                self._writer = rosbag2.Writer(
                    self.path, version=_ROS2_VERSION, storage_plugin=_ROS2_STORAGE[format]
                )
            else:
                self._writer = rosbag1.Writer(self.path)
            self._writer.open()
        except (rosbag1.WriterError, rosbag2.WriterError, OSError) as err:
            raise BagError(f"cannot create bag {self.path}: {err}") from err
        self._open = True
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
        """Close the bag (:meth:`close`), complete even when the block raised."""
        self.close()

    def close(self) -> None:
        """Write the index (ROS 1) or ``metadata.yaml`` (ROS 2) and close (idempotent)."""
        if self._open:
            self._open = False
            self._writer.close()

    def _next_seq(self, topic: str) -> int:
        seq = self._seq.get(topic, 0)
        self._seq[topic] = seq + 1
        return seq

    def write_message(self, topic: str, msgtype: str, message: Any, log_time_s: float) -> None:
        """Serialise any message of ``msgtype`` (rosbags spelling, ``sensor_msgs/msg/Image``),
        built with :attr:`message_types`, logged at ``log_time_s`` (seconds)."""
        key = (topic, msgtype)
        if key not in self._connections:
            self._connections[key] = self._add_connection(topic, msgtype)
        if isinstance(self._writer, rosbag2.Writer):
            data = self._store.serialize_cdr(message, msgtype)
        else:
            data = self._store.serialize_ros1(message, msgtype)
        # ROS 1's rosbag drops index entries at time 0 ("contains invalid time"): the earliest
        # log time written is 1 ns.
        self._writer.write(self._connections[key], max(1, round(log_time_s * 1e9)), data)

    def _add_connection(self, topic: str, msgtype: str) -> Connection:
        """A connection embedding the definition of ``msgtype``, ``/tf_static`` latched
        (transient-local QoS on ROS 2, ``latching=1`` on ROS 1)."""
        if isinstance(self._writer, rosbag2.Writer):
            qos = (_LATCHED_QOS,) if topic in _LATCHED_TOPICS else ()
            return self._writer.add_connection(
                topic, msgtype, typestore=self._store, offered_qos_profiles=qos
            )
        latching = 1 if topic in _LATCHED_TOPICS else None  # rosbag play latches it again
        return self._writer.add_connection(topic, msgtype, typestore=self._store, latching=latching)

    def write_scan(
        self, scan: LaserScan, topic: str = "/scan", log_time_s: float | None = None
    ) -> None:
        """Write a :class:`LaserScan` as ``sensor_msgs/LaserScan`` (stamp = ``scan.stamp_s``)."""
        msg = scan_to_msg(scan, self.message_types, self._next_seq(topic))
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
        msg = image_to_msg(
            image, stamp_s, frame_id, self.message_types, encoding, self._next_seq(topic)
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
        msg = compressed_image_to_msg(
            image, stamp_s, frame_id, self.message_types, fmt, self._next_seq(topic)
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
        msg = camera_to_msg(camera, stamp_s, self.message_types, self._next_seq(topic))
        self.write_message(topic, CAMERA_INFO_TYPE, msg, _log(stamp_s, log_time_s))

    def write_transforms(
        self,
        child_to_parent: Sequence[Transform3D],
        stamp_s: float,
        static: bool = False,
        log_time_s: float | None = None,
    ) -> None:
        """Write TF edges as one message on ``/tf`` (or ``/tf_static``): for each transform,
        parent = ``target``, child = ``source`` (it maps child points into the parent).

        Static edges belong in one message: a latched ``/tf_static`` hands a late subscriber
        only its last message, as tf2's static broadcaster (which sends all of them at once)
        relies on.
        """
        topic = "/tf_static" if static else "/tf"
        seq = self._next_seq(topic)
        edges = [transform_to_msg(t, stamp_s, self.message_types, seq) for t in child_to_parent]
        msg = tf_to_msg(edges, self.message_types)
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
        msg = odometry_to_msg(
            pose,
            Twist(),
            stamp_s,
            self.message_types,
            frame_id,
            child_frame_id,
            self._next_seq(topic),
        )
        self.write_message(topic, ODOMETRY_TYPE, msg, _log(stamp_s, log_time_s))


def _log(stamp_s: float, log_time_s: float | None) -> float:
    return stamp_s if log_time_s is None else log_time_s
