"""Odometry poses by stamp: interpolation, the ends, bounded memory."""

from __future__ import annotations

import math

import pytest

from lcfusion.core.pose_history import PoseHistory
from lcfusion.core.types import Pose2D


def test_a_stamp_between_two_poses_gets_their_interpolation() -> None:
    history = PoseHistory()
    history.add(1.0, Pose2D(0.0, 0.0, 0.0))
    history.add(1.1, Pose2D(0.1, 0.2, 0.4))
    pose = history.at(1.025)
    assert pose is not None
    assert (pose.x_m, pose.y_m, pose.theta_rad) == pytest.approx((0.025, 0.05, 0.1))


def test_the_heading_is_interpolated_along_the_shorter_arc() -> None:
    history = PoseHistory()
    history.add(0.0, Pose2D(0.0, 0.0, math.radians(170.0)))
    history.add(1.0, Pose2D(0.0, 0.0, math.radians(-170.0)))
    pose = history.at(0.5)
    assert pose is not None
    assert abs(pose.theta_rad) == pytest.approx(math.pi)


def test_after_the_newest_pose_the_newest_before_the_oldest_none() -> None:
    history = PoseHistory()
    assert history.at(1.0) is None
    history.add(1.0, Pose2D(1.0, 0.0, 0.0))
    history.add(2.0, Pose2D(2.0, 0.0, 0.0))
    assert history.at(0.5) is None
    assert history.at(2.0) == Pose2D(2.0, 0.0, 0.0)
    assert history.at(9.0) == Pose2D(2.0, 0.0, 0.0)
    assert history.at(1.0) == Pose2D(1.0, 0.0, 0.0)


def test_only_the_last_seconds_are_kept_and_late_poses_ignored() -> None:
    history = PoseHistory(keep_s=1.0)
    for k in range(1000):
        history.add(0.01 * k, Pose2D(0.01 * k, 0.0, 0.0))
    history.add(5.0, Pose2D(-1.0, 0.0, 0.0))  # out of order: ignored
    assert history.at(8.0) is None  # fell out of the kept second
    assert len(history) <= 101
    assert history.at(9.99) == Pose2D(9.99, 0.0, 0.0)
