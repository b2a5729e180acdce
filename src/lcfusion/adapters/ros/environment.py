"""The ROS 1 environment: importing rospy, its message classes, starting the node, parameters.

**Install path.** ROS 1 comes from Debian's own packages (``scripts/install-ros.sh``), built
for Debian's system ``python3``. rospy and the message packages are pure Python, so
:func:`import_rospy` makes them importable from the project's virtual environment by appending
Debian's ``dist-packages`` directory (``/usr/lib/python3/dist-packages``, or
``$LCFUSION_ROS_DIST_PACKAGES``) to the *end* of ``sys.path``: the venv's own numpy, PyYAML …
keep precedence. Nothing is imported before a function here is called, so importing this
module works on a machine without ROS.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from lcfusion.errors import RosError

__all__ = [
    "DEBIAN_DIST_PACKAGES",
    "INSTALL_HINT",
    "RospyTypes",
    "import_ros_module",
    "import_rospy",
    "init_node",
    "read_private_params",
    "ros_available",
]

#: Where Debian installs ROS 1's Python packages for its system ``python3``.
DEBIAN_DIST_PACKAGES = Path("/usr/lib/python3/dist-packages")
#: The one-line fix printed whenever ROS 1 is missing (the checkout's scripts/install-ros.sh
#: installs the same packages; an installed wheel has no scripts/).
INSTALL_HINT = (
    "install ROS 1 from Debian: apt install ros-core python3-rospy python3-rosbag "
    "python3-sensor-msgs python3-nav-msgs python3-geometry-msgs python3-visualization-msgs "
    "python3-tf2-ros (a checkout's scripts/install-ros.sh does it)"
)


def _dist_packages() -> Path:
    return Path(os.environ.get("LCFUSION_ROS_DIST_PACKAGES", str(DEBIAN_DIST_PACKAGES)))


def import_rospy() -> Any:
    """Import and return :mod:`rospy`, appending Debian's dist-packages to ``sys.path`` if needed.

    Raises:
        RosError: rospy is importable neither from the environment nor from Debian's
            dist-packages directory; the message says how to install it.
    """
    try:
        return importlib.import_module("rospy")
    except ImportError:
        pass
    directory = str(_dist_packages())
    if directory not in sys.path:
        sys.path.append(directory)
        importlib.invalidate_caches()
    try:
        return importlib.import_module("rospy")
    except ImportError as err:
        msg = f"rospy is not importable (also looked in {directory}): {err}; {INSTALL_HINT}"
        raise RosError(msg) from err


def ros_available() -> bool:
    """Whether rospy can be imported (after the Debian dist-packages fallback)."""
    try:
        import_rospy()
    except RosError:
        return False
    return True


def import_ros_module(name: str) -> Any:
    """Import a ROS Python module (``sensor_msgs.msg``, ``tf2_ros`` …) after rospy's path set-up.

    Raises:
        RosError: rospy is missing (see :func:`import_rospy`).
    """
    import_rospy()
    return importlib.import_module(name)


class RospyTypes:
    """:class:`~lcfusion.adapters.ros.messages.MessageTypes` over rospy's message classes.

    Arrays become lists (``uint8[]`` becomes ``bytes``), times ``rospy.Time``, as rospy
    serialises them.
    """

    def __init__(self) -> None:
        """Import rospy (raises :class:`RosError` without it)."""
        self._rospy = import_rospy()
        self._classes: dict[str, Any] = {}

    def new(self, msgtype: str, /, **fields: Any) -> Any:
        """A rospy message of ``msgtype`` (``sensor_msgs/LaserScan``) with ``fields``."""
        cls = self._classes.get(msgtype)
        if cls is None:
            package, name = msgtype.split("/")
            cls = getattr(import_ros_module(f"{package}.msg"), name)
            self._classes[msgtype] = cls
        return cls(**fields)

    def time(self, sec: int, nanosec: int) -> Any:
        """A ``rospy.Time``."""
        return self._rospy.Time(sec, nanosec)

    def duration(self, sec: int, nanosec: int) -> Any:
        """A ``rospy.Duration``."""
        return self._rospy.Duration(sec, nanosec)

    def array(self, values: ArrayLike, dtype: type[np.generic]) -> object:
        """``bytes`` for ``uint8[]``, else a list of ``dtype`` values."""
        array = np.asarray(values, dtype=dtype)
        if array.dtype == np.uint8:
            return array.tobytes()
        values_list: list[object] = array.reshape(-1).tolist()
        return values_list


def read_private_params() -> dict[str, object]:
    """The node's private (``~``) ROS parameters as a nested dict (``{}`` when none are set)."""
    rospy = import_rospy()
    prefix = rospy.resolve_name("~").rstrip("/") + "/"
    nested: dict[str, object] = {}
    for name in rospy.get_param_names():
        if not name.startswith(prefix):
            continue
        node = nested
        *parents, leaf = name[len(prefix) :].split("/")
        for parent in parents:
            child = node.setdefault(parent, {})
            assert isinstance(child, dict)
            node = child
        node[leaf] = rospy.get_param(name)
    return nested


def init_node(name: str, argv: Sequence[str] | None = None) -> None:
    """Register this process with the ROS master as node ``name`` (``__name:=`` remaps apply).

    rospy's own signal handlers are disabled: the caller owns SIGINT, so that the last thing a
    mission publishes is a zero velocity (see
    :meth:`~lcfusion.adapters.ros.base.RosRobotBase.stop`). A
    :class:`~lcfusion.adapters.ros.master_watch.MasterWatch` registers the node again if the
    master restarts.

    Raises:
        RosError: rospy is missing, or no ROS master answers at ``$ROS_MASTER_URI``.
    """
    rospy = import_rospy()
    rosgraph = import_ros_module("rosgraph")
    uri = rosgraph.get_master_uri()
    if not rosgraph.is_master_online(uri):
        raise RosError(f"no ROS master at ROS_MASTER_URI={uri}; start one with roscore")
    rospy.init_node(name, argv=list(argv) if argv is not None else None, disable_signals=True)
    from lcfusion.adapters.ros.master_watch import MasterWatch

    MasterWatch()
