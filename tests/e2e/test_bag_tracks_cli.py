"""``lcfusion detect-bag BAG --tracks``: every record carries the confirmed tracks after it."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from tests.bag_scenes import scene_scan, write_scene_bag

from lcfusion.adapters.rosbag import BagWriter
from lcfusion.app.cli import main

ARGS = ["--no-camera", "--no-frames", "--quiet"]


def _records(out: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (out / "detections.jsonl").read_text().splitlines()]


@pytest.fixture
def moving(tmp_path: Path) -> Path:
    """An object receding at 0.2 m/s (0.02 m per 10 Hz scan) in front of a wall."""
    path = tmp_path / "moving.bag"
    with BagWriter(path) as writer:
        for k in range(40):
            writer.write_scan(scene_scan(10.0 + 0.1 * k, object_x_m=1.0 + 0.02 * k))
    return path


def test_tracks_follow_the_contract_and_the_moving_object(moving: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main(["detect-bag", str(moving), *ARGS, "--tracks", "--out", str(out)]) == 0
    records = _records(out)
    assert len(records) == 40
    assert records[0]["tracks"] == []  # a track is confirmed after two scans
    object_ids = set()
    for record in records[2:]:
        tracks = record["tracks"]
        assert isinstance(tracks, list)
        for track in tracks:
            assert set(track) == {
                "id",
                "position",
                "velocity",
                "frame",
                "label",
                "label_confidence",
                "age",
            }
            assert isinstance(track["id"], int)
            assert track["frame"] == "laser"
            assert track["label"] is None  # no camera, no vote
        nearest = min(tracks, key=lambda t: math.hypot(*t["position"]))
        object_ids.add(nearest["id"])
    assert object_ids == {records[2]["tracks"][0]["id"]}  # one id all along
    last = min(records[-1]["tracks"], key=lambda t: math.hypot(*t["position"]))
    assert last["position"] == pytest.approx([1.78, 0.0], abs=0.01)
    assert last["velocity"] == pytest.approx([0.2, 0.0], abs=0.01)
    assert last["age"] == 39
    assert "track" in records[-1]["timing_ms"]


def test_the_tracker_settings_come_from_the_config_file(moving: Path, tmp_path: Path) -> None:
    config = tmp_path / "tracking.yaml"
    config.write_text("tracking:\n  birth_hits: 1\n  gate_m: 0.3\n")
    out = tmp_path / "out"
    argv = ["detect-bag", str(moving), *ARGS, "--tracks", "--config", str(config)]
    assert main([*argv, "--out", str(out)]) == 0
    first = _records(out)[0]
    assert len(first["tracks"]) == len(first["clusters"])  # confirmed at birth
    config.write_text("tracking:\n  birth_hits: 0\n")
    assert main([*argv, "--out", str(tmp_path / "bad")]) == 2


def test_without_tracks_the_records_have_none(moving: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main(["detect-bag", str(moving), *ARGS, "--out", str(out)]) == 0
    assert all("tracks" not in record for record in _records(out))


def test_a_track_carries_its_detections_label(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=6, compressed=True).path
    out = tmp_path / "out"
    assert (
        main(["detect-bag", str(bag), "--no-frames", "--quiet", "--tracks", "--out", str(out)]) == 0
    )
    last = _records(out)[-1]
    (detection,) = last["detections"]
    tracks = last["tracks"]
    assert isinstance(tracks, list)
    nearest = min(tracks, key=lambda t: math.hypot(*t["position"]))
    assert nearest["label"] == detection["label"]
    assert 0.0 < nearest["label_confidence"] <= 1.0


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--resume"], "--tracks cannot be combined with --resume"),
        (["--window", "1"], "--window cannot be combined with --tracks"),
    ],
)
def test_tracks_refuse_what_would_cut_them(
    moving: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    extra: list[str],
    message: str,
) -> None:
    argv = ["detect-bag", str(moving), *ARGS, "--tracks", "--out", str(tmp_path / "o"), *extra]
    assert main(argv) == 2
    assert capsys.readouterr().err.startswith(f"error: {message}")


@pytest.fixture
def driving(tmp_path: Path) -> Path:
    """A robot driving at 0.5 m/s towards a standing object (odometry on /odom, the laser
    0.2 m ahead of base_link on /tf_static): in the laser frame the object comes closer."""
    from lcfusion.core.types import Pose2D, Transform3D

    path = tmp_path / "driving.bag"
    with BagWriter(path) as writer:
        laser_on_base = Transform3D(np.eye(3), np.array([0.2, 0.0, 0.3]), "laser", "base_link")
        writer.write_transforms([laser_on_base], 9.0, static=True)
        for k in range(40):
            stamp = 10.0 + 0.1 * k
            x = 0.05 * k  # the base; the object stands at world x = 3.2
            writer.write_odometry(Pose2D(x, 0.0, 0.0), stamp)
            writer.write_scan(scene_scan(stamp, object_x_m=3.2 - x - 0.2))
    return path


def test_with_odometry_tracks_are_in_odom_and_a_standing_object_stands(
    driving: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    assert main(["detect-bag", str(driving), *ARGS, "--tracks", "--out", str(out)]) == 0
    records = _records(out)
    assert records[-1]["pose"] == pytest.approx([1.95, 0.0, 0.0])
    tracked = [r for r in records if r["tracks"]]
    assert len(tracked) >= 36
    for record in tracked:
        near = min(record["tracks"], key=lambda t: abs(t["position"][1]) + t["position"][0])
        assert near["frame"] == "odom"
        assert near["position"] == pytest.approx([3.2, 0.0], abs=0.03)
        assert math.hypot(*near["velocity"]) < 0.05
    # Without the odometry topic the same object approaches at the robot's speed.
    plain = tmp_path / "plain.bag"
    with BagWriter(plain) as writer:
        for k in range(40):
            writer.write_scan(scene_scan(10.0 + 0.1 * k, object_x_m=3.0 - 0.05 * k))
    out_plain = tmp_path / "plain"
    assert main(["detect-bag", str(plain), *ARGS, "--tracks", "--out", str(out_plain)]) == 0
    last = min(_records(out_plain)[-1]["tracks"], key=lambda t: t["position"][0])
    assert last["frame"] == "laser"
    assert last["velocity"][0] == pytest.approx(-0.5, abs=0.05)
