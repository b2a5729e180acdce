"""Tracking a run's clusters frame by frame: what ``detect-bag --tracks``, the demo and the
live node share.

:class:`FrameTracker` turns a frame's :class:`~lcfusion.core.frames.FrameResult` into
measurements for a :class:`~lcfusion.core.ports.Tracker` — every cluster centroid, the ones
the classifier saw carrying their detection's class tally (the boxes' summed top-k
probabilities) into their track's vote — and hands back the result with each detection's
``track_id`` and the confirmed tracks.

The frame of the tracks is fixed for a run: ``world_frame`` (``odom``) when the source has
odometry (said by the caller, or else when the first frame carries a pose), so that a
track's position and velocity are the object's own and not the robot's motion; else the
laser's frame. In the world frame a laser point ``p`` (laser frame) is at
``pose ∘ mount ∘ p``, ``mount`` being the laser's pose on the robot base (x forward, y left,
metres; yaw, radians).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from lcfusion.core.frames import FrameResult, SensorFrame
from lcfusion.core.ports import Tracker
from lcfusion.core.tracking import Measurement, Track
from lcfusion.core.types import Detection, FloatArray, Pose2D

__all__ = ["FrameTracker", "TrackedFrame", "laser_point_in_world", "laser_points_in_world"]


@dataclass(frozen=True)
class TrackedFrame:
    """A frame's result after tracking.

    Attributes:
        result: the detector's result, each detection carrying its ``track_id`` and
            ``track_label`` (``None`` while its track is tentative).
        tracks: the confirmed tracks after the frame.
    """

    result: FrameResult
    tracks: tuple[Track, ...]


def laser_point_in_world(
    pose: Pose2D, mount: Pose2D, x_m: float, y_m: float
) -> tuple[float, float]:
    """A laser-frame point in the world frame: ``pose ∘ mount ∘ (x, y)``, metres."""
    cm, sm = math.cos(mount.theta_rad), math.sin(mount.theta_rad)
    bx, by = mount.x_m + cm * x_m - sm * y_m, mount.y_m + sm * x_m + cm * y_m
    cp, sp = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
    return pose.x_m + cp * bx - sp * by, pose.y_m + sp * bx + cp * by


def laser_points_in_world(points_m: FloatArray, pose: Pose2D, mount: Pose2D) -> FloatArray:
    """(K, 2) laser-frame points in the world frame (``pose ∘ mount``), metres: where the
    tracks of a world-frame run put them."""
    points = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
    return np.array(
        [laser_point_in_world(pose, mount, float(x), float(y)) for x, y in points]
    ).reshape(-1, 2)


class FrameTracker:
    """Tracks the clusters of each frame (see the module docstring).

    Args:
        make_tracker: builds the tracker for the name of the frame the run tracks in.
        mount: the laser's pose on the robot base, or a function giving it for the laser's
            frame name at the first frame (a bag's TF tree); ``None`` (either way): at the
            base's origin.
        world_frame: the odometry frame's name.
        in_world: track in the world frame (``True``), in the laser frame (``False``), or as
            the first frame says (``None``: world when it carries a pose).
    """

    def __init__(
        self,
        make_tracker: Callable[[str], Tracker],
        mount: Pose2D | Callable[[str], Pose2D | None] | None = None,
        world_frame: str = "odom",
        in_world: bool | None = None,
    ) -> None:
        self._make_tracker = make_tracker
        self._given_world = in_world
        self._find_mount = mount
        self._mount = Pose2D(0.0, 0.0, 0.0)
        self._world_frame = world_frame
        self._tracker: Tracker | None = None
        self._in_world = False
        self._tracks: tuple[Track, ...] = ()
        self._frame_name = ""

    @property
    def tracks(self) -> tuple[Track, ...]:
        """The confirmed tracks after the last frame tracked."""
        return self._tracks

    def update(self, frame: SensorFrame, result: FrameResult) -> TrackedFrame:
        """Track ``result``'s clusters (the detector's result for ``frame``).

        A frame without a pose in a run tracking in the world frame moves no track: its
        result comes back without track ids, beside the tracks as they were.

        Raises:
            TrackingError: the frame's stamp is earlier than the previous one's (the tracks
                stay as they were; the caller may go on with the next frame).
        """
        if self._tracker is None:
            given = self._given_world
            self._in_world = frame.pose is not None if given is None else given
            self._frame_name = self._world_frame if self._in_world else frame.scan.frame_id
            self._tracker = self._make_tracker(self._frame_name)
            found = self._find_mount
            if callable(found):
                found = found(frame.scan.frame_id)
            if found is not None:
                self._mount = found
        pose = frame.pose
        if self._in_world and pose is None:
            return TrackedFrame(result, self._tracks)
        scores = {d.cluster.label: dict(_tally(d)) for d in result.detections}
        measurements = []
        for cluster in result.clusters:
            x, y = float(cluster.centroid_laser_m[0]), float(cluster.centroid_laser_m[1])
            if pose is not None and self._in_world:
                x, y = laser_point_in_world(pose, self._mount, x, y)
            measurements.append(Measurement(x, y, scores.get(cluster.label, {})))
        tracks = self._tracker.update(frame.stamp_s, measurements)
        self._tracks = tuple(track for track in tracks if track.confirmed)
        return TrackedFrame(_with_track_ids(result, tracks), self._tracks)


def _tally(detection: Detection) -> Sequence[tuple[str, float]]:
    """What a detection adds to its track's vote: its class tally, or its label alone."""
    return detection.class_scores or ((detection.label, detection.score),)


def _with_track_ids(result: FrameResult, tracks: Sequence[Track]) -> FrameResult:
    """``result`` with each detection's ``track_id`` and ``track_label`` (its cluster's
    confirmed track's)."""
    index_of = {cluster.label: index for index, cluster in enumerate(result.clusters)}
    track_of = {t.measurement: t for t in tracks if t.measurement is not None and t.confirmed}
    detections = []
    for detection in result.detections:
        track = track_of.get(index_of.get(detection.cluster.label, -1))
        detections.append(
            detection
            if track is None
            else dataclasses.replace(detection, track_id=track.id, track_label=track.label)
        )
    return dataclasses.replace(result, detections=detections)
