"""The :class:`~lcfusion.core.ports.RobotBase` of a ROS robot: ``geometry_msgs/Twist`` commands."""

from __future__ import annotations

import threading
import time
import warnings

from lcfusion.adapters.ros.environment import RospyTypes, import_ros_module, import_rospy
from lcfusion.adapters.ros.messages import twist_to_msg
from lcfusion.core.types import Twist

__all__ = ["RosRobotBase"]


class RosRobotBase:
    """Publishes velocity commands on a cmd_vel topic, with a watchdog of its own.

    The publisher is synchronous (no queue), so a command, and in particular the final zero
    velocity of :meth:`stop`, is on the wire when :meth:`send` returns. A timer publishes zero
    velocity whenever no command was sent for ``command_timeout_s`` — a second watchdog behind
    the controller's, for a loop that stalls (a slow classifier, a hung callback). Limits are
    the controller's job; this class sends what it is given.
    """

    def __init__(self, cmd_vel_topic: str, command_timeout_s: float = 0.5) -> None:
        """Advertise ``cmd_vel_topic`` (``init_node`` must have been called)."""
        rospy = import_rospy()
        geometry_msgs = import_ros_module("geometry_msgs.msg")
        self._types = RospyTypes()
        with warnings.catch_warnings():
            # rospy warns when queue_size is omitted; synchronous publishing is deliberate here.
            warnings.simplefilter("ignore", SyntaxWarning)
            self._publisher = rospy.Publisher(cmd_vel_topic, geometry_msgs.Twist)
        self._lock = threading.Lock()
        self._timeout_s = command_timeout_s
        self._last_send = time.monotonic()
        self._last = Twist()
        self._stopped = False
        self._timer = rospy.Timer(rospy.Duration.from_sec(command_timeout_s / 2.0), self._on_timer)

    @property
    def last_command(self) -> Twist:
        """The last command published."""
        with self._lock:
            return self._last

    def send(self, command: Twist) -> None:
        """Publish ``command`` (m/s forward, rad/s CCW); ignored after :meth:`stop`."""
        with self._lock:
            if self._stopped:
                return
            self._publish(command)

    def _publish(self, command: Twist) -> None:
        self._publisher.publish(twist_to_msg(command, self._types))
        self._last = command
        self._last_send = time.monotonic()

    def _on_timer(self, _event: object) -> None:
        with self._lock:
            idle = time.monotonic() - self._last_send
            moving = self._last != Twist()
            if not self._stopped and moving and idle > self._timeout_s:
                self._publish(Twist())

    def stop(self) -> None:
        """Publish zero velocity as the final command and refuse any later ones."""
        self._timer.shutdown()
        with self._lock:
            self._stopped = True
            self._publish(Twist())

    def wait_for_subscribers(self, count: int, timeout_s: float) -> bool:
        """Wait until ``count`` subscribers are connected; ``False`` on timeout."""
        deadline = time.monotonic() + timeout_s
        while self._publisher.get_num_connections() < count:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True
