"""``demo --resume``'s checks, without the simulator: the scenario's identity and the sink that
checks the interrupted run's records against the new run's."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from tests.fakes import detection_at

from lcfusion.adapters.formats.jsonl import JsonlDetectionSink, read_json_lines
from lcfusion.adapters.formats.records import record_document
from lcfusion.adapters.sim.scenario import load_scenario
from lcfusion.app.demo.resume import ReproducingSink, scenario_identity
from lcfusion.core.frames import FrameRecord, FrameResult
from lcfusion.core.types import Pose2D
from lcfusion.errors import ResumeError

SHORT_LAB = Path(__file__).resolve().parents[1] / "e2e" / "short_lab.yaml"


def _record(stamp: float, distance_m: float = 1.0) -> FrameRecord:
    result = FrameResult(
        stamp, detections=[detection_at("espresso", 0.9, distance_m)], timing_ms={"total": 3.0}
    )
    return FrameRecord(result, image_stamp_s=stamp, pose=Pose2D(stamp, 0.0, 0.0))


def _kept(*records: FrameRecord) -> list[dict[str, object]]:
    """What the interrupted run's lines read back as, with other timings."""
    kept = []
    for record in records:
        document = json.loads(json.dumps(record_document(record)))
        document["timing_ms"] = {"total": 99.0}
        kept.append(document)
    return kept


def test_the_scenario_identity_follows_its_content_not_its_layout(tmp_path: Path) -> None:
    text = SHORT_LAB.read_text(encoding="utf-8")
    moved = tmp_path / "moved.yaml"
    moved.write_text("# the same scenario, another comment\n" + text, encoding="utf-8")
    changed = tmp_path / "changed.yaml"
    changed.write_text(text.replace("dwell_s: 3.0", "dwell_s: 2.5"), encoding="utf-8")
    same = scenario_identity(SHORT_LAB, load_scenario(SHORT_LAB))
    assert scenario_identity(moved, load_scenario(moved))["sha256"] == same["sha256"]
    assert scenario_identity(changed, load_scenario(changed))["sha256"] != same["sha256"]
    assert same["name"] == "short_lab"
    assert same["path"] == str(SHORT_LAB)


def test_kept_records_are_checked_not_written_again_and_later_ones_appended(
    tmp_path: Path,
) -> None:
    path = tmp_path / "detections.jsonl"
    sink = ReproducingSink(_kept(_record(0.1), _record(0.2)), JsonlDetectionSink(path))
    for stamp in (0.1, 0.2, 0.3):
        sink.write(_record(stamp))
    sink.verify_complete()
    sink.close()
    assert sink.checked == 2
    assert [line["stamp"] for line in read_json_lines(path)] == [0.3]


def test_a_record_that_differs_from_the_kept_one_is_a_resume_error(tmp_path: Path) -> None:
    sink = ReproducingSink(_kept(_record(0.1)), JsonlDetectionSink(tmp_path / "d.jsonl"))
    with pytest.raises(ResumeError, match=r"record 1 \(stamp 0.1\) of the interrupted run"):
        sink.write(_record(0.1, distance_m=1.01))
    sink.close()


def test_a_run_that_makes_fewer_records_than_were_kept_is_a_resume_error(
    tmp_path: Path,
) -> None:
    sink = ReproducingSink(_kept(_record(0.1), _record(0.2)), JsonlDetectionSink(tmp_path / "d"))
    sink.write(_record(0.1))
    with pytest.raises(ResumeError, match="wrote 2 records, this run made only 1"):
        sink.verify_complete()
    sink.close()
