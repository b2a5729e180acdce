"""The laser→camera extrinsic from the live TF tree (``tf2_ros``)."""

from __future__ import annotations

from lcfusion.adapters.ros.environment import import_ros_module, import_rospy
from lcfusion.adapters.ros.messages import transform_from_msg
from lcfusion.core.types import Extrinsic, ProjectionConvention
from lcfusion.errors import RosError

__all__ = ["lookup_extrinsic"]


def lookup_extrinsic(laser_frame: str, camera_frame: str, timeout_s: float) -> Extrinsic:
    """The laser→camera-optical extrinsic from TF, waiting up to ``timeout_s`` seconds.

    TF's ``lookup_transform(camera, laser)`` maps laser-frame points into the camera frame,
    which is exactly :class:`Extrinsic`'s ``X_cam = R·X_laser + t`` (optical convention).
    ``init_node`` must have been called.

    Raises:
        RosError: the transform is not available within the timeout.
    """
    rospy = import_rospy()
    tf2_ros = import_ros_module("tf2_ros")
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
    return Extrinsic(transform_from_msg(msg).child_to_parent, ProjectionConvention.OPTICAL)
