"""Waiting for what a node needs before its first frame (camera_info, a TF transform).

A ROS node does not exit when a driver comes up after it: it waits, and says on its log what
it is waiting for. :func:`wait_for` is that loop, shared by the camera wait of
:class:`~lcfusion.adapters.ros.source.RosSensorSource` and the TF lookup of
:func:`~lcfusion.adapters.ros.tf.lookup_extrinsic`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

from lcfusion.errors import RosError

__all__ = ["WaitPolicy", "wait_for"]

T = TypeVar("T")


@dataclass(frozen=True)
class WaitPolicy:
    """How long to wait for a resource, and how often to say so.

    Attributes:
        timeout_s: give up (:class:`RosError`) after this long, seconds; ``0``: never give up.
        warn_every_s: log a warning after each such interval still waiting, seconds.
        poll_s: the longest single wait between checks of the stop flag, seconds.
    """

    timeout_s: float = 0.0
    warn_every_s: float = 5.0
    poll_s: float = 0.1


def wait_for(
    poll: Callable[[float], T | None],
    what: str,
    policy: WaitPolicy,
    stopped: Callable[[], bool],
    warn: Callable[[str], None],
) -> T | None:
    """Call ``poll(seconds)`` until it returns a value; ``None`` once ``stopped()`` holds.

    ``poll(seconds)`` looks for the resource, waiting up to ``seconds`` (wall time) for it,
    and returns it or ``None``. Every ``policy.warn_every_s`` without it, ``warn`` gets a
    line such as ``still waiting for camera_info on /camera/camera_info (10 s)``.

    Raises:
        RosError: ``policy.timeout_s`` is set and passed without the resource.
    """
    start = time.monotonic()
    next_warning = start + policy.warn_every_s
    while not stopped():
        now = time.monotonic()
        if policy.timeout_s and now - start >= policy.timeout_s:
            msg = f"no {what} within {policy.timeout_s:g} s"
            raise RosError(msg)
        if now >= next_warning:
            warn(f"still waiting for {what} ({now - start:.0f} s)")
            next_warning += policy.warn_every_s
        wait = min(policy.poll_s, next_warning - now)
        if policy.timeout_s:
            wait = min(wait, start + policy.timeout_s - now)
        found = poll(max(wait, 0.0))
        if found is not None:
            return found
    return None
