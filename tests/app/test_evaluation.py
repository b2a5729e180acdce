"""The evaluation runner with hand-made frames and fake detectors (no simulator, no network)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lcfusion.app.config import DetectorConfig
from lcfusion.app.eval_report import write_eval_report
from lcfusion.app.evaluation import (
    PRESETS,
    EvalSimOptions,
    Preset,
    PresetSettings,
    SceneFrames,
    merge_scene_scores,
    run_evaluation,
    score_scene,
)
from lcfusion.core.detection_metrics import MatchConfig
from lcfusion.core.frames import FrameRecord, FrameResult, SensorFrame
from lcfusion.core.ground_truth import (
    NO_LABEL,
    FrameTruth,
    ObjectTruth,
    TruthFrame,
    footprint_distance_m,
)
from lcfusion.core.ports import FrameDetector
from lcfusion.core.tracking_metrics import TrackingCounts
from lcfusion.core.types import (
    BoxProposal,
    CameraModel,
    Cluster,
    Detection,
    Extrinsic,
    LaserScan,
    Pose2D,
    Transform3D,
)
from lcfusion.errors import EvaluationError

CAMERA = CameraModel.from_intrinsics(300.0, 300.0, 159.5, 119.5, 320, 240)
EXTRINSIC = Extrinsic(Transform3D(np.eye(3), np.zeros(3), "laser", "camera"))
BOX = (100, 60, 160, 200)


def truth_object(object_id: str = "object_0", label: str = "carton") -> ObjectTruth:
    footprint = np.array([[1.75, -0.25], [2.25, -0.25], [2.25, 0.25], [1.75, 0.25]])
    return ObjectTruth(
        object_id,
        label,
        (2.0, 0.0),
        footprint,
        footprint_distance_m(footprint, 0.0, 0.0),
        (-0.14, 0.14),
        True,
        1.0,
        1.0,
        500,
        BOX,
        12,
    )


def sensor_frame(stamp_s: float, image: bool = True) -> SensorFrame:
    scan = LaserScan(stamp_s, "laser", -0.5, 0.01, 0.05, 8.0, np.full(101, 2.0))
    return SensorFrame(
        stamp_s=stamp_s,
        scan=scan,
        image=np.zeros((240, 320, 3), dtype=np.uint8) if image else None,
        image_stamp_s=stamp_s if image else None,
        camera=CAMERA if image else None,
        extrinsic=EXTRINSIC if image else None,
    )


def on_object(label: str, box: tuple[int, int, int, int]) -> Detection:
    centroid = np.array([1.76, 0.0, 0.0])
    cluster = Cluster(
        0, centroid[None], centroid[None], np.zeros(1, np.int64), centroid, 1.76, 0.0, 0.0, 0.0
    )
    proposal = BoxProposal(*box)
    return Detection(label, 1.0, proposal, (proposal,), 1.75, 0.0, cluster, "cumulative", 1.0)


class ScriptedDetector:
    """A FrameDetector that reports ``label`` with ``box`` on the object, counting its frames."""

    def __init__(self, label: str, box: tuple[int, int, int, int], seen: list[float]) -> None:
        self._label, self._box, self._seen = label, box, seen

    def __call__(self, frame: SensorFrame, /) -> FrameResult:
        self._seen.append(frame.stamp_s)
        detection = on_object(self._label, self._box)
        return FrameResult(frame.stamp_s, [], [], [detection], {"total": 5.0})


def preset(name: str, label: str, box: tuple[int, int, int, int], seen: list[float]) -> Preset:
    def build(_camera: CameraModel, _extrinsic: Extrinsic) -> FrameDetector:
        return ScriptedDetector(label, box, seen)

    return Preset(name, DetectorConfig(), build)


def scene(name: str, n: int, image: bool = True) -> SceneFrames:
    frames = (
        TruthFrame(
            sensor_frame(i * 0.1, image), FrameTruth(i * 0.1, (truth_object(),), scene=name), 0.1
        )
        for i in range(n)
    )
    return SceneFrames(name, "static", frames)


class MemoryRecorder:
    def __init__(self, log: list[tuple[str, str, float]], name: str) -> None:
        self._log, self._name = log, name

    def truth(self, truth: FrameTruth) -> None:
        self._log.append((self._name, "truth", truth.stamp_s))

    def detections(self, preset: str, frame: SensorFrame, record: FrameRecord) -> None:
        assert frame.stamp_s == record.result.stamp_s
        self._log.append((self._name, preset, record.result.stamp_s))

    def close(self) -> None:
        self._log.append((self._name, "closed", math.nan))


def test_every_preset_sees_every_frame_and_is_scored_apart() -> None:
    seen_good: list[float] = []
    seen_bad: list[float] = []
    shifted = (130, 60, 190, 200)
    result = run_evaluation(
        [scene("a", 3), scene("b", 2)],
        [preset("good", "carton", BOX, seen_good), preset("bad", "crate", shifted, seen_bad)],
    )
    assert seen_good == seen_bad == pytest.approx([0.0, 0.1, 0.2, 0.0, 0.1])
    good, bad = result.metrics["good"], result.metrics["bad"]
    assert (good.recall, good.label_accuracy, good.box_iou_mean) == (1.0, 1.0, 1.0)
    assert bad.recall == 1.0
    assert bad.label_accuracy == 0.0
    assert bad.box_iou_mean == pytest.approx(30 / 90)
    assert result.scenes == (("a", "static", 3), ("b", "static", 2))
    assert set(result.headline()) == {"good", "bad"}
    assert result.gallery["good"] == ()
    assert [(item.scene, item.object_id) for item in result.gallery["bad"]] == [
        ("a", "object_0"),
        ("b", "object_0"),
    ]


def test_the_gallery_keeps_the_worst_frame_of_each_object_and_the_worst_objects() -> None:
    result = run_evaluation(
        [scene("a", 6), scene("b", 2), scene("c", 2)],
        [preset("bad", "crate", (130, 60, 190, 200), [])],
        gallery_size=2,
    )
    items = result.gallery["bad"]
    assert [(item.scene, item.stamp_s) for item in items] == [("a", 0.0), ("b", 0.0)]
    assert items[0].chosen_box == (130, 60, 190, 200)
    assert items[0].truth_box == BOX
    assert items[0].badness == pytest.approx(1.0 + 1.0 - 30 / 90)


def test_truth_and_records_go_to_each_scene_recorder_which_is_closed() -> None:
    log: list[tuple[str, str, float]] = []
    run_evaluation(
        [scene("a", 2)],
        [preset("p", "carton", BOX, [])],
        recorder_for=lambda name: MemoryRecorder(log, name),
    )
    assert [(s, k) for s, k, _ in log] == [
        ("a", "truth"),
        ("a", "p"),
        ("a", "truth"),
        ("a", "p"),
        ("a", "closed"),
    ]


def test_a_frame_without_an_image_is_an_error_naming_the_scene() -> None:
    log: list[tuple[str, str, float]] = []
    with pytest.raises(EvaluationError, match="scene 'a', frame 0"):
        run_evaluation(
            [scene("a", 2, image=False)],
            [preset("p", "carton", BOX, [])],
            recorder_for=lambda name: MemoryRecorder(log, name),
        )
    assert log[-1][1] == "closed"


def test_presets_must_exist_and_have_unique_names() -> None:
    with pytest.raises(EvaluationError, match="at least one preset"):
        run_evaluation([scene("a", 1)], [])
    with pytest.raises(EvaluationError, match="unique"):
        run_evaluation([scene("a", 1)], [preset("p", "x", BOX, []), preset("p", "y", BOX, [])])


def test_the_thesis_preset_is_the_reference_method() -> None:
    thesis = PRESETS["thesis"].pipeline
    assert thesis.clustering.backend == "sklearn"
    assert thesis.clustering.features == "thesis"
    assert thesis.proposals.height_unit == "px"
    assert thesis.proposals.n_boxes == 3
    assert thesis.selection.value == "closest"
    assert thesis.voting.value == "cumulative"
    assert PRESETS["lcfusion"] == DetectorConfig()


def test_options_name_the_command_that_reproduces_them() -> None:
    assert EvalSimOptions().n_generated == 20
    assert EvalSimOptions(scenarios=("thesis_lab",)).n_generated == 0
    assert EvalSimOptions(scenes=3, seed=2, presets=("thesis",)).command() == (
        "lcfusion eval sim --scenes 3 --seed 2 --preset thesis"
    )


def test_the_report_writes_metrics_json_markdown_plots_and_gallery(tmp_path: Path) -> None:
    result = run_evaluation(
        [scene("a", 3)],
        [preset("good", "carton", BOX, []), preset("bad", "crate", (130, 60, 190, 200), [])],
        gallery_size=2,
    )
    files = write_eval_report(tmp_path, result, MatchConfig(), "lcfusion eval sim --scenes 1")
    for name in files:
        assert (tmp_path / name).stat().st_size > 0
    document = json.loads((tmp_path / "metrics.json").read_text())
    assert document["presets"]["good"]["recall"] == 1.0
    assert document["presets"]["bad"]["label_accuracy"] == 0.0
    assert document["presets"]["bad"]["confusion"] == {
        "truth": ["carton"],
        "predicted": ["crate"],
        "counts": [[3]],
    }
    assert document["scenes"] == [{"name": "a", "kind": "static", "frames": 3}]
    report = (tmp_path / "report.md").read_text()
    assert "| good | 1.000 | 1.000 |" in report
    assert "lcfusion eval sim --scenes 1" in report
    assert "gallery/bad_00.png" in files
    assert not any(name.startswith("gallery/good") for name in files)


class _RecordingAccumulator:
    """A TrackingAccumulator that keeps every frame it is given."""

    def __init__(self) -> None:
        self.frames: list[tuple[list[str], list[int], np.ndarray]] = []

    def update(self, object_ids: Any, track_ids: Any, distances: np.ndarray, /) -> None:
        self.frames.append((list(object_ids), list(track_ids), np.array(distances)))

    def counts(self) -> TrackingCounts:
        return TrackingCounts(frames=len(self.frames))


def _cluster(label: int, x: float, y: float) -> Cluster:
    c = np.array([x, y, 0.0])
    return Cluster(label, c[None], c[None], np.zeros(1, np.int64), c, x, 0.0, 0.0, 0.0)


def test_tracks_are_counted_against_the_objects_the_laser_sees_walls_left_out() -> None:
    faint = dataclasses.replace(truth_object("obstacle_0", NO_LABEL), laser_beams=2)
    clusters = [_cluster(0, 1.76, 0.0), _cluster(1, 4.9, 0.0), _cluster(2, 3.0, 1.5)]

    def build(_camera: CameraModel, _extrinsic: Extrinsic) -> FrameDetector:
        def detect(frame: SensorFrame, /) -> FrameResult:
            found = dataclasses.replace(on_object("carton", BOX), cluster=clusters[0])
            return FrameResult(frame.stamp_s, clusters, clusters[:1], [found], {"total": 1.0})

        return detect

    frames = (
        TruthFrame(
            dataclasses.replace(sensor_frame(i * 0.1), pose=Pose2D(0.0, 0.0, 0.0)),
            FrameTruth(i * 0.1, (truth_object(), faint), scene="s"),
            0.1,
        )
        for i in range(4)
    )
    walled = SceneFrames("s", "static", frames, laser_x_m=0.0, room_m=(-5.0, 5.0, -5.0, 5.0))
    accumulators: list[_RecordingAccumulator] = []

    def make() -> _RecordingAccumulator:
        accumulators.append(_RecordingAccumulator())
        return accumulators[-1]

    score = score_scene(walled, [Preset("p", DetectorConfig(), build)], tracking=make)
    [acc] = accumulators
    assert score.tracking == {"p": TrackingCounts(frames=4)}
    first, *later = acc.frames
    assert first[:2] == (["object_0"], [])  # no confirmed track yet; the faint one left out
    for object_ids, track_ids, distances in later:
        # The object's track and the one in free space (a false positive); not the wall's.
        assert object_ids == ["object_0"]
        assert len(track_ids) == 2
        assert distances[0, 0] == 0.0
        assert np.isnan(distances[0, 1])
    # The scored detections carry their track's label.
    metrics = merge_scene_scores([score], [PresetSettings("p", DetectorConfig())]).metrics["p"]
    assert metrics.track_label_accuracy == metrics.label_accuracy == 1.0
