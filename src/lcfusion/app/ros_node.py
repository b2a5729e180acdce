"""The live ROS 1 node: wiring of the ROS adapter, the detection pipeline and the mission.

``lcfusion ros detect`` and ``lcfusion ros navigate`` come here; so can a user's own script.
Settings come, in increasing priority, from the defaults, a YAML file (``--params``), and the
node's private ROS parameters (``~ros/slop_s``, ``~detector/pipeline/min_score`` …, e.g. set
by ``<rosparam>`` in a launch file). The YAML file and the parameter tree have the layout of
:class:`RosNodeConfig`::

    ros:                         # lcfusion.adapters.ros1.RosSettings
      topics: {scan: /scan, image: /camera/image_raw, camera_info: /camera/camera_info,
               odom: /RosAria/pose, cmd_vel: /RosAria/cmd_vel}
      slop_s: 0.05
      extrinsic_yaml: ""         # empty: the laser→camera transform comes from TF
    detector:                    # lcfusion.app.config.DetectorConfig
      model: {name: efficientnet_lite0}
      pipeline: {selection: closest, interest_labels: [], min_score: 0.0}
    navigation:                  # NavigationSettings (``ros navigate`` only)
      controller: {watchdog: {scan_timeout_s: 0.5}, limits: {max_linear_mps: 0.5}}
      interest: {labels: [espresso], max_distance_m: 1.5, dwell_s: 10.0}
      timeout_s: 300.0
      out_dir: ""                # when set: stop captures (PNG) and trajectory.csv go here

In mission mode the node runs :func:`lcfusion.app.mission.run_mission` unchanged over the ROS
ports: every scan drives the controller (its watchdog stops the robot when scans or odometry
go stale), the newest synchronised scan/image pair goes through the detector, and the last
command published is always zero velocity (goal reached, timeout, SIGINT or SIGTERM).
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lcfusion.adapters.ros1 import (
    RosClock,
    RosDetectionSink,
    RosRobotBase,
    RosSensorSource,
    RosSettings,
    init_node,
    read_private_params,
    resolve_extrinsic,
)
from lcfusion.app.bootstrap import build_pipeline
from lcfusion.app.config import DetectorConfig, load_config, parse_config
from lcfusion.app.mission import (
    InterestConfig,
    MissionConfig,
    MissionResult,
    run_mission,
    write_trajectory_csv,
)
from lcfusion.app.pipeline import DetectionPipeline, FrameResult
from lcfusion.core.navigation import ControllerConfig
from lcfusion.core.ports import Classifier
from lcfusion.core.types import (
    CameraModel,
    Detection,
    Pose2D,
    SensorFrame,
    UInt8Image,
)
from lcfusion.errors import ImageError

__all__ = [
    "DetectRunSummary",
    "NavigationSettings",
    "RosNodeConfig",
    "install_stop_handlers",
    "load_node_config",
    "merge_settings",
    "run_detect",
    "run_navigate",
    "start_node",
]


class NavigationSettings(BaseModel):
    """The mission settings of ``ros navigate`` (the goal comes from the command line).

    Attributes:
        controller: navigation controller parameters (watchdog, limits, gains …).
        interest: which detections stop the robot, and for how long.
        timeout_s: give up after this long, seconds (ROS time).
        out_dir: folder for stop captures (``stop_<n>.png``) and ``trajectory.csv``; empty:
            write nothing (the captures are still published on ``~image_annotated``).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    controller: ControllerConfig = ControllerConfig()
    interest: InterestConfig = InterestConfig()
    timeout_s: float = Field(default=300.0, gt=0.0)
    out_dir: str = ""

    def mission(self, goal: Pose2D) -> MissionConfig:
        """The mission to ``goal`` (world/odometry frame)."""
        return MissionConfig(
            goal=(goal.x_m, goal.y_m, goal.theta_rad),
            controller=self.controller,
            interest=self.interest,
            timeout_s=self.timeout_s,
        )


class RosNodeConfig(BaseModel):
    """All settings of the live node (see the module docstring for the layout)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    ros: RosSettings = RosSettings()
    detector: DetectorConfig = DetectorConfig()
    navigation: NavigationSettings = NavigationSettings()


def _merge(base: Mapping[str, object], override: Mapping[str, object]) -> dict[str, object]:
    merged = dict(base)
    for key, value in override.items():
        current = merged.get(key)
        if isinstance(current, Mapping) and isinstance(value, Mapping):
            merged[key] = _merge(current, value)
        else:
            merged[key] = value
    return merged


def load_node_config(
    path: str | Path | None, params: Mapping[str, object] | None = None
) -> RosNodeConfig:
    """Defaults, overridden by the YAML file at ``path`` (if any), overridden by ``params``.

    Raises:
        ConfigError: unreadable YAML or an invalid setting (the message names its source).
    """
    config = load_config(path, RosNodeConfig) if path is not None else RosNodeConfig()
    if not params:
        return config
    merged = _merge(config.model_dump(mode="json"), params)
    return parse_config(merged, RosNodeConfig, "the node's private ROS parameters")


def merge_settings(config: RosNodeConfig, overrides: Mapping[str, object]) -> RosNodeConfig:
    """``config`` with the (nested, partial) ``overrides`` applied, e.g. command-line flags.

    Raises:
        ConfigError: an override is invalid.
    """
    merged = _merge(config.model_dump(mode="json"), overrides)
    return parse_config(merged, RosNodeConfig, "the command-line options")


def start_node(
    name: str, params_path: str | Path | None, argv: Sequence[str] | None = None
) -> RosNodeConfig:
    """Register with the ROS master as ``name`` and load the settings (file, then ``~`` params).

    Raises:
        RosError: rospy missing or no master reachable.
        ConfigError: invalid settings.
    """
    init_node(name, argv)
    return load_node_config(params_path, read_private_params())


def install_stop_handlers(stop: Callable[[], None]) -> None:
    """Call ``stop`` on SIGINT and SIGTERM (main thread only; a no-op elsewhere).

    ``stop`` runs inside the signal handler, so it must not take locks: it should only set
    flags (:meth:`RosSensorSource.request_stop` does).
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
        latency_ms: per frame, milliseconds from the scan's arrival to the publication of its
            detections (includes the wait for the partner image).
        sync: the synchroniser's report (``SyncReport.as_dict``).
        frames_skipped: pairs passed over because the pipeline was still busy with an older
            one (the node always takes the newest pair).
        errors: dropped messages and frames, by error class.
    """

    frames: int = 0
    detections: int = 0
    latency_ms: list[float] = field(default_factory=list)
    sync: dict[str, object] = field(default_factory=dict)
    frames_skipped: int = 0
    errors: dict[str, int] = field(default_factory=dict)


def _same_camera(a: CameraModel, b: CameraModel) -> bool:
    return (
        (a.width_px, a.height_px) == (b.width_px, b.height_px)
        and np.array_equal(a.K, b.K)
        and np.array_equal(a.distortion, b.distortion)
    )


def _annotate_detections(frame: SensorFrame, detections: Sequence[Detection]) -> UInt8Image:
    """The frame's image with ``detections`` drawn on it (boxes, label, probability, range)."""
    from lcfusion.adapters.render import annotate_detections

    assert frame.image is not None
    return annotate_detections(frame.image, detections)


def run_detect(
    config: RosNodeConfig,
    classifier: Classifier | None = None,
    on_result: Callable[[FrameResult, dict[str, object]], None] | None = None,
) -> DetectRunSummary:
    """Detect on every synchronised scan/image pair until shutdown; publish each record.

    Waits for ``camera_info`` and the first pair, resolves the extrinsic (YAML or TF), builds
    the pipeline (``classifier`` overrides ``config.detector.model``), then for each pair
    publishes the frame record (the ``detect --json`` detections plus ``stamp``,
    ``image_stamp``, ``clusters``, ``timing_ms`` and ``latency_ms``) as JSON and RViz
    markers, and the annotated image when enabled. Returns when SIGINT/SIGTERM arrives or
    ROS shuts down. ``init_node`` (:func:`start_node`) must have been called.

    Raises:
        RosError: no camera_info or TF transform within ``config.ros.wait_timeout_s``.
    """
    settings = config.ros
    source = RosSensorSource(settings, mode="pairs", with_image=True)
    install_stop_handlers(source.request_stop)
    summary = DetectRunSummary()
    sink: RosDetectionSink | None = None
    try:
        camera = source.wait_for_camera()
        frame = source.read() if camera is not None else None
        if camera is None or frame is None:
            return summary
        sink = RosDetectionSink(settings, marker_frame=settings.laser_frame or frame.scan.frame_id)
        extrinsic = resolve_extrinsic(settings, frame.scan.frame_id, camera.frame_id)
        pipeline = build_pipeline(camera, extrinsic, config.detector, classifier)
        while frame is not None:
            latest_camera = source.camera
            if latest_camera is not None and not _same_camera(latest_camera, pipeline.camera):
                pipeline = DetectionPipeline(
                    pipeline.classifier, latest_camera, extrinsic, pipeline.config
                )
            try:
                result = pipeline.detect(frame.scan, frame.image)
            except ImageError as err:
                summary.errors[type(err).__name__] = summary.errors.get(type(err).__name__, 0) + 1
                frame = source.read()
                continue
            record = result.to_dict()
            record["image_stamp"] = frame.image_stamp_s
            arrival = frame.extras.get("arrival_s")
            latency_ms = (
                (time.time() - float(arrival)) * 1e3 if isinstance(arrival, float) else math.nan
            )
            record["latency_ms"] = latency_ms
            sink.write(record)
            if settings.annotate and frame.image is not None and sink.wants_image():
                sink.publish_image(
                    _annotate_detections(frame, result.detections),
                    frame.stamp_s,
                    pipeline.camera.frame_id,
                )
            summary.frames += 1
            summary.detections += len(result.detections)
            summary.latency_ms.append(latency_ms)
            if on_result is not None:
                on_result(result, record)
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


class _MissionDetector:
    """The mission's ``frame -> detections``: the pipeline on the pair riding with the frame.

    In ``scans`` mode a frame carries, in ``extras["pair"]``, the newest synchronised
    scan/image pair not yet seen; each such pair is detected once and its record published,
    so ``~detections`` works in mission mode too. Frames without a new pair give ``[]``; a
    pair that the pipeline rejects (an image whose size disagrees with camera_info) too.
    A new camera_info (other K, D or size) rebuilds the pipeline.
    """

    def __init__(
        self, source: RosSensorSource, sink: RosDetectionSink, pipeline: DetectionPipeline
    ) -> None:
        self._source = source
        self._sink = sink
        self.pipeline = pipeline

    def __call__(self, frame: SensorFrame, /) -> list[Detection]:
        pair = frame.extras.get("pair")
        if not isinstance(pair, SensorFrame) or pair.image is None:
            return []
        camera = self._source.camera
        pipeline = self.pipeline
        if camera is not None and not _same_camera(camera, pipeline.camera):
            pipeline = DetectionPipeline(
                pipeline.classifier, camera, pipeline.extrinsic, pipeline.config
            )
            self.pipeline = pipeline
        try:
            result = pipeline.detect(pair.scan, pair.image)
        except ImageError:
            return []
        record = result.to_dict()
        record["image_stamp"] = pair.image_stamp_s
        arrival = pair.extras.get("arrival_s")
        if isinstance(arrival, float):
            record["latency_ms"] = (time.time() - arrival) * 1e3
        self._sink.write(record)
        return result.detections


def run_navigate(
    config: RosNodeConfig, goal: Pose2D, classifier: Classifier | None = None
) -> MissionResult:
    """Drive to ``goal`` (odometry frame) with the mission loop over the ROS ports.

    Stops for ``config.navigation.interest`` objects on the way (captures published on
    ``~image_annotated`` and, with ``out_dir``, saved as PNG; the trajectory CSV too). Returns
    when the goal is reached, the timeout passes, or SIGINT/SIGTERM arrives; whatever the
    reason, the last command published on cmd_vel is zero velocity. ``init_node``
    (:func:`start_node`) must have been called.
    """
    settings = config.ros
    watchdog = config.navigation.controller.watchdog
    source = RosSensorSource(
        settings,
        mode="scans",
        with_image=True,
        odom_timeout_s=watchdog.odom_timeout_s if watchdog.enabled else None,
    )
    install_stop_handlers(source.request_stop)
    base = RosRobotBase(settings)
    sink: RosDetectionSink | None = None
    out_dir = Path(config.navigation.out_dir) if config.navigation.out_dir else None
    try:
        # Calibrate before the robot moves: camera_info, the first scan's frame, the extrinsic.
        camera = source.wait_for_camera()
        first = source.read() if camera is not None else None
        if camera is None or first is None:
            return MissionResult(goal_reached=False, final_pose=None, end_reason="source_ended")
        extrinsic = resolve_extrinsic(settings, first.scan.frame_id, camera.frame_id)
        pipeline = build_pipeline(camera, extrinsic, config.detector, classifier)
        sink = RosDetectionSink(settings, marker_frame=settings.laser_frame or first.scan.frame_id)
        detector = _MissionDetector(source, sink, pipeline)
        capture = _capture(detector, sink, out_dir)
        result = run_mission(
            source, base, RosClock(), config.navigation.mission(goal), detector, capture
        )
    finally:
        base.stop()
        source.close()
        if sink is not None:
            sink.close()
    if out_dir is not None:
        write_trajectory_csv(out_dir / "trajectory.csv", result.trajectory)
    return result


def _capture(
    detector: _MissionDetector, sink: RosDetectionSink, out_dir: Path | None
) -> Callable[[SensorFrame, object, int], str | None]:
    """The mission's capture callback: publish the annotated pair, save it under ``out_dir``."""

    def capture(frame: SensorFrame, detection: object, index: int) -> str | None:
        pair = frame.extras.get("pair")
        if not isinstance(pair, SensorFrame) or pair.image is None:
            return None
        assert isinstance(detection, Detection)
        image = _annotate_detections(pair, [detection])
        sink.publish_image(image, pair.stamp_s, detector.pipeline.camera.frame_id)
        if out_dir is None:
            return None
        from lcfusion.adapters.formats.image import save_image_rgb

        return str(save_image_rgb(image, out_dir / f"stop_{index}.png"))

    return capture
