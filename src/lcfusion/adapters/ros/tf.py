"""Transforms from the live TF tree (``tf2_ros``): the laser→camera extrinsic, the laser's
mount on the robot base."""

from __future__ import annotations

import time
from collections.abc import Callable

from lcfusion.adapters.ros.environment import import_ros_module, import_rospy
from lcfusion.adapters.ros.messages import RosMessage, transform_from_msg
from lcfusion.adapters.ros.waiting import WaitPolicy, wait_for
from lcfusion.core.types import Extrinsic, Pose2D, ProjectionConvention, Transform3D
from lcfusion.errors import RosError

__all__ = ["lookup_extrinsic", "lookup_mount"]


def _lookup(
    target_frame: str,
    source_frame: str,
    policy: WaitPolicy,
    stopped: Callable[[], bool],
) -> Transform3D | None:
    """The newest ``source_frame`` → ``target_frame`` transform, waited for as ``policy`` says.

    The transform is asked for without a TF timeout and polled on wall time, so the wait
    also ends under ``use_sim_time`` before any ``/clock`` came. While it is missing, a
    warning goes to the ROS log every ``policy.warn_every_s``.

    Raises:
        RosError: not available within ``policy.timeout_s`` (when set).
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
            message: RosMessage = buffer.lookup_transform(target_frame, source_frame, rospy.Time(0))
        except missing:
            time.sleep(seconds)
            return None
        return message

    try:
        msg = wait_for(
            poll,
            f"TF transform from '{source_frame}' to '{target_frame}'",
            policy,
            lambda: stopped() or rospy.is_shutdown(),
            rospy.logwarn,
        )
    finally:
        listener.unregister()
    return None if msg is None else transform_from_msg(msg).child_to_parent


def lookup_extrinsic(
    laser_frame: str,
    camera_frame: str,
    policy: WaitPolicy,
    stopped: Callable[[], bool] = lambda: False,
) -> Extrinsic | None:
    """The laser→camera-optical extrinsic from TF, waiting for it as ``policy`` says.

    TF's ``lookup_transform(camera, laser)`` maps laser-frame points into the camera frame,
    which is exactly :class:`Extrinsic`'s ``X_cam = R·X_laser + t`` (optical convention).
    ``init_node`` must have been called. Returns ``None`` when ``stopped()`` (or a ROS
    shutdown) ends the wait.

    Raises:
        RosError: the transform is not available within ``policy.timeout_s`` (when set).
    """
    transform = _lookup(camera_frame, laser_frame, policy, stopped)
    return None if transform is None else Extrinsic(transform, ProjectionConvention.OPTICAL)


def lookup_mount(
    base_frame: str, laser_frame: str, policy: WaitPolicy, stopped: Callable[[], bool]
) -> Pose2D | None:
    """The laser's planar pose on the robot base from TF: x, y (metres) and yaw (radians) of
    ``laser_frame`` in ``base_frame``.

    ``None`` when ``stopped()`` ends the wait, or when the transform does not come within
    ``policy.timeout_s`` (a warning on the ROS log says so).
    """
    try:
        transform = _lookup(base_frame, laser_frame, policy, stopped)
    except RosError as err:
        import_rospy().logwarn(f"{err}: tracks take the laser to be at the base's origin")
        return None
    return None if transform is None else Pose2D.from_transform(transform)
