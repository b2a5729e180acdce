"""The evaluation runner: detector presets scored against ground truth on the same frames.

Each scene is a stream of :class:`~lcfusion.core.ground_truth.TruthFrame` (a sensor frame and
what is really in it); every preset's detector sees every frame, one after the other, so the
presets are compared on identical images and scans, and a
:class:`~lcfusion.core.detection_metrics.DetectionScorer` per preset sums the figures.
Scenes come one at a time and frames are not kept: memory is bounded by one scene's parts,
the true positives' errors and a small gallery of the worst frames.

A scene is scored on its own (:func:`score_scene`: its scorers and its worst frames, a
:class:`SceneScore`), and the scenes' scores are merged in scene order
(:func:`merge_scene_scores`), so an evaluation whose scenes ran on several workers
(:func:`run_scene_tasks`, any :class:`~lcfusion.core.ports.WorkerPool`) gives exactly the
figures and gallery of one that ran them one after the other (:func:`run_evaluation`).

Presets (:data:`PRESETS`):

* ``thesis`` — the reference method done plainly: scikit-learn DBSCAN on the thesis
  features (Y_cam, r), the closest cluster in view, three boxes of fixed pixel heights centred
  on the scan line, cumulative voting over the top-5 of each box. The thesis fixes its three
  heights in pixels; the preset uses 120, 240 and 360 px (a quarter, a half and three
  quarters of a 480-row image).
* ``lcfusion`` — :class:`~lcfusion.app.config.DetectorConfig` as shipped.

Any detector settings file joins them under its file stem (``--config``). Presets that name
the same model share one classifier.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from lcfusion.app.bag_run import DetectorFactory
from lcfusion.app.config import DetectorConfig
from lcfusion.app.pipeline import PipelineConfig
from lcfusion.app.tracking import FrameTracker, laser_points_in_world
from lcfusion.core.batch import TaskOutcome, TaskT
from lcfusion.core.clustering import ClusteringConfig, SelectionMode
from lcfusion.core.detection_metrics import (
    DetectionMetrics,
    DetectionScorer,
    FrameScore,
    MatchConfig,
    MatchedDetection,
)
from lcfusion.core.frames import FrameRecord, SensorFrame
from lcfusion.core.ground_truth import FrameTruth, TruthFrame
from lcfusion.core.ports import FrameDetector, WorkerPool
from lcfusion.core.proposals import ProposalConfig
from lcfusion.core.tracking import MultiObjectTracker, Track
from lcfusion.core.tracking_metrics import (
    TrackingAccumulator,
    TrackingCounts,
    footprint_distances,
)
from lcfusion.core.types import Pose2D, UInt8Image
from lcfusion.core.voting import VotingScheme
from lcfusion.errors import EvaluationError

__all__ = [
    "PRESETS",
    "EvalResult",
    "EvalSimOptions",
    "GalleryItem",
    "GalleryRank",
    "Preset",
    "PresetSettings",
    "SceneFrames",
    "SceneRecorder",
    "SceneScore",
    "merge_scene_scores",
    "run_evaluation",
    "run_scene_tasks",
    "score_scene",
]

#: The named presets: ``thesis`` (the reference method) and ``lcfusion`` (the defaults).
PRESETS: Mapping[str, DetectorConfig] = {
    "thesis": DetectorConfig(
        pipeline=PipelineConfig(
            clustering=ClusteringConfig(features="thesis", backend="sklearn", engine="numpy"),
            proposals=ProposalConfig(
                mode="thesis", heights=(120.0, 240.0, 360.0), height_unit="px", anchor="scan_line"
            ),
            selection=SelectionMode.CLOSEST,
            voting=VotingScheme.CUMULATIVE,
            top_k=5,
        )
    ),
    "lcfusion": DetectorConfig(),
}


@dataclass(frozen=True)
class EvalSimOptions:
    """What ``lcfusion eval sim`` evaluates and where it writes.

    Attributes:
        scenes: generated scenes; ``None``: 20, or 0 when scenario files are given.
        seed: the scene generator's seed (scene i depends only on it and i).
        scenarios: scenario YAML files or bundled names, evaluated after the generated ones.
        presets: named presets (:data:`PRESETS`), in table order.
        configs: detector settings files, each one more preset named by its file stem.
        model: the classifier of every preset whose settings name none (``None``: the
            default EfficientNet-Lite0).
        objects: the photo catalogue folder (``None``: the default one, if present).
        out_dir: the report folder, or ``None`` to write nothing.
        gallery_size: worst frames kept per preset.
        mcap: also write each scene's frames and each preset's results as
            ``scenes/<scene>/detections_<preset>.mcap`` for Foxglove (needs ``out_dir``).
        workers: how many scenes are evaluated at once (1: in this process; more: on Ray
            workers). The figures do not depend on it.
        ray_address: a Ray cluster to run the workers on (``auto``, ``HOST:PORT``,
            ``ray://HOST:PORT``), or ``None`` for a local Ray instance when ``workers`` > 1.
        walkers: walkers (moving person-sized cylinders) added to every generated scene.
    """

    scenes: int | None = None
    seed: int = 0
    scenarios: tuple[str, ...] = ()
    presets: tuple[str, ...] = ("thesis", "lcfusion")
    configs: tuple[Path, ...] = ()
    model: str | None = None
    objects: Path | None = None
    out_dir: Path | None = None
    gallery_size: int = 8
    mcap: bool = False
    workers: int = 1
    ray_address: str | None = None
    walkers: int = 0

    @property
    def n_generated(self) -> int:
        """How many scenes are generated."""
        if self.scenes is not None:
            return self.scenes
        return 0 if self.scenarios else 20

    def command(self) -> str:
        """The ``lcfusion eval sim`` command line that reproduces these options' figures.

        ``--workers`` and ``--ray-address`` are left out: they change where the scenes run and
        how long it takes, not what the report says.
        """
        parts = ["lcfusion", "eval", "sim", "--scenes", str(self.n_generated)]
        parts += ["--seed", str(self.seed)]
        if self.walkers:
            parts += ["--walkers", str(self.walkers)]
        for scenario in self.scenarios:
            parts += ["--scenario", scenario]
        for preset in self.presets:
            parts += ["--preset", preset]
        for config in self.configs:
            parts += ["--config", str(config)]
        if self.model is not None:
            parts += ["--model", self.model]
        if self.objects is not None:
            parts += ["--objects", str(self.objects)]
        if self.mcap:
            parts.append("--mcap")
        return " ".join(parts)


@dataclass(frozen=True)
class PresetSettings:
    """A named detector's settings: what a report says of a preset, and what a worker needs to
    build it.

    Attributes:
        name: how tables and files name it.
        config: its settings (written into ``metrics.json``).
    """

    name: str
    config: DetectorConfig


@dataclass(frozen=True)
class Preset(PresetSettings):
    """A named detector under evaluation.

    Attributes:
        detector_for: builds a fresh detector for a camera and extrinsic (one per scene, so no
            state crosses scenes).
    """

    detector_for: DetectorFactory


@dataclass(frozen=True)
class SceneFrames:
    """One scene to evaluate: its name, how it was made, and its frames (consumed once).

    Attributes:
        name / kind / frames: the scene, how it was made, its frames.
        laser_x_m: the laser's mount ahead of the robot base, metres (tracks in ``odom``).
        room_m: the room's walls ``(x_min, x_max, y_min, y_max)`` (world frame, metres):
            tracks on them are not ground truth and, matching no object, are left out of the
            tracking figures; ``None``: no walls.
    """

    name: str
    kind: str
    frames: Iterable[TruthFrame]
    laser_x_m: float = 0.0
    room_m: tuple[float, float, float, float] | None = None


#: The tracking figures of an evaluation that did not track (all ``None``).
_NO_TRACKS = TrackingCounts()

#: Objects the laser hits with fewer beams than this are not tracking ground truth (DBSCAN
#: needs three points for a cluster).
MIN_TRACKED_BEAMS = 3
#: The largest distance between a track and an object's footprint that matches, metres.
TRACK_MATCH_M = 0.3
#: A track this close to a wall (or beyond it) that matches no object is on the wall, metres.
WALL_MARGIN_M = 0.3


class _SceneTracks:
    """One preset's tracks over a scene and their CLEAR-MOT counts (see :func:`score_scene`)."""

    def __init__(
        self, scene: SceneFrames, config: DetectorConfig, accumulator: TrackingAccumulator
    ) -> None:
        self._mount = Pose2D(scene.laser_x_m, 0.0, 0.0)
        self._room = scene.room_m
        self._accumulator = accumulator
        self.tracker = FrameTracker(
            lambda name: MultiObjectTracker(config.tracking, frame=name),
            mount=self._mount,
            in_world=True,
        )

    def _on_wall(self, x_m: float, y_m: float) -> bool:
        if self._room is None:
            return False
        x_min, x_max, y_min, y_max = self._room
        margin = WALL_MARGIN_M
        inside = x_min + margin < x_m < x_max - margin and y_min + margin < y_m < y_max - margin
        return not inside

    def score(self, truth: FrameTruth, frame: SensorFrame, tracks: Sequence[Track]) -> None:
        """Count one frame: the objects the laser sees against the confirmed tracks."""
        if frame.pose is None:
            return
        objects = [o for o in truth.objects if o.laser_beams >= MIN_TRACKED_BEAMS]
        footprints = [
            laser_points_in_world(o.footprint_laser_m, frame.pose, self._mount) for o in objects
        ]
        positions = np.array([t.position_m for t in tracks], dtype=np.float64).reshape(-1, 2)
        distances = footprint_distances(footprints, positions, TRACK_MATCH_M)
        kept = [
            j
            for j, (x, y) in enumerate(positions)
            if np.isfinite(distances[:, j]).any() or not self._on_wall(float(x), float(y))
        ]
        track_ids = [int(tracks[j].id or 0) for j in kept]
        self._accumulator.update([o.object_id for o in objects], track_ids, distances[:, kept])

    def counts(self) -> TrackingCounts:
        """The scene's counts."""
        return self._accumulator.counts()


class SceneRecorder(Protocol):
    """Where one scene's ground truth and each preset's records are written."""

    def truth(self, truth: FrameTruth) -> None:
        """Write one frame's ground truth."""

    def detections(self, preset: str, frame: SensorFrame, record: FrameRecord) -> None:
        """Write one frame's record of ``preset`` (``frame``: the sensor data it came from)."""

    def close(self) -> None:
        """Flush and close the scene's files."""


@dataclass(frozen=True, eq=False)
class GalleryItem:
    """One bad frame of a preset, kept for the gallery.

    Attributes:
        preset: the preset.
        scene / stamp_s / object_id: which object in which frame.
        badness: (1 − IoU) + 1 for a wrong label; 2 for a missed object.
        image: the camera image (RGB, uint8, H×W×3; a copy).
        truth_box / chosen_box: the ground-truth box and the detector's (``None`` if missed).
        caption: what went wrong, one line.
    """

    preset: str
    scene: str
    stamp_s: float
    object_id: str
    badness: float
    image: UInt8Image
    truth_box: tuple[int, int, int, int] | None
    chosen_box: tuple[int, int, int, int] | None
    caption: str


#: How bad a gallery frame is: (badness, visible pixels, −scene position, −offer position in
#: its scene). Greater is worse; ties go to the earlier scene, then the earlier frame.
GalleryRank = tuple[float, int, int, int]


@dataclass(frozen=True)
class EvalResult:
    """What an evaluation found.

    Attributes:
        metrics: the figures per preset, in preset order.
        matched: every true positive per preset (for plots).
        gallery: the worst frames per preset, worst first.
        scenes: (name, kind, frames) of every scene evaluated.
        wall_s: wall-clock seconds of the scenes' evaluation.
        presets: the presets' names and settings, in preset order.
        workers: how many scenes were evaluated at once.
        tracking: per preset, its tracks' CLEAR-MOT and identity counts over every scene
            (empty when the evaluation did not track).
    """

    metrics: dict[str, DetectionMetrics]
    matched: dict[str, tuple[MatchedDetection, ...]]
    gallery: dict[str, tuple[GalleryItem, ...]]
    scenes: tuple[tuple[str, str, int], ...]
    wall_s: float
    presets: tuple[PresetSettings, ...] = field(default=())
    workers: int = 1
    tracking: dict[str, TrackingCounts] = field(default_factory=dict)

    def headline(self) -> dict[str, dict[str, float | int | None]]:
        """``{preset: {figure: value}}``: the ``--json`` line's ``presets`` entry (the
        tracking figures ``None`` when the evaluation did not track)."""
        return {
            name: {**m.headline(), **self.tracking.get(name, _NO_TRACKS).headline()}
            for name, m in self.metrics.items()
        }


def _worst_item(preset: str, score: FrameScore) -> tuple[float, int, str, str]:
    """(badness, visible pixels, object id, caption) of a frame's worst object.

    Badness 0 when every object was found, rightly named, with a perfect box; a missed
    object is worst (2), the bigger it shows the worse.
    """
    worst = (0.0, 0, "", "")
    for missed in score.missed:
        caption = f"{preset}: missed {missed.label!r} at {missed.range_m:.2f} m"
        worst = max(worst, (2.0, missed.visible_pixels, missed.object_id, caption))
    for match in score.matched:
        iou = match.iou if match.iou is not None else 0.0
        badness = (1.0 - iou) + (0.0 if match.correct else 1.0)
        caption = (
            f"{preset}: {match.label!r} for {match.true_label!r}, IoU {iou:.2f}, "
            f"range {match.true_range_m:.2f} m"
        )
        worst = max(worst, (badness, 0, match.object_id, caption))
    return worst


class _Gallery:
    """The ``size`` worst frames of one preset, one per object (images copied only if kept).

    Ranked by :data:`GalleryRank`. An object already shown is replaced only by a worse frame
    of the same object. What it keeps is the ``size`` objects of greatest rank, each with its
    worst frame, whatever order the frames come in: a kept object's rank only grows and the
    weakest kept rank only grows, so an object once dropped returns only with a worse frame.
    So galleries of scenes merge into the gallery of all of them (:func:`merge_scene_scores`).
    """

    def __init__(self, preset: str, size: int) -> None:
        self._preset = preset
        self._size = size
        self._kept: dict[tuple[str, str], tuple[GalleryRank, GalleryItem]] = {}
        self._offers = itertools.count()

    def offer(self, truth: FrameTruth, score: FrameScore, image: UInt8Image) -> None:
        """Keep the frame ``truth`` describes if its worst object ranks among the worst
        (frames offered in time order; their scene position is 0)."""
        badness, pixels, object_id, caption = _worst_item(self._preset, score)
        if badness <= 0.0 or self._size == 0:
            return
        rank = (badness, pixels, 0, -next(self._offers))
        key = (truth.scene, object_id)
        if not self.wants(key, rank):
            return
        truth_box = next((o.box_xyxy for o in truth.objects if o.object_id == object_id), None)
        chosen = next((m.chosen_box for m in score.matched if m.object_id == object_id), None)
        item = GalleryItem(
            self._preset,
            truth.scene,
            truth.stamp_s,
            object_id,
            badness,
            image.copy(),
            truth_box,
            chosen,
            caption,
        )
        self.keep(key, rank, item)

    def wants(self, key: tuple[str, str], rank: GalleryRank) -> bool:
        """Whether a frame of the object ``key`` (scene, object id) with ``rank`` is kept."""
        if self._size == 0:
            return False
        previous = self._kept.get(key)
        if previous is not None:
            return rank > previous[0]
        return len(self._kept) < self._size or rank > min(r for r, _ in self._kept.values())

    def keep(self, key: tuple[str, str], rank: GalleryRank, item: GalleryItem) -> None:
        """Keep ``item`` as the frame of ``key`` (once :meth:`wants` said so), dropping the
        weakest object if the gallery is full."""
        if key not in self._kept and len(self._kept) == self._size:
            weakest = min(self._kept, key=lambda k: self._kept[k][0])
            del self._kept[weakest]
        self._kept[key] = (rank, item)

    def entries(self) -> tuple[tuple[GalleryRank, GalleryItem], ...]:
        """The kept frames with their ranks, worst first."""
        return tuple(sorted(self._kept.values(), key=lambda entry: entry[0], reverse=True))


@dataclass(frozen=True)
class SceneScore:
    """One scene's share of an evaluation: what a worker hands back (picklable).

    Attributes:
        name / kind / frames: the scene, how it was made and its camera frames.
        scorers: per preset (in preset order), the scorer of this scene's frames alone.
        gallery: per preset, this scene's worst frames with their ranks (scene position 0),
            worst first.
        tracking: per preset, the CLEAR-MOT and identity counts of its tracks (empty when
            the scene was scored without tracking).
    """

    name: str
    kind: str
    frames: int
    scorers: dict[str, DetectionScorer]
    gallery: dict[str, tuple[tuple[GalleryRank, GalleryItem], ...]]
    tracking: dict[str, TrackingCounts] = field(default_factory=dict)


def _check_presets(presets: Sequence[PresetSettings]) -> None:
    if not presets:
        raise EvaluationError("an evaluation needs at least one preset")
    names = [p.name for p in presets]
    if len(set(names)) != len(names):
        raise EvaluationError(f"preset names must be unique, got {names}")


def score_scene(
    scene: SceneFrames,
    presets: Sequence[Preset],
    match: MatchConfig | None = None,
    recorder_for: Callable[[str], SceneRecorder] | None = None,
    gallery_size: int = 8,
    progress: Callable[[str, int], None] | None = None,
    tracking: Callable[[], TrackingAccumulator] | None = None,
) -> SceneScore:
    """Score every preset on every frame of one scene: the one implementation of scoring.

    With ``tracking`` (it makes the counter of one preset's tracks), every preset also tracks
    the scene's clusters in the odometry frame (its ``tracking`` settings): the detections
    it is scored on carry their track's label (``track_label_accuracy``), and its confirmed
    tracks are counted against the objects the laser sees (:data:`MIN_TRACKED_BEAMS`), a
    track matching an object within :data:`TRACK_MATCH_M` of its footprint; tracks on the
    walls that match nothing are left out.

    Args:
        scene: the scene, a one-pass stream of frames with ground truth.
        presets: the detectors to compare (each gets a fresh detector for the scene).
        match: matching settings (default :class:`MatchConfig`).
        recorder_for: opens the scene's files by its name (ground truth, records; closed when
            the scene ends, also on error), or ``None``.
        gallery_size: worst frames kept per preset.
        progress: called with (scene name, frames so far) after each frame.
        tracking: makes a tracking counter (``None``: no tracking figures).

    Raises:
        EvaluationError: a frame without image, camera or extrinsic.
    """
    recorder = recorder_for(scene.name) if recorder_for is not None else None
    tracks = (
        {p.name: _SceneTracks(scene, p.config, tracking()) for p in presets}
        if tracking is not None
        else {}
    )
    scorers = {p.name: DetectionScorer(match) for p in presets}
    galleries = {p.name: _Gallery(p.name, gallery_size) for p in presets}
    detectors: dict[str, FrameDetector] = {}
    count = 0
    try:
        for index, item in enumerate(scene.frames):
            frame = item.frame
            if frame.image is None or frame.camera is None or frame.extrinsic is None:
                msg = (
                    f"scene {scene.name!r}, frame {index} at {frame.stamp_s} s: an "
                    "evaluation frame needs an image, a camera model and an extrinsic"
                )
                raise EvaluationError(msg)
            if recorder is not None:
                recorder.truth(item.truth)
            for preset in presets:
                detector = detectors.get(preset.name)
                if detector is None:
                    detector = preset.detector_for(frame.camera, frame.extrinsic)
                    detectors[preset.name] = detector
                result = detector(frame)
                scene_tracks = tracks.get(preset.name)
                frame_tracks = None
                if scene_tracks is not None:
                    tracked = scene_tracks.tracker.update(frame, result)
                    result, frame_tracks = tracked.result, tracked.tracks
                    scene_tracks.score(item.truth, frame, frame_tracks)
                score = scorers[preset.name].add(item.truth, result, item.period_s)
                galleries[preset.name].offer(item.truth, score, frame.image)
                if recorder is not None:
                    record = FrameRecord(
                        result,
                        index=index,
                        image_stamp_s=frame.image_stamp_s,
                        pose=frame.pose,
                        tracks=frame_tracks,
                    )
                    recorder.detections(preset.name, frame, record)
            count = index + 1
            if progress is not None:
                progress(scene.name, count)
    finally:
        if recorder is not None:
            recorder.close()
    return SceneScore(
        scene.name,
        scene.kind,
        count,
        scorers,
        {name: gallery.entries() for name, gallery in galleries.items()},
        {name: scene_tracks.counts() for name, scene_tracks in tracks.items()},
    )


def merge_scene_scores(
    scores: Sequence[SceneScore],
    presets: Sequence[PresetSettings],
    match: MatchConfig | None = None,
    gallery_size: int = 8,
    wall_s: float = 0.0,
    workers: int = 1,
) -> EvalResult:
    """The evaluation of ``scores``' scenes, in the order given (the scenes' order).

    Each preset's scorers are merged (:meth:`DetectionScorer.merge`) and its galleries
    re-ranked with each scene's position, so the result is the one of scoring the scenes one
    after the other with one scorer and one gallery per preset.

    Args:
        scores: one per scene (scored with ``presets`` and ``match``).
        presets: the presets, in table order.
        match: matching settings (default :class:`MatchConfig`).
        gallery_size: worst frames kept per preset.
        wall_s: wall-clock seconds the scenes took, for the report.
        workers: how many scenes were evaluated at once, for the report.

    Raises:
        EvaluationError: no preset, repeated preset names, or a score without a preset.
    """
    _check_presets(presets)
    scorers = {p.name: DetectionScorer(match) for p in presets}
    galleries = {p.name: _Gallery(p.name, gallery_size) for p in presets}
    tracking: dict[str, TrackingCounts] = {}
    for position, scene in enumerate(scores):
        for name, counts in scene.tracking.items():
            tracking[name] = tracking.get(name, TrackingCounts()) + counts
        for name, scorer in scorers.items():
            if name not in scene.scorers:
                raise EvaluationError(f"scene {scene.name!r} has no score of preset {name!r}")
            scorer.merge(scene.scorers[name])
            for (badness, pixels, _, offer), item in scene.gallery[name]:
                key, rank = (item.scene, item.object_id), (badness, pixels, -position, offer)
                if galleries[name].wants(key, rank):
                    galleries[name].keep(key, rank, item)
    return EvalResult(
        metrics={name: scorer.summary() for name, scorer in scorers.items()},
        matched={name: scorer.matched for name, scorer in scorers.items()},
        gallery={
            name: tuple(item for _, item in gallery.entries())
            for name, gallery in galleries.items()
        },
        scenes=tuple((scene.name, scene.kind, scene.frames) for scene in scores),
        wall_s=wall_s,
        presets=tuple(presets),
        workers=workers,
        tracking=tracking,
    )


def run_evaluation(
    scenes: Iterable[SceneFrames],
    presets: Sequence[Preset],
    match: MatchConfig | None = None,
    recorder_for: Callable[[str], SceneRecorder] | None = None,
    gallery_size: int = 8,
    progress: Callable[[str, int], None] | None = None,
    tracking: Callable[[], TrackingAccumulator] | None = None,
) -> EvalResult:
    """Score every preset on every frame of every scene, in this process, scene by scene.

    Args:
        scenes: the scenes, each a one-pass stream of frames with ground truth (unique
            names).
        presets: the detectors to compare (at least one; names unique).
        match: matching settings (default :class:`MatchConfig`).
        recorder_for: opens the files of a scene by name (ground truth, records), or ``None``.
        gallery_size: worst frames kept per preset.
        progress: called with (scene name, frames so far) after each frame.
        tracking: makes a tracking counter per scene and preset (see :func:`score_scene`).

    Raises:
        EvaluationError: no preset, repeated preset names, or a frame without image,
            camera or extrinsic.
    """
    _check_presets(presets)
    start = time.perf_counter()
    scores = [
        score_scene(scene, presets, match, recorder_for, gallery_size, progress, tracking)
        for scene in scenes
    ]
    return merge_scene_scores(
        scores, presets, match, gallery_size, wall_s=time.perf_counter() - start
    )


def _one_line(error: str) -> str:
    return " ".join(error.split())


def run_scene_tasks(
    tasks: Mapping[str, TaskT],
    pool: WorkerPool[TaskT, SceneScore],
    presets: Sequence[PresetSettings],
    match: MatchConfig | None = None,
    gallery_size: int = 8,
    progress: Callable[[str, int, int], None] | None = None,
) -> EvalResult:
    """Evaluate scenes as independent tasks on ``pool``; the result of :func:`run_evaluation`.

    Each task is one scene that ``pool``'s workers score with :func:`score_scene` (and whose
    files they write); the scores are merged in the order of ``tasks``, whatever order the
    scenes finish in, so figures and gallery do not depend on the pool.

    Args:
        tasks: scene name → the task that evaluates it, in scene order.
        pool: runs the tasks (its workers scored with ``presets``, ``match`` and
            ``gallery_size``).
        presets: the presets, in table order.
        match: matching settings (default :class:`MatchConfig`).
        gallery_size: worst frames kept per preset.
        progress: called with (scene name, scenes done, scenes in all) as each scene ends.

    Raises:
        EvaluationError: no preset, repeated preset names, or a scene that failed (after its
            retry): raised once every task has ended, naming each failed scene and its error;
            the other scenes' files are complete.
    """
    _check_presets(presets)
    names = list(tasks)
    done = 0

    def ended(outcome: TaskOutcome[SceneScore]) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(names[outcome.index], done, len(names))

    start = time.perf_counter()
    outcomes = pool.run(list(tasks.values()), on_done=ended)
    wall_s = time.perf_counter() - start
    failed = [f"{names[o.index]!r}: {_one_line(o.error)}" for o in outcomes if o.error is not None]
    if failed:
        msg = (
            f"{len(failed)} of {len(names)} scenes failed (the others' files are written, "
            f"no report): {'; '.join(failed)}"
        )
        raise EvaluationError(msg)
    scores = [o.value for o in outcomes if o.value is not None]
    return merge_scene_scores(scores, presets, match, gallery_size, wall_s, pool.workers)
