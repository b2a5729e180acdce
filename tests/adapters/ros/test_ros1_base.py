"""The ROS robot base and clock on a real master (commands received by a real subscriber)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import pytest
from ros_helpers import TopicRecorder, wait_until

from lcfusion.adapters.ros import RosClock, RosRobotBase
from lcfusion.core.types import Twist

pytestmark = pytest.mark.ros

Record = Callable[[str, Any], TopicRecorder]


def _base(topic: str, timeout_s: float = 0.3) -> RosRobotBase:
    return RosRobotBase(topic, command_timeout_s=timeout_s)


def _twists(recorder: TopicRecorder) -> list[tuple[float, float]]:
    return [(m.linear.x, m.angular.z) for _, m in recorder.snapshot()]


def test_sent_commands_arrive_as_geometry_twist(rospy_node: Any, record: Record) -> None:
    geometry_msgs = __import__("geometry_msgs.msg", fromlist=["Twist"])
    received = record("/test_base/cmd_vel", geometry_msgs.Twist)
    base = _base("/test_base/cmd_vel")
    assert base.wait_for_subscribers(1, 5.0)
    base.send(Twist(0.3, -0.2))
    wait_until(lambda: received.count() >= 1, 5.0, "the first command")
    assert _twists(received)[0] == pytest.approx((0.3, -0.2))
    base.stop()


def test_base_publishes_zero_when_commands_stop_coming(rospy_node: Any, record: Record) -> None:
    geometry_msgs = __import__("geometry_msgs.msg", fromlist=["Twist"])
    received = record("/test_watchdog/cmd_vel", geometry_msgs.Twist)
    base = _base("/test_watchdog/cmd_vel", timeout_s=0.3)
    assert base.wait_for_subscribers(1, 5.0)
    base.send(Twist(0.5, 0.0))
    sent_at = time.monotonic()
    wait_until(lambda: (0.0, 0.0) in _twists(received), 3.0, "a zero command from the timer")
    # The timer ticks every timeout/2, so the zero comes within 1.5 timeouts (+ scheduling).
    assert time.monotonic() - sent_at < 0.3 * 1.5 + 0.3
    assert _twists(received)[-1] == (0.0, 0.0)
    assert base.last_command == Twist()
    base.stop()


def test_stop_publishes_zero_last_and_refuses_later_commands(
    rospy_node: Any, record: Record
) -> None:
    geometry_msgs = __import__("geometry_msgs.msg", fromlist=["Twist"])
    received = record("/test_stop/cmd_vel", geometry_msgs.Twist)
    base = _base("/test_stop/cmd_vel", timeout_s=5.0)
    assert base.wait_for_subscribers(1, 5.0)
    base.send(Twist(0.4, 0.1))
    base.stop()
    base.send(Twist(0.4, 0.1))
    wait_until(lambda: received.count() >= 2, 5.0, "two commands")
    assert _twists(received) == [pytest.approx((0.4, 0.1)), (0.0, 0.0)]


def test_ros_clock_follows_wall_time_without_sim_time(rospy_node: Any) -> None:
    clock = RosClock()
    start = clock.now()
    assert start == pytest.approx(time.time(), abs=0.5)
    clock.sleep(0.05)
    assert clock.now() - start >= 0.05
