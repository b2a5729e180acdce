"""``lcfusion bag-info`` and ``lcfusion detect-bag`` end to end, on written and real bags."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from tests.bag_scenes import OBJECT_X_M, write_scene_bag

from lcfusion.adapters.rosbag import BAG_FORMATS, BagReader
from lcfusion.app.cli import main
from lcfusion.core.position_recall import RecallSummary, match_positions

LEG_RADIUS_M = 0.15


def _lines(out: Path) -> list[dict[str, object]]:
    text = (out / "detections.jsonl").read_text(encoding="utf-8")
    return [json.loads(line) for line in text.splitlines()]


@pytest.mark.parametrize("bag_format", BAG_FORMATS)
def test_bag_info_json_follows_the_interface_contract(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], bag_format: str
) -> None:
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=5, bag_format=bag_format)
    assert main(["bag-info", str(bag.path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["format"] == bag_format
    assert {"topics", "start", "end", "duration_s", "selected"} <= set(info)
    for topic in info["topics"]:
        assert {"name", "type", "count", "rate_hz"} <= set(topic)
    assert info["selected"] == {
        "scan": "/scan",
        "image": "/camera/image_raw",
        "camera_info": "/camera/camera_info",
    }


def test_bag_info_table_names_the_selected_topics(
    shared_data: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = shared_data / "bags" / "leg_tracker" / "negative_2.bag"
    assert main(["bag-info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "/right_scan  sensor_msgs/LaserScan" in out
    assert "lcfusion would use: scan=/left_scan, image=-, camera_info=-" in out


def test_unreadable_bag_is_a_one_line_error(
    shared_data: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = shared_data / "bags" / "ccny_scan_tools" / "demo.bag"
    assert main(["detect-bag", str(path), "--no-camera", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: cannot read bag")
    assert "Traceback" not in err


def test_localisation_only_clusters_every_scan_of_the_old_ccny_bag(
    shared_data: Path, tmp_path: Path
) -> None:
    path = shared_data / "bags" / "ccny_scan_tools" / "demo_indexfixed.bag"
    out = tmp_path / "ccny"
    code = main(
        ["detect-bag", str(path), "--no-camera", "--no-frames", "--quiet", "--out", str(out)]
    )
    assert code == 0
    lines = _lines(out)
    assert len(lines) == 360
    assert all(line["clusters"] for line in lines)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete"
    assert summary["warnings"] == {}


def _leg_recall(bag: Path, out: Path) -> tuple[int, int, int]:
    """(labelled legs matched one-to-one by a cluster centroid within 0.15 m, legs, scans)."""
    lines = _lines(out)
    with BagReader(bag) as reader:
        # Each label message is written just before its scan (their stamps are 0): pair by order.
        labels = [
            np.array([[p.position.x, p.position.y] for p in m.decode().poses]).reshape(-1, 2)
            for m in reader.messages(["/leg_cluster_positions"])
        ]
    assert len(labels) == len(lines)
    summary = RecallSummary()
    for legs, line in zip(labels, lines, strict=True):
        centroids = np.array([c["centroid"] for c in line["clusters"]]).reshape(-1, 2)  # type: ignore[attr-defined]
        summary = summary.add(match_positions(centroids, legs, LEG_RADIUS_M))
    return summary.recalled, summary.labels, summary.scans


@pytest.mark.slow
def test_leg_tracker_labelled_legs_are_found_by_localisation(
    shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    hits = total = 0
    for bag in sorted((shared_data / "bags" / "leg_tracker").glob("positive_*_extracted.bag")):
        out = tmp_path / bag.stem
        argv = ["detect-bag", str(bag), "--no-camera", "--no-frames", "--quiet", "--out", str(out)]
        assert main(argv) == 0
        h, t, scans = _leg_recall(bag, out)
        with capsys.disabled():
            print(f"\n{bag.name}: {scans} scans, leg recall {h}/{t} = {h / t:.4f}")
        hits, total = hits + h, total + t
    recall = hits / total
    with capsys.disabled():
        print(f"leg_tracker positive_*: recall {hits}/{total} = {recall:.4f} (0.15 m)")
    assert total == 1164
    assert recall >= 0.99


@pytest.mark.parametrize("bag_format", BAG_FORMATS)
def test_detect_bag_resume_continues_where_it_stopped(tmp_path: Path, bag_format: str) -> None:
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=6, bag_format=bag_format)
    out = tmp_path / "out"
    argv = ["detect-bag", str(bag.path), "--no-camera", "--quiet", "--out", str(out)]
    assert main([*argv, "--end", "0.25"]) == 0
    assert len(_lines(out)) == 3
    assert main(argv) == 2  # refuses to overwrite
    assert main([*argv, "--resume"]) == 0
    assert [line["index"] for line in _lines(out)] == list(range(6))


@pytest.mark.torch
@pytest.mark.slow
def test_detect_bag_with_the_real_model_recognises_the_photo(tmp_path: Path) -> None:
    pytest.importorskip("torch")
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=4, compressed=True)
    out = tmp_path / "out"
    assert main(["detect-bag", str(bag.path), "--quiet", "--device", "cpu", "--out", str(out)]) == 0
    lines = _lines(out)
    assert len(lines) == 4
    for line in lines:
        (detection,) = line["detections"]  # type: ignore[misc]
        assert detection["distance_m"] == pytest.approx(OBJECT_X_M, abs=0.02)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["mode"] == "detection"
    assert sum(summary["label_counts"].values()) == 4
    if Path(__file__).resolve().parents[2].joinpath("..", "shared", "data", "objects").is_dir():
        assert summary["label_counts"] == {"carton": 4}


@pytest.mark.torch
@pytest.mark.slow
@pytest.mark.parametrize("compressed", [False, True], ids=["rgb8", "jpeg"])
def test_detect_bag_writes_the_same_records_from_ros1_and_ros2_bags_of_one_recording(
    tmp_path: Path, compressed: bool
) -> None:
    pytest.importorskip("torch")
    records = {}
    for bag_format in BAG_FORMATS:
        bag = write_scene_bag(
            tmp_path / f"scene_{bag_format}.bag",
            n_scans=4,
            compressed=compressed,
            bag_format=bag_format,
        )
        out = tmp_path / f"out_{bag_format}"
        argv = ["detect-bag", str(bag.path), "--quiet", "--device", "cpu", "--out", str(out)]
        assert main(argv) == 0
        records[bag_format] = [
            {k: v for k, v in line.items() if k != "timing_ms"} for line in _lines(out)
        ]
    assert len(records["ros1"]) == 4
    assert all(line["detections"] for line in records["ros1"])
    assert records["ros2-sqlite"] == records["ros1"]
    assert records["ros2-mcap"] == records["ros1"]
