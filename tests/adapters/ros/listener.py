"""Prints every ``std_msgs/String`` of a topic, one per line (a subscriber in its own process).

python tests/adapters/ros/listener.py TOPIC
"""

from __future__ import annotations

import sys
from typing import Any

from lcfusion.adapters.ros import import_ros_module, import_rospy


def main() -> None:
    """Subscribe to ``sys.argv[1]`` and print each message's data until shut down."""
    rospy = import_rospy()
    std_msgs = import_ros_module("std_msgs.msg")
    rospy.init_node("lcfusion_listener", anonymous=True)

    def show(msg: Any) -> None:
        print(msg.data, flush=True)

    rospy.Subscriber(sys.argv[1], std_msgs.String, show, queue_size=100)
    rospy.spin()


if __name__ == "__main__":
    main()
