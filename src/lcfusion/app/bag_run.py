"""Running the detector over a ROS 1 bag: the ``lcfusion detect-bag`` application logic.

:func:`run_bag` streams a bag once, pairs scans with images (:mod:`lcfusion.core.sync`),
runs a :class:`FrameDetector` on every ``every``-th pair (or scan, localisation-only), and
writes into ``out_dir``:

* ``detections.jsonl`` — one JSON object per processed pair/scan, flushed per line:
  ``{"stamp", "image_stamp", "clusters": [{"centroid": [x, y], "nearest_m", "n_points"}],
  "detections": [...as detect --json...], "timing_ms": {stage: ms}, "frame"}``;
* ``frames/NNNNNN.png`` — the annotated image (or a top-down view of the scan without one);
* ``warnings.jsonl`` — one line per message that could not be used (and why);
* ``summary.json`` — counts per label, per-stage latency percentiles, warnings by kind, the
  synchronisation report and the run's status (``complete``, ``interrupted``, ``failed``).

Ctrl-C or a crash leaves every line written so far and still writes the summary;
``resume=True`` continues after the last complete line (a half-written last line is cut off).
Memory is bounded: messages are read one at a time and the synchroniser holds at most
``SyncConfig.max_pending`` messages per stream.
"""

from __future__ import annotations

import json
import sys
import time
from array import array
from collections import Counter
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, TextIO

import cv2
import numpy as np

from lcfusion.adapters.rosbag import (
    BagMessage,
    BagReader,
    TopicSelection,
    camera_model_from_msg,
    compressed_image_from_msg,
    image_from_msg,
    scan_from_msg,
    select_topics,
    stamp_of,
    transforms_from_tf_msg,
)
from lcfusion.adapters.rosbag.reader import COMPRESSED_IMAGE_TYPE
from lcfusion.app.bootstrap import build_classifier, build_pipeline
from lcfusion.app.config import DetectorConfig
from lcfusion.app.localisation import localiser_for
from lcfusion.app.pipeline import FrameResult
from lcfusion.app.serialize import frame_record
from lcfusion.core.clustering import ClusteringConfig
from lcfusion.core.ports import Classifier
from lcfusion.core.sync import Pair, StreamSynchronizer, SyncConfig
from lcfusion.core.tf_tree import TfTree
from lcfusion.core.types import (
    CameraModel,
    Cluster,
    Extrinsic,
    LaserScan,
    UInt8Image,
)
from lcfusion.errors import BagError, ConfigError, ImageError, LcfusionError

__all__ = [
    "BagRunOptions",
    "BagRunSummary",
    "DetectorFactory",
    "FrameDetector",
    "LocalisationDetector",
    "latency_percentiles",
    "pipeline_detector_factory",
    "run_bag",
]

DETECTIONS_FILE = "detections.jsonl"
WARNINGS_FILE = "warnings.jsonl"
SUMMARY_FILE = "summary.json"
FRAMES_DIR = "frames"
#: Pairing defaults for bags: 50 ms slop, and header stamps may run up to 0.5 s out of the
#: recording order (recorders log on arrival, drivers stamp on acquisition).
DEFAULT_SYNC = SyncConfig(slop_s=0.05, max_delay_s=0.5)


class FrameDetector(Protocol):
    """Runs on one scan and (optionally) its paired RGB image."""

    def __call__(self, scan: LaserScan, image: UInt8Image | None) -> FrameResult:
        """Detect in one frame."""
        ...


#: Builds a detector for a camera and extrinsic (called again when either changes).
DetectorFactory = Callable[[CameraModel, Extrinsic], FrameDetector]


class LocalisationDetector:
    """Localisation only: DBSCAN clusters of the scan, no recognition."""

    def __init__(
        self,
        config: ClusteringConfig | None = None,
        extrinsic: Extrinsic | None = None,
        camera: CameraModel | None = None,
    ) -> None:
        """Cluster with ``config``; ``extrinsic``/``camera`` only add pixel spans."""
        self.config = config if config is not None else ClusteringConfig()
        self.extrinsic = extrinsic
        self.camera = camera
        self._localise = localiser_for(self.config.engine)

    def __call__(self, scan: LaserScan, image: UInt8Image | None) -> FrameResult:  # noqa: ARG002
        """Cluster the scan (the image is not used)."""
        start = time.perf_counter()
        clusters = self._localise(scan, self.extrinsic, self.camera, self.config)
        elapsed_ms = (time.perf_counter() - start) * 1e3
        return FrameResult(scan.stamp_s, clusters, [], [], {"localise": elapsed_ms})


def pipeline_detector_factory(
    config: DetectorConfig | None = None, classifier: Classifier | None = None
) -> DetectorFactory:
    """A factory of :class:`~lcfusion.app.pipeline.DetectionPipeline` detectors, built through
    :mod:`lcfusion.app.bootstrap`.

    The classifier (``config.model``, unless ``classifier`` is given) is built on the first
    call only, so a localisation-only run never loads a network; later pipelines (a new
    camera_info or TF) share it.
    """
    detector_config = config if config is not None else DetectorConfig()
    shared: list[Classifier] = [] if classifier is None else [classifier]

    def build(camera: CameraModel, extrinsic: Extrinsic) -> FrameDetector:
        if not shared:
            shared.append(build_classifier(detector_config.model))
        return build_pipeline(camera, extrinsic, detector_config, shared[0])

    return build


@dataclass(frozen=True)
class BagRunOptions:
    """Options of :func:`run_bag` (the ``detect-bag`` flags).

    Attributes:
        out_dir: where outputs go (created).
        every: process every N-th pair (or scan without a camera), N ≥ 1.
        start_s: skip messages recorded earlier than this many seconds after the bag's start.
        end_s: stop at this many seconds after the bag's start.
        no_camera: localisation only, even if the bag has images.
        scan_topic / image_topic / camera_info_topic: override auto-detection.
        extrinsic: the laser→camera extrinsic; ``None`` looks it up in the bag's TF tree.
        camera: the camera model; ``None`` takes it from the bag's CameraInfo messages.
        resume: continue an interrupted run in ``out_dir`` (use the same options again).
        write_frames: write annotated PNG frames.
        video_fps: also write the annotated frames as an MP4 (OpenCV ``mp4v``) at this
            frame rate; ``None`` for no video. Each run (a resumed one too) writes its own
            ``video_NNNNNN.mp4``, named by its first frame index.
        sync: pairing parameters (slop, offset).
        clustering: DBSCAN parameters for localisation-only runs.
    """

    out_dir: Path
    every: int = 1
    start_s: float | None = None
    end_s: float | None = None
    no_camera: bool = False
    scan_topic: str | None = None
    image_topic: str | None = None
    camera_info_topic: str | None = None
    extrinsic: Extrinsic | None = None
    camera: CameraModel | None = None
    resume: bool = False
    write_frames: bool = True
    video_fps: float | None = None
    sync: SyncConfig = field(default_factory=lambda: DEFAULT_SYNC)
    clustering: ClusteringConfig = field(default_factory=ClusteringConfig)

    def __post_init__(self) -> None:
        if self.video_fps is not None and not self.video_fps > 0.0:
            raise ConfigError(f"--video fps must be positive, got {self.video_fps}")
        if self.every < 1:
            raise ConfigError(f"--every must be >= 1, got {self.every}")
        if self.start_s is not None and self.end_s is not None and not self.end_s > self.start_s:
            raise ConfigError(f"--end ({self.end_s} s) must be after --start ({self.start_s} s)")


@dataclass
class BagRunSummary:
    """The outcome of :func:`run_bag` (also written as ``summary.json``)."""

    status: str
    mode: str
    bag: str
    selected: dict[str, str | None]
    frames_processed: int
    frames_this_run: int
    messages_read: int
    label_counts: dict[str, int]
    clusters_total: int
    latency_ms: dict[str, dict[str, float]]
    warnings: dict[str, int]
    sync: dict[str, object]
    wall_s: float
    out_dir: str

    def as_dict(self) -> dict[str, object]:
        """JSON-ready view."""
        return dict(self.__dict__)


def latency_percentiles(
    samples_ms: Mapping[str, Sequence[float]],
) -> dict[str, dict[str, float]]:
    """Per stage: count, mean, p50, p90, p99 and max of the samples, milliseconds."""
    out: dict[str, dict[str, float]] = {}
    for stage, values in sorted(samples_ms.items()):
        if not values:
            continue
        array = np.asarray(values, dtype=np.float64)
        p50, p90, p99 = np.percentile(array, [50, 90, 99])
        out[stage] = {
            "count": float(array.size),
            "mean": float(array.mean()),
            "p50": float(p50),
            "p90": float(p90),
            "p99": float(p99),
            "max": float(array.max()),
        }
    return out


class _Outputs:
    """The output folder: append-only JSONL files, frames, and the resume point."""

    def __init__(self, out_dir: Path, resume: bool) -> None:
        self.dir = out_dir
        self.dir.mkdir(parents=True, exist_ok=True)
        self.detections_path = out_dir / DETECTIONS_FILE
        self.warnings_path = out_dir / WARNINGS_FILE
        self.resume_after_index = -1
        if self.detections_path.exists() and self.detections_path.stat().st_size > 0:
            if not resume:
                raise ConfigError(
                    f"{self.detections_path} already exists; pass --resume to continue that run "
                    "or choose another --out"
                )
            self.resume_after_index = _cut_to_last_complete_line(self.detections_path)
        elif not resume and self.warnings_path.exists():
            self.warnings_path.unlink()
        (out_dir / FRAMES_DIR).mkdir(exist_ok=True)
        self.video: Any = None  # cv2.VideoWriter, opened with the first frame
        self.video_size: tuple[int, int] = (0, 0)
        self.detections: TextIO = self.detections_path.open("a", encoding="utf-8")
        self.warnings: TextIO = self.warnings_path.open("a", encoding="utf-8")

    def write_line(self, handle: TextIO, record: dict[str, object]) -> None:
        handle.write(json.dumps(record, allow_nan=False) + "\n")
        handle.flush()

    def add_video_frame(self, picture_rgb: UInt8Image, index: int, fps: float) -> None:
        height, width = picture_rgb.shape[:2]
        if self.video is None:
            path = self.dir / f"video_{index:06d}.mp4"
            self.video = cv2.VideoWriter(
                str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, (width, height)
            )
            if not self.video.isOpened():
                raise ImageError(f"OpenCV cannot write an MP4 video to {path}")
            self.video_size = (width, height)
        if (width, height) != self.video_size:
            picture_rgb = np.asarray(cv2.resize(picture_rgb, self.video_size), dtype=np.uint8)
        self.video.write(cv2.cvtColor(picture_rgb, cv2.COLOR_RGB2BGR))

    def close(self) -> None:
        if self.video is not None:
            self.video.release()
        self.detections.close()
        self.warnings.close()


def _cut_to_last_complete_line(path: Path) -> int:
    """Drop a half-written last line; return the frame index of the last complete one."""
    data = path.read_bytes()
    good_end = 0
    last_index = -1
    position = 0
    for line in data.splitlines(keepends=True):
        position += len(line)
        if not line.endswith(b"\n"):
            break
        try:
            record = json.loads(line)
            last_index = int(record["index"])
        except (ValueError, KeyError, TypeError):
            break
        good_end = position
    if good_end < len(data):
        with path.open("r+b") as handle:
            handle.truncate(good_end)
    return last_index


@dataclass
class _State:
    """Mutable counters of a run."""

    warnings: Counter[str] = field(default_factory=Counter)
    frames_this_run: int = 0
    candidates: int = 0
    messages_read: int = 0


class _Run:
    """One pass over a bag (see :func:`run_bag`)."""

    def __init__(
        self,
        selection: TopicSelection,
        options: BagRunOptions,
        outputs: _Outputs,
        detector_factory: DetectorFactory | None,
    ) -> None:
        self.selection = selection
        self.options = options
        self.outputs = outputs
        self.camera_mode = selection.image is not None and not options.no_camera
        self.factory = detector_factory
        self.state = _State()
        self.tf = TfTree()
        self.camera: CameraModel | None = options.camera
        self.detector: FrameDetector | None = None
        self._detector_key: tuple[object, ...] | None = None
        self.localiser = LocalisationDetector(options.clustering, options.extrinsic)
        self.sync: StreamSynchronizer[LaserScan, BagMessage] = StreamSynchronizer(options.sync)

    # -- warnings --------------------------------------------------------------------------

    def warn(self, kind: str, message: str, stamp_s: float | None, topic: str | None) -> None:
        self.state.warnings[kind] += 1
        self.outputs.write_line(
            self.outputs.warnings,
            {"kind": kind, "message": message, "stamp": stamp_s, "topic": topic},
        )

    # -- message handling ------------------------------------------------------------------

    def handle(self, message: BagMessage) -> None:
        topic = message.topic
        if topic in self.selection.tf:
            self._handle_tf(message)
        elif topic == self.selection.camera_info and self.options.camera is None:
            try:
                self.camera = camera_model_from_msg(message.decode())
            except (LcfusionError, ValueError) as err:
                self.warn("bad_camera_info", str(err), message.log_time_s, topic)
        elif topic == self.selection.scan:
            scan = self._decode_scan(message)
            if scan is None:
                return
            if self.camera_mode:
                for pair in self.sync.push_scan(scan.stamp_s, scan):
                    self._process_pair(pair)
            else:
                index = self._take_turn()
                if index is not None:
                    self._emit(index, scan, None, None, self.localiser)
        elif topic == self.selection.image and self.camera_mode:
            try:
                stamp = _header_stamp(message)
            except BagError as err:
                self.warn("bad_image", str(err), message.log_time_s, topic)
                return
            for pair in self.sync.push_image(stamp, message):
                self._process_pair(pair)

    def drive(self, messages: Iterator[BagMessage], bar: Any) -> str:
        """Handle every message, then flush the synchroniser; returns the run status."""
        status = "complete"
        while True:
            try:
                message = next(messages)
            except StopIteration:
                break
            except BagError as err:
                # Damage part-way through the bag: keep what was written and stop cleanly.
                self.warn("bag_corrupt", str(err), None, None)
                status = "truncated"
                break
            self.state.messages_read += 1
            self.handle(message)
            bar.update(1)
            if self.state.messages_read % 50 == 0:
                bar.set_postfix(
                    pairs=self.sync.report.pairs,
                    frames=self.state.frames_this_run,
                    warnings=sum(self.state.warnings.values()),
                    refresh=False,
                )
        if self.camera_mode:
            for pair in self.sync.flush():
                self._process_pair(pair)
        return status

    def _handle_tf(self, message: BagMessage) -> None:
        try:
            edges = transforms_from_tf_msg(message.decode())
            for edge in edges:
                self.tf.set_transform(
                    edge.parent,
                    edge.child,
                    edge.child_to_parent,
                    edge.stamp_s,
                    static=message.topic.endswith("tf_static"),
                )
        except LcfusionError as err:
            self.warn("bad_tf", str(err), message.log_time_s, message.topic)

    def _decode_scan(self, message: BagMessage) -> LaserScan | None:
        try:
            return scan_from_msg(message.decode())
        except LcfusionError as err:
            self.warn("bad_scan", str(err), message.log_time_s, message.topic)
            return None

    def _take_turn(self) -> int | None:
        """The frame index of this candidate if it is to be processed now, else ``None``.

        Candidates (pairs, or scans without a camera) are numbered in bag order, so a resumed
        run with the same options numbers them the same and skips those already written.
        """
        index = self.state.candidates
        self.state.candidates += 1
        if index % self.options.every or index <= self.outputs.resume_after_index:
            return None
        return index

    def _process_pair(self, pair: Pair[LaserScan, BagMessage]) -> None:
        index = self._take_turn()
        if index is None:
            return
        message = pair.image
        try:
            decoded = message.decode()
            if message.msgtype == COMPRESSED_IMAGE_TYPE:
                image = compressed_image_from_msg(decoded)
            else:
                image = image_from_msg(decoded)
        except LcfusionError as err:
            self.warn("bad_image", str(err), pair.image_stamp_s, message.topic)
            return
        detector = self._camera_detector(pair.scan, image, pair.image_stamp_s, message.topic)
        if detector is not None:
            self._emit(index, pair.scan, image, pair.image_stamp_s, detector)

    def _camera_detector(
        self, scan: LaserScan, image: UInt8Image, image_stamp_s: float, topic: str
    ) -> FrameDetector | None:
        camera = self.camera
        if camera is None:
            self.warn("no_camera_info", "no camera_info received yet", image_stamp_s, topic)
            return None
        if image.shape[0] != camera.height_px or image.shape[1] != camera.width_px:
            self.warn(
                "image_size_mismatch",
                f"image is {image.shape[1]}x{image.shape[0]} but camera_info says "
                f"{camera.width_px}x{camera.height_px}",
                image_stamp_s,
                topic,
            )
            return None
        extrinsic = self.options.extrinsic
        if extrinsic is None:
            try:
                extrinsic = Extrinsic(self.tf.lookup(scan.frame_id, camera.frame_id))
            except LcfusionError as err:
                self.warn("no_extrinsic", str(err), image_stamp_s, topic)
                return None
        key = (
            camera.K.tobytes(),
            camera.distortion.tobytes(),
            camera.width_px,
            camera.height_px,
            extrinsic.laser_to_camera.as_matrix().tobytes(),
            extrinsic.convention,
        )
        if self.detector is None or key != self._detector_key:
            if self.factory is None:
                raise ConfigError("camera mode needs a detector factory")
            self.detector = self.factory(camera, extrinsic)
            self._detector_key = key
        return self.detector

    def _emit(
        self,
        index: int,
        scan: LaserScan,
        image: UInt8Image | None,
        image_stamp_s: float | None,
        detector: FrameDetector,
    ) -> None:
        try:
            result = detector(scan, image)
        except LcfusionError as err:
            self.warn("detector_error", str(err), scan.stamp_s, self.selection.scan)
            return
        timing = dict(result.timing_ms)
        frame_name: str | None = None
        if self.options.write_frames or self.options.video_fps is not None:
            start = time.perf_counter()
            picture = (
                _annotate(image, result) if image is not None else _top_down(scan, result.clusters)
            )
            if self.options.write_frames:
                frame_name = f"{FRAMES_DIR}/{index:06d}.png"
                path = self.outputs.dir / frame_name
                if not cv2.imwrite(str(path), cv2.cvtColor(picture, cv2.COLOR_RGB2BGR)):
                    raise ImageError(f"could not write {path}")
            if self.options.video_fps is not None:
                self.outputs.add_video_frame(picture, index, self.options.video_fps)
            timing["render"] = (time.perf_counter() - start) * 1e3
        record = frame_record(scan.stamp_s, result.clusters, result.detections, timing)
        record.update({"index": index, "image_stamp": image_stamp_s, "frame": frame_name})
        self.outputs.write_line(self.outputs.detections, record)
        self.state.frames_this_run += 1


def _header_stamp(message: BagMessage) -> float:
    try:
        return stamp_of(message.decode())
    except AttributeError as err:
        raise BagError(f"{message.msgtype} on {message.topic} has no header stamp") from err


_COLOURS = [(230, 25, 75), (60, 180, 75), (255, 225, 25), (0, 130, 200), (245, 130, 48)]


def _annotate(image: UInt8Image, result: FrameResult) -> UInt8Image:
    """The image with cluster spans (thin) and detection boxes, labels and distances (thick)."""
    canvas = np.ascontiguousarray(image.copy())
    height = canvas.shape[0]
    for cluster in result.clusters:
        if cluster.pixel_span_u is not None:
            u0, u1 = (round(v) for v in cluster.pixel_span_u)
            v = round(cluster.pixel_v) if cluster.pixel_v is not None else height // 2
            colour = _COLOURS[cluster.label % len(_COLOURS)]
            cv2.line(canvas, (u0, v), (u1, v), colour, 2)
    for detection in result.detections:
        x0, y0, x1, y1 = detection.box.as_xyxy()
        colour = _COLOURS[detection.cluster.label % len(_COLOURS)]
        cv2.rectangle(canvas, (x0, y0), (x1 - 1, y1 - 1), colour, 2)
        text = f"{detection.label} {detection.probability:.2f} {detection.distance_m:.2f} m"
        cv2.putText(
            canvas, text, (x0 + 2, max(y0 - 4, 12)), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, 1
        )
    result_image: UInt8Image = canvas
    return result_image


def _top_down(scan: LaserScan, clusters: list[Cluster], size_px: int = 400) -> UInt8Image:
    """A top-down view of the scan (laser at the bottom centre, X up), clusters coloured."""
    canvas = np.full((size_px, size_px, 3), 255, dtype=np.uint8)
    finite = scan.ranges_m[np.isfinite(scan.ranges_m)]
    reach = float(min(scan.range_max_m, finite.max() if finite.size else 1.0, 30.0)) or 1.0
    scale = (size_px / 2 - 10) / reach
    origin = np.array([size_px / 2, size_px - 10.0])

    def to_px(xy: np.ndarray[Any, np.dtype[np.float64]]) -> np.ndarray[Any, np.dtype[np.int32]]:
        px = np.column_stack([origin[0] - xy[:, 1] * scale, origin[1] - xy[:, 0] * scale])
        return np.round(px).astype(np.int32)

    bearings = scan.bearings_rad()
    valid = (
        np.isfinite(scan.ranges_m)
        & (scan.ranges_m >= scan.range_min_m)
        & (scan.ranges_m <= scan.range_max_m)
    )
    xy = np.column_stack(
        [
            scan.ranges_m[valid] * np.cos(bearings[valid]),
            scan.ranges_m[valid] * np.sin(bearings[valid]),
        ]
    )
    px = np.clip(to_px(xy), 0, size_px - 1)
    canvas[px[:, 1], px[:, 0]] = (90, 90, 90)
    for cluster in clusters:
        colour = _COLOURS[cluster.label % len(_COLOURS)]
        points = to_px(cluster.points_laser_m[:, :2])
        for k in range(points.shape[0]):
            cv2.circle(canvas, (int(points[k, 0]), int(points[k, 1])), 2, colour, -1)
    cv2.circle(canvas, (int(origin[0]), int(origin[1])), 4, (0, 0, 0), -1)
    return canvas


def _summarise(run: _Run, status: str, started: float, reader: BagReader) -> BagRunSummary:
    """Summary over every line of ``detections.jsonl`` (earlier resumed runs included)."""
    labels: Counter[str] = Counter()
    samples: dict[str, array[float]] = {}  # 8 bytes a sample: summaries of long bags stay small
    frames = 0
    clusters = 0
    for record in _read_jsonl(run.outputs.detections_path):
        frames += 1
        clusters += len(record.get("clusters", []))
        for detection in record.get("detections", []):
            labels[str(detection["label"])] += 1
        for stage, value in record.get("timing_ms", {}).items():
            samples.setdefault(stage, array("d")).append(float(value))
    warnings: Counter[str] = Counter(
        str(w.get("kind", "?")) for w in _read_jsonl(run.outputs.warnings_path)
    )
    return BagRunSummary(
        status=status,
        mode="detection" if run.camera_mode else "localisation",
        bag=str(reader.path),
        selected=run.selection.as_dict(),
        frames_processed=frames,
        frames_this_run=run.state.frames_this_run,
        messages_read=run.state.messages_read,
        label_counts=dict(labels.most_common()),
        clusters_total=clusters,
        latency_ms=latency_percentiles(samples),
        warnings=dict(sorted(warnings.items())),
        sync=run.sync.report.as_dict() if run.camera_mode else {},
        wall_s=time.perf_counter() - started,
        out_dir=str(run.outputs.dir),
    )


def _read_jsonl(path: Path) -> Iterator[dict[str, Any]]:
    if not path.exists():
        return
    with path.open(encoding="utf-8") as handle:
        for line in handle:
            if line.endswith("\n"):
                try:
                    yield json.loads(line)
                except ValueError:
                    continue


def run_bag(
    bag_path: str | Path,
    options: BagRunOptions,
    detector_factory: DetectorFactory | None = None,
    progress: bool = False,
) -> BagRunSummary:
    """Run detection (or localisation only) over a bag; see the module docstring.

    Camera mode (the bag has an image topic and ``no_camera`` is off) needs
    ``detector_factory``; without an image topic the run is localisation-only. Raises
    :class:`~lcfusion.errors.BagError` for an unreadable bag or one with no LaserScan topic,
    :class:`~lcfusion.errors.ConfigError` for bad options; per-message problems are warnings.
    """
    from tqdm import tqdm

    started = time.perf_counter()
    with BagReader(bag_path) as reader:
        selection = select_topics(
            reader, options.scan_topic, options.image_topic, options.camera_info_topic
        )
        if selection.scan is None:
            topics = [f"{t.name} ({t.msgtype})" for t in reader.topics()]
            raise BagError(f"no sensor_msgs/LaserScan topic in {reader.path}; topics: {topics}")
        camera_mode = selection.image is not None and not options.no_camera
        if camera_mode and selection.camera_info is None and options.camera is None:
            raise BagError(
                f"{reader.path} has images on {selection.image} but no sensor_msgs/CameraInfo "
                "topic; pass --camera CAMERA.yaml, --camera-info-topic or --no-camera"
            )
        if camera_mode and detector_factory is None:
            raise ConfigError("detection over images needs a detector; use --no-camera")
        outputs = _Outputs(Path(options.out_dir), options.resume)
        run = _Run(selection, options, outputs, detector_factory)
        topics = [selection.scan]
        if camera_mode:
            topics += [t for t in (selection.image, selection.camera_info) if t is not None]
            topics += list(selection.tf)
        start = None if options.start_s is None else reader.start_s + options.start_s
        end = None if options.end_s is None else reader.start_s + options.end_s
        status = "failed"
        bar = tqdm(
            total=reader.count(topics, start, end),
            unit="msg",
            file=sys.stderr,
            disable=not progress,
            dynamic_ncols=True,
        )
        try:
            status = run.drive(reader.messages(topics, start, end), bar)
        except KeyboardInterrupt:
            status = "interrupted"
            raise
        finally:
            bar.close()
            outputs.close()
            summary = _summarise(run, status, started, reader)
            (outputs.dir / SUMMARY_FILE).write_text(
                json.dumps(summary.as_dict(), indent=2) + "\n", encoding="utf-8"
            )
    return summary
