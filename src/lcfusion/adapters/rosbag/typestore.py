"""The ROS message factory over a rosbags typestore (what the bag writer builds messages with)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from rosbags.typesys.store import Typestore

__all__ = ["TypestoreTypes"]


class TypestoreTypes:
    """:class:`~lcfusion.adapters.ros.messages.MessageTypes` over a rosbags typestore.

    Arrays become contiguous numpy arrays of the field's element type and times
    ``builtin_interfaces/msg/Time``, as rosbags serialises them.
    """

    def __init__(self, store: Typestore) -> None:
        """Build the messages of ``store`` (e.g. ``ros1_typestore()``)."""
        self.store = store

    def new(self, msgtype: str, /, **fields: Any) -> Any:
        """A message of ``msgtype`` (ROS 1 spelling ``sensor_msgs/LaserScan``) with ``fields``."""
        package, name = msgtype.split("/")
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
