"""ROS 1 bags through ``rosbags``: streaming reading, conversion to core types, writing.

Importing this package imports ``rosbags`` (a base dependency) but not ROS itself.
"""

from __future__ import annotations

from lcfusion.adapters.rosbag.convert import (
    SUPPORTED_ENCODINGS,
    StampedTransform,
    camera_model_from_msg,
    compressed_image_from_msg,
    image_from_msg,
    pose_from_odometry,
    scan_from_msg,
    stamp_of,
    transforms_from_tf_msg,
)
from lcfusion.adapters.rosbag.info import TopicSelection, bag_info, select_topics
from lcfusion.adapters.rosbag.reader import BagMessage, BagReader, TopicSummary, ros1_typestore
from lcfusion.adapters.rosbag.writer import BagWriter

__all__ = [
    "SUPPORTED_ENCODINGS",
    "BagMessage",
    "BagReader",
    "BagWriter",
    "StampedTransform",
    "TopicSelection",
    "TopicSummary",
    "bag_info",
    "camera_model_from_msg",
    "compressed_image_from_msg",
    "image_from_msg",
    "pose_from_odometry",
    "ros1_typestore",
    "scan_from_msg",
    "select_topics",
    "stamp_of",
    "transforms_from_tf_msg",
]
