"""``lcfusion eval sim`` and ``lcfusion eval bag`` end to end.

``eval sim`` runs the real thing: generated scenes rendered headless in MuJoCo, ground truth
from segmentation renders, both presets with the offline EfficientNet-Lite0. ``eval bag``
reads the real leg_tracker bags of ``../shared/data/bags`` (skipped where they are absent).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from tests.e2e.golden_bags import ros2_twin

from lcfusion.adapters.sim.scenario import load_scenario
from lcfusion.app.cli import main

SHORT_LAB = Path(__file__).resolve().parent / "short_lab.yaml"
HEADLINE = {
    "precision",
    "recall",
    "f1",
    "label_accuracy",
    "distance_error_m_median",
    "bearing_error_deg_median",
    "box_iou_mean",
    "box_iou_ge_0_7",
    "label_changes_per_min",
    "frames",
    "objects",
    "mota",
    "motp_m",
    "idf1",
    "id_switches",
    "label_accuracy_per_frame",
    "track_label_accuracy",
    "track_label_changes_per_min",
}


def _last_json(capsys: pytest.CaptureFixture[str]) -> dict[str, object]:
    lines = capsys.readouterr().out.strip().splitlines()
    document = json.loads(lines[-1])
    assert isinstance(document, dict)
    return document


def _stamps(path: Path) -> list[float]:
    return [json.loads(line)["stamp"] for line in path.read_text().splitlines()]


@pytest.mark.sim
@pytest.mark.torch
@pytest.mark.slow
@pytest.mark.usefixtures("sim_ready")
def test_eval_sim_scores_both_presets_and_writes_truth_beside_the_detections(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "eval"
    assert main(["eval", "sim", "--scenes", "2", "--seed", "0", "--out", str(out), "--json"]) == 0
    presets = _last_json(capsys)["presets"]
    assert isinstance(presets, dict)
    assert list(presets) == ["thesis", "lcfusion"]
    for figures in presets.values():
        assert set(figures) >= HEADLINE
        assert figures["frames"] > 0
        assert figures["objects"] > 0
        assert 0.0 < figures["mota"] <= 1.0
        assert 0.0 < figures["idf1"] <= 1.0
        assert figures["motp_m"] < 0.3
        assert figures["label_accuracy_per_frame"] == figures["label_accuracy"]
    assert presets["thesis"]["frames"] == presets["lcfusion"]["frames"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert [s["kind"] for s in metrics["scenes"]] == ["static", "drive"]
    assert metrics["presets"]["thesis"]["config"]["pipeline"]["clustering"]["backend"] == "sklearn"
    report = (out / "report.md").read_text()
    assert "| thesis |" in report
    assert "| lcfusion |" in report
    assert "## Tracks" in report
    assert metrics["presets"]["lcfusion"]["mota"] == presets["lcfusion"]["mota"]
    assert "lcfusion eval sim --scenes 2 --seed 0" in report
    for plot in ("confusion_thesis", "iou_histogram", "distance_error", "class_precision_recall"):
        assert (out / "plots" / f"{plot}.png").stat().st_size > 0
    assert list((out / "gallery").glob("*.png"))
    for scene in sorted((out / "scenes").iterdir()):
        truth = _stamps(scene / "ground_truth.jsonl")
        assert truth
        assert _stamps(scene / "detections_thesis.jsonl") == truth
        assert _stamps(scene / "detections_lcfusion.jsonl") == truth
        first = json.loads((scene / "ground_truth.jsonl").read_text().splitlines()[0])
        assert {"id", "label", "range_m", "box_xyxy", "visible_fraction"} <= set(
            first["objects"][0]
        )
        reloaded = load_scenario(scene / "scenario.yaml")
        assert reloaded.name == scene.name


@pytest.mark.sim
@pytest.mark.torch
@pytest.mark.slow
@pytest.mark.usefixtures("sim_ready")
def test_a_scenario_without_a_goal_is_evaluated_at_its_start_pose(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = yaml.safe_load(SHORT_LAB.read_text())
    del data["mission"]
    data["objects"][0]["texture"] = {"skimage": "coffee"}
    scenario = tmp_path / "held.yaml"
    scenario.write_text(yaml.safe_dump(data))
    out = tmp_path / "eval"
    args = ["eval", "sim", "--scenario", str(scenario), "--preset", "lcfusion", "--json"]
    assert main([*args, "--out", str(out)]) == 0
    presets = _last_json(capsys)["presets"]
    assert isinstance(presets, dict)
    assert list(presets) == ["lcfusion"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["scenes"] == [{"name": "short_lab", "kind": "held", "frames": 10}]
    truth = [json.loads(line) for line in (out / "scenes/short_lab/ground_truth.jsonl").open()]
    poses = {tuple(round(v, 6) for v in frame["pose"]) for frame in truth}
    assert poses == {(0.0, 0.0, 0.0)}
    espresso = next(o for o in truth[0]["objects"] if o["label"] == "espresso")
    assert espresso["in_view"]
    assert presets["lcfusion"]["recall"] == 1.0


@pytest.mark.sim
@pytest.mark.torch
@pytest.mark.slow
@pytest.mark.usefixtures("sim_ready")
def test_a_scenario_with_a_goal_is_evaluated_along_its_mission_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "eval"
    args = ["eval", "sim", "--scenario", str(SHORT_LAB), "--preset", "thesis", "--json"]
    assert main([*args, "--out", str(out), "--gallery", "0"]) == 0
    assert _last_json(capsys)["presets"]
    metrics = json.loads((out / "metrics.json").read_text())
    (scene,) = metrics["scenes"]
    assert scene["kind"] == "mission"
    truth = [json.loads(line) for line in (out / "scenes/short_lab/ground_truth.jsonl").open()]
    assert len(truth) == scene["frames"] > 20
    assert truth[-1]["pose"][0] > 3.0  # the robot drove most of the 3.8 m towards the goal
    assert not list((out / "gallery").glob("*.png"))


def test_a_bad_config_is_a_one_line_error_naming_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("pipeline: {selection: nearest}\n")
    assert main(["eval", "sim", "--scenes", "1", "--config", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ")
    assert "bad.yaml" in err
    assert "selection" in err


def test_nothing_to_evaluate_is_an_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["eval", "sim", "--scenes", "0", "--out", str(tmp_path)]) == 2
    assert "nothing to evaluate" in capsys.readouterr().err


def test_eval_bag_of_a_missing_file_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["eval", "bag", str(tmp_path / "none.bag"), "--labels", "/x"]) == 2
    assert capsys.readouterr().err.startswith("error: ")


def test_eval_bag_recalls_the_labelled_legs(
    leg_tracker: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = leg_tracker / "positive_1_extracted.bag"
    assert main(["eval", "bag", str(bag), "--labels", "/leg_cluster_positions", "--json"]) == 0
    document = _last_json(capsys)
    assert document["scans"] == 197
    recall = document["recall"]
    assert isinstance(recall, float)
    assert 0.9 < recall <= 1.0
    assert isinstance(document["unlabelled_clusters_per_scan"], float)


def test_eval_bag_without_labels_counts_clusters_on_every_scan_topic(
    leg_tracker: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = leg_tracker / "negative_2.bag"
    assert main(["eval", "bag", str(bag), "--preset", "thesis", "--json"]) == 0
    document = _last_json(capsys)
    assert document["scans"] == 1304
    assert document["recall"] is None
    assert document["clusters_per_scan"] > 0


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_eval_bag_of_a_ros2_twin_gives_the_ros1_figures(
    leg_tracker: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], storage: str
) -> None:
    bag = leg_tracker / "positive_1_extracted.bag"
    twin = ros2_twin(bag, tmp_path / "twin", storage)
    assert main(["eval", "bag", str(bag), "--labels", "/leg_cluster_positions", "--json"]) == 0
    ros1 = _last_json(capsys)
    assert main(["eval", "bag", str(twin), "--labels", "/leg_cluster_positions", "--json"]) == 0
    ros2 = _last_json(capsys)
    volatile = ("bag", "wall_s", "scans_per_s", "timing_ms")
    assert {k: v for k, v in ros2.items() if k not in volatile} == {
        k: v for k, v in ros1.items() if k not in volatile
    }


@pytest.mark.slow
def test_eval_bag_tracks_cover_at_least_95_percent_of_the_labelled_legs(
    leg_tracker: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    covered = labels = switches = 0
    for bag in sorted(leg_tracker.glob("positive_*_extracted.bag")):
        argv = ["eval", "bag", str(bag), "--labels", "/leg_cluster_positions", "--tracks"]
        assert main([*argv, "--json"]) == 0
        tracks = _last_json(capsys)["tracks"]
        assert isinstance(tracks, dict)
        assert set(tracks) == {
            "coverage", "labels", "covered", "id_switches", "identities", "tracks"
        }  # fmt: skip
        covered += tracks["covered"]
        labels += tracks["labels"]
        switches += tracks["id_switches"]
    assert labels == 1164
    print(f"\nleg_tracker positive_*: {covered}/{labels} legs covered by a track "
          f"({covered / labels:.3f}), {switches} id switches")  # fmt: skip
    assert covered / labels >= 0.95


def test_eval_bag_tracks_need_one_scan_topic(
    leg_tracker: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["eval", "bag", str(leg_tracker / "negative_2.bag"), "--tracks"]) == 2
    err = capsys.readouterr().err
    assert "--tracks follows one laser" in err
    assert "--scan-topic" in err


@pytest.mark.sim
@pytest.mark.torch
@pytest.mark.slow
@pytest.mark.usefixtures("sim_ready")
def test_eval_sim_with_walkers_tracks_them_and_names_the_option_in_the_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "eval"
    argv = ["eval", "sim", "--scenes", "2", "--walkers", "1", "--out", str(out), "--json"]
    assert main([*argv, "--preset", "lcfusion"]) == 0
    figures = _last_json(capsys)["presets"]["lcfusion"]
    assert isinstance(figures, dict)
    assert 0.0 < figures["mota"] <= 1.0
    for scene in ("scene_000", "scene_001"):
        scenario = load_scenario(out / "scenes" / scene / "scenario.yaml", goal_optional=True)
        [walker] = [o for o in scenario.obstacles if o.path is not None]
        assert walker.position_at(0.0) != walker.position_at(2.0)
    assert "--walkers 1" in (out / "report.md").read_text()


def test_eval_sim_refuses_a_negative_number_of_walkers(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["eval", "sim", "--scenes", "1", "--walkers", "-1", "--out", str(tmp_path)]) == 2
    assert "--walkers must be 0 or more" in capsys.readouterr().err


@pytest.mark.sim
@pytest.mark.torch
@pytest.mark.slow
@pytest.mark.usefixtures("sim_ready")
def test_without_motmetrics_the_tracking_figures_are_null_and_a_note_says_why(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from lcfusion.app import bootstrap

    monkeypatch.setattr(bootstrap, "_mot_accumulator", lambda: None)
    argv = ["eval", "sim", "--scenes", "1", "--preset", "lcfusion", "--out", str(tmp_path)]
    assert main([*argv, "--json"]) == 0
    captured = capsys.readouterr()
    figures = json.loads(captured.out.strip().splitlines()[-1])["presets"]["lcfusion"]
    assert (figures["mota"], figures["idf1"], figures["id_switches"]) == (None, None, None)
    assert "note: no tracking figures: they need motmetrics" in captured.err
    assert figures["recall"] is not None
