"""Running a scenario's mission in the simulator and recording it (the first part of the demo).

:func:`run_scenario` drives :func:`~lcfusion.app.mission.run_mission` over the parts that
:func:`lcfusion.app.bootstrap.run_demo` builds — the simulator (sensor source, robot base and
clock at once), the detection pipeline, and the recorders: the JSONL detection sink, the
camera video, the ROS bag — and returns a :class:`DemoRun`: the mission's result and what was
seen on the way (each detection with its world position, where the robot stood at each stop),
the input of :mod:`lcfusion.app.demo.scoring`.

Files written into the output folder while running: ``detections.jsonl`` (one
:class:`~lcfusion.core.frames.FrameRecord` per processed camera frame, with the odometry pose
when it was taken), ``stops/stop_NN_<label>.png`` (the annotated image captured at each stop),
``clusters/stop_NN.png`` (the top-down cluster view of that scan) and ``camera.mp4`` (every
camera frame with the projected scan, boxes and a caption). With ``DemoOptions.mcap_path``
every processed camera frame also goes, with that captioned picture, to a
:class:`~lcfusion.core.ports.ResultRecorder` (the MCAP file for Foxglove).

One concern, running a scenario's mission and recording it, so the module is longer than
most.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from lcfusion.adapters.formats.image import save_image_rgb
from lcfusion.adapters.render.overlay import (
    annotate_detections,
    draw_caption,
    draw_projected_scan,
)
from lcfusion.adapters.render.topdown import draw_topdown
from lcfusion.adapters.render.video import VideoWriter
from lcfusion.adapters.sim.scenario import DEFAULT_SCENARIO, Scenario
from lcfusion.app.config import DetectorConfig
from lcfusion.app.mission import InterestConfig, MissionConfig, MissionResult, run_mission
from lcfusion.app.pipeline import DetectionPipeline, PipelineConfig
from lcfusion.app.tracking import FrameTracker, laser_point_in_world
from lcfusion.core.frames import FrameRecord, FrameResult, SensorFrame
from lcfusion.core.navigation import ControllerConfig, GoalConfig, TrajectorySample
from lcfusion.core.ports import Clock, DetectionSink, ResultRecorder, RobotBase, SensorSource
from lcfusion.core.proposals import ProposalConfig
from lcfusion.core.types import Detection, Pose2D, UInt8Image

__all__ = [
    "DemoOptions",
    "DemoParts",
    "DemoRun",
    "FrameRecorder",
    "SeenDetection",
    "SimRecorder",
    "detector_config_for",
    "mission_config_for",
    "run_scenario",
]

#: Box heights proposed for every cluster, metres above the floor (the scenario objects are
#: 0.4-0.6 m tall; the lowest box hugs them, the others add context).
_BOX_HEIGHTS_M = (0.35, 0.5, 0.65)


@dataclass(frozen=True)
class DemoOptions:
    """What the demo runs and where it writes.

    Attributes:
        scenario: a bundled scenario name or a YAML path.
        out_dir: output folder; ``None`` writes no report (e.g. only a bag).
        seconds: sim-time limit replacing the scenario's ``time_limit_s``.
        model: classifier name, ``.onnx`` path or model directory (ignored when a
            classifier is given).
        threads: classifier inference threads (``None``: the backend's default).
        video: write ``camera.mp4``.
        bag_path: also record the sensors into this bag (a file for ROS 1, a folder for
            rosbag2).
        bag_format: the bag's format, one of ``lcfusion.adapters.rosbag.BAG_FORMATS``
            (``ros1``, ``ros2-sqlite``, ``ros2-mcap``).
        mcap_path: also write every processed camera frame's inputs and results into this
            MCAP file for Foxglove.
        progress: show a progress bar on stderr.
        parallel: run the detector on a worker thread, beside the simulation; the mission
            then gets each camera frame's detections one camera period late.
        resume: complete the run in ``out_dir`` that was cut short (see
            :mod:`lcfusion.app.demo.resume`).
        tracks: track the clusters in the odometry frame (:mod:`lcfusion.app.tracking`):
            records carry the tracks and each detection its ``track_id``, and the mission
            stops once per track.
        controller: replaces the scenario's ``mission.controller`` (``None``: keep it).
    """

    scenario: str | Path = DEFAULT_SCENARIO
    out_dir: Path | None = Path("out/demo")
    seconds: float | None = None
    model: str = "efficientnet_lite0"
    threads: int | None = 1
    video: bool = True
    bag_path: Path | None = None
    bag_format: str = "ros1"
    mcap_path: Path | None = None
    progress: bool = True
    parallel: bool = False
    resume: bool = False
    tracks: bool = True
    controller: str | None = None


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
    controller = ControllerConfig.preset(spec.controller).model_copy(
        update={
            "control_period_s": 1.0 / scenario.laser.rate_hz,
            "goal": GoalConfig(
                xy_tolerance_m=goal.position_tolerance_m,
                yaw_tolerance_rad=math.radians(goal.yaw_tolerance_deg),
            ),
        }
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


def world_xy(scenario: Scenario, pose: Pose2D, detection: Detection) -> tuple[float, float]:
    """World position (metres) of a detection's cluster centroid seen from ``pose``."""
    cx, cy = (
        float(detection.cluster.centroid_laser_m[0]),
        float(detection.cluster.centroid_laser_m[1]),
    )
    return laser_point_in_world(pose, Pose2D(scenario.laser.x_m, 0.0, 0.0), cx, cy)


class FrameRecorder(Protocol):
    """Records every sensor frame the mission reads (a ROS bag)."""

    def write(self, frame: SensorFrame) -> None:
        """Record one frame."""
        ...

    def close(self) -> None:
        """Finish the recording."""
        ...


class Simulator(SensorSource, RobotBase, Clock, Protocol):
    """The simulator: a sensor source, robot base and clock in one."""


@dataclass(frozen=True, eq=False)
class DemoParts:
    """What :func:`run_scenario` runs with (built by :func:`lcfusion.app.bootstrap.run_demo`).

    Attributes:
        scenario: the scenario being run.
        sim: the simulator (source, base and clock).
        pipeline: the detector for the simulated camera.
        sink: receives one record per processed camera frame, or ``None``.
        video: receives every captioned camera frame, or ``None``.
        bag: records every frame read, or ``None``.
        out_dir: where stop captures go, or ``None`` for none.
        recorder: receives every processed camera frame with its record and captioned
            picture, or ``None``.
        tracking: tracks the detector's clusters (the records carry the tracks, the mission
            gets each detection's ``track_id``), or ``None``.
    """

    scenario: Scenario
    sim: Simulator
    pipeline: DetectionPipeline
    sink: DetectionSink | None = None
    video: VideoWriter | None = None
    bag: FrameRecorder | None = None
    out_dir: Path | None = None
    recorder: ResultRecorder | None = None
    tracking: FrameTracker | None = None


@dataclass(frozen=True)
class SeenDetection:
    """A detection made while the robot's pose was known, and where it put the object."""

    detection: Detection
    world_xy_m: tuple[float, float]


@dataclass
class DemoRun:
    """What a run produced: the mission's result and what was seen on the way.

    Attributes:
        mission: the mission's own result (trajectory, stops, end reason).
        seen: every detection made with a known pose, with its world position.
        stop_positions: per stop index, the world position of the object it stopped at.
        frames: camera frames processed by the pipeline.
        classifier_calls: forward passes of the classifier.
        files: every file written, relative to the output folder.
    """

    mission: MissionResult
    seen: list[SeenDetection] = field(default_factory=list)
    stop_positions: dict[int, tuple[float, float]] = field(default_factory=dict)
    frames: int = 0
    classifier_calls: int = 0
    files: list[str] = field(default_factory=list)


@dataclass
class _CameraFrame:
    """A camera frame waiting for its detection result before it goes into the video."""

    frame: SensorFrame
    submitted: bool = False
    done: bool = False
    result: FrameResult | None = None
    record: FrameRecord | None = None


class SimRecorder:
    """The recording around a simulated mission: detector, source wrapper, captures, video, logs.

    It is the mission's :class:`~lcfusion.core.ports.SensorSource` (:meth:`read` passes the
    simulator's frames on, recording them), its :class:`~lcfusion.core.ports.FrameDetector`
    (:meth:`__call__`), its capture callback (:meth:`capture`) and its step observer
    (:meth:`on_step`); :meth:`close` finishes every recording.

    With ``parallel`` the pipeline runs on a worker thread (the classifier gets its own core):
    the detections of camera frame k reach the mission when it hands over frame k + 1, one
    camera period later, as on a robot whose detector runs beside its controller. Results are
    consumed in frame order, so the run stays deterministic.
    """

    def __init__(
        self,
        parts: DemoParts,
        parallel: bool = False,
        on_frame: Callable[[UInt8Image], None] | None = None,
    ) -> None:
        self.parts = parts
        self.scenario = parts.scenario
        self.on_frame = on_frame
        self.run = DemoRun(MissionResult(goal_reached=False, final_pose=None))
        self.last_sample: TrajectorySample | None = None
        self._queue: deque[_CameraFrame] = deque()
        self._in_flight: tuple[_CameraFrame, Future[FrameResult]] | None = None
        self._source_of: dict[int, _CameraFrame] = {}
        self._pool = ThreadPoolExecutor(1, "lcfusion-detector") if parallel else None
        if parts.sink is not None:
            self.run.files.append("detections.jsonl")
        if parts.video is not None:
            self.run.files.append("camera.mp4")

    # -- the SensorSource the mission reads ---------------------------------------------------

    def read(self) -> SensorFrame | None:
        """The simulator's next frame, recorded (``None`` when the simulation ends)."""
        for entry in self._queue:
            if not entry.submitted:
                entry.done = True  # the mission skipped it (dwelling): no result will come
        self._flush()
        frame = self.parts.sim.read()
        if frame is None:
            return None
        if self.parts.bag is not None:
            self.parts.bag.write(frame)
        if frame.image is not None:
            self._queue.append(_CameraFrame(frame))
        return frame

    # -- the FrameDetector the mission calls ----------------------------------------------------

    def __call__(self, frame: SensorFrame, /) -> FrameResult:
        """The detections of ``frame`` (serial), or of the previous camera frame (parallel)."""
        empty = FrameResult(frame.stamp_s)
        entry = next((e for e in self._queue if e.frame is frame), None)
        if entry is None:
            return empty
        entry.submitted = True
        pipeline = self.parts.pipeline
        if self._pool is None:
            return self._finish(entry, pipeline(frame))
        previous = self._in_flight
        self._in_flight = (entry, self._pool.submit(pipeline, frame))
        if previous is None:
            return empty
        result = self._finish(previous[0], previous[1].result())
        # A result older than one camera period (the mission dwelt in between) is logged but
        # not acted on: the robot has moved on since that frame.
        late_s = frame.stamp_s - previous[0].frame.stamp_s
        return result if late_s <= 1.5 / self.scenario.camera.rate_hz else empty

    def _finish(self, entry: _CameraFrame, result: FrameResult) -> FrameResult:
        frame = entry.frame
        tracks = None
        if self.parts.tracking is not None:
            tracked = self.parts.tracking.update(frame, result)
            result, tracks = tracked.result, tracked.tracks
        entry.result, entry.done = result, True
        self.run.frames += 1
        self.run.classifier_calls += result.n_forward_passes
        for detection in result.detections:
            self._source_of[id(detection)] = entry
            if frame.pose is not None:
                position = world_xy(self.scenario, frame.pose, detection)
                self.run.seen.append(SeenDetection(detection, position))
        entry.record = FrameRecord(
            result, image_stamp_s=frame.image_stamp_s, pose=frame.pose, tracks=tracks
        )
        if self.parts.sink is not None:
            self.parts.sink.write(entry.record)
        return result

    # -- the mission's capture callback and step observer --------------------------------------

    def capture(self, frame: SensorFrame, detection: Detection, index: int) -> str | None:
        """Save the stop's annotated image and cluster view, from the detection's own frame."""
        entry = self._source_of.get(id(detection))
        source = entry.frame if entry is not None else frame
        if source.pose is not None:
            self.run.stop_positions[index] = world_xy(self.scenario, source.pose, detection)
        out = self.parts.out_dir
        if out is None or source.image is None:
            return None
        name = f"stops/stop_{index:02d}_{detection.label.replace(' ', '_')}.png"
        save_image_rgb(annotate_detections(self._overlay(source), [detection]), out / name)
        clusters = entry.result.clusters if entry and entry.result else [detection.cluster]
        view = f"clusters/stop_{index:02d}.png"
        picture = draw_topdown(
            source.scan,
            clusters,
            selected=[detection.cluster.label],
            detections=[detection],
            title=f"stop {index}: {detection.label} at {detection.distance_m:.2f} m "
            f"(t = {source.stamp_s:.1f} s)",
        )
        save_image_rgb(picture, out / view)
        self.run.files += [name, view]
        return name

    def on_step(self, sample: TrajectorySample) -> None:
        """Remember the newest trajectory sample (the video's caption shows it)."""
        self.last_sample = sample

    # -- video ---------------------------------------------------------------------------------

    def _overlay(self, frame: SensorFrame) -> UInt8Image:
        assert frame.image is not None
        rig = self.parts.pipeline
        scale_m = (0.0, self.scenario.laser.range_max_m)
        return draw_projected_scan(
            frame.image, frame.scan, rig.camera, rig.extrinsic, scale_m, radius_px=2, legend=False
        )

    def _flush(self) -> None:
        while self._queue and self._queue[0].done:
            entry = self._queue.popleft()
            for key in [k for k, e in self._source_of.items() if e is entry]:
                del self._source_of[key]
            recorder = self.parts.recorder
            if self.parts.video is None and self.on_frame is None and recorder is None:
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
            if self.parts.video is not None:
                self.parts.video.write(image)
            if self.on_frame is not None:
                self.on_frame(image)
            if recorder is not None and entry.record is not None:
                recorder.write(entry.frame, entry.record, image)

    def close(self) -> None:
        """Collect the last result, write the remaining video frames, close every recording."""
        if self._in_flight is not None:
            entry, future = self._in_flight
            self._in_flight = None
            self._finish(entry, future.result())
        if self._pool is not None:
            self._pool.shutdown()
        for entry in self._queue:
            entry.done = True
        self._flush()
        for recording in (self.parts.sink, self.parts.video, self.parts.bag, self.parts.recorder):
            if recording is not None:
                recording.close()


def run_scenario(
    parts: DemoParts,
    config: MissionConfig,
    parallel: bool = False,
    progress: bool = False,
    on_frame: Callable[[UInt8Image], None] | None = None,
) -> DemoRun:
    """Run the mission of ``config`` through ``parts``, recording it; see the module docstring.

    Args:
        parts: the simulator, pipeline and recorders.
        config: the mission (goal, controller, interest rule, time limit).
        parallel: detect on a worker thread (see :class:`SimRecorder`).
        progress: show a tqdm bar over sim time on stderr.
        on_frame: called with every annotated camera frame (a live view).
    """
    recorder = SimRecorder(parts, parallel, on_frame)
    bar = _Progress(config.timeout_s, recorder) if progress else None
    try:
        recorder.run.mission = run_mission(
            recorder,
            parts.sim,
            parts.sim,
            config,
            detector=recorder,
            capture=recorder.capture,
            on_step=bar.update if bar is not None else recorder.on_step,
        )
    finally:
        recorder.close()
        if bar is not None:
            bar.close()
    return recorder.run


class _Progress:
    """A tqdm bar over sim time showing the mode, detections and stops."""

    def __init__(self, total_s: float, recorder: SimRecorder) -> None:
        from tqdm import tqdm

        self._recorder = recorder
        self._bar = tqdm(total=round(total_s, 1), unit="sim s", dynamic_ncols=True, leave=True)
        self._shown = 0.0

    def update(self, sample: TrajectorySample) -> None:
        self._recorder.on_step(sample)
        if sample.t_s - self._shown >= 0.5:
            self._bar.update(round(sample.t_s - self._shown, 1))
            self._shown = round(sample.t_s, 1)
            run = self._recorder.run
            self._bar.set_postfix(
                mode=sample.mode,
                detections=len(run.seen),
                stops=len(run.stop_positions),
                refresh=False,
            )

    def close(self) -> None:
        # A mission that ends early (goal reached) completes the bar at its own end time.
        last = self._recorder.last_sample
        if last is not None:
            self._bar.total = round(last.t_s, 1)
            self._bar.n = self._bar.total
            self._bar.refresh()
        self._bar.close()
