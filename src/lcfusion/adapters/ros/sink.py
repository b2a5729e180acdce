"""The :class:`~lcfusion.core.ports.DetectionSink` of a ROS node: records as topics."""

from __future__ import annotations

import json

from lcfusion.adapters.formats.records import record_document
from lcfusion.adapters.ros.environment import RospyTypes, import_ros_module, import_rospy
from lcfusion.adapters.ros.messages import detections_to_markers, image_to_msg
from lcfusion.core.frames import FrameRecord
from lcfusion.core.types import UInt8Image

__all__ = ["RosDetectionSink"]


class RosDetectionSink:
    """Publishes each record as JSON and RViz markers, and annotated images on request.

    :meth:`write` publishes the record (:func:`~lcfusion.adapters.formats.records.record_document`,
    the schema of every lcfusion output) as ``std_msgs/String`` JSON on ``detections_topic``,
    and its detections as a ``visualization_msgs/MarkerArray`` on ``markers_topic`` (in
    ``marker_frame``, the laser frame). :meth:`publish_image` publishes an annotated RGB image
    on ``annotated_image_topic``.
    """

    def __init__(
        self,
        detections_topic: str,
        markers_topic: str,
        annotated_image_topic: str,
        marker_frame: str,
    ) -> None:
        """Advertise the output topics (``init_node`` must have been called)."""
        rospy = import_rospy()
        std_msgs = import_ros_module("std_msgs.msg")
        sensor_msgs = import_ros_module("sensor_msgs.msg")
        visualization_msgs = import_ros_module("visualization_msgs.msg")
        self._types = RospyTypes()
        self._marker_frame = marker_frame
        self._json = rospy.Publisher(detections_topic, std_msgs.String, queue_size=10)
        self._markers = rospy.Publisher(markers_topic, visualization_msgs.MarkerArray, queue_size=2)
        self._image = rospy.Publisher(annotated_image_topic, sensor_msgs.Image, queue_size=2)

    def write(self, record: FrameRecord) -> None:
        """Publish one record: its JSON document, markers per detection and per track."""
        document = json.dumps(record_document(record), allow_nan=False)
        self._json.publish(self._types.new("std_msgs/String", data=document))
        markers = detections_to_markers(
            record.result.detections,
            record.result.stamp_s,
            self._marker_frame,
            self._types,
            tracks=record.tracks or (),
        )
        self._markers.publish(markers)

    def wants_image(self) -> bool:
        """Whether anyone subscribes to the annotated image (drawing it is not free)."""
        return bool(self._image.get_num_connections() > 0)

    def publish_image(self, rgb: UInt8Image, stamp_s: float, frame_id: str) -> None:
        """Publish an annotated RGB image (H×W×3 uint8) stamped ``stamp_s`` in ``frame_id``."""
        self._image.publish(image_to_msg(rgb, stamp_s, frame_id, self._types))

    def close(self) -> None:
        """Unadvertise the output topics."""
        for publisher in (self._json, self._markers, self._image):
            publisher.unregister()
