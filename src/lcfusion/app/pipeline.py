"""The detection pipeline: one (scan, image) pair in, labelled detections out.

Stages, each a pure core function except the classifier, which is a port::

    localise (scan → clusters) → select (closest | all) → propose_boxes (per cluster)
      → crop_boxes (views, no copy) → Classifier.classify (ONE batch for every distinct box
      of every selected cluster) → vote (per cluster) → filter (labels of interest, minimum
      score)

A frame makes at most one ``classify`` call: none when no selected cluster has a box in view.

Optional reuse of classification (``PipelineConfig.reuse``, off by default): a selected
cluster whose boxes are identical to those of a cluster of the previous frame, whose centroid
lies less than ``reuse.max_motion_m`` from where that cluster was classified, and whose cached
predictions are at most ``reuse.max_age_s`` old (scan stamps), takes those predictions
instead of being classified again; when every selected cluster hits, the frame makes no
``classify`` call. Voting then sees the same predictions as in the frame that computed them,
so a detection differs from what a fresh classification would give only through what
changed inside the unchanged boxes (lighting, a person passing behind) during at most
``max_age_s``. ``docs/performance.md`` gives the measured effect.
Every stage is timed (milliseconds, :func:`time.perf_counter`); ``timing_ms`` holds the keys
``localise``, ``select``, ``proposals``, ``crop``, ``classify``, ``vote`` and ``total``, so
the overhead outside the network is ``total − classify``.

One concern, the detection pipeline (and its localisation-only variant), so the module is
longer than most.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field

from lcfusion.app.localisation import localiser_for
from lcfusion.core.box_refinement import refine_box
from lcfusion.core.clustering import ClusteringConfig, SelectionMode, select_clusters
from lcfusion.core.frames import FrameResult, SensorFrame
from lcfusion.core.ports import Classifier, Localiser
from lcfusion.core.preprocessing import crop_boxes
from lcfusion.core.proposals import ProposalConfig, propose_boxes
from lcfusion.core.types import (
    BoxProposal,
    CameraModel,
    Cluster,
    Detection,
    Extrinsic,
    LaserScan,
    Prediction,
    UInt8Image,
    rgb_image,
)
from lcfusion.core.voting import VotingScheme, cumulative_scores, vote
from lcfusion.errors import ClassifierError, ConfigError, ImageError

__all__ = [
    "TIMING_STAGES",
    "DetectionPipeline",
    "LocalisationDetector",
    "PipelineConfig",
    "ReuseConfig",
]

#: The keys of :attr:`~lcfusion.core.frames.FrameResult.timing_ms`, in pipeline order.
TIMING_STAGES: tuple[str, ...] = (
    "localise",
    "select",
    "proposals",
    "crop",
    "classify",
    "vote",
    "total",
)


class ReuseConfig(BaseModel):
    """Reuse of a static cluster's classification across frames (see the module docstring).

    Attributes:
        enabled: off by default: every frame classifies every selected cluster.
        max_motion_m: largest centroid displacement (laser frame, metres) from where the
            cached cluster was classified for which a cluster counts as the same, unmoved
            object (its boxes must also be identical).
        max_age_s: predictions older than this (seconds of scan stamps since the frame that
            classified them) are recomputed, so a static object is re-classified at least
            every ``max_age_s``.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    enabled: bool = False
    max_motion_m: float = Field(default=0.05, gt=0.0)
    max_age_s: float = Field(default=1.0, ge=0.0)


class PipelineConfig(BaseModel):
    """Settings of :class:`DetectionPipeline` (validated at the boundary, frozen).

    Attributes:
        clustering: DBSCAN settings of the localisation.
        proposals: box-proposal settings (heights, anchor, laser height above the floor).
        selection: ``"closest"`` (the thesis': the nearest cluster in view) or ``"all"``.
        voting: ``"cumulative"`` (the thesis') or ``"simple"``.
        top_k: how many (label, probability) pairs per box the classifier returns for voting.
        interest_labels: the objects of interest; when non-empty, detections whose voted
            label is not among them are dropped. Empty: keep every label.
        min_score: detections whose voting score is below it are dropped (cumulative scores
            are sums over the boxes, so they range over [0, n_boxes]).
        scan_z_m: height of the scan plane in the laser frame, metres (0 for a frame at the
            laser itself).
        reuse: reuse of an unmoved cluster's classification (off by default).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    clustering: ClusteringConfig = ClusteringConfig()
    proposals: ProposalConfig = ProposalConfig()
    selection: SelectionMode = SelectionMode.CLOSEST
    voting: VotingScheme = VotingScheme.CUMULATIVE
    top_k: int = Field(default=5, ge=1)
    interest_labels: tuple[str, ...] = ()
    min_score: float = Field(default=0.0, ge=0.0)
    scan_z_m: float = 0.0
    reuse: ReuseConfig = ReuseConfig()


class _Stopwatch:
    """Accumulates milliseconds per stage between successive :meth:`lap` calls."""

    def __init__(self) -> None:
        self.start = time.perf_counter()
        self._last = self.start
        self.laps: dict[str, float] = {}

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.laps[stage] = self.laps.get(stage, 0.0) + (now - self._last) * 1e3
        self._last = now

    def finish(self) -> dict[str, float]:
        self.laps["total"] = (time.perf_counter() - self.start) * 1e3
        return {stage: self.laps.get(stage, 0.0) for stage in TIMING_STAGES}


@dataclass(frozen=True, eq=False)
class _Classified:
    """A cluster's classification kept for reuse: where it was, its boxes, its predictions,
    and the box it reported when that is not one of them (the refined box)."""

    centroid_laser_m: tuple[float, float, float]
    boxes: tuple[tuple[int, int, int, int], ...]
    predictions: tuple[Prediction, ...]
    stamp_s: float
    reported: BoxProposal | None


def _xyxy(box: BoxProposal) -> tuple[int, int, int, int]:
    return (box.x0, box.y0, box.x1, box.y1)


def _box_key(boxes: Sequence[BoxProposal]) -> tuple[tuple[int, int, int, int], ...]:
    return tuple(_xyxy(b) for b in boxes)


class DetectionPipeline:
    """Laser-camera detection for one calibrated rig (camera model + laser→camera extrinsic).

    Args:
        classifier: any implementation of the :class:`~lcfusion.core.ports.Classifier` port.
        camera: the camera model; images must have its size.
        extrinsic: the laser→camera extrinsic and its projection convention.
        config: the pipeline settings (default :class:`PipelineConfig`).

    Raises:
        ConfigError: an interest label the classifier does not know (when it reports labels).
        ClusteringError: ``config.clustering.engine`` names an engine that is not installed.
    """

    def __init__(
        self,
        classifier: Classifier,
        camera: CameraModel,
        extrinsic: Extrinsic,
        config: PipelineConfig | None = None,
    ) -> None:
        self._classifier = classifier
        self._camera = camera
        self._extrinsic = extrinsic
        self._config = config if config is not None else PipelineConfig()
        self._localise = localiser_for(self._config.clustering.engine)
        self._previous: list[_Classified] = []
        known = set(classifier.labels)
        unknown = [label for label in self._config.interest_labels if label not in known]
        if known and unknown:
            raise ConfigError(
                f"interest_labels {unknown} are not labels of model {classifier.name!r} "
                f"(e.g. {sorted(known)[:5]})"
            )

    @property
    def classifier(self) -> Classifier:
        """The classifier every frame's crops go to."""
        return self._classifier

    @property
    def camera(self) -> CameraModel:
        """The camera model of the rig."""
        return self._camera

    @property
    def extrinsic(self) -> Extrinsic:
        """The laser→camera extrinsic of the rig."""
        return self._extrinsic

    @property
    def config(self) -> PipelineConfig:
        """The pipeline settings."""
        return self._config

    def forget_classifications(self) -> None:
        """Empty the reuse cache: the next frame classifies every selected cluster."""
        self._previous = []

    def check_image(self, image: UInt8Image) -> None:
        """Raise :class:`ImageError` unless ``image`` is uint8 RGB of the camera's size."""
        height, width = rgb_image(image, "image").shape[:2]
        if (width, height) != (self._camera.width_px, self._camera.height_px):
            raise ImageError(
                f"image is {width}x{height} px but the camera model is "
                f"{self._camera.width_px}x{self._camera.height_px} px"
            )

    def detect(self, scan: LaserScan, image: UInt8Image | None) -> FrameResult:
        """Run the whole pipeline on one scan and its paired RGB image (uint8, H×W×3).

        With ``image=None`` only the localisation runs (clusters with their pixel spans,
        no detections, no classifier call).

        Raises:
            ImageError: the image is not uint8 RGB or its size differs from the camera's.
            ClassifierError: the classifier returned a wrong number of predictions.
            VotingError / ProposalError / ClusteringError: invalid inputs of a core stage.
        """
        if image is not None:
            self.check_image(image)
        config = self._config
        watch = _Stopwatch()
        clusters = self._localise(
            scan, self._extrinsic, self._camera, config.clustering, z_m=config.scan_z_m
        )
        watch.lap("localise")
        if image is None:
            return FrameResult(scan.stamp_s, clusters, [], [], watch.finish())
        selected = select_clusters(clusters, config.selection)
        watch.lap("select")
        proposals = config.proposals
        proposed = [
            propose_boxes(cluster, self._camera, self._extrinsic, proposals) for cluster in selected
        ]
        if proposals.mode == "refined" and proposals.refinement.classify == "proposals":
            # What is classified does not depend on the refined box, so reuse is decided on
            # the proposals, and a reused cluster keeps its refined box too.
            reused = self._reusable(scan.stamp_s, selected, proposed)
            boxed = [
                (boxes, hit.reported) if hit is not None else self._boxes(cluster, image, boxes)
                for cluster, boxes, hit in zip(selected, proposed, reused, strict=True)
            ]
        else:
            boxed = [
                self._boxes(cluster, image, boxes)
                for cluster, boxes in zip(selected, proposed, strict=True)
            ]
            reused = self._reusable(scan.stamp_s, selected, [boxes for boxes, _ in boxed])
        boxes_per_cluster = [boxes for boxes, _ in boxed]
        reported = [box for _, box in boxed]
        watch.lap("proposals")
        # Identical boxes (e.g. tall boxes clamped at the image's top edge) are the same crop:
        # each distinct box is classified once.
        distinct: dict[tuple[int, int, int, int], int] = {}
        slots = [
            distinct.setdefault(_xyxy(box), len(distinct))
            for boxes, hit in zip(boxes_per_cluster, reused, strict=True)
            if hit is None
            for box in boxes
        ]
        crops = crop_boxes(image, [BoxProposal(*key) for key in distinct])
        watch.lap("crop")
        fresh: list[Prediction] = []
        n_passes = 0
        if crops:
            unique = self._classifier.classify(crops, top_k=config.top_k)
            n_passes = 1
            if len(unique) != len(crops):
                raise ClassifierError(
                    f"classifier {self._classifier.name!r} returned {len(unique)} "
                    f"predictions for {len(crops)} crops"
                )
            fresh = [unique[slot] for slot in slots]
        watch.lap("classify")
        predictions = self._merge(
            scan.stamp_s, selected, boxes_per_cluster, reported, reused, fresh
        )
        detections = self._vote_all(selected, boxes_per_cluster, predictions, reported)
        watch.lap("vote")
        n_reused = sum(hit is not None for hit in reused)
        return FrameResult(
            scan.stamp_s, clusters, selected, detections, watch.finish(), n_passes, n_reused
        )

    def _boxes(
        self, cluster: Cluster, image: UInt8Image, boxes: list[BoxProposal]
    ) -> tuple[list[BoxProposal], BoxProposal | None]:
        """The boxes to classify for one cluster (in voting order) and the box to report,
        given its proposals (``boxes``).

        ``proposals.mode: thesis`` — the proposals of :func:`propose_boxes`, and the voted one
        is reported (``None`` here). ``refined`` — the refined box is reported; what is
        classified follows ``refinement.classify`` (by default the same proposals: the refined
        crop labels worse, docs/detection.md, "Refined boxes"). A cluster whose proposals all
        fall outside the image has no detection in either mode: classifying its refined crop
        instead named every such object wrongly and added more detections on walls than on
        objects.
        """
        proposals = self._config.proposals
        if proposals.mode != "refined" or not boxes:
            return boxes, None
        refined = refine_box(
            cluster,
            image,
            self._camera,
            self._extrinsic,
            proposals.laser_height_m,
            proposals.refinement,
        )
        if refined is None:
            return boxes, None
        classify = proposals.refinement.classify
        if classify == "refined":
            return [refined], refined
        if classify == "both":
            return [refined, *boxes], refined
        return boxes, refined

    def _reusable(
        self,
        stamp_s: float,
        selected: Sequence[Cluster],
        boxes_per_cluster: Sequence[Sequence[BoxProposal]],
    ) -> list[_Classified | None]:
        """Per selected cluster, the previous frame's classification it may reuse, or None.

        A hit needs: reuse enabled, boxes identical to the cached cluster's, a centroid
        within ``max_motion_m`` of where it was classified, and an age in [0, max_age_s].
        Each cached entry serves at most one cluster. Clusters without boxes never hit
        (they are not classified).
        """
        reuse = self._config.reuse
        hits: list[_Classified | None] = [None] * len(selected)
        if not reuse.enabled or not self._previous:
            return hits
        free = list(self._previous)
        limit = reuse.max_motion_m * reuse.max_motion_m
        for index, (cluster, boxes) in enumerate(zip(selected, boxes_per_cluster, strict=True)):
            if not boxes:
                continue
            key = _box_key(boxes)
            x, y, z = cluster.centroid_laser_m.tolist()
            for entry in free:
                age = stamp_s - entry.stamp_s
                ex, ey, ez = entry.centroid_laser_m
                moved = (x - ex) ** 2 + (y - ey) ** 2 + (z - ez) ** 2
                if entry.boxes == key and moved < limit and 0.0 <= age <= reuse.max_age_s:
                    hits[index] = entry
                    free.remove(entry)
                    break
        return hits

    def _merge(
        self,
        stamp_s: float,
        selected: Sequence[Cluster],
        boxes_per_cluster: Sequence[Sequence[BoxProposal]],
        reported: Sequence[BoxProposal | None],
        reused: Sequence[_Classified | None],
        fresh: Sequence[Prediction],
    ) -> list[Prediction]:
        """Every box's prediction in pipeline order (cached or fresh); refreshes the cache."""
        enabled = self._config.reuse.enabled
        predictions: list[Prediction] = []
        cache: list[_Classified] = []
        start = 0
        for cluster, boxes, report, hit in zip(
            selected, boxes_per_cluster, reported, reused, strict=True
        ):
            if hit is not None:
                # Unchanged: the entry keeps where and when the cluster was classified.
                predictions.extend(hit.predictions)
                cache.append(hit)
                continue
            mine = fresh[start : start + len(boxes)]
            start += len(boxes)
            predictions.extend(mine)
            if enabled and boxes:
                x, y, z = cluster.centroid_laser_m.tolist()
                entry = _Classified((x, y, z), _box_key(boxes), tuple(mine), stamp_s, report)
                cache.append(entry)
        if enabled:
            self._previous = cache
        return predictions

    def __call__(self, frame: SensorFrame, /) -> FrameResult:
        """:meth:`detect` on the frame's scan and image (the ``FrameDetector`` port)."""
        return self.detect(frame.scan, frame.image)

    def _vote_all(
        self,
        selected: Sequence[Cluster],
        boxes_per_cluster: Sequence[Sequence[BoxProposal]],
        predictions: Sequence[Prediction],
        reported: Sequence[BoxProposal | None],
    ) -> list[Detection]:
        config = self._config
        interest = set(config.interest_labels)
        detections: list[Detection] = []
        start = 0
        for cluster, boxes, report in zip(selected, boxes_per_cluster, reported, strict=True):
            mine = predictions[start : start + len(boxes)]
            start += len(boxes)
            if not boxes:
                continue
            result = vote(mine, config.voting)
            if interest and result.label not in interest:
                continue
            if result.score < config.min_score:
                continue
            # Refined mode reports the refined box (with the voted box's probability).
            voted = boxes[result.box_index]
            detections.append(
                Detection(
                    label=result.label,
                    score=result.score,
                    box=voted if report is None else report,
                    proposals=tuple(boxes),
                    distance_m=cluster.nearest_m,
                    bearing_rad=cluster.bearing_rad,
                    cluster=cluster,
                    scheme=config.voting.value,
                    probability=result.probability,
                    class_scores=tuple(
                        sorted(cumulative_scores(mine).items(), key=lambda s: (-s[1], s[0]))
                    ),
                    voted_box=None if report is None or report == voted else voted,
                )
            )
        return detections


class LocalisationDetector:
    """Localisation only: the DBSCAN clusters of a frame's scan, no recognition.

    The :class:`~lcfusion.core.ports.FrameDetector` of runs without a camera (a bag without
    images, ``detect-bag --no-camera``); no classifier is loaded.

    Args:
        config: the clustering settings.
        extrinsic: the laser→camera extrinsic; with ``camera`` it only adds pixel spans.
        camera: the camera model, or ``None``.
    """

    def __init__(
        self,
        config: ClusteringConfig | None = None,
        extrinsic: Extrinsic | None = None,
        camera: CameraModel | None = None,
    ) -> None:
        self.config = config if config is not None else ClusteringConfig()
        self.extrinsic = extrinsic
        self.camera = camera
        # "auto" settles its engine at the first frame: importing numba costs about 50 MB
        # that a run which never localises (a bag of unusable images) should not pay. A named
        # engine is checked now.
        auto = self.config.engine == "auto"
        self._localise: Localiser | None = None if auto else localiser_for(self.config.engine)

    def __call__(self, frame: SensorFrame, /) -> FrameResult:
        """Cluster the frame's scan (its image is not used); timed as ``localise``."""
        localise = self._localise
        if localise is None:
            localise = self._localise = localiser_for(self.config.engine)
        start = time.perf_counter()
        clusters = localise(frame.scan, self.extrinsic, self.camera, self.config)
        elapsed_ms = (time.perf_counter() - start) * 1e3
        return FrameResult(frame.scan.stamp_s, clusters, timing_ms={"localise": elapsed_ms})
