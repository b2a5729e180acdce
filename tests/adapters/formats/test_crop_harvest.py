"""The crop harvest: each detection's voted crop as a PNG with its sidecar, by track or label."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from tests.bag_scenes import scene_scan
from tests.fakes import detection_at

from lcfusion.adapters.formats.crop_harvest import CropHarvester, crop_group
from lcfusion.adapters.formats.image import load_image_rgb
from lcfusion.core.frames import FrameRecord, FrameResult, SensorFrame
from lcfusion.core.tracking import Track
from lcfusion.core.types import BoxProposal
from lcfusion.errors import FormatError


def frame_image() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)


def test_each_detection_becomes_its_crop_and_sidecar_grouped_by_track(tmp_path: Path) -> None:
    image = frame_image()
    tracked = replace(
        detection_at("espresso", 1.8, 2.1, 0.25), box=BoxProposal(10, 5, 30, 25), track_id=7
    )
    loose = replace(detection_at("Egyptian cat", 0.9, 3.0), box=BoxProposal(0, 0, 8, 16))
    record = FrameRecord(FrameResult(12.5, detections=(tracked, loose)), 3, image_stamp_s=12.49)
    harvester = CropHarvester(tmp_path / "crops")
    harvester.write(SensorFrame(12.5, scene_scan(12.5), image), record, None)
    harvester.close()
    assert harvester.written == 2
    crop = tmp_path / "crops" / "track-0007" / "000003_00.png"
    np.testing.assert_array_equal(load_image_rgb(crop), image[5:25, 10:30])
    sidecar = json.loads(crop.with_suffix(".json").read_text())
    assert sidecar == {
        "stamp_s": 12.5,
        "image_stamp_s": 12.49,
        "frame": 3,
        "detection": 0,
        "cluster": 0,
        "track_id": 7,
        "distance_m": 2.1,
        "bearing_rad": 0.25,
        "label": "espresso",
        "score": 1.8,
        "probability": 1.8,
        "box_px": [10, 5, 30, 25],
        "reported_box_px": [10, 5, 30, 25],
    }
    other = tmp_path / "crops" / "label-Egyptian_cat" / "000003_01.png"
    np.testing.assert_array_equal(load_image_rgb(other), image[0:16, 0:8])
    assert json.loads(other.with_suffix(".json").read_text())["track_id"] is None


def test_a_refined_detection_gives_the_crop_its_label_was_voted_on(tmp_path: Path) -> None:
    image = frame_image()
    detection = replace(
        detection_at("carton", 1.0, 1.0),
        box=BoxProposal(12, 10, 30, 40),
        voted_box=BoxProposal(10, 20, 32, 48),
    )
    record = FrameRecord(FrameResult(1.0, detections=(detection,)), 0)
    CropHarvester(tmp_path).write(SensorFrame(1.0, scene_scan(1.0), image), record, None)
    crop = tmp_path / "label-carton" / "000000_00.png"
    np.testing.assert_array_equal(load_image_rgb(crop), image[20:48, 10:32])
    sidecar = json.loads(crop.with_suffix(".json").read_text())
    assert sidecar["box_px"] == [10, 20, 32, 48]
    assert sidecar["reported_box_px"] == [12, 10, 30, 40]


def test_a_tracked_crop_carries_its_tracks_position(tmp_path: Path) -> None:
    track = Track(7, (2.0, -0.3), (0.0, 0.0), "odom", 4, 4, 0, 0, "carton", 1.0)
    detection = replace(detection_at("carton", 1.0, 1.0), box=BoxProposal(0, 0, 4, 4), track_id=7)
    record = FrameRecord(FrameResult(1.0, detections=(detection,)), 0, tracks=(track,))
    CropHarvester(tmp_path).write(SensorFrame(1.0, scene_scan(1.0), frame_image()), record, None)
    sidecar = json.loads((tmp_path / "track-0007" / "000000_00.json").read_text())
    assert sidecar["track_position_m"] == [2.0, -0.3]
    assert sidecar["track_frame"] == "odom"


def test_frames_without_an_image_or_a_record_index_are_handled(tmp_path: Path) -> None:
    harvester = CropHarvester(tmp_path)
    detection = replace(detection_at("carton", 1.0, 1.0), box=BoxProposal(0, 0, 4, 4))
    record = FrameRecord(FrameResult(1.0, detections=(detection,)))
    harvester.write(SensorFrame(1.0, scene_scan(1.0)), record, None)  # scan only
    harvester.write(SensorFrame(2.0, scene_scan(2.0), frame_image()), record, None)
    assert harvester.written == 1
    assert (tmp_path / "label-carton" / "000001_00.png").is_file()  # numbered by arrival


@pytest.mark.parametrize(
    ("label", "folder"),
    [("crash helmet", "label-crash_helmet"), ("../x", "label-.._x"), ("%%", "label-none")],
)
def test_labels_become_safe_folder_names(label: str, folder: str) -> None:
    assert crop_group(detection_at(label, 1.0, 1.0)) == folder


def test_a_harvest_folder_that_is_a_file_is_refused(tmp_path: Path) -> None:
    (tmp_path / "crops").write_text("x")
    with pytest.raises(FormatError, match="is a file"):
        CropHarvester(tmp_path / "crops")
