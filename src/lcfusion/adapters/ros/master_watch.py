"""Registering the node again when the ROS master restarts.

rospy registers a node's topics once, at start: after a ``rosmaster`` restart the new master
knows nothing of them, so a subscriber started afterwards never finds the node's outputs, and
a driver restarted afterwards is never connected to its inputs (connections made before the
restart keep working: they are between the nodes). :class:`MasterWatch` watches the master's
pid and, when it changes, announces every publication and subscription again through rospy's
own registration path (the listeners its ``RegManager`` uses, which also connect the node to
the publishers the new master names).
"""

from __future__ import annotations

import threading

from lcfusion.adapters.ros.environment import import_ros_module, import_rospy

__all__ = ["MasterWatch"]


class MasterWatch:
    """A daemon thread that registers this node again with a restarted ROS master.

    While the master does not answer, the node keeps running on its existing connections and
    one warning says so; once a master answers with another pid, every topic and service is
    registered again and an info line says so. ``init_node`` must have been called.
    """

    def __init__(self, period_s: float = 1.0) -> None:
        """Start watching, checking the master every ``period_s`` seconds."""
        self._period_s = period_s
        self._stop = threading.Event()
        rosgraph = import_ros_module("rosgraph")
        self._master = rosgraph.Master(import_rospy().get_name())
        self._unreachable = (OSError, rosgraph.MasterException)
        self._pid: int | None = self._master_pid()
        self.reregistrations = 0
        self._thread = threading.Thread(target=self._run, name="lcfusion-master-watch", daemon=True)
        self._thread.start()

    def _master_pid(self) -> int | None:
        try:
            pid: int = self._master.getPid()
        except self._unreachable:
            return None
        return pid

    def _run(self) -> None:
        rospy = import_rospy()
        warned = False
        while not self._stop.wait(self._period_s) and not rospy.is_shutdown():
            pid = self._master_pid()
            if pid is None:
                if not warned:
                    rospy.logwarn(
                        "the ROS master does not answer; running on the existing connections "
                        "and registering again when it is back"
                    )
                    warned = True
                continue
            warned = False
            if pid != self._pid:
                self._register_again()
                rospy.loginfo(f"the ROS master restarted (pid {pid}): registered again")
                self._pid = pid

    def _register_again(self) -> None:
        """Announce every publication, subscription and service to the current master."""
        registration = import_ros_module("rospy.impl.registration")
        kinds = registration.Registration
        listeners = registration.get_registration_listeners()
        topics = registration.get_topic_manager()
        for name, data_type in topics.get_publications():
            listeners.notify_added(name, data_type, kinds.PUB)
        for name, data_type in topics.get_subscriptions():
            listeners.notify_added(name, data_type, kinds.SUB)
        for name, uri in registration.get_service_manager().get_services():
            listeners.notify_added(name, uri, kinds.SRV)
        self.reregistrations += 1

    def close(self) -> None:
        """Stop watching (the thread ends within one period)."""
        self._stop.set()
