"""The :class:`~lcfusion.core.ports.Clock` of a ROS node: ROS time (sim time when enabled)."""

from __future__ import annotations

from lcfusion.adapters.ros.environment import import_rospy

__all__ = ["RosClock"]


class RosClock:
    """ROS time: ``/clock`` when ``use_sim_time`` is set, else wall time (``init_node`` first)."""

    def now(self) -> float:
        """ROS time, seconds."""
        return float(import_rospy().get_time())

    def sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` of ROS time; returns early (without raising) on shutdown."""
        rospy = import_rospy()
        try:
            rospy.sleep(seconds)
        except rospy.ROSInterruptException:
            return
