"""Live ROS 1 through rospy, and the one ROS message layer.

* :mod:`~lcfusion.adapters.ros.messages` — every conversion between ROS messages and core
  types, both directions, for rospy's messages and for rosbags' (the bag adapter uses it too);
* :mod:`~lcfusion.adapters.ros.environment` — importing rospy (Debian's dist-packages
  fallback), its message classes, starting the node, reading private parameters;
* :mod:`~lcfusion.adapters.ros.tf` — the laser→camera extrinsic from TF;
* the live ports: :class:`RosSensorSource` (``source``), :class:`RosRobotBase` (``base``),
  :class:`RosClock` (``clock``), :class:`RosDetectionSink` (``sink``).

This is the only package of lcfusion that imports rospy, rosgraph, tf2_ros and the ROS message
packages, and it does so inside the functions and classes that need them: importing it works
on a machine without ROS. Only the composition root (:mod:`lcfusion.app.bootstrap`) builds
the live ports; the message layer is also imported by :mod:`lcfusion.adapters.rosbag` and by
code that converts bag messages.
"""

from __future__ import annotations

from lcfusion.adapters.ros.base import RosRobotBase
from lcfusion.adapters.ros.clock import RosClock
from lcfusion.adapters.ros.environment import (
    DEBIAN_DIST_PACKAGES,
    INSTALL_HINT,
    RospyTypes,
    import_ros_module,
    import_rospy,
    init_node,
    read_private_params,
    ros_available,
)
from lcfusion.adapters.ros.messages import (
    SUPPORTED_ENCODINGS,
    MessageTypes,
    RosMessage,
    StampedTransform,
    camera_from_msg,
    camera_to_msg,
    compressed_image_from_msg,
    compressed_image_to_msg,
    detections_to_markers,
    image_from_msg,
    image_to_msg,
    odometry_from_msg,
    odometry_to_msg,
    scan_from_msg,
    scan_to_msg,
    stamp_of,
    tf_to_msg,
    transform_from_msg,
    transform_to_msg,
    transforms_from_msg,
    twist_to_msg,
)
from lcfusion.adapters.ros.sink import RosDetectionSink
from lcfusion.adapters.ros.source import RosSensorSource
from lcfusion.adapters.ros.tf import lookup_extrinsic, lookup_mount

__all__ = [
    "DEBIAN_DIST_PACKAGES",
    "INSTALL_HINT",
    "SUPPORTED_ENCODINGS",
    "MessageTypes",
    "RosClock",
    "RosDetectionSink",
    "RosMessage",
    "RosRobotBase",
    "RosSensorSource",
    "RospyTypes",
    "StampedTransform",
    "camera_from_msg",
    "camera_to_msg",
    "compressed_image_from_msg",
    "compressed_image_to_msg",
    "detections_to_markers",
    "image_from_msg",
    "image_to_msg",
    "import_ros_module",
    "import_rospy",
    "init_node",
    "lookup_extrinsic",
    "lookup_mount",
    "odometry_from_msg",
    "odometry_to_msg",
    "read_private_params",
    "ros_available",
    "scan_from_msg",
    "scan_to_msg",
    "stamp_of",
    "tf_to_msg",
    "transform_from_msg",
    "transform_to_msg",
    "transforms_from_msg",
    "twist_to_msg",
]
