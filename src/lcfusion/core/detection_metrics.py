"""Detection quality against ground truth: matching, precision/recall, errors, box overlap.

Definitions (one frame at a time, then summed over every frame of every scene):

* **Match.** A detection matches an object when its cluster's centroid (laser frame, x-y)
  lies on the object's floor footprint or within ``MatchConfig.tolerance_m`` of it
  (default 0.15 m: the laser's points lie on the object's surface, so a correct cluster's
  centroid is within a few centimetres of the footprint; 0.15 m still keeps apart objects
  standing 0.3 m from each other). Each object takes at most one detection and each
  detection at most one object: an optimal assignment (the most pairs within tolerance,
  then the smallest summed centroid-to-footprint distance).
* **Objects that count** (the recall denominator) are labelled objects (not distractors)
  that a person looking at the image would expect found: at least
  ``min_visible_fraction`` of their in-image silhouette unoccluded and at least
  ``min_in_frame_fraction`` of their silhouette inside the image. A detection matched to a
  labelled object that does not count is ignored (neither right nor wrong).
* **True positive**: a detection matched to an object that counts, whatever its label.
  **False positive**: a detection matched to a distractor, or to nothing (a wall, clutter).
  Precision = TP / (TP + FP), recall = TP / objects that count (both summed over frames:
  an object counts once per frame), F1 their harmonic mean.
  A detector that finds every object but names each wrongly has recall 1 and label
  accuracy 0: localisation and recognition are scored apart.
* **Label accuracy**: share of true positives whose label equals the object's. The
  confusion matrix counts (true label, reported label) over true positives and detections
  matched to distractors (true label ``"none"``).
* **Per class** (true labels): recall = objects of the class that count and were found with
  the right label / objects of the class that count; precision = detections reporting the
  class that were right / detections reporting it (ignored ones aside).
* **Distance error**: |reported distance − true nearest range| (metres); **bearing error**:
  |reported bearing − middle of the object's bearing span| (degrees, wrapped to [0, 180]);
  both over true positives, as median and 95th percentile.
* **Box IoU**: the chosen box against the ground-truth box (the visible pixels' extent),
  over true positives whose object has a box: mean and the shares ≥ 0.5 and ≥ 0.7.
* **Label stability**: changes of the reported label between successive true positives of
  the same object, per minute the object counts (frames it counts × the frame period).
* **Track labels**: the same two figures (``track_label_accuracy``,
  ``track_label_changes_per_min``) for the label a tracking run shows: each true positive's
  track label (its track's vote) where it has one, else its own label. Without tracking they
  equal the per-frame figures (``label_accuracy``, also ``label_accuracy_per_frame``).
* **Timing**: the detector's ``timing_ms["total"]`` per frame, median and 95th percentile.

Undefined figures (no detection, no true positive) are ``None``, never 0 or 1.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from lcfusion.core.assignment import match_within
from lcfusion.core.frames import FrameResult
from lcfusion.core.ground_truth import NO_LABEL, FrameTruth, ObjectTruth
from lcfusion.core.types import Detection, IntArray
from lcfusion.errors import EvaluationError

__all__ = [
    "ClassMetrics",
    "Confusion",
    "DetectionMetrics",
    "DetectionScorer",
    "FrameScore",
    "MatchConfig",
    "MatchedDetection",
    "box_iou",
    "match_detections",
]


def box_iou(
    a_xyxy: tuple[int, int, int, int] | Sequence[int],
    b_xyxy: tuple[int, int, int, int] | Sequence[int],
) -> float:
    """Intersection over union of two pixel boxes (x0, y0, x1, y1; x1, y1 exclusive).

    Empty boxes (zero area) overlap nothing: 0.0.
    """
    ax0, ay0, ax1, ay1 = (float(v) for v in a_xyxy)
    bx0, by0, bx1, by1 = (float(v) for v in b_xyxy)
    inter_w = max(0.0, min(ax1, bx1) - max(ax0, bx0))
    inter_h = max(0.0, min(ay1, by1) - max(ay0, by0))
    inter = inter_w * inter_h
    union = max(0.0, ax1 - ax0) * max(0.0, ay1 - ay0) + max(0.0, bx1 - bx0) * max(0.0, by1 - by0)
    union -= inter
    return inter / union if union > 0.0 else 0.0


@dataclass(frozen=True)
class MatchConfig:
    """How detections are matched to objects and which objects count (module docstring).

    Attributes:
        tolerance_m: largest distance from a cluster's centroid to an object's footprint for
            a match, metres.
        min_visible_fraction: an object counts when at least this share of its in-image
            silhouette is unoccluded.
        min_in_frame_fraction: ... and at least this share of its silhouette is in the image.
    """

    tolerance_m: float = 0.15
    min_visible_fraction: float = 0.25
    min_in_frame_fraction: float = 0.25

    def __post_init__(self) -> None:
        if not (self.tolerance_m > 0.0 and math.isfinite(self.tolerance_m)):
            raise EvaluationError(f"tolerance_m must be positive, got {self.tolerance_m}")
        for name in ("min_visible_fraction", "min_in_frame_fraction"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise EvaluationError(f"{name} must lie in [0, 1], got {value}")

    def counts(self, obj: ObjectTruth) -> bool:
        """Whether ``obj`` is one the detector is expected to find."""
        return (
            not obj.is_distractor
            and obj.in_view
            and obj.visible_fraction >= self.min_visible_fraction
            and obj.in_frame_fraction >= self.min_in_frame_fraction
        )


def match_detections(
    detections: Sequence[Detection], objects: Sequence[ObjectTruth], tolerance_m: float
) -> list[tuple[int, int, float]]:
    """One-to-one matches (detection index, object index, distance m) within tolerance.

    The assignment (:func:`~lcfusion.core.assignment.match_within`) maximises the pairs
    whose centroid-to-footprint distance (laser frame, metres) is within ``tolerance_m``,
    then minimises their summed distance; pairs are returned in detection order.
    """
    if not detections or not objects:
        return []
    cost = np.array(
        [
            [
                obj.distance_to_m(
                    float(det.cluster.centroid_laser_m[0]), float(det.cluster.centroid_laser_m[1])
                )
                for obj in objects
            ]
            for det in detections
        ]
    )
    return [(r, c, float(cost[r, c])) for r, c in match_within(cost, tolerance_m)]


@dataclass(frozen=True)
class MatchedDetection:
    """One detection matched to an object that counts (a true positive).

    Attributes:
        scene: the scene's name.
        stamp_s: the frame's stamp, seconds.
        object_id: the object's id within the scene.
        true_label / label: the object's class and the reported one.
        true_range_m / distance_m: true nearest range and reported distance, metres.
        bearing_error_deg: |reported − true bearing|, degrees.
        iou: box IoU with the ground-truth box, or ``None`` when the object shows no pixel.
        truth_box / chosen_box: the two boxes (x0, y0, x1, y1), the first maybe ``None``.
        track_label: the label of the detection's track (its vote), or ``None`` (not
            tracked, a tentative track, or no vote yet).
    """

    scene: str
    stamp_s: float
    object_id: str
    true_label: str
    label: str
    true_range_m: float
    distance_m: float
    bearing_error_deg: float
    iou: float | None
    truth_box: tuple[int, int, int, int] | None
    chosen_box: tuple[int, int, int, int]
    track_label: str | None = None

    @property
    def correct(self) -> bool:
        """Whether the reported label is the object's."""
        return self.label == self.true_label

    @property
    def shown_label(self) -> str:
        """What a tracking run shows for the object: its track's label, else the frame's."""
        return self.track_label if self.track_label is not None else self.label


@dataclass(frozen=True)
class FrameScore:
    """How one frame's detections fared.

    Attributes:
        matched: true positives.
        missed: objects that counted but no detection matched.
        false_alarms: detections matched to a distractor or to nothing.
        ignored: detections matched to a labelled object that did not count.
    """

    matched: tuple[MatchedDetection, ...]
    missed: tuple[ObjectTruth, ...]
    false_alarms: tuple[Detection, ...]
    ignored: int


@dataclass(frozen=True)
class ClassMetrics:
    """Precision and recall of one true class (``None`` where undefined)."""

    precision: float | None
    recall: float | None
    f1: float | None
    objects: int
    detections: int


@dataclass(frozen=True)
class Confusion:
    """Counts of (true label, reported label): ``counts[i, j]`` for ``truth[i]`` reported as
    ``predicted[j]``; both label lists sorted."""

    truth: tuple[str, ...]
    predicted: tuple[str, ...]
    counts: IntArray


@dataclass(frozen=True)
class DetectionMetrics:
    """Every figure of one detector over an evaluation (see the module docstring)."""

    precision: float | None
    recall: float | None
    f1: float | None
    label_accuracy: float | None
    distance_error_m_median: float | None
    distance_error_m_p95: float | None
    bearing_error_deg_median: float | None
    bearing_error_deg_p95: float | None
    box_iou_mean: float | None
    box_iou_ge_0_5: float | None
    box_iou_ge_0_7: float | None
    label_changes_per_min: float | None
    timing_ms_median: float | None
    timing_ms_p95: float | None
    frames: int
    objects: int
    object_frames: int
    true_positives: int
    false_positives: int
    false_positives_on_distractors: int
    misses: int
    per_class: dict[str, ClassMetrics] = field(default_factory=dict)
    confusion: Confusion = field(
        default_factory=lambda: Confusion((), (), np.zeros((0, 0), dtype=np.int64))
    )
    track_label_accuracy: float | None = None
    track_label_changes_per_min: float | None = None

    def headline(self) -> dict[str, float | int | None]:
        """The summary figures as a flat mapping (the ``--json`` line's per-preset entry)."""
        return {
            "precision": self.precision,
            "recall": self.recall,
            "f1": self.f1,
            "label_accuracy": self.label_accuracy,
            "label_accuracy_per_frame": self.label_accuracy,
            "track_label_accuracy": self.track_label_accuracy,
            "distance_error_m_median": self.distance_error_m_median,
            "distance_error_m_p95": self.distance_error_m_p95,
            "bearing_error_deg_median": self.bearing_error_deg_median,
            "bearing_error_deg_p95": self.bearing_error_deg_p95,
            "box_iou_mean": self.box_iou_mean,
            "box_iou_ge_0_5": self.box_iou_ge_0_5,
            "box_iou_ge_0_7": self.box_iou_ge_0_7,
            "label_changes_per_min": self.label_changes_per_min,
            "track_label_changes_per_min": self.track_label_changes_per_min,
            "timing_ms_median": self.timing_ms_median,
            "timing_ms_p95": self.timing_ms_p95,
            "frames": self.frames,
            "objects": self.objects,
            "object_frames": self.object_frames,
            "true_positives": self.true_positives,
            "false_positives": self.false_positives,
            "false_positives_on_distractors": self.false_positives_on_distractors,
            "misses": self.misses,
        }


def _ratio(num: float, den: float) -> float | None:
    return num / den if den > 0 else None


def _f1(precision: float | None, recall: float | None) -> float | None:
    if precision is None or recall is None:
        return None
    return 0.0 if precision + recall == 0.0 else 2.0 * precision * recall / (precision + recall)


def _percentile(values: Sequence[float], q: float) -> float | None:
    return float(np.percentile(np.asarray(values, dtype=np.float64), q)) if values else None


def _bearing_error_deg(reported_rad: float, true_rad: float) -> float:
    delta = math.remainder(reported_rad - true_rad, 2.0 * math.pi)
    return abs(math.degrees(delta))


class DetectionScorer:
    """Scores one detector frame by frame and sums the figures (module docstring).

    Feed every frame with :meth:`add` (scenes one after another, their frames in time order);
    :meth:`summary` gives the totals at any point. Memory grows with the number of true
    positives (their errors are kept for medians and plots), not with the images. Scorers of
    different scenes (e.g. scored on different workers) combine with :meth:`merge`.
    """

    def __init__(self, config: MatchConfig | None = None) -> None:
        self._config = config or MatchConfig()
        self._frames = 0
        self._fp = 0
        self._fp_distractor = 0
        self._misses = 0
        self._matched: list[MatchedDetection] = []
        self._timings: list[float] = []
        self._counted_objects: set[tuple[str, str]] = set()
        self._object_frames = 0
        self._visible_s: dict[tuple[str, str], float] = defaultdict(float)
        self._first_label: dict[tuple[str, str], str] = {}
        self._last_label: dict[tuple[str, str], str] = {}
        self._changes = 0
        self._first_shown: dict[tuple[str, str], str] = {}
        self._last_shown: dict[tuple[str, str], str] = {}
        self._shown_changes = 0
        self._confusion: Counter[tuple[str, str]] = Counter()
        self._class_objects: Counter[str] = Counter()
        self._class_found: Counter[str] = Counter()
        self._reported: Counter[str] = Counter()
        self._reported_right: Counter[str] = Counter()

    @property
    def config(self) -> MatchConfig:
        """The matching settings."""
        return self._config

    @property
    def matched(self) -> tuple[MatchedDetection, ...]:
        """Every true positive so far, in the order scored."""
        return tuple(self._matched)

    def add(self, truth: FrameTruth, result: FrameResult, frame_period_s: float) -> FrameScore:
        """Score one frame: ``result`` of the detector on the frame ``truth`` describes.

        ``frame_period_s`` is the time this frame stands for (the camera period, seconds),
        used for label changes per minute of visibility.

        Raises:
            EvaluationError: the period is not positive and finite.
        """
        if not (frame_period_s > 0.0 and math.isfinite(frame_period_s)):
            raise EvaluationError(f"frame_period_s must be positive, got {frame_period_s}")
        config = self._config
        self._frames += 1
        if "total" in result.timing_ms:
            self._timings.append(float(result.timing_ms["total"]))
        objects = truth.objects
        detections = result.detections
        pairs = match_detections(detections, objects, config.tolerance_m)
        by_detection = {d: o for d, o, _ in pairs}
        counted = [config.counts(obj) for obj in objects]
        for index, obj in enumerate(objects):
            if counted[index]:
                key = (truth.scene, obj.object_id)
                self._counted_objects.add(key)
                self._visible_s[key] += frame_period_s
                self._object_frames += 1
                self._class_objects[obj.label] += 1
        matched: list[MatchedDetection] = []
        false_alarms: list[Detection] = []
        ignored = 0
        found: set[int] = set()
        for d_index, det in enumerate(detections):
            o_index = by_detection.get(d_index)
            if o_index is None:
                false_alarms.append(det)
                self._reported[det.label] += 1
                continue
            obj = objects[o_index]
            if obj.is_distractor:
                false_alarms.append(det)
                self._fp_distractor += 1
                self._reported[det.label] += 1
                self._confusion[(NO_LABEL, det.label)] += 1
                continue
            if not counted[o_index]:
                ignored += 1
                continue
            found.add(o_index)
            matched.append(self._true_positive(truth, obj, det))
        self._fp += len(false_alarms)
        missed = tuple(obj for i, obj in enumerate(objects) if counted[i] and i not in found)
        self._misses += len(missed)
        return FrameScore(tuple(matched), missed, tuple(false_alarms), ignored)

    def _true_positive(
        self, truth: FrameTruth, obj: ObjectTruth, det: Detection
    ) -> MatchedDetection:
        box = det.box.as_xyxy()
        chosen = (box[0], box[1], box[2], box[3])
        iou = box_iou(chosen, obj.box_xyxy) if obj.box_xyxy is not None else None
        match = MatchedDetection(
            scene=truth.scene,
            stamp_s=truth.stamp_s,
            object_id=obj.object_id,
            true_label=obj.label,
            label=det.label,
            true_range_m=obj.range_m,
            distance_m=det.distance_m,
            bearing_error_deg=_bearing_error_deg(det.bearing_rad, obj.bearing_rad),
            iou=iou,
            truth_box=obj.box_xyxy,
            chosen_box=chosen,
            track_label=det.track_label,
        )
        self._matched.append(match)
        self._confusion[(obj.label, det.label)] += 1
        self._reported[det.label] += 1
        if match.correct:
            self._class_found[obj.label] += 1
            self._reported_right[det.label] += 1
        key = (truth.scene, obj.object_id)
        previous = self._last_label.get(key)
        if previous is not None and previous != det.label:
            self._changes += 1
        self._first_label.setdefault(key, det.label)
        self._last_label[key] = det.label
        shown = match.shown_label
        before = self._last_shown.get(key)
        if before is not None and before != shown:
            self._shown_changes += 1
        self._first_shown.setdefault(key, shown)
        self._last_shown[key] = shown
        return match

    def merge(self, other: DetectionScorer) -> None:
        """Add every frame ``other`` scored, as if :meth:`add` had been given them after this
        scorer's frames.

        The result is exactly that of one scorer fed this scorer's frames, then ``other``'s
        (same counts, same true positives in the same order, so the same medians and means to
        the last bit) when the two scored different scenes — an evaluation's scenes have unique
        names. An object both saw (a scene name in both) continues: a label change between
        this scorer's last label of it and ``other``'s first counts, and its visible time is
        the sum of both (equal to the frame-by-frame sum up to rounding).

        Raises:
            EvaluationError: the two scorers match with different settings.
        """
        if other._config != self._config:
            msg = f"cannot merge scorers of different settings: {self._config} and {other._config}"
            raise EvaluationError(msg)
        self._frames += other._frames
        self._fp += other._fp
        self._fp_distractor += other._fp_distractor
        self._misses += other._misses
        self._matched.extend(other._matched)
        self._timings.extend(other._timings)
        self._counted_objects |= other._counted_objects
        self._object_frames += other._object_frames
        for key, seconds in other._visible_s.items():
            self._visible_s[key] += seconds
        for key, label in other._first_label.items():
            previous = self._last_label.get(key)
            if previous is not None and previous != label:
                self._changes += 1
            self._first_label.setdefault(key, label)
        self._last_label.update(other._last_label)
        self._changes += other._changes
        for key, label in other._first_shown.items():
            previous = self._last_shown.get(key)
            if previous is not None and previous != label:
                self._shown_changes += 1
            self._first_shown.setdefault(key, label)
        self._last_shown.update(other._last_shown)
        self._shown_changes += other._shown_changes
        self._confusion.update(other._confusion)
        self._class_objects.update(other._class_objects)
        self._class_found.update(other._class_found)
        self._reported.update(other._reported)
        self._reported_right.update(other._reported_right)

    def summary(self) -> DetectionMetrics:
        """The figures over every frame added so far."""
        tp = len(self._matched)
        precision = _ratio(tp, tp + self._fp)
        recall = _ratio(tp, tp + self._misses)
        correct = sum(m.correct for m in self._matched)
        distance_errors = [abs(m.distance_m - m.true_range_m) for m in self._matched]
        bearing_errors = [m.bearing_error_deg for m in self._matched]
        ious = [m.iou for m in self._matched if m.iou is not None]
        visible_min = sum(self._visible_s.values()) / 60.0
        return DetectionMetrics(
            precision=precision,
            recall=recall,
            f1=_f1(precision, recall),
            label_accuracy=_ratio(correct, tp),
            distance_error_m_median=_percentile(distance_errors, 50.0),
            distance_error_m_p95=_percentile(distance_errors, 95.0),
            bearing_error_deg_median=_percentile(bearing_errors, 50.0),
            bearing_error_deg_p95=_percentile(bearing_errors, 95.0),
            box_iou_mean=float(np.mean(ious)) if ious else None,
            box_iou_ge_0_5=_ratio(sum(v >= 0.5 for v in ious), len(ious)),
            box_iou_ge_0_7=_ratio(sum(v >= 0.7 for v in ious), len(ious)),
            label_changes_per_min=_ratio(self._changes, visible_min) if tp else None,
            timing_ms_median=_percentile(self._timings, 50.0),
            timing_ms_p95=_percentile(self._timings, 95.0),
            frames=self._frames,
            objects=len(self._counted_objects),
            object_frames=self._object_frames,
            true_positives=tp,
            false_positives=self._fp,
            false_positives_on_distractors=self._fp_distractor,
            misses=self._misses,
            per_class=self._per_class(),
            confusion=self._confusion_matrix(),
            track_label_accuracy=_ratio(
                sum(m.shown_label == m.true_label for m in self._matched), tp
            ),
            track_label_changes_per_min=_ratio(self._shown_changes, visible_min) if tp else None,
        )

    def _per_class(self) -> dict[str, ClassMetrics]:
        classes = sorted(self._class_objects)
        result = {}
        for label in classes:
            precision = _ratio(self._reported_right[label], self._reported[label])
            recall = _ratio(self._class_found[label], self._class_objects[label])
            result[label] = ClassMetrics(
                precision=precision,
                recall=recall,
                f1=_f1(precision, recall),
                objects=self._class_objects[label],
                detections=self._reported[label],
            )
        return result

    def _confusion_matrix(self) -> Confusion:
        truth = tuple(sorted({t for t, _ in self._confusion}))
        predicted = tuple(sorted({p for _, p in self._confusion}))
        counts = np.zeros((len(truth), len(predicted)), dtype=np.int64)
        for (t, p), n in self._confusion.items():
            counts[truth.index(t), predicted.index(p)] = n
        return Confusion(truth, predicted, counts)
