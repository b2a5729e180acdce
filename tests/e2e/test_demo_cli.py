"""``lcfusion demo`` and ``lcfusion record-sim`` end to end on a shortened lab scenario.

These run the real thing: MuJoCo rendering headless, the offline EfficientNet-Lite0, the
navigation controller and the mission (about 15 s of sim time each).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from lcfusion.app.cli import main

SHORT_LAB = Path(__file__).resolve().parent / "short_lab.yaml"
CONTRACT_KEYS = {
    "goal_reached",
    "final_pose",
    "stops",
    "collisions",
    "sim_seconds",
    "wall_seconds",
}


def _jsonl(path: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]


def _by_stamp(path: Path) -> dict[float, dict[str, object]]:
    frames = {}
    for frame in _jsonl(path):
        stamp = frame["stamp"]
        assert isinstance(stamp, float)
        frames[round(stamp, 4)] = frame
    return frames


@pytest.mark.sim
@pytest.mark.torch
@pytest.mark.slow
@pytest.mark.usefixtures("sim_ready")
def test_demo_reaches_the_goal_and_stops_at_the_espresso_box(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    code = main(["demo", str(SHORT_LAB), "--out", str(out), "--headless", "--quiet"])
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert set(report) == CONTRACT_KEYS
    assert report["goal_reached"] is True
    x, y, _ = report["final_pose"]
    assert abs(x - 3.8) < 0.2
    assert abs(y - 1.0) < 0.2
    assert report["collisions"] == 0
    (stop,) = report["stops"]
    assert set(stop) == {"label", "t_start", "t_end", "distance_m", "image"}
    assert stop["label"] == "espresso"
    assert stop["t_end"] - stop["t_start"] == pytest.approx(3.0, abs=0.1)
    assert 0.5 < stop["distance_m"] <= 2.0
    assert (out / stop["image"]).stat().st_size > 10_000
    assert report["sim_seconds"] < 40.0
    assert code == 0
    assert "**PASS**" in (out / "report.md").read_text(encoding="utf-8")
    with (out / "trajectory.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == ["t_s", "x_m", "y_m", "theta_rad", "v_mps", "omega_radps", "mode"]
    assert {row["mode"] for row in rows} >= {"dwell", "goal_reached"}
    frames = _jsonl(out / "detections.jsonl")
    assert frames
    assert {"stamp", "clusters", "detections", "timing_ms", "pose"} <= set(frames[0])
    for name in ("trajectory.png", "pose.png", "velocity.png", "clusters/stop_00.png"):
        assert (out / name).stat().st_size > 5_000, name
    assert (out / "camera.mp4").stat().st_size > 50_000


@pytest.mark.sim
@pytest.mark.torch
@pytest.mark.slow
@pytest.mark.usefixtures("sim_ready")
@pytest.mark.parametrize(
    ("bag_format", "name"), [("ros1", "run.bag"), ("ros2-sqlite", "run"), ("ros2-mcap", "run")]
)
def test_a_recorded_sim_bag_reproduces_the_demo_detections(
    tmp_path: Path, bag_format: str, name: str
) -> None:
    from lcfusion.adapters.rosbag import BagReader
    from lcfusion.adapters.sim import load_scenario
    from lcfusion.app.bag_run import BagRunOptions
    from lcfusion.app.bootstrap import detect_bag
    from lcfusion.app.config import load_detector_config
    from lcfusion.app.demo import detector_config_for

    bag = tmp_path / name
    demo = tmp_path / "demo"
    argv = ["record-sim", str(SHORT_LAB), "--out", str(bag), "--report", str(demo), "--quiet"]
    assert main([*argv, "--format", bag_format]) == 0
    with BagReader(bag) as reader:
        assert reader.format == bag_format
        counts = {topic.name: topic.count for topic in reader.topics()}
    assert {
        "/scan",
        "/camera/image_raw",
        "/camera/camera_info",
        "/odom",
        "/tf",
        "/tf_static",
    } <= set(counts)
    assert counts["/scan"] > counts["/camera/image_raw"] > 0
    assert counts["/camera/camera_info"] == counts["/camera/image_raw"]
    assert counts["/odom"] == counts["/tf"] == counts["/scan"]
    config = detector_config_for(load_scenario(SHORT_LAB))
    assert load_detector_config(tmp_path / f"{name}.detector.yaml") == config
    replay = tmp_path / "replay"
    detect_bag(bag, BagRunOptions(out_dir=replay, write_frames=False), config)
    demo_frames = _by_stamp(demo / "detections.jsonl")
    bag_frames = _by_stamp(replay / "detections.jsonl")
    common = sorted(set(demo_frames) & set(bag_frames))
    assert len(common) == len(demo_frames)
    for stamp in common:
        ours, theirs = demo_frames[stamp]["detections"], bag_frames[stamp]["detections"]
        assert isinstance(ours, list)
        assert isinstance(theirs, list)
        assert [d["label"] for d in ours] == [d["label"] for d in theirs], stamp
        for a, b in zip(ours, theirs, strict=True):
            assert a["distance_m"] == pytest.approx(b["distance_m"], abs=1e-3)
            assert all(abs(p - q) <= 1 for p, q in zip(a["box_xyxy"], b["box_xyxy"], strict=True))


def test_a_bad_scenario_is_a_one_line_error_naming_the_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "name: bad\nmission: {goal: {x_m: 3, y_m: 0}}\n"
        "obstacles: [{position_m: [1, 1], size: 3, geometry: {shape: box, size_m: [1, 1, 1]}}]\n"
    )
    assert main(["demo", str(bad), "--out", str(tmp_path / "out"), "--headless"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {bad}: field 'obstacles.0.size': unknown key (got 3)")
    assert "Traceback" not in err


def test_demo_list_prints_the_bundled_scenarios(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--list"]) == 0
    assert capsys.readouterr().out.split() == [
        "aruco_box",
        "cluttered_room",
        "corridor",
        "thesis_lab",
    ]


def test_without_a_display_the_demo_falls_back_to_headless(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from lcfusion.app.cli.demo import _live_view

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert _live_view(headless=True) is None
    assert _live_view(headless=False) is None
    assert "running headless" in capsys.readouterr().err


def test_record_sim_refuses_to_overwrite_a_bag(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "run.bag"
    bag.write_bytes(b"")
    assert main(["record-sim", str(SHORT_LAB), "--out", str(bag), "--quiet"]) == 2
    assert "does not overwrite bags" in capsys.readouterr().err


def test_record_sim_offers_every_format_the_bag_writer_writes() -> None:
    from lcfusion.adapters.rosbag import BAG_FORMATS
    from lcfusion.app.cli import build_parser

    parser = build_parser()
    args = parser.parse_args(["record-sim", "--out", "x"])
    assert args.format == "ros1"
    for bag_format in BAG_FORMATS:
        assert parser.parse_args(["record-sim", "--out", "x", "--format", bag_format]).format
    with pytest.raises(SystemExit):
        parser.parse_args(["record-sim", "--out", "x", "--format", "ros3"])
