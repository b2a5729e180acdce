"""What flows through a run, frame by frame: sensor frames in, detection results and records out.

* :class:`SensorFrame` — what a :class:`~lcfusion.core.ports.SensorSource` delivers at one
  instant: the scan, the image paired with it, odometry, and the calibration valid for it.
* :class:`FrameResult` — what a :class:`~lcfusion.core.ports.FrameDetector` found in one frame.
* :class:`FrameRecord` — one frame's result with its run context (index, image stamp, pose,
  picture file, latency): what a :class:`~lcfusion.core.ports.DetectionSink` receives.

Every field is typed; adapters do not hang data on frames under string keys.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from lcfusion.core.types import (
    CameraModel,
    Cluster,
    Detection,
    Extrinsic,
    LaserScan,
    Pose2D,
    Twist,
    UInt8Image,
)

if TYPE_CHECKING:
    from lcfusion.core.tracking import Track

__all__ = ["FrameRecord", "FrameResult", "SensorFrame"]


@dataclass(frozen=True, eq=False)
class SensorFrame:
    """What a sensor source delivers at one instant.

    Attributes:
        stamp_s: time of the frame, seconds (the scan's stamp).
        scan: the newest laser scan (laser frame).
        image: the RGB image paired with the scan (uint8, H×W×3), or ``None``.
        image_stamp_s: the image's own stamp, seconds, or ``None``.
        pose: odometry pose (odometry frame), or ``None`` when unknown or too old.
        twist: measured body velocity, or ``None``.
        camera: the camera model valid for ``image`` (from ``camera_info`` or the simulator),
            or ``None`` when unknown.
        extrinsic: the laser→camera extrinsic valid for this frame, or ``None`` when the
            source does not know it (the caller's calibration applies).
        ground_truth: the true pose, where the source knows it (simulators), else ``None``.
        collisions: contact events so far, where the source detects them (simulators).
        arrival_s: wall-clock time (``time.time()``, seconds) at which the scan arrived,
            where the source is live.
        odom_stamp_s: stamp of the odometry the pose came from, seconds, or ``None``.
        stale: ``True`` when no new scan arrived and the source repeats its newest frame so
            that the mission's watchdog sees the data age (live sources).
        paired: the newest synchronised scan/image pair not delivered before, riding along
            with a scan-rate frame (a live source in mission mode), or ``None``.
    """

    stamp_s: float
    scan: LaserScan
    image: UInt8Image | None = None
    image_stamp_s: float | None = None
    pose: Pose2D | None = None
    twist: Twist | None = None
    camera: CameraModel | None = None
    extrinsic: Extrinsic | None = None
    ground_truth: Pose2D | None = None
    collisions: int | None = None
    arrival_s: float | None = None
    odom_stamp_s: float | None = None
    stale: bool = False
    paired: SensorFrame | None = None


@dataclass(frozen=True, eq=False)
class FrameResult:
    """What a detector found in one frame.

    Attributes:
        stamp_s: the scan's stamp, seconds.
        clusters: every cluster of the scan, nearest first (laser frame).
        selected: the clusters that went on to recognition (a subset of ``clusters``).
        detections: the kept detections, in the order of ``selected``.
        timing_ms: milliseconds per stage (the pipeline's ``TIMING_STAGES``).
        n_forward_passes: classifier calls made for this frame (0 or 1).
        n_reused: selected clusters whose predictions came from a reuse cache.
    """

    stamp_s: float
    clusters: Sequence[Cluster] = ()
    selected: Sequence[Cluster] = ()
    detections: Sequence[Detection] = ()
    timing_ms: dict[str, float] = field(default_factory=dict)
    n_forward_passes: int = 0
    n_reused: int = 0


@dataclass(frozen=True, eq=False)
class FrameRecord:
    """One processed frame as a run reports it: the result and where it came from.

    Attributes:
        result: what the detector found.
        index: the frame's number in its run (bag runs number every candidate frame in bag
            order, so a resumed run numbers them alike), or ``None``.
        image_stamp_s: the paired image's stamp, seconds, or ``None`` without an image.
        pose: the odometry pose when the frame was taken, or ``None``.
        frame_file: the picture written for the frame, relative to the run's folder, or
            ``None`` when none was written.
        latency_ms: milliseconds from the scan's arrival to the record (live runs), or
            ``None``.
        tracks: the confirmed tracks after this frame (``--tracks``), or ``None`` when the
            run does not track.
    """

    result: FrameResult
    index: int | None = None
    image_stamp_s: float | None = None
    pose: Pose2D | None = None
    frame_file: str | None = None
    latency_ms: float | None = None
    tracks: tuple[Track, ...] | None = None
