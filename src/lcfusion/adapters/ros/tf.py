"""The laser→camera extrinsic from the live TF tree (``tf2_ros``)."""

from __future__ import annotations

import time
from collections.abc import Callable

from lcfusion.adapters.ros.environment import import_ros_module, import_rospy
from lcfusion.adapters.ros.messages import RosMessage, transform_from_msg
from lcfusion.adapters.ros.waiting import WaitPolicy, wait_for
from lcfusion.core.types import Extrinsic, ProjectionConvention

__all__ = ["lookup_extrinsic"]


def lookup_extrinsic(
    laser_frame: str,
    camera_frame: str,
    policy: WaitPolicy,
    stopped: Callable[[], bool] = lambda: False,
) -> Extrinsic | None:
    """The laser→camera-optical extrinsic from TF, waiting for it as ``policy`` says.

    TF's ``lookup_transform(camera, laser)`` maps laser-frame points into the camera frame,
    which is exactly :class:`Extrinsic`'s ``X_cam = R·X_laser + t`` (optical convention).
    The newest transform is asked for without a TF timeout and polled on wall time, so the
    wait also ends under ``use_sim_time`` before any ``/clock`` came. While it is missing, a
    warning goes to the ROS log every ``policy.warn_every_s``. ``init_node`` must have been
    called. Returns ``None`` when ``stopped()`` (or a ROS shutdown) ends the wait.

    Raises:
        RosError: the transform is not available within ``policy.timeout_s`` (when set).
    """
    rospy = import_rospy()
    tf2_ros = import_ros_module("tf2_ros")
    buffer = tf2_ros.Buffer()
    listener = tf2_ros.TransformListener(buffer)
    missing = (
        tf2_ros.LookupException,
        tf2_ros.ConnectivityException,
        tf2_ros.ExtrapolationException,
    )

    def poll(seconds: float) -> RosMessage | None:
        try:
            message: RosMessage = buffer.lookup_transform(camera_frame, laser_frame, rospy.Time(0))
        except missing:
            time.sleep(seconds)
            return None
        return message

    try:
        msg = wait_for(
            poll,
            f"TF transform from '{laser_frame}' to '{camera_frame}'",
            policy,
            lambda: stopped() or rospy.is_shutdown(),
            rospy.logwarn,
        )
    finally:
        listener.unregister()
    if msg is None:
        return None
    return Extrinsic(transform_from_msg(msg).child_to_parent, ProjectionConvention.OPTICAL)
