"""The demo's wiring: scenario → mission and detector settings, the recorder, the report.

The runs here use a scripted classifier (tests.fakes.FakeClassifier) on the shortened lab,
so they need MuJoCo with a headless renderer but no network weights.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from tests.fakes import FakeClassifier
from tests.sim_support import require_rendering

from lcfusion.adapters.sim import load_scenario
from lcfusion.app.bootstrap import run_demo
from lcfusion.app.demo import DemoOptions, detector_config_for, mission_config_for
from lcfusion.core.types import Prediction

SHORT_LAB = Path(__file__).resolve().parents[1] / "e2e" / "short_lab.yaml"


@pytest.fixture(scope="module")
def sim_and_renderer() -> None:
    """Skip unless MuJoCo renders headless."""
    require_rendering()


def _always(label: str, probability: float = 0.9) -> FakeClassifier:
    return FakeClassifier(
        lambda _crop: Prediction(((label, probability), ("other", 1.0 - probability))),
        labels=(label, "other", "espresso"),
    )


def test_mission_settings_come_from_the_scenario() -> None:
    scenario = load_scenario("thesis_lab")
    config = mission_config_for(scenario, seconds=42.0)
    assert config.goal == pytest.approx((5.0, 5.2, math.radians(15.0)))
    assert config.controller.control_period_s == pytest.approx(1.0 / 30.0)
    assert config.controller.goal.xy_tolerance_m == 0.1
    assert config.controller.goal.yaw_tolerance_rad == pytest.approx(math.radians(5.0))
    assert config.interest.labels == ("espresso",)
    assert config.interest.dwell_s == 10.0
    assert config.interest.max_distance_m == 2.0
    assert config.timeout_s == 42.0
    assert mission_config_for(scenario).timeout_s == scenario.mission.time_limit_s


def test_detector_boxes_stand_on_the_floor_below_the_scenario_laser() -> None:
    config = detector_config_for(load_scenario("thesis_lab"))
    proposals = config.pipeline.proposals
    assert proposals.height_unit == "m"
    assert proposals.anchor == "floor"
    assert proposals.laser_height_m == 0.3
    assert config.pipeline.interest_labels == ()
    assert config.model.name == "efficientnet_lite0"


def _frames(path: Path) -> list[tuple[float, list[str]]]:
    records = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]
    return [(r["stamp"], [d["label"] for d in r["detections"]]) for r in records]


@pytest.mark.sim
@pytest.mark.usefixtures("sim_and_renderer")
def test_parallel_detection_matches_serial_one_camera_frame_later(tmp_path: Path) -> None:
    results = {}
    for parallel in (False, True):
        out = tmp_path / ("parallel" if parallel else "serial")
        options = DemoOptions(
            scenario=SHORT_LAB,
            out_dir=out,
            seconds=6.0,
            video=False,
            progress=False,
            parallel=parallel,
        )
        results[parallel] = (run_demo(options, classifier=_always("espresso")), out)
    (serial, serial_out), (parallel, parallel_out) = results[False], results[True]
    # A frame detected in both modes gives the same detections (the two runs dwell at
    # different times, so a few frames are detected in one mode only).
    ours = dict(_frames(serial_out / "detections.jsonl"))
    theirs = dict(_frames(parallel_out / "detections.jsonl"))
    common = set(ours) & set(theirs)
    assert len(common) >= 0.8 * len(ours)
    assert all(ours[stamp] == theirs[stamp] for stamp in common)
    (first_serial, *_), (first_parallel, *_) = serial.mission.stops, parallel.mission.stops
    assert first_parallel.t_start == pytest.approx(first_serial.t_start + 0.1, abs=1e-6)
    assert first_parallel.label == first_serial.label == "espresso"
    assert len(parallel.mission.stops) == len(serial.mission.stops)


@pytest.mark.sim
@pytest.mark.usefixtures("sim_and_renderer")
def test_a_run_without_the_expected_stop_fails_its_report(tmp_path: Path) -> None:
    options = DemoOptions(
        scenario=SHORT_LAB, out_dir=tmp_path, seconds=4.0, video=False, progress=False
    )
    result = run_demo(options, classifier=_always("carton"))
    assert not result.passed
    assert result.mission.stops == []
    (check,) = result.score.objects
    assert (check.label, check.stopped, check.stop_label) == ("espresso", False, None)
    report = json.loads((tmp_path / "report.json").read_text(encoding="utf-8"))
    assert report["stops"] == []
    assert report["goal_reached"] is False
    text = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "| stop at espresso_box (espresso) | **FAIL** | no stop" in text
    assert "Overall: **FAIL**" in text


@pytest.mark.sim
@pytest.mark.usefixtures("sim_and_renderer")
def test_demo_tracks_objects_in_the_odometry_frame_and_stops_once_per_track(
    tmp_path: Path,
) -> None:
    options = DemoOptions(
        scenario=SHORT_LAB, out_dir=tmp_path, seconds=12.0, video=False, progress=False
    )
    result = run_demo(options, classifier=_always("espresso"))
    records = [json.loads(x) for x in (tmp_path / "detections.jsonl").read_text().splitlines()]
    assert all(track["frame"] == "odom" for r in records for track in r["tracks"])

    # The espresso box (centre (2.0, -0.3), 0.6 m square) is one track that stays on it: the
    # centroid of the faces the laser sees, inside the box's footprint, about at rest.
    def inside(track: dict[str, list[float]]) -> bool:
        x, y = track["position"]
        return abs(x - 2.0) <= 0.4 and abs(y + 0.3) <= 0.4

    first = next(r for r in records if any(inside(t) for t in r["tracks"]))
    box_id = next(t["id"] for t in first["tracks"] if inside(t))
    on_box = [t for r in records for t in r["tracks"] if t["id"] == box_id]
    assert len(on_box) >= 0.8 * (len(records) - records.index(first))
    assert all(inside(t) for t in on_box)
    speeds = sorted(math.hypot(*t["velocity"]) for t in on_box)
    assert speeds[len(speeds) // 2] < 0.1
    assert on_box[-1]["label"] == "espresso"
    ids = {d["track_id"] for r in records for d in r["detections"] if "track_id" in d}
    assert box_id in ids
    # One stop at the box (its track confirmed after the stop takes the stop over), and no
    # track stopped at twice.
    stop_tracks = []
    at_box = 0
    for stop in result.mission.stops:
        at = min(records, key=lambda r: abs(r["stamp"] - stop.t_start))
        [found] = [d for d in at["detections"] if d["label"] == stop.label]
        cluster = next(c for c in at["clusters"] if c["label"] == found["cluster"])
        x, y, theta = at["pose"]
        cx, cy = cluster["centroid"][0] + 0.1, cluster["centroid"][1]  # laser 0.1 m ahead
        world = (x + math.cos(theta) * cx - math.sin(theta) * cy,
                 y + math.sin(theta) * cx + math.cos(theta) * cy)  # fmt: skip
        at_box += inside({"position": list(world)})
        if "track_id" in found:
            stop_tracks.append(found["track_id"])
    assert at_box == 1
    assert len(set(stop_tracks)) == len(stop_tracks)


@pytest.mark.sim
@pytest.mark.usefixtures("sim_and_renderer")
def test_demo_without_tracks_writes_no_tracks(tmp_path: Path) -> None:
    options = DemoOptions(
        scenario=SHORT_LAB, out_dir=tmp_path, seconds=3.0, video=False, progress=False,
        tracks=False,
    )  # fmt: skip
    run_demo(options, classifier=_always("espresso"))
    records = [json.loads(x) for x in (tmp_path / "detections.jsonl").read_text().splitlines()]
    assert records
    assert all("tracks" not in r for r in records)
    assert all("track_id" not in d for r in records for d in r["detections"])
