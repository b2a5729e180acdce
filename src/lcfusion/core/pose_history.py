"""The robot's recent odometry poses, and its pose at any stamp among them (interpolated).

A scan is stamped between two odometry messages; its pose is the linear interpolation of
theirs (x and y linearly, the heading along the shorter arc). A stamp after the newest pose
takes the newest (odometry comes at 20-50 Hz: the error is at most one period's motion); a
stamp before the oldest kept pose has none. Only the poses of the last ``keep_s`` seconds
are kept, so memory does not grow with a run's length.
"""

from __future__ import annotations

import bisect
import math
from collections import deque

from lcfusion.core.types import Pose2D

__all__ = ["PoseHistory"]


class PoseHistory:
    """Odometry poses by stamp (see the module docstring).

    Args:
        keep_s: how far behind the newest stamp poses are kept, seconds.
    """

    def __init__(self, keep_s: float = 2.0) -> None:
        self._keep_s = keep_s
        self._stamps: deque[float] = deque()
        self._poses: deque[Pose2D] = deque()

    def __len__(self) -> int:
        """How many poses are kept."""
        return len(self._stamps)

    def add(self, stamp_s: float, pose: Pose2D) -> None:
        """Add a pose (odometry frame) stamped ``stamp_s``; one older than the newest is
        ignored (odometry out of order)."""
        if not math.isfinite(stamp_s) or (self._stamps and stamp_s < self._stamps[-1]):
            return
        self._stamps.append(stamp_s)
        self._poses.append(pose)
        while self._stamps and self._stamps[0] < stamp_s - self._keep_s:
            self._stamps.popleft()
            self._poses.popleft()

    def at(self, stamp_s: float) -> Pose2D | None:
        """The pose at ``stamp_s``: interpolated between the poses around it, the newest
        after the last, ``None`` before the first (or with none)."""
        if not self._stamps or stamp_s < self._stamps[0]:
            return None
        after = bisect.bisect_left(self._stamps, stamp_s)
        if after >= len(self._stamps):
            return self._poses[-1]
        if self._stamps[after] == stamp_s or after == 0:
            return self._poses[after]
        t0, t1 = self._stamps[after - 1], self._stamps[after]
        p0, p1 = self._poses[after - 1], self._poses[after]
        f = (stamp_s - t0) / (t1 - t0)
        turn = math.atan2(
            math.sin(p1.theta_rad - p0.theta_rad), math.cos(p1.theta_rad - p0.theta_rad)
        )
        theta = p0.theta_rad + f * turn
        return Pose2D(
            p0.x_m + f * (p1.x_m - p0.x_m),
            p0.y_m + f * (p1.y_m - p0.y_m),
            math.atan2(math.sin(theta), math.cos(theta)),
        )
