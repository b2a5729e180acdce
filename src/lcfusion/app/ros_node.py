"""The live ROS 1 node's services: detection on every synchronised pair, and the mission.

``lcfusion ros detect`` and ``lcfusion ros navigate`` come here; so can a user's own script.
The services receive their ports (:class:`LivePorts`, a robot base and a clock), which
:mod:`lcfusion.app.bootstrap` (``build_ros_detect``, ``build_ros_navigate``) builds over ROS
topics and tests build from fakes. Settings: :class:`lcfusion.app.config.RosNodeConfig`.

In mission mode the node runs :func:`lcfusion.app.mission.run_mission` unchanged over the live
ports: every scan drives the controller (its watchdog stops the robot when scans or odometry
go stale), the newest synchronised scan/image pair riding along with a scan
(:attr:`SensorFrame.paired`) goes through the detector, and the last command sent is always
zero velocity (goal reached, timeout, SIGINT or SIGTERM).
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Protocol

from lcfusion.adapters.formats.image import save_image_rgb
from lcfusion.adapters.render import annotate_detections
from lcfusion.app.config import NavigationSettings
from lcfusion.app.mission import CaptureCallback, MissionResult, run_mission, write_trajectory_csv
from lcfusion.app.tracking import FrameTracker
from lcfusion.core.frames import FrameRecord, FrameResult, SensorFrame
from lcfusion.core.ports import Clock, DetectionSink, FrameDetector, RobotBase, SensorSource
from lcfusion.core.sync import SyncReport
from lcfusion.core.types import CameraModel, Detection, Extrinsic, Pose2D, UInt8Image
from lcfusion.errors import ImageError, TrackingError

__all__ = [
    "AnnotatedImageSink",
    "DetectRunSummary",
    "DetectorProvider",
    "LivePorts",
    "LiveSource",
    "StoppableBase",
    "install_stop_handlers",
    "run_detect",
    "run_navigate",
]


class LiveSource(SensorSource, Protocol):
    """A live sensor source (:class:`~lcfusion.adapters.ros.source.RosSensorSource`)."""

    @property
    def sync_report(self) -> SyncReport:
        """The synchroniser's counts."""
        ...

    @property
    def frames_skipped(self) -> int:
        """Pairs passed over because the consumer was busy with an older one."""
        ...

    @property
    def errors(self) -> Mapping[str, int]:
        """Dropped messages by error class name."""
        ...

    @property
    def stop_requested(self) -> bool:
        """Whether a stop was requested (the source ends soon)."""
        ...

    def wait_for_camera(self, timeout_s: float | None = None) -> CameraModel | None:
        """The first camera model, or ``None`` when a stop ends the wait."""
        ...

    def request_stop(self) -> None:
        """Make :meth:`read` return ``None`` soon; safe in a signal handler."""
        ...

    def close(self) -> None:
        """Release the source."""
        ...


class AnnotatedImageSink(DetectionSink, Protocol):
    """A detection sink that also publishes annotated images (the ROS sink)."""

    def wants_image(self) -> bool:
        """Whether an annotated image would be seen (drawing it is not free)."""
        ...

    def publish_image(self, rgb: UInt8Image, stamp_s: float, frame_id: str) -> None:
        """Publish an RGB image (H×W×3 uint8) stamped ``stamp_s`` in ``frame_id``."""
        ...


class DetectorProvider(Protocol):
    """The detector for a calibration (:class:`lcfusion.app.bootstrap.DetectorCache`)."""

    def detector_for(self, camera: CameraModel, extrinsic: Extrinsic) -> FrameDetector:
        """A detector for ``camera`` and ``extrinsic`` (rebuilt only when they change)."""
        ...


class StoppableBase(RobotBase, Protocol):
    """A robot base whose last command can be made final (zero velocity)."""

    def stop(self) -> None:
        """Send zero velocity and refuse any later command."""
        ...


@dataclass(frozen=True)
class LivePorts:
    """What the live services run on.

    Attributes:
        source: the live frames.
        detectors: the detector for each frame's calibration.
        open_sink: ``open_sink(laser_frame)`` opens the sink for records, markers in the
            frame of the scans (``laser_frame``, the first scan's ``header.frame_id``).
        resolve_extrinsic: ``resolve_extrinsic(laser_frame, camera_frame, stopped)``: the
            laser→camera extrinsic for the frames of the first scan and the first
            ``camera_info``, waiting for it until it comes or ``stopped()`` holds (``None``).
        start_tracking: ``start_tracking(laser_frame, stopped)``: the tracker of the run's
            clusters, or ``None`` for a run that does not track.
    """

    source: LiveSource
    detectors: DetectorProvider
    open_sink: Callable[[str], AnnotatedImageSink]
    resolve_extrinsic: Callable[[str, str, Callable[[], bool]], Extrinsic | None]
    start_tracking: Callable[[str, Callable[[], bool]], FrameTracker] | None = None


def install_stop_handlers(stop: Callable[[], None]) -> None:
    """Call ``stop`` on SIGINT and SIGTERM (main thread only; a no-op elsewhere).

    ``stop`` runs inside the signal handler, so it must not take locks: it should only set
    flags (:meth:`LiveSource.request_stop` does).
    """
    if threading.current_thread() is not threading.main_thread():
        return

    def handler(_signum: int, _frame: FrameType | None) -> None:
        stop()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


@dataclass
class DetectRunSummary:
    """What a detection run did.

    Attributes:
        frames: scan/image pairs processed.
        detections: detections published, all frames together.
        latency_ms: per frame whose arrival is known, milliseconds from the scan's arrival
            to its record (includes the wait for the partner image).
        sync: the synchroniser's report (``SyncReport.as_dict``).
        frames_skipped: pairs passed over because the pipeline was still busy with an older
            one (the node always takes the newest pair).
        errors: dropped messages and frames, by error class.
        tracks: confirmed tracks the run saw (distinct ids; 0 when it does not track).
    """

    frames: int = 0
    detections: int = 0
    latency_ms: list[float] = field(default_factory=list)
    sync: dict[str, object] = field(default_factory=dict)
    frames_skipped: int = 0
    errors: dict[str, int] = field(default_factory=dict)
    tracks: int = 0


def _count(errors: dict[str, int] | None, err: Exception) -> None:
    if errors is not None:
        errors[type(err).__name__] = errors.get(type(err).__name__, 0) + 1


def _detect(
    frame: SensorFrame,
    detectors: DetectorProvider,
    extrinsic: Extrinsic,
    errors: dict[str, int] | None = None,
    tracking: FrameTracker | None = None,
) -> FrameRecord | None:
    """The record of a frame with an image, or ``None`` (no image, or the image rejected:
    counted in ``errors`` when given); with ``tracking``, the record carries the tracks (a
    frame stamped before the last moves none, counted as a ``TrackingError``)."""
    if frame.image is None or frame.camera is None:
        return None
    try:
        result = detectors.detector_for(frame.camera, extrinsic)(frame)
    except ImageError as err:
        _count(errors, err)
        return None
    tracks = None
    if tracking is not None:
        try:
            tracked = tracking.update(frame, result)
            result, tracks = tracked.result, tracked.tracks
        except TrackingError as err:
            _count(errors, err)
            tracks = tracking.tracks
    latency_ms = None if frame.arrival_s is None else (time.time() - frame.arrival_s) * 1e3
    return FrameRecord(
        result,
        image_stamp_s=frame.image_stamp_s,
        pose=frame.pose,
        latency_ms=latency_ms,
        tracks=tracks,
    )


def _start_tracking(ports: LivePorts, laser_frame: str) -> FrameTracker | None:
    if ports.start_tracking is None:
        return None
    return ports.start_tracking(laser_frame, lambda: ports.source.stop_requested)


def _publish_annotated(
    sink: AnnotatedImageSink, frame: SensorFrame, detections: Sequence[Detection]
) -> UInt8Image | None:
    """Draw ``detections`` on the frame's image and publish it; the picture, or ``None``."""
    if frame.image is None or frame.camera is None:
        return None
    image = annotate_detections(frame.image, detections)
    sink.publish_image(image, frame.stamp_s, frame.camera.frame_id)
    return image


def run_detect(ports: LivePorts, annotate: bool = True) -> DetectRunSummary:
    """Detect on every synchronised scan/image pair until the source ends; publish each record.

    Waits for the first camera model and pair, resolves the extrinsic for their frames (each
    wait warning on the ROS log while it lasts, and ended by a stop), opens the sink, then
    writes one :class:`FrameRecord` per pair (with the image stamp, the pose
    and the latency) and, with ``annotate`` and a subscriber, the annotated image. Returns
    when SIGINT/SIGTERM arrives or the source ends; the source and the sink are closed.

    Raises:
        RosError: no camera_info or extrinsic within the wait's timeout (when one is set).
    """
    source = ports.source
    install_stop_handlers(source.request_stop)
    summary = DetectRunSummary()
    sink: AnnotatedImageSink | None = None
    try:
        camera = source.wait_for_camera()
        frame = source.read() if camera is not None else None
        if camera is None or frame is None:
            return summary
        extrinsic = ports.resolve_extrinsic(
            frame.scan.frame_id, camera.frame_id, lambda: source.stop_requested
        )
        if extrinsic is None:
            return summary
        tracking = _start_tracking(ports, frame.scan.frame_id)
        sink = ports.open_sink(frame.scan.frame_id)
        seen: set[int] = set()
        while frame is not None:
            record = _detect(frame, ports.detectors, extrinsic, summary.errors, tracking)
            if record is not None:
                seen.update(t.id for t in record.tracks or () if t.id is not None)
                summary.tracks = len(seen)
                sink.write(record)
                if annotate and sink.wants_image():
                    _publish_annotated(sink, frame, record.result.detections)
                summary.frames += 1
                summary.detections += len(record.result.detections)
                if record.latency_ms is not None:
                    summary.latency_ms.append(record.latency_ms)
            frame = source.read()
    finally:
        summary.sync = source.sync_report.as_dict()
        summary.frames_skipped = source.frames_skipped
        for name, count in source.errors.items():
            summary.errors[name] = summary.errors.get(name, 0) + count
        source.close()
        if sink is not None:
            sink.close()
    return summary


class _PairDetector:
    """The mission's detector: the pair riding along with a scan frame, each pair once.

    A frame's :attr:`~SensorFrame.paired` is the newest synchronised scan/image pair not yet
    delivered; its record is written to the sink (so ``~detections`` works in mission mode
    too). Frames without a new pair, and pairs whose image is rejected, find nothing.
    """

    def __init__(
        self,
        detectors: DetectorProvider,
        extrinsic: Extrinsic,
        sink: AnnotatedImageSink,
        tracking: FrameTracker | None = None,
    ) -> None:
        self._detectors = detectors
        self._extrinsic = extrinsic
        self._sink = sink
        self._tracking = tracking

    def __call__(self, frame: SensorFrame, /) -> FrameResult:
        pair = frame.paired
        record = (
            None
            if pair is None
            else _detect(pair, self._detectors, self._extrinsic, tracking=self._tracking)
        )
        if record is None:
            return FrameResult(frame.stamp_s)
        self._sink.write(record)
        return record.result


def _capture(sink: AnnotatedImageSink, out_dir: Path | None) -> CaptureCallback:
    """The mission's capture: publish the stop's annotated pair, save it under ``out_dir``."""

    def capture(frame: SensorFrame, detection: Detection, index: int) -> str | None:
        pair = frame.paired
        image = None if pair is None else _publish_annotated(sink, pair, [detection])
        if image is None or out_dir is None:
            return None
        return str(save_image_rgb(image, out_dir / f"stop_{index}.png"))

    return capture


def run_navigate(
    ports: LivePorts,
    base: StoppableBase,
    clock: Clock,
    navigation: NavigationSettings,
    goal: Pose2D,
) -> MissionResult:
    """Drive to ``goal`` (odometry frame) with the mission loop over the live ports.

    Calibrates before the robot moves (the first camera model and scan, the extrinsic), then
    stops for ``navigation.interest`` objects on the way (captures published as annotated
    images and, with ``out_dir``, saved as PNG; the trajectory CSV too). Returns when the goal
    is reached, the timeout passes, or SIGINT/SIGTERM arrives; whatever the reason, the last
    command sent is zero velocity (``base.stop``), and the source and sink are closed.

    Raises:
        RosError: no camera_info or extrinsic within the wait's timeout (when one is set).
    """
    source = ports.source
    install_stop_handlers(source.request_stop)
    sink: AnnotatedImageSink | None = None
    out_dir = Path(navigation.out_dir) if navigation.out_dir else None
    try:
        camera = source.wait_for_camera()
        first = source.read() if camera is not None else None
        extrinsic = (
            None
            if camera is None or first is None
            else ports.resolve_extrinsic(
                first.scan.frame_id, camera.frame_id, lambda: source.stop_requested
            )
        )
        if camera is None or first is None or extrinsic is None:
            return MissionResult(goal_reached=False, final_pose=None, end_reason="source_ended")
        tracking = _start_tracking(ports, first.scan.frame_id)
        sink = ports.open_sink(first.scan.frame_id)
        detector = _PairDetector(ports.detectors, extrinsic, sink, tracking)
        result = run_mission(
            source, base, clock, navigation.mission(goal), detector, _capture(sink, out_dir)
        )
    finally:
        base.stop()
        source.close()
        if sink is not None:
            sink.close()
    if out_dir is not None:
        write_trajectory_csv(out_dir / "trajectory.csv", result.trajectory)
    return result
