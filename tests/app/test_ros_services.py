"""The live node's services over fakes: what ``ros detect`` and ``ros navigate`` do, without ROS.

The ROS adapters themselves are tested against a real master in ``tests/adapters/ros``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import pytest
from tests.fakes import RecordingSink, detection_at

from lcfusion.adapters.formats.extrinsic import save_extrinsic
from lcfusion.app.bootstrap import resolve_ros_extrinsic
from lcfusion.app.config import NavigationSettings, RosSettings
from lcfusion.app.mission import InterestConfig
from lcfusion.app.ros_node import LivePorts, run_detect, run_navigate
from lcfusion.app.tracking import FrameTracker
from lcfusion.core.frames import FrameResult, SensorFrame
from lcfusion.core.navigation import ControllerConfig
from lcfusion.core.ports import FrameDetector
from lcfusion.core.sync import SyncReport
from lcfusion.core.tracking import MultiObjectTracker, TrackerConfig
from lcfusion.core.types import (
    CameraModel,
    Extrinsic,
    LaserScan,
    Pose2D,
    Transform3D,
    Twist,
    UInt8Image,
)
from lcfusion.errors import ImageError

CAMERA = CameraModel.from_intrinsics(100.0, 100.0, 16.0, 12.0, 32, 24, frame_id="camera")
RECALIBRATED = CameraModel.from_intrinsics(90.0, 90.0, 16.0, 12.0, 32, 24, frame_id="camera")
EXTRINSIC = Extrinsic(Transform3D(np.eye(3), np.zeros(3), "laser", "camera"))
IMAGE = np.full((24, 32, 3), 80, np.uint8)


def _scan(stamp_s: float) -> LaserScan:
    return LaserScan(stamp_s, "laser", -math.pi / 2, math.pi / 180, 0.05, 8.0, np.full(181, 8.0))


def _pair(stamp_s: float, camera: CameraModel = CAMERA) -> SensorFrame:
    return SensorFrame(
        stamp_s,
        _scan(stamp_s),
        IMAGE,
        stamp_s + 0.01,
        Pose2D(stamp_s, 0.0, 0.0),
        camera=camera,
        arrival_s=1.0,
    )


class FakeLiveSource:
    """Hands out the given frames, then ``None``; records being closed and stopped."""

    def __init__(self, frames: list[SensorFrame], camera: CameraModel | None = CAMERA) -> None:
        self.frames = list(frames)
        self.camera = camera
        self.closed = False
        self.stop_requested = False
        self.frames_skipped = 2
        self.errors: Mapping[str, int] = {"ScanError": 1}

    @property
    def sync_report(self) -> SyncReport:
        return SyncReport()

    def wait_for_camera(self, timeout_s: float | None = None) -> CameraModel | None:
        return self.camera

    def read(self) -> SensorFrame | None:
        return self.frames.pop(0) if self.frames and not self.stop_requested else None

    def request_stop(self) -> None:
        self.stop_requested = True

    def close(self) -> None:
        self.closed = True


class FakeAnnotatedSink(RecordingSink):
    """A recording sink that also keeps the annotated images it is asked to publish."""

    def __init__(self, wants: bool = True) -> None:
        super().__init__()
        self.wants = wants
        self.images: list[tuple[UInt8Image, float, str]] = []

    def wants_image(self) -> bool:
        return self.wants

    def publish_image(self, rgb: UInt8Image, stamp_s: float, frame_id: str) -> None:
        self.images.append((rgb, stamp_s, frame_id))


class FakeDetectors:
    """``detector_for``: an ``espresso`` 1 m ahead in every frame; records each calibration."""

    def __init__(self, reject_images: bool = False) -> None:
        self.calibrations: list[tuple[CameraModel, Extrinsic]] = []
        self.reject_images = reject_images

    def detector_for(self, camera: CameraModel, extrinsic: Extrinsic) -> FrameDetector:
        self.calibrations.append((camera, extrinsic))

        def detect(frame: SensorFrame, /) -> FrameResult:
            if self.reject_images:
                raise ImageError("image is 32x24 px but the camera model is 64x48 px")
            return FrameResult(frame.stamp_s, detections=[detection_at("espresso", 0.9, 1.0)])

        return detect


class FakeBase:
    """Records commands and the final stop."""

    def __init__(self) -> None:
        self.sent: list[Twist] = []
        self.stopped = False

    def send(self, command: Twist) -> None:
        self.sent.append(command)

    def stop(self) -> None:
        self.stopped = True
        self.sent.append(Twist())


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += seconds


def _ports(
    source: FakeLiveSource, sink: FakeAnnotatedSink, detectors: FakeDetectors
) -> tuple[LivePorts, list[tuple[str, ...]]]:
    calls: list[tuple[str, ...]] = []

    def open_sink(laser_frame: str) -> FakeAnnotatedSink:
        calls.append(("open_sink", laser_frame))
        return sink

    def resolve(
        laser_frame: str, camera_frame: str, stopped: Callable[[], bool]
    ) -> Extrinsic | None:
        calls.append(("resolve_extrinsic", laser_frame, camera_frame))
        return None if stopped() else EXTRINSIC

    return LivePorts(source, detectors, open_sink, resolve), calls


def test_detect_writes_one_record_per_pair_with_its_stamps_pose_and_latency() -> None:
    source = FakeLiveSource([_pair(1.0), _pair(1.1)])
    sink, detectors = FakeAnnotatedSink(), FakeDetectors()
    ports, calls = _ports(source, sink, detectors)
    summary = run_detect(ports)
    assert calls == [("resolve_extrinsic", "laser", "camera"), ("open_sink", "laser")]
    assert [r.result.stamp_s for r in sink.records] == [1.0, 1.1]
    assert [r.image_stamp_s for r in sink.records] == pytest.approx([1.01, 1.11])
    assert [r.pose for r in sink.records] == [Pose2D(1.0, 0.0, 0.0), Pose2D(1.1, 0.0, 0.0)]
    assert all(r.latency_ms is not None and r.latency_ms > 0.0 for r in sink.records)
    assert [(s, f) for _, s, f in sink.images] == [(1.0, "camera"), (1.1, "camera")]
    assert (summary.frames, summary.detections, len(summary.latency_ms)) == (2, 2, 2)
    assert (summary.frames_skipped, summary.errors) == (2, {"ScanError": 1})
    assert source.closed
    assert sink.closed


def test_detect_asks_for_the_detector_of_each_frames_camera() -> None:
    source = FakeLiveSource([_pair(1.0), _pair(1.1, RECALIBRATED)])
    detectors = FakeDetectors()
    run_detect(_ports(source, FakeAnnotatedSink(), detectors)[0])
    assert [camera for camera, _ in detectors.calibrations] == [CAMERA, RECALIBRATED]
    assert all(extrinsic is EXTRINSIC for _, extrinsic in detectors.calibrations)


def test_detect_draws_nothing_without_a_subscriber_or_with_annotate_off() -> None:
    quiet = FakeAnnotatedSink(wants=False)
    run_detect(_ports(FakeLiveSource([_pair(1.0)]), quiet, FakeDetectors())[0])
    off = FakeAnnotatedSink()
    run_detect(_ports(FakeLiveSource([_pair(1.0)]), off, FakeDetectors())[0], annotate=False)
    assert (len(quiet.records), quiet.images, len(off.records), off.images) == (1, [], 1, [])


def test_detect_counts_rejected_images_and_writes_no_record_for_them() -> None:
    sink = FakeAnnotatedSink()
    ports, _ = _ports(FakeLiveSource([_pair(1.0)]), sink, FakeDetectors(reject_images=True))
    summary = run_detect(ports)
    assert sink.records == []
    assert summary.errors == {"ScanError": 1, "ImageError": 1}


def test_detect_ends_quietly_when_stopped_before_the_first_camera_info() -> None:
    source = FakeLiveSource([_pair(1.0)], camera=None)
    ports, calls = _ports(source, FakeAnnotatedSink(), FakeDetectors())
    summary = run_detect(ports)
    assert (summary.frames, calls, source.closed) == (0, [], True)


class _StoppedDuringExtrinsicSource(FakeLiveSource):
    """A source stopped (SIGINT) while the node waits for the TF transform."""

    def read(self) -> SensorFrame | None:
        frame = super().read()
        self.request_stop()
        return frame


def test_detect_ends_quietly_when_stopped_while_waiting_for_the_extrinsic() -> None:
    source = _StoppedDuringExtrinsicSource([_pair(1.0), _pair(1.1)])
    sink = FakeAnnotatedSink()
    ports, calls = _ports(source, sink, FakeDetectors())
    summary = run_detect(ports)
    assert (summary.frames, sink.records, source.closed) == (0, [], True)
    assert calls == [("resolve_extrinsic", "laser", "camera")]


def test_navigate_sends_zero_and_ends_when_stopped_while_waiting_for_the_extrinsic() -> None:
    source = _StoppedDuringExtrinsicSource([_pair(1.0)])
    base = FakeBase()
    ports, calls = _ports(source, FakeAnnotatedSink(), FakeDetectors())
    result = run_navigate(ports, base, FakeClock(), NavigationSettings(), Pose2D(2.0, 0.0, 0.0))
    assert result.end_reason == "source_ended"
    assert calls == [("resolve_extrinsic", "laser", "camera")]
    assert base.sent == [Twist()]
    assert source.closed


class _ClusterDetectors(FakeDetectors):
    """An ``espresso`` 1 m ahead in every frame, on a cluster of its own (what tracks see)."""

    def detector_for(self, camera: CameraModel, extrinsic: Extrinsic) -> FrameDetector:
        def detect(frame: SensorFrame, /) -> FrameResult:
            found = detection_at("espresso", 0.9, 1.0)
            return FrameResult(frame.stamp_s, [found.cluster], [found.cluster], [found])

        return detect


def _tracking(laser_frame: str, stopped: Callable[[], bool]) -> FrameTracker:
    return FrameTracker(lambda name: MultiObjectTracker(TrackerConfig(birth_hits=2), frame=name))


def test_detect_tracks_in_the_odometry_frame_and_counts_the_tracks() -> None:
    # The robot drives at 1 m/s (pose x = t) and the object keeps 1 m ahead: it walks too.
    source = FakeLiveSource([_pair(0.1 * k) for k in range(10)])
    sink = FakeAnnotatedSink()
    ports, _ = _ports(source, sink, _ClusterDetectors())
    summary = run_detect(dataclasses.replace(ports, start_tracking=_tracking))
    assert summary.tracks == 1
    first, second, *later = sink.records
    assert first.tracks == ()  # tentative until its second hit
    assert [d.track_id for d in first.result.detections] == [None]
    assert [d.track_id for r in (second, *later) for d in r.result.detections] == [0] * 9
    [track] = later[-1].tracks or ()
    assert track.frame == "odom"
    assert track.position_m[0] == pytest.approx(0.9 + 1.0, abs=0.05)
    assert track.velocity_mps[0] == pytest.approx(1.0, abs=0.2)


def test_detect_without_tracking_writes_records_without_tracks() -> None:
    sink = FakeAnnotatedSink()
    ports, _ = _ports(FakeLiveSource([_pair(1.0), _pair(1.1)]), sink, _ClusterDetectors())
    summary = run_detect(ports)
    assert summary.tracks == 0
    assert [r.tracks for r in sink.records] == [None, None]


def _scan_frames(n: int, pair_every: int) -> list[SensorFrame]:
    """Scan-rate frames 0.1 s apart; every ``pair_every``-th carries a synchronised pair."""
    frames = []
    for k in range(n):
        t = 0.1 * k
        paired = _pair(t) if k % pair_every == 0 else None
        frames.append(SensorFrame(t, _scan(t), pose=Pose2D(0.0, 0.0, 0.0), paired=paired))
    return frames


class _SyncedSource(FakeLiveSource):
    """Stamps each frame with the clock's time, as a live source would."""

    def __init__(self, frames: list[SensorFrame], clock: FakeClock) -> None:
        super().__init__(frames)
        self.clock = clock

    def read(self) -> SensorFrame | None:
        frame = super().read()
        if frame is None:
            return None
        t = self.clock.now()
        paired = None if frame.paired is None else _pair(t)
        return SensorFrame(t, _scan(t), pose=frame.pose, paired=paired)


def test_navigate_detects_each_riding_pair_once_stops_and_ends_at_zero(tmp_path: Path) -> None:
    clock = FakeClock()
    source = _SyncedSource(_scan_frames(40, pair_every=4), clock)
    sink, base = FakeAnnotatedSink(wants=False), FakeBase()
    ports, _ = _ports(source, sink, FakeDetectors())
    # the fake scan is a wall 8 m all round, which closes the map planner's way to the goal:
    # this test is about the riding pairs, so it drives the reactive field
    navigation = NavigationSettings(
        interest=InterestConfig(labels=("espresso",), dwell_s=0.5),
        out_dir=str(tmp_path),
        controller=ControllerConfig.reactive(),
    )
    result = run_navigate(ports, base, clock, navigation, Pose2D(20.0, 0.0, 0.0))
    assert result.end_reason == "source_ended"
    [stop] = result.stops
    assert stop.label == "espresso"
    assert stop.image == str(tmp_path / "stop_0.png")
    assert (tmp_path / "stop_0.png").stat().st_size > 0
    assert (tmp_path / "trajectory.csv").is_file()
    # The capture is published even without a subscriber (it is the stop's record).
    assert len(sink.images) == 1
    # Records come from the riding pairs only, one each, none while dwelling.
    stamps = [r.result.stamp_s for r in sink.records]
    assert stamps == sorted(set(stamps))
    assert 1 <= len(stamps) < 10
    assert base.stopped
    assert base.sent[-1] == Twist()
    assert source.closed
    assert sink.closed


def test_the_extrinsic_yaml_takes_precedence_over_tf(tmp_path: Path) -> None:
    extrinsic = Extrinsic(Transform3D.from_rpy(0.1, -0.2, 0.3, [0.05, 0.3, 0.01]))
    path = save_extrinsic(extrinsic, tmp_path / "extrinsic.yaml")
    settings = RosSettings(extrinsic_yaml=str(path))
    loaded = resolve_ros_extrinsic(settings, "laser", "camera", lambda: False)
    assert loaded is not None
    np.testing.assert_allclose(
        loaded.laser_to_camera.as_matrix(), extrinsic.laser_to_camera.as_matrix()
    )
