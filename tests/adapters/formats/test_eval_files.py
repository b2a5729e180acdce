"""An evaluated scene's files, and clearing an earlier evaluation's folders."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from lcfusion.adapters.formats.eval_files import SceneFiles, clear_previous_evaluation
from lcfusion.core.frames import FrameRecord, FrameResult, SensorFrame
from lcfusion.core.ground_truth import FrameTruth, ObjectTruth
from lcfusion.core.types import LaserScan, UInt8Image


def _frame(stamp_s: float) -> SensorFrame:
    return SensorFrame(stamp_s, LaserScan(stamp_s, "laser", 0.0, 0.1, 0.1, 10.0, np.ones(3)))


class ListRecorder:
    """A :class:`~lcfusion.core.ports.ResultRecorder` keeping its calls."""

    def __init__(self) -> None:
        self.calls: list[tuple[float, float, bool]] = []
        self.closed = 0

    def write(self, frame: SensorFrame, record: FrameRecord, picture: UInt8Image | None) -> None:
        self.calls.append((frame.stamp_s, record.result.stamp_s, picture is None))

    def close(self) -> None:
        self.closed += 1


def test_truth_and_each_presets_records_go_to_their_own_files(tmp_path: Path) -> None:
    footprint = np.array([[1.0, -0.2], [1.4, -0.2], [1.4, 0.2], [1.0, 0.2]])
    obj = ObjectTruth(
        "object_0",
        "carton",
        (1.2, 0.0),
        footprint,
        1.0,
        (-0.2, 0.2),
        True,
        1.0,
        0.5,
        42,
        (10, 20, 30, 40),
        7,
    )
    files = SceneFiles(tmp_path / "scene")
    for stamp in (0.0, 0.1):
        files.truth(FrameTruth(stamp, (obj,), scene="scene"))
        for preset in ("a", "b"):
            files.detections(preset, _frame(stamp), FrameRecord(FrameResult(stamp), index=0))
    files.close()
    truth = [json.loads(line) for line in (tmp_path / "scene/ground_truth.jsonl").open()]
    assert [t["stamp"] for t in truth] == [0.0, 0.1]
    assert truth[0]["objects"][0]["box_xyxy"] == [10, 20, 30, 40]
    assert truth[0]["objects"][0]["visible_fraction"] == 0.5
    assert truth[0]["objects"][0]["bearing_rad"] == 0.0
    for preset in ("a", "b"):
        lines = (tmp_path / f"scene/detections_{preset}.jsonl").read_text().splitlines()
        assert [json.loads(line)["stamp"] for line in lines] == [0.0, 0.1]


def test_a_folder_without_an_evaluation_is_not_cleared(tmp_path: Path) -> None:
    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / "mine.txt").write_text("keep")
    clear_previous_evaluation(tmp_path)
    assert (tmp_path / "scenes" / "mine.txt").is_file()
    (tmp_path / "metrics.json").write_text("{}")
    clear_previous_evaluation(tmp_path)
    assert not (tmp_path / "scenes").exists()


def test_each_preset_gets_its_own_recording_of_every_frame_closed_with_the_scene(
    tmp_path: Path,
) -> None:
    opened: dict[str, ListRecorder] = {}

    def recorder_for(preset: str) -> ListRecorder:
        opened[preset] = ListRecorder()
        return opened[preset]

    files = SceneFiles(tmp_path / "scene", recorder_for)
    for stamp in (0.0, 0.1):
        for preset in ("a", "b"):
            files.detections(preset, _frame(stamp), FrameRecord(FrameResult(stamp), index=0))
    assert sorted(opened) == ["a", "b"]
    assert all(r.closed == 0 for r in opened.values())
    files.close()
    for recorder in opened.values():
        assert recorder.calls == [(0.0, 0.0, True), (0.1, 0.1, True)]
        assert recorder.closed == 1
