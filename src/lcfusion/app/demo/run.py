"""``lcfusion demo``: the thesis' proof of concept, run headless in the MuJoCo simulator.

:func:`run_demo` builds the object graph — scenario → :class:`MujocoSimulator` (sensor source,
robot base and clock at once) → :class:`~lcfusion.app.pipeline.DetectionPipeline` with the
real classifier → :func:`~lcfusion.app.mission.run_mission` — and records the run. With an
output folder it writes:

* ``report.json`` — the interface contract: ``{"goal_reached": bool, "final_pose": [x, y,
  theta], "stops": [{"label", "t_start", "t_end", "distance_m", "image"}], "collisions": int,
  "sim_seconds": float, "wall_seconds": float}`` (metres, radians, sim seconds; ``image`` is
  relative to the folder);
* ``report.md`` — one page: the pass/fail checks and every figure;
* ``trajectory.csv`` — ``t_s,x_m,y_m,theta_rad,v_mps,omega_radps,mode`` per control step;
* ``detections.jsonl`` — one :func:`~lcfusion.app.serialize.frame_record` per processed
  camera frame, plus ``"image_stamp"`` and ``"pose": [x, y, theta]`` (odometry when it was
  taken);
* ``stops/stop_NN_<label>.png`` — the annotated image captured at each stop, and
  ``clusters/stop_NN.png`` — the top-down cluster view of that scan;
* ``trajectory.png``, ``pose.png``, ``velocity.png`` — the thesis' Figs. 4.7, 4.9-4.11;
* ``camera.mp4`` — every camera frame with the projected scan, boxes and a caption.

With ``bag_path`` the sensors are also recorded as a ROS 1 bag (``lcfusion record-sim``):
``/scan``, ``/camera/image_raw`` (rgb8), ``/camera/camera_info``, ``/odom``, ``/tf``
(odom → base_link) and ``/tf_static`` (base_link → laser, base_link → camera_optical).
"""

from __future__ import annotations

import json
import math
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np
import yaml

from lcfusion.adapters.render import annotate_detections, plot_scan_topdown
from lcfusion.adapters.sim.report import (
    MapMarker,
    VideoRecorder,
    draw_caption,
    draw_scan_points,
    save_pose_plot,
    save_trajectory_plot,
    save_velocity_plot,
)
from lcfusion.adapters.sim.scenario import (
    DEFAULT_SCENARIO,
    Scenario,
    footprint_distance_m,
    load_scenario,
)
from lcfusion.adapters.sim.simulator import MujocoSimulator
from lcfusion.app.config import DetectorConfig
from lcfusion.app.mission import (
    DetectionLike,
    InterestConfig,
    MissionConfig,
    MissionResult,
    StopRecord,
    run_mission,
    write_trajectory_csv,
)
from lcfusion.app.pipeline import DetectionPipeline, FrameResult, PipelineConfig
from lcfusion.core.geometry import laser_to_camera, project_points, scan_to_points
from lcfusion.core.navigation import ControllerConfig, GoalConfig, TrajectorySample
from lcfusion.core.navigation.trajectory import trajectory_arrays
from lcfusion.core.ports import Classifier
from lcfusion.core.proposals import ProposalConfig
from lcfusion.core.types import Detection, Pose2D, SensorFrame, Transform3D, UInt8Image
from lcfusion.errors import ConfigError

__all__ = [
    "DemoOptions",
    "DemoResult",
    "ObjectCheck",
    "SimRecorder",
    "detector_config_for",
    "mission_config_for",
    "run_demo",
]

#: Box heights proposed for every cluster, metres above the floor (the scenario objects are
#: 0.4-0.6 m tall; the lowest box hugs them, the others add context).
_BOX_HEIGHTS_M = (0.35, 0.5, 0.65)
#: A detection lies on a scenario solid when its cluster centroid is this close to the
#: solid's footprint, metres.
_ON_SOLID_M = 0.35
#: A stop belongs to an object when the estimated object position is this close, metres.
_STOP_MATCH_M = 0.6
#: Allowed difference between the measured and the configured dwell, seconds.
_DWELL_SLACK_S = 0.5


@dataclass(frozen=True)
class DemoOptions:
    """What :func:`run_demo` runs and where it writes.

    Attributes:
        scenario: a bundled scenario name or a YAML path.
        out_dir: output folder; ``None`` writes no report (e.g. only a bag).
        seconds: sim-time limit replacing the scenario's ``time_limit_s``.
        model: classifier name or ``.onnx`` path (ignored when a classifier is given).
        threads: classifier inference threads (``None``: the backend's default).
        video: write ``camera.mp4``.
        bag_path: also record the sensors into this ROS 1 bag.
        progress: show a progress bar on stderr.
        parallel: run the detector on a worker thread, beside the simulation; the mission
            then gets each camera frame's detections one camera period late.
    """

    scenario: str | Path = DEFAULT_SCENARIO
    out_dir: Path | None = Path("out/demo")
    seconds: float | None = None
    model: str = "efficientnet_lite0"
    threads: int | None = 1
    video: bool = True
    bag_path: Path | None = None
    progress: bool = True
    parallel: bool = False


@dataclass(frozen=True)
class ObjectCheck:
    """Whether the robot stopped at one object of interest with the right label."""

    name: str
    label: str
    stopped: bool
    stop_label: str | None
    dwell_s: float | None


@dataclass
class DemoResult:
    """The outcome of :func:`run_demo`.

    Attributes:
        report: the ``report.json`` document.
        mission: the mission's own result (trajectory, stops, end reason).
        objects: per object of interest, whether the robot stopped at it correctly.
        detection_accuracy: fraction of the confident detections (score ≥ the scenario's
            ``min_score``, range ≤ its ``max_detection_distance_m``) lying on a labelled object
            that carry its label (``None`` when none fell on one).
        detections_on_objects: how many confident detections fell on a labelled object.
        false_alarms: confident detections with an interest label on no labelled object.
        frames: camera frames processed by the pipeline.
        classifier_calls: forward passes of the classifier.
        passed: every check of ``report.md`` passed.
        files: every file written, relative to ``out_dir``.
    """

    report: dict[str, object]
    mission: MissionResult
    objects: list[ObjectCheck]
    detection_accuracy: float | None
    detections_on_objects: int
    false_alarms: int
    frames: int
    classifier_calls: int
    passed: bool
    files: list[str] = field(default_factory=list)


def detector_config_for(scenario: Scenario, model: str = "efficientnet_lite0") -> DetectorConfig:
    """The detector settings the demo uses for ``scenario`` (also written beside a sim bag).

    Closest object in view, cumulative voting over three floor-anchored boxes of metric
    height; no label filter (the mission applies the interest rule, and every detection is
    logged).
    """
    proposals = ProposalConfig(
        heights=_BOX_HEIGHTS_M, height_unit="m", laser_height_m=scenario.laser.height_m
    )
    return DetectorConfig.model_validate(
        {"model": {"name": model}, "pipeline": PipelineConfig(proposals=proposals).model_dump()}
    )


def mission_config_for(scenario: Scenario, seconds: float | None = None) -> MissionConfig:
    """The mission of ``scenario``: its goal and tolerances, interest rule and time limit.

    The control period is the laser period, so the controller sees every scan.
    """
    goal = scenario.mission.goal
    spec = scenario.mission
    controller = ControllerConfig(
        control_period_s=1.0 / scenario.laser.rate_hz,
        goal=GoalConfig(
            xy_tolerance_m=goal.position_tolerance_m,
            yaw_tolerance_rad=math.radians(goal.yaw_tolerance_deg),
        ),
    )
    interest = InterestConfig(
        labels=scenario.interest_labels,
        min_score=spec.min_score,
        max_distance_m=spec.max_detection_distance_m,
        dwell_s=spec.dwell_s,
    )
    return MissionConfig(
        goal=(goal.x_m, goal.y_m, goal.theta_rad),
        controller=controller,
        interest=interest,
        timeout_s=spec.time_limit_s if seconds is None else seconds,
    )


def _laser_in_base(scenario: Scenario) -> Transform3D:
    laser = scenario.laser
    return Transform3D(np.eye(3), np.array([laser.x_m, 0.0, laser.height_m]), "laser", "base_link")


def _world_xy(scenario: Scenario, pose: Pose2D, detection: Detection) -> tuple[float, float]:
    """World position (metres) of a detection's cluster centroid seen from ``pose``."""
    cx, cy = (
        float(detection.cluster.centroid_laser_m[0]),
        float(detection.cluster.centroid_laser_m[1]),
    )
    forward = scenario.laser.x_m + cx
    c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
    return pose.x_m + c * forward - s * cy, pose.y_m + s * forward + c * cy


class _BagRecorder:
    """Writes every frame the mission reads into a ROS 1 bag."""

    def __init__(self, path: Path, sim: MujocoSimulator, scenario: Scenario) -> None:
        from lcfusion.adapters.rosbag.writer import BagWriter

        self._writer = BagWriter(path)
        self._sim = sim
        laser_to_base = _laser_in_base(scenario)
        camera_to_base = laser_to_base.compose(sim.extrinsic.laser_to_camera.inverse())
        self._writer.write_transform(laser_to_base, 0.0, static=True)
        self._writer.write_transform(camera_to_base, 0.0, static=True)

    def write(self, frame: SensorFrame) -> None:
        writer = self._writer
        writer.write_scan(frame.scan)
        if frame.pose is not None:
            writer.write_odometry(frame.pose, frame.stamp_s)
            pose = frame.pose
            odom = Transform3D.from_rpy(
                0.0, 0.0, pose.theta_rad, [pose.x_m, pose.y_m, 0.0], "base_link", "odom"
            )
            writer.write_transform(odom, frame.stamp_s)
        if frame.image is not None and frame.image_stamp_s is not None:
            writer.write_image(frame.image, frame.image_stamp_s)
            writer.write_camera_info(self._sim.camera_model, frame.image_stamp_s)

    def close(self) -> None:
        self._writer.close()


@dataclass
class _CameraFrame:
    """A camera frame waiting for its detection result before it goes into the video."""

    frame: SensorFrame
    submitted: bool = False
    done: bool = False
    result: FrameResult | None = None


class SimRecorder:
    """The recording around a simulated mission: detector, source wrapper, captures, video, logs.

    It is the mission's :class:`~lcfusion.core.ports.SensorSource` (:meth:`read` passes the
    simulator's frames on, recording them), its detector (:meth:`detect`), its capture
    callback (:meth:`capture`) and its step observer (:meth:`on_step`); :meth:`close` finishes
    every file. Several missions may run through one recorder (legs of one run).

    With ``parallel`` the pipeline runs on a worker thread (the classifier gets its own core):
    the detections of camera frame k reach the mission when it hands over frame k + 1, one
    camera period later, as on a robot whose detector runs beside its controller. Results are
    consumed in frame order, so the run stays deterministic.
    """

    def __init__(
        self,
        scenario: Scenario,
        sim: MujocoSimulator,
        pipeline: DetectionPipeline,
        options: DemoOptions,
        on_frame: Callable[[UInt8Image], None] | None = None,
    ) -> None:
        self.scenario = scenario
        self.sim = sim
        self.pipeline = pipeline
        self.out = options.out_dir
        self.on_frame = on_frame
        self.frames = 0
        self.classifier_calls = 0
        self.detections: list[tuple[Detection, tuple[float, float]]] = []
        self.stop_positions: dict[int, tuple[float, float]] = {}
        self.files: list[str] = []
        self.last_sample: TrajectorySample | None = None
        self._queue: deque[_CameraFrame] = deque()
        self._in_flight: tuple[_CameraFrame, Future[FrameResult]] | None = None
        self._source_of: dict[int, _CameraFrame] = {}
        self._pool = ThreadPoolExecutor(1, "lcfusion-detector") if options.parallel else None
        self._jsonl: IO[str] | None = None
        self._video: VideoRecorder | None = None
        self._bag: _BagRecorder | None = None
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            self._jsonl = (self.out / "detections.jsonl").open("w", encoding="utf-8")
            self.files.append("detections.jsonl")
            if options.video:
                camera = sim.camera_model
                self._video = VideoRecorder(
                    self.out / "camera.mp4",
                    scenario.camera.rate_hz,
                    camera.width_px,
                    camera.height_px,
                )
                self.files.append("camera.mp4")
        if options.bag_path is not None:
            self._bag = _BagRecorder(options.bag_path, sim, scenario)

    # -- the SensorSource the mission reads ---------------------------------------------------

    def read(self) -> SensorFrame | None:
        for entry in self._queue:
            if not entry.submitted:
                entry.done = True  # the mission skipped it (dwelling): no result will come
        self._flush()
        frame = self.sim.read()
        if frame is None:
            return None
        if self._bag is not None:
            self._bag.write(frame)
        if frame.image is not None:
            self._queue.append(_CameraFrame(frame))
        return frame

    # -- the FrameDetector the mission calls ----------------------------------------------------

    def detect(self, frame: SensorFrame) -> list[Detection]:
        entry = next((e for e in self._queue if e.frame is frame), None)
        if entry is None:
            return []
        entry.submitted = True
        if self._pool is None:
            return self._finish(entry, self.pipeline.detect(frame.scan, frame.image))
        previous = self._in_flight
        self._in_flight = (entry, self._pool.submit(self.pipeline.detect, frame.scan, frame.image))
        if previous is None:
            return []
        detections = self._finish(previous[0], previous[1].result())
        # A result older than one camera period (the mission dwelt in between) is logged but
        # not acted on: the robot has moved on since that frame.
        late_s = frame.stamp_s - previous[0].frame.stamp_s
        return detections if late_s <= 1.5 / self.scenario.camera.rate_hz else []

    def _finish(self, entry: _CameraFrame, result: FrameResult) -> list[Detection]:
        entry.result, entry.done = result, True
        frame = entry.frame
        self.frames += 1
        self.classifier_calls += result.n_forward_passes
        for detection in result.detections:
            self._source_of[id(detection)] = entry
            if frame.pose is not None:
                self.detections.append((detection, _world_xy(self.scenario, frame.pose, detection)))
        if self._jsonl is not None:
            record = result.to_dict()
            record["image_stamp"] = frame.image_stamp_s
            if frame.pose is not None:
                record["pose"] = [frame.pose.x_m, frame.pose.y_m, frame.pose.theta_rad]
            self._jsonl.write(json.dumps(record, allow_nan=False) + "\n")
            self._jsonl.flush()
        return result.detections

    # -- the mission's capture callback and step observer --------------------------------------

    def capture(self, frame: SensorFrame, detection: DetectionLike, index: int) -> str | None:
        """Save the stop's annotated image and cluster view, from the detection's own frame."""
        if not isinstance(detection, Detection):
            return None
        entry = self._source_of.get(id(detection))
        source = entry.frame if entry is not None else frame
        if source.pose is not None:
            self.stop_positions[index] = _world_xy(self.scenario, source.pose, detection)
        if self.out is None or source.image is None:
            return None
        import cv2

        name = f"stops/stop_{index:02d}_{detection.label.replace(' ', '_')}.png"
        image = annotate_detections(self._overlay(source), [detection])
        (self.out / "stops").mkdir(exist_ok=True)
        cv2.imwrite(str(self.out / name), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        clusters = entry.result.clusters if entry and entry.result else [detection.cluster]
        view = f"clusters/stop_{index:02d}.png"
        plot_scan_topdown(
            source.scan,
            clusters,
            self.out / view,
            highlight=[detection.cluster.label],
            detections=[detection],
            title=f"stop {index}: {detection.label} at {detection.distance_m:.2f} m "
            f"(t = {source.stamp_s:.1f} s)",
        )
        self.files += [name, view]
        return name

    def on_step(self, sample: TrajectorySample) -> None:
        self.last_sample = sample

    # -- video ---------------------------------------------------------------------------------

    def _overlay(self, frame: SensorFrame) -> UInt8Image:
        assert frame.image is not None
        points = scan_to_points(frame.scan)
        projection = project_points(
            laser_to_camera(points.xyz_m, self.sim.extrinsic), self.sim.camera_model
        )
        uv = projection.uv_px[projection.in_image]
        return draw_scan_points(
            frame.image, uv, points.ranges_m[projection.in_image], self.scenario.laser.range_max_m
        )

    def _flush(self) -> None:
        while self._queue and self._queue[0].done:
            entry = self._queue.popleft()
            for key in [k for k, e in self._source_of.items() if e is entry]:
                del self._source_of[key]
            if self._video is None and self.on_frame is None:
                continue
            image = self._overlay(entry.frame)
            if entry.result is not None and entry.result.detections:
                image = annotate_detections(image, entry.result.detections)
            caption = f"t = {entry.frame.stamp_s:5.1f} s"
            sample = self.last_sample
            if sample is not None:
                caption += (
                    f"   mode: {sample.mode}   v = {sample.v_mps:+.2f} m/s"
                    f"   w = {sample.omega_radps:+.2f} rad/s"
                )
            image = draw_caption(image, caption)
            if self._video is not None:
                self._video.write(image)
            if self.on_frame is not None:
                self.on_frame(image)

    def close(self) -> None:
        """Collect the last result, write the remaining video frames, close every file."""
        if self._in_flight is not None:
            entry, future = self._in_flight
            self._in_flight = None
            self._finish(entry, future.result())
        if self._pool is not None:
            self._pool.shutdown()
        for entry in self._queue:
            entry.done = True
        self._flush()
        if self._jsonl is not None:
            self._jsonl.close()
        if self._video is not None:
            self._video.close()
        if self._bag is not None:
            self._bag.close()


def _check_objects(
    scenario: Scenario, stops: list[StopRecord], positions: dict[int, tuple[float, float]]
) -> list[ObjectCheck]:
    checks = []
    interest = set(scenario.interest_labels)
    for obj in scenario.objects:
        if obj.label not in interest:
            continue
        match: StopRecord | None = None
        for index, stop in enumerate(stops):
            if index in positions and footprint_distance_m(obj, *positions[index]) < _STOP_MATCH_M:
                match = stop
                break
        checks.append(
            ObjectCheck(
                name=obj.name or obj.label,
                label=obj.label,
                stopped=match is not None and match.label == obj.label,
                stop_label=None if match is None else match.label,
                dwell_s=None if match is None else match.t_end - match.t_start,
            )
        )
    return checks


def _stray_stops(objects: list[ObjectCheck], stops: list[StopRecord]) -> int:
    """Stops that belong to no object of interest."""
    return len(stops) - sum(o.stop_label is not None for o in objects)


def _confident(scenario: Scenario, detection: Detection) -> bool:
    """Whether the mission would act on ``detection`` (its score and range pass the rule)."""
    spec = scenario.mission
    return (
        detection.score >= spec.min_score and detection.distance_m <= spec.max_detection_distance_m
    )


def _accuracy(
    scenario: Scenario, detections: list[tuple[Detection, tuple[float, float]]]
) -> tuple[float | None, int, int]:
    """Score the detections the mission would act on against the scenario's labels.

    Returns (accuracy, n on labelled objects, n false alarms): accuracy is the fraction of
    confident detections lying on a labelled object that carry its label; a false alarm is a
    confident detection with an interest label lying on no labelled object.
    """
    interest = set(scenario.interest_labels)
    on_objects = correct = false_alarms = 0
    for detection, (x, y) in detections:
        if not _confident(scenario, detection):
            continue
        nearest = min(scenario.solids, key=lambda s: footprint_distance_m(s, x, y), default=None)
        on_solid = nearest is not None and footprint_distance_m(nearest, x, y) <= _ON_SOLID_M
        label = getattr(nearest, "label", None) if on_solid else None
        if label is None:
            false_alarms += detection.label in interest
            continue
        on_objects += 1
        correct += detection.label == label
    return (correct / on_objects if on_objects else None), on_objects, false_alarms


def _report_json(mission: MissionResult, wall_s: float) -> dict[str, object]:
    pose = mission.final_pose
    return {
        "goal_reached": mission.goal_reached,
        "final_pose": [pose.x_m, pose.y_m, pose.theta_rad] if pose is not None else None,
        "stops": [
            {
                "label": stop.label,
                "t_start": stop.t_start,
                "t_end": stop.t_end,
                "distance_m": stop.distance_m,
                "image": stop.image,
            }
            for stop in mission.stops
        ],
        "collisions": mission.collisions,
        "sim_seconds": mission.sim_seconds,
        "wall_seconds": wall_s,
    }


def _write_figures(
    out: Path, scenario: Scenario, run: SimRecorder, mission: MissionResult
) -> list[str]:
    samples = mission.trajectory
    columns = trajectory_arrays(samples)
    intervals = [(s.t_start, s.t_end) for s in mission.stops]
    stops = [
        MapMarker(s.pose.x_m, s.pose.y_m, f"stop {i}: {s.label}")
        for i, s in enumerate(mission.stops)
        if s.pose is not None
    ]
    seen = [MapMarker(x, y, d.label) for d, (x, y) in run.detections]
    write_trajectory_csv(out / "trajectory.csv", samples)
    save_trajectory_plot(
        out / "trajectory.png", scenario, columns["x_m"], columns["y_m"], stops, seen
    )
    save_pose_plot(
        out / "pose.png",
        columns["t_s"],
        columns["x_m"],
        columns["y_m"],
        columns["theta_rad"],
        intervals,
    )
    save_velocity_plot(
        out / "velocity.png", columns["t_s"], columns["v_mps"], columns["omega_radps"], intervals
    )
    return ["trajectory.csv", "trajectory.png", "pose.png", "velocity.png"]


def _mark(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def _report_md(scenario: Scenario, result: DemoResult, video: bool) -> str:
    report = result.report
    mission = result.mission
    goal = scenario.mission.goal
    pose = mission.final_pose
    lines = [f"# lcfusion demo: {scenario.name}", "", scenario.description, ""]
    checks: list[tuple[str, bool, str]] = []
    if pose is not None:
        error_m = math.hypot(pose.x_m - goal.x_m, pose.y_m - goal.y_m)
        yaw_error = math.degrees(
            abs(
                math.atan2(
                    math.sin(pose.theta_rad - goal.theta_rad),
                    math.cos(pose.theta_rad - goal.theta_rad),
                )
            )
        )
        detail = (
            f"final pose ({pose.x_m:.2f}, {pose.y_m:.2f}) m, {math.degrees(pose.theta_rad):.1f}°;"
            f" error {error_m:.3f} m, {yaw_error:.1f}° (tolerance {goal.position_tolerance_m} m,"
            f" {goal.yaw_tolerance_deg}°); ended by {mission.end_reason}"
        )
    else:
        detail = "no odometry"
    checks.append(("goal reached", mission.goal_reached, detail))
    for obj in result.objects:
        dwell = "no stop" if obj.dwell_s is None else f"stopped {obj.dwell_s:.2f} s"
        label = obj.stop_label or "-"
        checks.append(
            (f"stop at {obj.name} ({obj.label})", obj.stopped, f"{dwell}, label {label!r}")
        )
        if obj.dwell_s is not None:
            ok = abs(obj.dwell_s - scenario.mission.dwell_s) <= _DWELL_SLACK_S
            checks.append(
                (
                    f"dwell at {obj.name}",
                    ok,
                    f"{obj.dwell_s:.2f} s (≈ {scenario.mission.dwell_s} s)",
                )
            )
    stray = _stray_stops(result.objects, mission.stops)
    checks.append(("no stop elsewhere", stray == 0, f"{stray} stops at no object of interest"))
    checks.append(("no collision", mission.collisions == 0, f"{mission.collisions} collisions"))
    if result.detection_accuracy is not None:
        checks.append(
            (
                "detection accuracy",
                result.detection_accuracy >= 0.8,
                f"{result.detection_accuracy:.1%} of {result.detections_on_objects} confident "
                "detections on labelled objects carry the expected label (≥ 80 %); "
                f"{result.false_alarms} false alarms elsewhere",
            )
        )
    lines += ["| check | result | detail |", "|---|---|---|"]
    lines += [f"| {name} | **{_mark(ok)}** | {detail} |" for name, ok, detail in checks]
    lines += [
        "",
        f"Overall: **{_mark(result.passed)}**. Sim time {report['sim_seconds']:.1f} s, wall time "
        f"{report['wall_seconds']:.1f} s; {result.frames} camera frames processed, "
        f"{result.classifier_calls} classifier forward passes.",
        "",
        "## Stops",
        "",
    ]
    for index, stop in enumerate(mission.stops):
        lines.append(
            f"{index}. **{stop.label}** (score {stop.score:.2f}) at {stop.distance_m:.2f} m, "
            f"t = {stop.t_start:.1f}–{stop.t_end:.1f} s"
        )
        if stop.image:
            lines += [
                "",
                f"![stop {index}]({stop.image}) ![clusters {index}](clusters/stop_{index:02d}.png)",
                "",
            ]
    if not mission.stops:
        lines.append("No stop.")
    lines += [
        "",
        "## Trajectory",
        "",
        "![trajectory](trajectory.png)",
        "",
        "![x, y, θ over time](pose.png)",
        "",
        "![v, ω over time](velocity.png)",
        "",
        "Data: `trajectory.csv`, `detections.jsonl`, `report.json`"
        + (", camera video `camera.mp4`." if video else "."),
        "",
    ]
    return "\n".join(lines)


def run_demo(
    options: DemoOptions,
    classifier: Classifier | None = None,
    on_frame: Callable[[UInt8Image], None] | None = None,
) -> DemoResult:
    """Run a scenario's mission in the simulator and write its report.

    Args:
        options: scenario, output folder, limits, recording.
        classifier: the classifier to use (default: ``options.model`` through
            :func:`lcfusion.app.bootstrap.build_classifier`).
        on_frame: called with every annotated camera frame (a live view).

    Raises:
        ScenarioError: the scenario is invalid.
        SimulationError: MuJoCo or its renderer is unavailable.
        ClassifierError: the classifier cannot be built.
    """
    wall_start = time.perf_counter()
    scenario = load_scenario(options.scenario)
    if options.seconds is not None and not options.seconds > 0.0:
        msg = f"--seconds must be positive, got {options.seconds}"
        raise ConfigError(msg)
    mission_config = mission_config_for(scenario, options.seconds)
    detector_config = detector_config_for(scenario, options.model)
    if classifier is None:
        from lcfusion.app.bootstrap import build_classifier

        model = detector_config.model.model_copy(update={"threads": options.threads})
        classifier = build_classifier(model)
    duration = mission_config.timeout_s + 1.0
    with MujocoSimulator(scenario, duration_s=duration) as sim:
        pipeline = DetectionPipeline(
            classifier, sim.camera_model, sim.extrinsic, detector_config.pipeline
        )
        run = SimRecorder(scenario, sim, pipeline, options, on_frame)
        progress = _Progress(mission_config.timeout_s, run) if options.progress else None
        try:
            mission = run_mission(
                run,
                sim,
                sim,
                mission_config,
                detector=run.detect,
                capture=run.capture,
                on_step=progress.update if progress is not None else run.on_step,
            )
        finally:
            run.close()
            if progress is not None:
                progress.close()
    if options.bag_path is not None:
        _write_bag_sidecar(options.bag_path, scenario, detector_config)
    objects = _check_objects(scenario, mission.stops, run.stop_positions)
    accuracy, on_objects, false_alarms = _accuracy(scenario, run.detections)
    result = DemoResult(
        report=_report_json(mission, time.perf_counter() - wall_start),
        mission=mission,
        objects=objects,
        detection_accuracy=accuracy,
        detections_on_objects=on_objects,
        false_alarms=false_alarms,
        frames=run.frames,
        classifier_calls=run.classifier_calls,
        passed=False,
        files=list(run.files),
    )
    dwell_ok = all(
        o.dwell_s is not None and abs(o.dwell_s - scenario.mission.dwell_s) <= _DWELL_SLACK_S
        for o in objects
    )
    result.passed = (
        mission.goal_reached
        and mission.collisions == 0
        and all(o.stopped for o in objects)
        and _stray_stops(objects, mission.stops) == 0
        and dwell_ok
        and (accuracy is None or accuracy >= 0.8)
    )
    if options.out_dir is not None:
        out = options.out_dir
        result.files += _write_figures(out, scenario, run, mission)
        result.report["wall_seconds"] = time.perf_counter() - wall_start
        (out / "report.json").write_text(json.dumps(result.report, indent=2) + "\n")
        (out / "report.md").write_text(_report_md(scenario, result, options.video))
        result.files += ["report.json", "report.md"]
    return result


def _write_bag_sidecar(bag: Path, scenario: Scenario, config: DetectorConfig) -> None:
    """Write ``<bag>.detector.yaml``: the demo's detector settings, for ``detect-bag``."""
    data = config.model_dump(mode="json", exclude_none=True)
    header = (
        f"# Detector settings of the simulated run of scenario {scenario.name!r}:\n"
        "# (the lcfusion.app.config.DetectorConfig schema)\n"
    )
    path = bag.with_name(bag.name + ".detector.yaml")
    path.write_text(header + yaml.safe_dump(data, sort_keys=False))


class _Progress:
    """A tqdm bar over sim time showing the mode, detections and stops."""

    def __init__(self, total_s: float, run: SimRecorder) -> None:
        from tqdm import tqdm

        self._run = run
        self._bar = tqdm(total=round(total_s, 1), unit="sim s", dynamic_ncols=True, leave=True)
        self._shown = 0.0

    def update(self, sample: TrajectorySample) -> None:
        self._run.on_step(sample)
        if sample.t_s - self._shown >= 0.5:
            self._bar.update(round(sample.t_s - self._shown, 1))
            self._shown = round(sample.t_s, 1)
            self._bar.set_postfix(
                mode=sample.mode,
                detections=len(self._run.detections),
                stops=len(self._run.stop_positions),
                refresh=False,
            )

    def close(self) -> None:
        # A mission that ends early (goal reached) completes the bar at its own end time.
        last = self._run.last_sample
        if last is not None:
            self._bar.total = round(last.t_s, 1)
            self._bar.n = self._bar.total
            self._bar.refresh()
        self._bar.close()
