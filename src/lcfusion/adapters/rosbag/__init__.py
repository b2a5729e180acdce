"""ROS 1 and ROS 2 bags through ``rosbags``: streaming reading, topic selection, writing.

Messages become core types (and core types messages) through the one message layer,
:mod:`lcfusion.adapters.ros.messages`, shared with the live node; its from-message names are
re-exported here so that a bag's user finds them beside :class:`BagReader`. The writer builds
its messages with :class:`TypestoreTypes`, that layer's factory over a rosbags typestore.

Importing this package imports ``rosbags`` (a base dependency) but not ROS itself. The app
layer imports it (the composition root :mod:`lcfusion.app.bootstrap`, and the services that
read bags); no other adapter does.
"""

from __future__ import annotations

from lcfusion.adapters.ros.messages import (
    SUPPORTED_ENCODINGS,
    StampedTransform,
    camera_from_msg,
    compressed_image_from_msg,
    image_from_msg,
    odometry_from_msg,
    scan_from_msg,
    stamp_of,
    transforms_from_msg,
)
from lcfusion.adapters.rosbag.info import TopicSelection, bag_info, select_topics
from lcfusion.adapters.rosbag.labels import (
    POSE_ARRAY_TYPE,
    BagScanSample,
    EvalTopics,
    eval_samples,
    select_eval_topics,
)
from lcfusion.adapters.rosbag.reader import BagMessage, BagReader, TopicSummary, ros1_typestore
from lcfusion.adapters.rosbag.typestore import TypestoreTypes
from lcfusion.adapters.rosbag.writer import BAG_FORMATS, BagWriter

__all__ = [
    "BAG_FORMATS",
    "POSE_ARRAY_TYPE",
    "SUPPORTED_ENCODINGS",
    "BagMessage",
    "BagReader",
    "BagScanSample",
    "BagWriter",
    "EvalTopics",
    "StampedTransform",
    "TopicSelection",
    "TopicSummary",
    "TypestoreTypes",
    "bag_info",
    "camera_from_msg",
    "compressed_image_from_msg",
    "eval_samples",
    "image_from_msg",
    "odometry_from_msg",
    "ros1_typestore",
    "scan_from_msg",
    "select_eval_topics",
    "select_topics",
    "stamp_of",
    "transforms_from_msg",
]
