"""The ROS message factory over a rosbags typestore (what the bag writer builds messages with)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from rosbags.typesys.store import Typestore

__all__ = ["TypestoreTypes"]

#: Fields the message layer spells the ROS 1 way → their ROS 2 Humble name (``None``: the
#: field does not exist in ROS 2 and is dropped). Every other message the bag writer builds
#: has the same fields in both.
_ROS2_FIELDS: dict[str, dict[str, str | None]] = {
    "std_msgs/Header": {"seq": None},
    "sensor_msgs/CameraInfo": {"D": "d", "K": "k", "R": "r", "P": "p"},
}


class TypestoreTypes:
    """:class:`~lcfusion.adapters.ros.messages.MessageTypes` over a rosbags typestore.

    Arrays become contiguous numpy arrays of the field's element type and times
    ``builtin_interfaces/msg/Time`` (``sec``, ``nanosec``), as rosbags serialises them for
    both ROS versions.

    The message layer builds ROS 1 messages. Over a ROS 2 typestore (``ros2=True``), :meth:`new`
    translates their fields to the ROS 2 Humble definitions:

    ==========================  ===============  ====================
    message                     ROS 1 fields     ROS 2 Humble fields
    ==========================  ===============  ====================
    ``std_msgs/Header``         ``seq``          (none: dropped)
    ``sensor_msgs/CameraInfo``  ``D K R P``      ``d k r p``
    ==========================  ===============  ====================

    ``LaserScan``, ``Image``, ``CompressedImage``, ``RegionOfInterest``, ``Odometry`` (and its
    pose, twist and covariance parts), ``TFMessage``, ``TransformStamped``, ``Time`` and
    ``Duration`` have the same fields in both. ``visualization_msgs/Marker`` gains texture and
    mesh-file fields in ROS 2 that the message layer does not set, so markers cannot be built
    over a ROS 2 typestore (the message class raises ``TypeError`` for the missing fields).
    """

    def __init__(self, store: Typestore, ros2: bool = False) -> None:
        """Build the messages of ``store``: ``ros1_typestore()``, or with ``ros2=True`` a ROS 2
        typestore such as ``get_typestore(Stores.ROS2_HUMBLE)``."""
        self.store = store
        self.ros2 = ros2

    def new(self, msgtype: str, /, **fields: Any) -> Any:
        """A message of ``msgtype`` (ROS 1 spelling ``sensor_msgs/LaserScan``) with ``fields``
        (ROS 1 names; renamed for a ROS 2 typestore, see the class table)."""
        package, name = msgtype.split("/")
        if self.ros2:
            fields = _ros2_fields(msgtype, fields)
        return self.store.types[f"{package}/msg/{name}"](**fields)

    def time(self, sec: int, nanosec: int) -> Any:
        """A ``builtin_interfaces/msg/Time``."""
        return self.new("builtin_interfaces/Time", sec=sec, nanosec=nanosec)

    def duration(self, sec: int, nanosec: int) -> Any:
        """A ``builtin_interfaces/msg/Duration``."""
        return self.new("builtin_interfaces/Duration", sec=sec, nanosec=nanosec)

    def array(self, values: ArrayLike, dtype: type[np.generic]) -> object:
        """A contiguous numpy array of ``dtype``."""
        return np.ascontiguousarray(values, dtype=dtype)


def _ros2_fields(msgtype: str, fields: dict[str, Any]) -> dict[str, Any]:
    """``fields`` of ``msgtype`` (ROS 1 names) renamed and dropped per :data:`_ROS2_FIELDS`."""
    renames = _ROS2_FIELDS.get(msgtype, {})
    ros2: dict[str, Any] = {}
    for key, value in fields.items():
        ros2_key = renames.get(key, key)
        if ros2_key is not None:
            ros2[ros2_key] = value
    return ros2
