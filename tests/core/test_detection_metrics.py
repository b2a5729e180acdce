"""Detection metrics on hand-built frames whose answers are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lcfusion.core.detection_metrics import (
    DetectionScorer,
    MatchConfig,
    box_iou,
    match_detections,
)
from lcfusion.core.frames import FrameResult
from lcfusion.core.ground_truth import NO_LABEL, FrameTruth, ObjectTruth, footprint_distance_m
from lcfusion.core.types import BoxProposal, Cluster, Detection, FloatArray
from lcfusion.errors import EvaluationError

PERIOD_S = 0.1


def square(cx: float, cy: float, half: float = 0.25) -> FloatArray:
    return np.array(
        [
            [cx - half, cy - half],
            [cx + half, cy - half],
            [cx + half, cy + half],
            [cx - half, cy + half],
        ]
    )


def obj(
    object_id: str,
    label: str,
    x: float,
    y: float,
    box: tuple[int, int, int, int] | None = (100, 100, 200, 300),
    visible: float = 1.0,
    in_frame: float = 1.0,
) -> ObjectTruth:
    footprint = square(x, y)
    range_m = footprint_distance_m(footprint, 0.0, 0.0)
    bearings = np.arctan2(footprint[:, 1], footprint[:, 0])
    return ObjectTruth(
        object_id=object_id,
        label=label,
        position_laser_m=(x, y),
        footprint_laser_m=footprint,
        range_m=range_m,
        bearing_span_rad=(float(bearings.min()), float(bearings.max())),
        in_view=True,
        in_frame_fraction=in_frame,
        visible_fraction=visible,
        visible_pixels=1000 if box else 0,
        box_xyxy=box,
        laser_beams=10,
    )


def detection(
    label: str, x: float, y: float, box: tuple[int, int, int, int], distance_m: float | None = None
) -> Detection:
    """A detection whose cluster's centroid is (x, y) on the object's near face."""
    centroid = np.array([x, y, 0.0])
    cluster = Cluster(
        label=0,
        points_laser_m=centroid[None, :],
        points_camera_m=centroid[None, :],
        beam_index=np.zeros(1, dtype=np.int64),
        centroid_laser_m=centroid,
        nearest_m=math.hypot(x, y),
        bearing_min_rad=math.atan2(y, x),
        bearing_max_rad=math.atan2(y, x),
        width_m=0.0,
    )
    proposal = BoxProposal(*box)
    reported = math.hypot(x, y) if distance_m is None else distance_m
    return Detection(
        label, 1.0, proposal, (proposal,), reported, math.atan2(y, x), cluster, "x", 1.0
    )


def perfect(o: ObjectTruth, label: str | None = None) -> Detection:
    """A detection on the middle of the object's near face, its true range and box."""
    x, y = o.position_laser_m
    near_x = x - 0.25
    assert o.box_xyxy is not None
    return detection(label or o.label, near_x, y, o.box_xyxy, distance_m=o.range_m)


def result(detections: list[Detection], total_ms: float = 10.0) -> FrameResult:
    return FrameResult(0.0, [], [], detections, {"total": total_ms})


def scene_frames() -> list[FrameTruth]:
    a = obj("a", "carton", 2.0, 0.0)
    b = obj("b", "coffee mug", 3.0, 1.0, box=(300, 120, 360, 240))
    return [FrameTruth(i * PERIOD_S, (a, b), scene="s") for i in range(4)]


def test_a_perfect_detector_scores_one_everywhere() -> None:
    scorer = DetectionScorer()
    for truth in scene_frames():
        scorer.add(truth, result([perfect(o) for o in truth.objects]), PERIOD_S)
    m = scorer.summary()
    assert m.precision == m.recall == m.f1 == m.label_accuracy == 1.0
    assert m.box_iou_mean == m.box_iou_ge_0_5 == m.box_iou_ge_0_7 == 1.0
    assert m.distance_error_m_median == pytest.approx(0.0, abs=1e-12)
    assert m.label_changes_per_min == 0.0
    assert (m.frames, m.objects, m.true_positives, m.false_positives, m.misses) == (4, 2, 8, 0, 0)
    assert m.per_class["carton"].precision == m.per_class["carton"].recall == 1.0


def test_every_object_one_class_off_scores_recall_one_and_label_accuracy_zero() -> None:
    scorer = DetectionScorer()
    for truth in scene_frames():
        scorer.add(truth, result([perfect(o, label="crate") for o in truth.objects]), PERIOD_S)
    m = scorer.summary()
    assert m.recall == 1.0
    assert m.precision == 1.0
    assert m.label_accuracy == 0.0
    assert m.per_class["carton"].recall == 0.0
    assert m.per_class["carton"].precision is None
    assert m.confusion.truth == ("carton", "coffee mug")
    assert m.confusion.predicted == ("crate",)
    assert m.confusion.counts.tolist() == [[4], [4]]


def test_a_box_shifted_by_half_its_width_scores_iou_one_third() -> None:
    assert box_iou((0, 0, 100, 50), (50, 0, 150, 50)) == pytest.approx(1.0 / 3.0)
    truth = scene_frames()[0]
    a = truth.objects[0]
    assert a.box_xyxy is not None
    x0, y0, x1, y1 = a.box_xyxy
    shift = (x1 - x0) // 2
    det = detection("carton", 1.75, 0.0, (x0 + shift, y0, x1 + shift, y1))
    scorer = DetectionScorer()
    scorer.add(FrameTruth(0.0, (a,), scene="s"), result([det]), PERIOD_S)
    assert scorer.summary().box_iou_mean == pytest.approx(1.0 / 3.0)
    assert scorer.summary().box_iou_ge_0_5 == 0.0


def test_disjoint_and_empty_boxes_have_zero_iou() -> None:
    assert box_iou((0, 0, 10, 10), (20, 20, 30, 30)) == 0.0
    assert box_iou((0, 0, 0, 0), (0, 0, 0, 0)) == 0.0


def test_a_detection_beyond_the_tolerance_is_a_false_positive_and_the_object_a_miss() -> None:
    a = obj("a", "carton", 2.0, 0.0)
    far = detection("carton", 1.75 - 0.2, 0.0, (100, 100, 200, 300))
    scorer = DetectionScorer(MatchConfig(tolerance_m=0.15))
    score = scorer.add(FrameTruth(0.0, (a,), scene="s"), result([far]), PERIOD_S)
    assert (len(score.matched), len(score.missed), len(score.false_alarms)) == (0, 1, 1)
    m = scorer.summary()
    assert (m.precision, m.recall, m.f1) == (0.0, 0.0, 0.0)
    assert m.label_accuracy is None
    assert m.box_iou_mean is None


def test_one_object_takes_one_detection_the_other_is_a_false_positive() -> None:
    a = obj("a", "carton", 2.0, 0.0)
    dets = [perfect(a), detection("carton", 1.80, 0.05, (0, 0, 10, 10))]
    scorer = DetectionScorer()
    score = scorer.add(FrameTruth(0.0, (a,), scene="s"), result(dets), PERIOD_S)
    assert [m.chosen_box for m in score.matched] == [a.box_xyxy]
    assert len(score.false_alarms) == 1
    assert scorer.summary().precision == 0.5


def test_the_assignment_is_optimal_not_greedy() -> None:
    # Detection 0 lies between both objects but closer to a; detection 1 fits only a.
    # Greedy matching would give a to detection 0 and leave b unmatched.
    a = obj("a", "carton", 2.0, 0.0)
    b = obj("b", "carton", 2.0, 0.62)
    dets = [
        detection("carton", 2.0, 0.31 - 0.01, (0, 0, 1, 1)),
        detection("carton", 1.80, 0.0, (0, 0, 1, 1)),
    ]
    pairs = match_detections(dets, [a, b], tolerance_m=0.15)
    assert [(d, o) for d, o, _ in pairs] == [(0, 1), (1, 0)]


def test_a_detection_on_a_distractor_is_a_false_positive_in_the_none_row() -> None:
    a = obj("a", "carton", 2.0, 0.0)
    bin_ = obj("bin", NO_LABEL, 2.0, 1.0, box=(400, 100, 450, 200))
    scorer = DetectionScorer()
    scorer.add(
        FrameTruth(0.0, (a, bin_), scene="s"),
        result([perfect(a), perfect(bin_, label="ashcan")]),
        PERIOD_S,
    )
    m = scorer.summary()
    assert (m.true_positives, m.false_positives, m.false_positives_on_distractors) == (1, 1, 1)
    assert m.objects == 1
    assert m.confusion.truth == ("carton", NO_LABEL)
    assert m.confusion.predicted == ("ashcan", "carton")
    assert m.confusion.counts.tolist() == [[0, 1], [1, 0]]


def test_mostly_hidden_objects_do_not_count_and_detections_on_them_are_ignored() -> None:
    hidden = obj("h", "carton", 2.0, 0.0, visible=0.1)
    scorer = DetectionScorer(MatchConfig(min_visible_fraction=0.25))
    score = scorer.add(FrameTruth(0.0, (hidden,), scene="s"), result([perfect(hidden)]), PERIOD_S)
    assert score.ignored == 1
    m = scorer.summary()
    assert (m.true_positives, m.false_positives, m.misses, m.objects) == (0, 0, 0, 0)
    assert m.precision is None
    assert m.recall is None


def test_distance_and_bearing_errors_are_absolute_medians_and_p95() -> None:
    a = obj("a", "carton", 2.0, 0.0)
    scorer = DetectionScorer()
    errors = [0.0, 0.1, -0.2, 0.3]
    for i, err in enumerate(errors):
        det = detection("carton", 1.75, 0.0, (100, 100, 200, 300), distance_m=a.range_m + err)
        scorer.add(FrameTruth(i * PERIOD_S, (a,), scene="s"), result([det]), PERIOD_S)
    m = scorer.summary()
    assert m.distance_error_m_median == pytest.approx(0.15)
    assert m.distance_error_m_p95 == pytest.approx(np.percentile([0.0, 0.1, 0.2, 0.3], 95))
    assert m.bearing_error_deg_median == pytest.approx(0.0, abs=1e-9)


def test_bearing_error_wraps_around_pi() -> None:
    behind = obj("a", "carton", -2.0, 0.0)
    x, y = -1.75, 0.01
    det = detection("carton", x, y, (0, 0, 1, 1))
    object.__setattr__(det, "bearing_rad", -math.pi + 0.01)
    scorer = DetectionScorer()
    scorer.add(FrameTruth(0.0, (behind,), scene="s"), result([det]), PERIOD_S)
    span_mid = behind.bearing_rad
    expected = abs(math.degrees(math.remainder(-math.pi + 0.01 - span_mid, 2 * math.pi)))
    assert scorer.summary().bearing_error_deg_median == pytest.approx(expected)
    assert expected < 180.0


def test_label_changes_are_counted_per_minute_of_visibility() -> None:
    a = obj("a", "carton", 2.0, 0.0)
    labels = ["carton", "crate", "crate", "carton", "carton", "carton"]
    scorer = DetectionScorer()
    for i, label in enumerate(labels):
        scorer.add(FrameTruth(i * PERIOD_S, (a,), scene="s"), result([perfect(a, label)]), PERIOD_S)
    # two changes over 6 frames x 0.1 s = 0.01 min
    assert scorer.summary().label_changes_per_min == pytest.approx(2 / (0.6 / 60.0))


def test_the_same_object_id_in_two_scenes_is_two_objects() -> None:
    a = obj("a", "carton", 2.0, 0.0)
    scorer = DetectionScorer()
    scorer.add(FrameTruth(0.0, (a,), scene="s1"), result([perfect(a, "carton")]), PERIOD_S)
    scorer.add(FrameTruth(0.0, (a,), scene="s2"), result([perfect(a, "crate")]), PERIOD_S)
    m = scorer.summary()
    assert m.objects == 2
    assert m.label_changes_per_min == 0.0


def test_timing_is_the_median_and_p95_of_total_milliseconds() -> None:
    scorer = DetectionScorer()
    for i, ms in enumerate([10.0, 20.0, 30.0]):
        scorer.add(FrameTruth(i * PERIOD_S, (), scene="s"), result([], total_ms=ms), PERIOD_S)
    m = scorer.summary()
    assert m.timing_ms_median == 20.0
    assert m.frames == 3
    assert (m.precision, m.recall, m.f1) == (None, None, None)


def test_invalid_settings_and_periods_are_rejected() -> None:
    with pytest.raises(EvaluationError, match="tolerance_m"):
        MatchConfig(tolerance_m=0.0)
    with pytest.raises(EvaluationError, match="min_visible_fraction"):
        MatchConfig(min_visible_fraction=1.5)
    with pytest.raises(EvaluationError, match="frame_period_s"):
        DetectionScorer().add(FrameTruth(0.0, ()), result([]), 0.0)


def test_footprint_distance_is_zero_inside_and_euclidean_outside() -> None:
    footprint = square(0.0, 0.0, half=1.0)
    assert footprint_distance_m(footprint, 0.5, -0.5) == 0.0
    assert footprint_distance_m(footprint, 3.0, 0.0) == pytest.approx(2.0)
    assert footprint_distance_m(footprint, 2.0, 2.0) == pytest.approx(math.sqrt(2.0))
    assert footprint_distance_m(footprint[::-1], 3.0, 0.0) == pytest.approx(2.0)


def test_ground_truth_rejects_malformed_objects() -> None:
    with pytest.raises(EvaluationError, match="footprint"):
        ObjectTruth(
            "x", "carton", (0.0, 0.0), np.zeros((2, 2)), 0.0, (0.0, 0.0), True, 1.0, 1.0, 0, None, 0
        )
    with pytest.raises(EvaluationError, match="visible_fraction"):
        obj("x", "carton", 1.0, 0.0, visible=1.2)
    a = obj("a", "carton", 1.0, 0.0)
    with pytest.raises(EvaluationError, match="repeats an object id"):
        FrameTruth(0.0, (a, a))
