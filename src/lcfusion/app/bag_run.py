"""Running the detector over a bag: the ``lcfusion detect-bag`` service.

:func:`run_bag` takes the parts :func:`lcfusion.app.bootstrap.detect_bag` builds — the bag's
frames (:class:`~lcfusion.adapters.rosbag.frames.BagFrames`: scans paired with images by
stamp, each with its calibration), a :class:`~lcfusion.core.ports.DetectionSink`, the
warning log and the detectors — runs a :class:`~lcfusion.core.ports.FrameDetector` on every
``every``-th candidate frame, and writes into ``out_dir``:

* ``detections.jsonl`` — one record per processed pair/scan, flushed per line (the schema of
  :mod:`lcfusion.adapters.formats.records`, with ``index``, ``image_stamp`` and ``frame``);
* ``frames/NNNNNN.png`` — the annotated image (or a top-down view of the scan without one);
* ``warnings.jsonl`` — one line per message that could not be used (and why);
* ``summary.json`` — counts per label, per-stage latency percentiles, warnings by kind, the
  synchronisation report and the run's status (``complete``, ``truncated``,
  ``interrupted``, ``failed``);
* with ``--mcap FILE``, every processed frame's scan, image, pose, detections and picture in
  an MCAP file for Foxglove (:class:`~lcfusion.core.ports.ResultRecorder`).

Ctrl-C or a crash leaves every line written so far and still writes the summary; a resumed
run continues after the last complete record (candidates are numbered in bag order, so the
same options number them alike). Memory is bounded by the frames adapter: one message at a
time, at most ``SyncConfig.max_pending`` pending per stream.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from array import array
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lcfusion.adapters.formats.image import save_image_rgb
from lcfusion.adapters.formats.jsonl import WarningLog, read_json_lines
from lcfusion.adapters.render.overlay import annotate_detections
from lcfusion.adapters.render.topdown import draw_topdown
from lcfusion.adapters.render.video import VideoWriter
from lcfusion.adapters.rosbag.frames import BagFrames, FrameCandidate, WarningCallback
from lcfusion.adapters.rosbag.info import TopicSelection
from lcfusion.adapters.rosbag.reader import BagReader
from lcfusion.app.tracking import FrameTracker
from lcfusion.core.clustering import ClusteringConfig
from lcfusion.core.frames import FrameRecord, FrameResult, SensorFrame
from lcfusion.core.ports import DetectionSink, FrameDetector, ResultRecorder
from lcfusion.core.sync import SyncConfig
from lcfusion.core.tracking import MultiObjectTracker, Track, TrackerConfig
from lcfusion.core.types import CameraModel, Extrinsic, UInt8Image
from lcfusion.errors import BagError, ConfigError, FormatError, LcfusionError, TrackingError

__all__ = [
    "DEFAULT_SYNC",
    "DETECTIONS_FILE",
    "FRAMES_DIR",
    "RUN_FILE",
    "SUMMARY_FILE",
    "WARNINGS_FILE",
    "BagRunOptions",
    "BagRunParts",
    "BagRunSummary",
    "DetectorFactory",
    "IndexWindow",
    "IndexedWarning",
    "RecordCounts",
    "WindowGate",
    "camera_mode",
    "check_out_dir",
    "count_records",
    "latency_percentiles",
    "read_summary",
    "run_bag",
    "write_summary",
]

DETECTIONS_FILE = "detections.jsonl"
WARNINGS_FILE = "warnings.jsonl"
SUMMARY_FILE = "summary.json"
#: Which bag and settings the folder's run has (:mod:`lcfusion.app.run_identity`).
RUN_FILE = "run.json"
FRAMES_DIR = "frames"
#: Pairing defaults for bags: 50 ms slop, and header stamps may run up to 0.5 s out of the
#: recording order (recorders log on arrival, drivers stamp on acquisition).
DEFAULT_SYNC = SyncConfig(slop_s=0.05, max_delay_s=0.5)

#: The detector for a calibration: ``detectors(camera, extrinsic)`` (called for every frame;
#: :class:`lcfusion.app.bootstrap.DetectorCache` rebuilds only when the calibration changes).
DetectorFactory = Callable[[CameraModel, Extrinsic], FrameDetector]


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
            ``video_NNNNNN.mp4``, named by the first candidate index it may hold.
        mcap_path: also write the results as this MCAP file for Foxglove; ``None`` for none.
            Not with ``resume`` (an MCAP file cannot be appended to).
        sync: pairing parameters (slop, offset).
        clustering: DBSCAN parameters for localisation-only runs.
        tracks: follow the clusters with :class:`~lcfusion.core.tracking.MultiObjectTracker`
            (in the laser frame) and write each frame's confirmed tracks (``--tracks``). Not
            with ``resume`` (the tracks of the frames before would be missing).
        tracking: the tracker's settings.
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
    mcap_path: Path | None = None
    sync: SyncConfig = field(default_factory=lambda: DEFAULT_SYNC)
    clustering: ClusteringConfig = field(default_factory=ClusteringConfig)
    tracks: bool = False
    tracking: TrackerConfig = field(default_factory=TrackerConfig)

    def __post_init__(self) -> None:
        if self.tracks and self.resume:
            raise ConfigError(
                "--tracks cannot be combined with --resume: a resumed run would start its "
                "tracks afresh; run again into a new --out"
            )
        if self.video_fps is not None and not self.video_fps > 0.0:
            raise ConfigError(f"--video fps must be positive, got {self.video_fps}")
        if self.mcap_path is not None and self.resume:
            raise ConfigError(
                f"--mcap cannot be combined with --resume: an MCAP file cannot be appended to "
                f"({self.mcap_path}); resume without --mcap, or run again into a new --out"
            )
        if self.every < 1:
            raise ConfigError(f"--every must be >= 1, got {self.every}")
        for flag, value in (("--start", self.start_s), ("--end", self.end_s)):
            if value is not None and not math.isfinite(value):
                raise ConfigError(f"{flag} must be a finite number of seconds, got {value}")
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


@dataclass(frozen=True)
class IndexWindow:
    """The candidates of a bag numbered ``first`` ≤ index < ``stop`` (``stop=None``: to the end).

    A run in a window reads the bag from its start exactly as the whole run does, so the
    camera model, the TF tree and the synchroniser are in the whole run's state when the
    window's first candidate comes and candidates are numbered alike; it processes only its
    own candidates and stops reading after its last. Its warnings are the ones the whole run
    writes from just after the candidate before ``first`` up to its last candidate (the last
    window: to the end of the bag), so the windows of a bag together write exactly the whole
    run's records and warnings, each once.
    """

    first: int = 0
    stop: int | None = None

    def __post_init__(self) -> None:
        if self.first < 0 or (self.stop is not None and self.stop <= self.first):
            raise ConfigError(f"a candidate window needs 0 <= first < stop, got {self}")

    @property
    def name(self) -> str:
        """``FIRST-STOP`` (six digits each; ``FIRST-end`` for the last window)."""
        return f"{self.first:06d}-" + ("end" if self.stop is None else f"{self.stop:06d}")

    def holds(self, index: int) -> bool:
        """Whether the candidate numbered ``index`` is this window's."""
        return self.first <= index and (self.stop is None or index < self.stop)

    def ended(self, candidates_read: int) -> bool:
        """Whether every candidate of the window has been read."""
        return self.stop is not None and candidates_read >= self.stop


#: ``warn(kind, message, stamp_s, topic, index)``: a warning and the candidate it belongs to.
IndexedWarning = Callable[[str, str, "float | None", "str | None", int], None]


class WindowGate:
    """Numbers a run's warnings by candidate and passes on those of its share of the bag.

    The run counts the candidates it has read in :attr:`candidates_read` (the numbering of
    every candidate) and sets :attr:`processing` to the index of the candidate it is
    processing (``None`` in between). A warning raised while
    reading belongs to the next candidate (index ``candidates_read``), one raised while
    processing to that candidate. A warning is passed on when its candidate is in the run's
    window (:class:`IndexWindow`; while processing it always is) and comes after
    ``resume_after`` (a resumed run reads the bag again from its start: the earlier run wrote
    the warnings up to its last record, and :class:`~lcfusion.adapters.formats.jsonl.WarningLog`
    kept exactly those).

    Args:
        window: the run's window of candidates.
        resume_after: the last candidate an earlier run wrote (resume), else -1.
    """

    def __init__(self, window: IndexWindow, resume_after: int = -1) -> None:
        self.window = window
        self.resume_after = resume_after
        self.candidates_read = 0
        self.processing: int | None = None

    def guard(self, warn: IndexedWarning) -> WarningCallback:
        """``warn``, called with the candidate's index for this run's warnings only."""

        def guarded(kind: str, message: str, stamp_s: float | None, topic: str | None) -> None:
            index = self.candidates_read if self.processing is None else self.processing
            if self.window.holds(index) and index > self.resume_after:
                warn(kind, message, stamp_s, topic, index)

        return guarded


@dataclass(frozen=True, eq=False)
class BagRunParts:
    """What :func:`run_bag` works with (built by :func:`lcfusion.app.bootstrap.detect_bag`).

    Attributes:
        frames: the bag's candidate frames.
        sink: receives one record per processed frame (``detections.jsonl``).
        warnings: the warning log the frames adapter also writes to.
        localiser: the detector of frames without an image (localisation only).
        detectors: the detector for a calibration (camera mode); ``None`` without a camera.
        video: receives every annotated frame (``--video``), or ``None``.
        recorder: receives every processed frame with its record and picture (``--mcap``),
            or ``None``.
        gate: the window of candidates this run processes, the last one an earlier run wrote
            (resume), and the gate its warnings pass (the default: the whole bag, from the
            start).
    """

    frames: BagFrames
    sink: DetectionSink
    warnings: WarningLog
    localiser: FrameDetector
    detectors: DetectorFactory | None = None
    video: VideoWriter | None = None
    recorder: ResultRecorder | None = None
    gate: WindowGate = field(default_factory=lambda: WindowGate(IndexWindow()))


def camera_mode(reader: BagReader, selection: TopicSelection, options: BagRunOptions) -> bool:
    """Whether the run pairs images (the bag has them and ``no_camera`` is off).

    Raises:
        BagError: the bag has no LaserScan topic, or images but no camera model at all.
    """
    if selection.scan is None:
        topics = [f"{t.name} ({t.msgtype})" for t in reader.topics()]
        raise BagError(f"no sensor_msgs/LaserScan topic in {reader.path}; topics: {topics}")
    with_camera = selection.image is not None and not options.no_camera
    if with_camera and selection.camera_info is None and options.camera is None:
        raise BagError(
            f"{reader.path} has images on {selection.image} but no sensor_msgs/CameraInfo "
            "topic; pass --camera CAMERA.yaml, --camera-info-topic or --no-camera"
        )
    return with_camera


def check_out_dir(out_dir: Path, resume: bool) -> None:
    """Refuse to start a new run over an earlier run's records unless resuming, and any run
    whose output files are links leading out of ``out_dir``.

    Raises:
        ConfigError: ``out_dir`` already holds a non-empty ``detections.jsonl`` and ``resume``
            is off; or one of the files a run writes (records, warnings, summary, ``run.json``,
            the frames folder) is a symbolic link to a place outside ``out_dir`` (a run would
            write there).
    """
    root = out_dir.resolve()
    for name in (DETECTIONS_FILE, WARNINGS_FILE, SUMMARY_FILE, RUN_FILE, FRAMES_DIR):
        path = out_dir / name
        if path.is_symlink() and not path.resolve().is_relative_to(root):
            raise ConfigError(
                f"{path} is a link to {path.resolve()}, outside {out_dir}: lcfusion writes "
                "only inside its output folder; remove the link or choose another --out"
            )
    detections = out_dir / DETECTIONS_FILE
    if not resume and detections.exists() and detections.stat().st_size > 0:
        raise ConfigError(
            f"{detections} already exists; pass --resume to continue that run "
            "or choose another --out"
        )


class _Run:
    """One pass over a bag (see :func:`run_bag`)."""

    def __init__(self, parts: BagRunParts, options: BagRunOptions) -> None:
        self.parts = parts
        self.options = options
        self.out_dir = Path(options.out_dir)
        self.frames_this_run = 0
        self.video = parts.video
        self._warn = parts.gate.guard(parts.warnings.warn)
        self._tracking = (
            FrameTracker(
                lambda name: MultiObjectTracker(options.tracking, frame=name),
                mount=parts.frames.laser_mount,
                in_world=parts.frames.selection.odometry is not None,
            )
            if options.tracks
            else None
        )
        if options.write_frames:
            (self.out_dir / FRAMES_DIR).mkdir(parents=True, exist_ok=True)

    def drive(self, bar: Any) -> str:
        """Process every candidate frame; returns the run status."""
        frames = self.parts.frames

        def on_message() -> None:
            bar.update(1)
            if frames.messages_read % 50 == 0:
                bar.set_postfix(
                    pairs=frames.sync_report.pairs,
                    frames=self.frames_this_run,
                    warnings=sum(self.parts.warnings.counts.values()),
                    refresh=False,
                )

        gate = self.parts.gate
        for candidate in frames.candidates(on_message):
            index = self._take_turn()
            if index is not None:
                gate.processing = index
                try:
                    self._process(index, candidate)
                finally:
                    gate.processing = None
            if gate.window.ended(gate.candidates_read):
                self._check_resumed_records(gate.candidates_read)
                return "complete"
        if not frames.truncated:
            self._check_resumed_records(gate.candidates_read)
            self._check_some_frame_used()
        return "truncated" if frames.truncated else "complete"

    def _check_some_frame_used(self) -> None:
        """A whole run in detection mode over a bag with scans must use at least one pair.

        Raises:
            BagError: not one frame could be used (no pair, or every pair warned about).
        """
        frames, gate = self.parts.frames, self.parts.gate
        report = frames.sync_report
        whole = gate.window == IndexWindow() and gate.resume_after < 0
        if not (whole and frames.camera_mode and self.frames_this_run == 0 and report.scans_seen):
            return
        raise BagError(
            f"not one frame of {frames.reader.path} could be used: {report.pairs} of "
            f"{report.scans_seen} scans paired with an image, warnings "
            f"{dict(sorted(self.parts.warnings.counts.items())) or '{}'} (each in "
            f"{self.parts.warnings.path}); check the topics and the calibration, or pass "
            "--no-camera"
        )

    def _check_resumed_records(self, candidates: int) -> None:
        """A resumed run's kept records must be of candidates this run has read.

        Raises:
            ConfigError: they go beyond the candidates the bag has (with these options).
        """
        last = self.parts.gate.resume_after
        if last >= candidates:
            raise ConfigError(
                f"{self.out_dir / DETECTIONS_FILE} holds records up to index {last}, but this "
                f"run has only {candidates} candidates: they are not records of it; run "
                "again into a new --out"
            )

    def _take_turn(self) -> int | None:
        """The index of this candidate if it is to be processed now, else ``None``.

        Candidates (pairs, or scans without a camera) are numbered in bag order, so a resumed
        run with the same options numbers them the same and skips those already written; a
        run in a window skips those of other windows.
        """
        gate = self.parts.gate
        index = gate.candidates_read
        gate.candidates_read += 1  # reading on, towards the next candidate
        if index % self.options.every or index <= gate.resume_after or not gate.window.holds(index):
            return None
        return index

    def _process(self, index: int, candidate: FrameCandidate) -> None:
        frame = self.parts.frames.frame(candidate)
        if frame is None:
            return
        detector = self.parts.localiser
        if frame.image is not None:
            if self.parts.detectors is None or frame.camera is None or frame.extrinsic is None:
                raise ConfigError("detection over images needs a detector; use --no-camera")
            detector = self.parts.detectors(frame.camera, frame.extrinsic)
        try:
            result = detector(frame)
        except LcfusionError as err:
            self._warn("detector_error", str(err), frame.stamp_s, self.parts.frames.selection.scan)
            return
        timing = dict(result.timing_ms)
        frame_name: str | None = None
        picture: UInt8Image | None = None
        if self.options.write_frames or self.video is not None or self.parts.recorder is not None:
            start = time.perf_counter()
            picture = self._picture(frame, result)
            if self.options.write_frames:
                frame_name = f"{FRAMES_DIR}/{index:06d}.png"
                save_image_rgb(picture, self.out_dir / frame_name)
            if self.video is not None:
                self.video.write(picture)
            timing["render"] = (time.perf_counter() - start) * 1e3
        tracks = None
        if self._tracking is not None:
            result, tracks = self._track(self._tracking, frame, result, timing)
        timed = dataclasses.replace(result, timing_ms=timing)
        record = FrameRecord(
            timed, index, frame.image_stamp_s, frame.pose, frame_file=frame_name, tracks=tracks
        )
        self.parts.sink.write(record)
        if self.parts.recorder is not None:
            self.parts.recorder.write(frame, record, picture)
        self.frames_this_run += 1

    def _track(
        self,
        tracking: FrameTracker,
        frame: SensorFrame,
        result: FrameResult,
        timing: dict[str, float],
    ) -> tuple[FrameResult, tuple[Track, ...]]:
        """The result with its detections' track ids, and the confirmed tracks after it (in
        ``odom`` when the bag has odometry, else the laser frame); a scan stamped before the
        last is a warning."""
        start = time.perf_counter()
        try:
            tracked = tracking.update(frame, result)
            result, tracks = tracked.result, tracked.tracks
        except TrackingError as err:  # a scan stamped before the last: tracks go on without it
            self._warn("track_stamp", str(err), frame.stamp_s, self.parts.frames.selection.scan)
            tracks = tracking.tracks
        timing["track"] = (time.perf_counter() - start) * 1e3
        return result, tracks

    def _picture(self, frame: SensorFrame, result: FrameResult) -> UInt8Image:
        """The annotated image (cluster spans and detections), or the scan from above."""
        if frame.image is not None:
            return annotate_detections(frame.image, result.detections, result.clusters)
        return draw_topdown(frame.scan, result.clusters, size_px=400)

    def close(self) -> LcfusionError | None:
        """Close every output, each even if another fails; the first failure, if any."""
        closers: list[Callable[[], None]] = [self.parts.sink.close, self.parts.warnings.close]
        if self.video is not None:
            closers.insert(0, self.video.close)
        if self.parts.recorder is not None:
            closers.insert(0, self.parts.recorder.close)
        first: LcfusionError | None = None
        for close in closers:
            try:
                close()
            except LcfusionError as err:
                first = first or err
        return first


@dataclass(frozen=True)
class RecordCounts:
    """What a run folder's ``detections.jsonl`` and ``warnings.jsonl`` hold, counted.

    Attributes:
        frames: records.
        clusters: clusters over all records.
        labels: detections per label, most common first.
        latency_ms: per-stage latency percentiles (:func:`latency_percentiles`).
        warnings: warnings per kind, sorted by kind.
    """

    frames: int
    clusters: int
    labels: dict[str, int]
    latency_ms: dict[str, dict[str, float]]
    warnings: dict[str, int]


def count_records(out_dir: Path) -> RecordCounts:
    """Count every line of ``out_dir``'s records and warnings (earlier resumed runs included)."""
    labels: Counter[str] = Counter()
    samples: dict[str, array[float]] = {}  # 8 bytes a sample: summaries of long bags stay small
    n_frames = 0
    clusters = 0
    for record in read_json_lines(out_dir / DETECTIONS_FILE):
        n_frames += 1
        clusters += len(record.get("clusters", []))
        for detection in record.get("detections", []):
            labels[str(detection["label"])] += 1
        for stage, value in record.get("timing_ms", {}).items():
            samples.setdefault(stage, array("d")).append(float(value))
    warnings: Counter[str] = Counter(
        str(w.get("kind", "?")) for w in read_json_lines(out_dir / WARNINGS_FILE)
    )
    return RecordCounts(
        n_frames,
        clusters,
        dict(labels.most_common()),
        latency_percentiles(samples),
        dict(sorted(warnings.items())),
    )


def _summarise(run: _Run, status: str, started: float) -> BagRunSummary:
    """Summary over every line of ``detections.jsonl`` (earlier resumed runs included)."""
    counts = count_records(run.out_dir)
    frames = run.parts.frames
    return BagRunSummary(
        status=status,
        mode="detection" if frames.camera_mode else "localisation",
        bag=str(frames.reader.path),
        selected=frames.selection.as_dict(),
        frames_processed=counts.frames,
        frames_this_run=run.frames_this_run,
        messages_read=frames.messages_read,
        label_counts=counts.labels,
        clusters_total=counts.clusters,
        latency_ms=counts.latency_ms,
        warnings=counts.warnings,
        sync=frames.sync_report.as_dict() if frames.camera_mode else {},
        wall_s=time.perf_counter() - started,
        out_dir=str(run.out_dir),
    )


def write_summary(out_dir: Path, summary: BagRunSummary) -> None:
    """Write ``summary`` as ``out_dir/summary.json``.

    Raises:
        FormatError: it cannot be written (a full disk).
    """
    path = out_dir / SUMMARY_FILE
    try:
        path.write_text(json.dumps(summary.as_dict(), indent=2) + "\n", encoding="utf-8")
    except OSError as err:
        raise FormatError(f"cannot write {path}: {err.strerror or err}") from err


def read_summary(out_dir: Path) -> BagRunSummary:
    """The run's ``out_dir/summary.json``.

    Raises:
        FormatError: there is none, or it is not a run's summary.
    """
    path = out_dir / SUMMARY_FILE
    try:
        return BagRunSummary(**json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError, TypeError, RecursionError) as err:
        raise FormatError(f"{path} is not a run's summary ({err})") from err


def run_bag(parts: BagRunParts, options: BagRunOptions, progress: bool = False) -> BagRunSummary:
    """Run detection (or localisation only) over a bag's frames; see the module docstring.

    Per-message problems are warnings. Ctrl-C (``KeyboardInterrupt``) and any other exception
    propagate after the records are closed and ``summary.json`` is written.

    Raises:
        ConfigError: a frame with an image but no ``parts.detectors``.
    """
    from tqdm import tqdm

    started = time.perf_counter()
    run = _Run(parts, options)
    status = "failed"
    bar = tqdm(
        total=parts.frames.count(),
        unit="msg",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
    )
    try:
        status = run.drive(bar)
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        bar.close()
        closing = run.close()
        summary = _summarise(run, status, started)
        write_summary(run.out_dir, summary)
        if closing is not None and sys.exc_info()[1] is None:
            raise closing
    return summary
