"""Recording sensor frames into a ROS 1 or ROS 2 bag (what ``lcfusion record-sim`` writes).

:class:`FrameBagRecorder` writes each :class:`~lcfusion.core.frames.SensorFrame` as the
messages a robot would have recorded: ``/scan``; with a pose, ``/odom`` and the odom →
base_link edge on ``/tf``; with an image, ``/camera/image_raw`` (rgb8) and
``/camera/camera_info`` of the frame's camera. The fixed sensor mounts go once onto
``/tf_static`` when the recorder opens. The bag is a ROS 1 ``.bag`` file or a rosbag2 folder
(SQLite or MCAP storage), one of :data:`~lcfusion.adapters.rosbag.writer.BAG_FORMATS`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from lcfusion.adapters.rosbag.writer import BagWriter
from lcfusion.core.frames import SensorFrame
from lcfusion.core.types import Transform3D

__all__ = ["FrameBagRecorder"]


class FrameBagRecorder:
    """Writes every frame into a new ROS 1 or ROS 2 bag.

    Args:
        path: the bag to create (it must not exist): the ``.bag`` file for ``ros1``, the
            rosbag2 folder for ``ros2-sqlite`` and ``ros2-mcap``.
        static_transforms: the fixed mounts (child → parent, e.g. laser → base_link), written
            in one message on ``/tf_static`` at time 0.
        base_frame: the robot's frame, the child of ``odom`` on ``/tf``.
        format: one of :data:`~lcfusion.adapters.rosbag.writer.BAG_FORMATS`.

    Raises:
        BagError: an unknown ``format``, or the bag exists or cannot be created.
    """

    def __init__(
        self,
        path: Path,
        static_transforms: Sequence[Transform3D] = (),
        base_frame: str = "base_link",
        format: str = "ros1",
    ) -> None:
        self._writer = BagWriter(path, format)
        self._base_frame = base_frame
        if static_transforms:
            self._writer.write_transforms(static_transforms, 0.0, static=True)

    def write(self, frame: SensorFrame) -> None:
        """Write the frame's scan, odometry (+ TF) and image (+ camera_info)."""
        writer = self._writer
        writer.write_scan(frame.scan)
        if frame.pose is not None:
            pose = frame.pose
            writer.write_odometry(pose, frame.stamp_s)
            writer.write_transforms([pose.as_transform(self._base_frame, "odom")], frame.stamp_s)
        if frame.image is not None and frame.image_stamp_s is not None:
            writer.write_image(frame.image, frame.image_stamp_s)
            if frame.camera is not None:
                writer.write_camera_info(frame.camera, frame.image_stamp_s)

    def close(self) -> None:
        """Complete the bag (its index, or ``metadata.yaml`` for ROS 2) and close it."""
        self._writer.close()
