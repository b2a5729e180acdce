"""``detect-bag --mcap`` and ``demo --mcap`` end to end: the MCAP file matches the run's records.

Every file is read back with the real ``mcap`` reader and every message validated against its
vendored Foxglove schema (:func:`tests.mcap_files.read_mcap`).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from tests.bag_scenes import CAMERA, write_scene_bag
from tests.fakes import FakeClassifier
from tests.mcap_files import McapMessage, read_mcap
from tests.sim_support import require_rendering

from lcfusion.adapters.foxglove.messages import nanoseconds
from lcfusion.app.bag_run import BagRunOptions
from lcfusion.app.bootstrap import detect_bag, evaluate_sim
from lcfusion.app.cli import main
from lcfusion.app.evaluation import EvalSimOptions
from lcfusion.app.pipeline import LocalisationDetector
from lcfusion.core.frames import FrameRecord, FrameResult, SensorFrame
from lcfusion.core.types import Prediction, UInt8Image
from lcfusion.errors import ConfigError

SHORT_LAB = Path(__file__).resolve().parent / "short_lab.yaml"


def _lines(path: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]


def _on(messages: list[McapMessage], topic: str) -> list[McapMessage]:
    return [m for m in messages if m.topic == topic]


def _carton_classifier() -> FakeClassifier:
    return FakeClassifier(lambda _crop: Prediction((("carton", 0.8), ("crate", 0.15))))


def _detected_labels(scene: McapMessage) -> list[str]:
    """The ``label`` metadata of a SceneUpdate's entities that carry a detection."""
    labels = []
    for entity in scene.data["entities"]:
        metadata = {m["key"]: m["value"] for m in entity["metadata"]}
        if "label" in metadata:
            labels.append(metadata["label"])
    return labels


def test_detect_bag_no_camera_writes_one_scene_update_per_processed_scan(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=6)
    out, mcap = tmp_path / "out", tmp_path / "results.mcap"
    argv = ["detect-bag", str(bag.path), "--no-camera", "--mcap", str(mcap), "--out", str(out)]
    assert main([*argv, "--every", "2", "--quiet"]) == 0
    lines = _lines(out / "detections.jsonl")
    assert [line["index"] for line in lines] == [0, 2, 4]
    messages = read_mcap(mcap)
    scenes = _on(messages, "/lcfusion/detections")
    assert {m.schema for m in scenes} == {"foxglove.SceneUpdate"}
    assert len(scenes) == len(lines) == 3
    assert [m.log_time_ns for m in scenes] == [nanoseconds(float(line["stamp"])) for line in lines]  # type: ignore[arg-type]
    log_times = [m.log_time_ns for m in messages]
    assert log_times == sorted(log_times)
    for scene, line in zip(scenes, lines, strict=True):
        clusters = line["clusters"]
        assert isinstance(clusters, list)
        entities = scene.data["entities"]
        assert [e["id"] for e in entities] == [f"cluster-{c['label']}" for c in clusters]
        assert [e["texts"][0]["text"] for e in entities] == [
            f"cluster {c['label']}" for c in clusters
        ]
        for entity, cluster in zip(entities, clusters, strict=True):
            position = entity["cubes"][0]["pose"]["position"]
            assert [position["x"], position["y"]] == pytest.approx(cluster["centroid"])
            assert entity["frame_id"] == "laser"
    assert {m.topic for m in messages} == {
        "/scan",
        "/lcfusion/detections",
        "/lcfusion/annotated_image",
    }
    scan = _on(messages, "/scan")[0].data
    assert scan["frame_id"] == "laser"
    assert len(scan["ranges"]) == 181


def test_detect_bag_mcap_matches_the_detections_and_boxes_of_detections_jsonl(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(
        "lcfusion.app.bootstrap.build_classifier", lambda _config: _carton_classifier()
    )
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=4, compressed=True)
    out, mcap = tmp_path / "out", tmp_path / "results.mcap"
    argv = ["detect-bag", str(bag.path), "--mcap", str(mcap), "--out", str(out), "--quiet"]
    assert main(argv) == 0
    lines = _lines(out / "detections.jsonl")
    messages = read_mcap(mcap)
    scenes = _on(messages, "/lcfusion/detections")
    annotations = _on(messages, "/lcfusion/image_annotations")
    images = _on(messages, "/camera/image")
    assert len(scenes) == len(annotations) == len(images) == len(lines) == 4
    assert len(_on(messages, "/lcfusion/annotated_image")) == 4
    for scene, annotation, image, line in zip(scenes, annotations, images, lines, strict=True):
        detections = line["detections"]
        assert isinstance(detections, list)
        assert detections, "the fake classifier names the object in every pair"
        assert _detected_labels(scene) == [d["label"] for d in detections]
        boxes = [
            [
                min(p["x"] for p in outline["points"]),
                min(p["y"] for p in outline["points"]),
                max(p["x"] for p in outline["points"]),
                max(p["y"] for p in outline["points"]),
            ]
            for outline in annotation.data["points"]
        ]
        assert boxes == [d["box_xyxy"] for d in detections]
        assert [t["text"] for t in annotation.data["texts"]] == [
            f"{d['label']} {d['score']:.2f}" for d in detections
        ]
        stamp = annotation.data["points"][0]["timestamp"]
        image_ns = nanoseconds(float(line["image_stamp"]))  # type: ignore[arg-type]
        assert stamp["sec"] * 1_000_000_000 + stamp["nsec"] == image_ns
        assert image.data["timestamp"] == stamp
        assert image.data["frame_id"] == CAMERA.frame_id
        assert image.data["format"] == "jpeg"
        assert scene.log_time_ns == nanoseconds(float(line["stamp"]))  # type: ignore[arg-type]


def test_mcap_with_resume_is_refused_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=2)
    out, mcap = tmp_path / "out", tmp_path / "results.mcap"
    argv = ["detect-bag", str(bag.path), "--no-camera", "--quiet", "--out", str(out)]
    assert main([*argv, "--resume", "--mcap", str(mcap)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --mcap cannot be combined with --resume: ")
    assert str(mcap) in err
    assert not mcap.exists()
    assert not out.exists()


@pytest.mark.parametrize("where", ["folder", "below a file"])
def test_an_unwritable_mcap_path_is_a_one_line_error_and_costs_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], where: str
) -> None:
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=2)
    out = tmp_path / "out"
    argv = ["detect-bag", str(bag.path), "--no-camera", "--quiet", "--out", str(out)]
    assert main(argv) == 0
    before = (out / "detections.jsonl").read_bytes()
    if where == "folder":
        mcap = tmp_path / "a folder"
        mcap.mkdir()
    else:
        (tmp_path / "file.txt").write_text("not a folder")
        mcap = tmp_path / "file.txt" / "results.mcap"
    again = tmp_path / "again"
    assert main([*argv[:-1], str(again), "--mcap", str(mcap)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: cannot open MCAP file {mcap} for writing")
    assert "Traceback" not in err
    assert not again.exists()
    assert (out / "detections.jsonl").read_bytes() == before


class _StopsAtTheThirdScan:
    """The localisation detector, until the third frame raises ``stop``."""

    def __init__(self, stop: BaseException) -> None:
        self.inner = LocalisationDetector()
        self.stop = stop
        self.calls = 0

    def __call__(self, frame: SensorFrame, /) -> FrameResult:
        self.calls += 1
        if self.calls == 3:
            raise self.stop
        return self.inner(frame)


@pytest.mark.parametrize("stop", [KeyboardInterrupt(), RuntimeError("the detector broke")])
def test_a_run_stopped_by_ctrl_c_or_an_error_leaves_a_finished_mcap(
    tmp_path: Path, stop: BaseException
) -> None:
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=6)
    out, mcap = tmp_path / "out", tmp_path / "results.mcap"
    options = BagRunOptions(out_dir=out, no_camera=True, write_frames=False, mcap_path=mcap)
    with pytest.raises(type(stop)):
        detect_bag(bag.path, options, localiser=_StopsAtTheThirdScan(stop))
    lines = _lines(out / "detections.jsonl")
    scenes = _on(read_mcap(mcap), "/lcfusion/detections")
    assert len(scenes) == len(lines) == 2
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["status"] == ("interrupted" if isinstance(stop, KeyboardInterrupt) else "failed")


class _ListRecorder:
    """A :class:`~lcfusion.core.ports.ResultRecorder` keeping every call."""

    def __init__(self) -> None:
        self.calls: list[tuple[SensorFrame, FrameRecord, UInt8Image | None]] = []
        self.closed = False

    def write(self, frame: SensorFrame, record: FrameRecord, picture: UInt8Image | None) -> None:
        self.calls.append((frame, record, picture))

    def close(self) -> None:
        self.closed = True


@pytest.mark.parametrize("write_frames", [True, False])
def test_the_bag_run_hands_the_recorder_every_record_with_its_picture(
    tmp_path: Path, write_frames: bool
) -> None:
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=3)
    recorder = _ListRecorder()
    options = BagRunOptions(out_dir=tmp_path / "out", write_frames=write_frames)
    detect_bag(bag.path, options, classifier=_carton_classifier(), recorder=recorder)
    assert recorder.closed
    lines = _lines(tmp_path / "out" / "detections.jsonl")
    assert [record.index for _, record, _ in recorder.calls] == [line["index"] for line in lines]
    for frame, record, picture in recorder.calls:
        assert frame.stamp_s == record.result.stamp_s
        assert frame.image is not None
        assert picture is not None  # drawn for the recorder even without --frames
        assert picture.shape == frame.image.shape


@pytest.mark.sim
def test_demo_mcap_holds_the_pose_frames_and_one_scene_update_per_detections_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    require_rendering()
    monkeypatch.setattr(
        "lcfusion.app.bootstrap.build_classifier", lambda _config: _carton_classifier()
    )
    out, mcap = tmp_path / "demo", tmp_path / "demo.mcap"
    argv = ["demo", str(SHORT_LAB), "--seconds", "1.5", "--out", str(out), "--mcap", str(mcap)]
    main([*argv, "--headless", "--quiet", "--no-video"])
    lines = _lines(out / "detections.jsonl")
    messages = read_mcap(mcap)
    scenes = _on(messages, "/lcfusion/detections")
    assert len(lines) >= 3
    assert len(scenes) == len(lines)
    assert [m.log_time_ns for m in scenes] == [nanoseconds(float(line["stamp"])) for line in lines]  # type: ignore[arg-type]
    for scene, line in zip(scenes, lines, strict=True):
        detections = line["detections"]
        assert isinstance(detections, list)
        assert _detected_labels(scene) == [d["label"] for d in detections]
    poses = _on(messages, "/odom_pose")
    assert len(poses) == len(lines)
    for pose, line in zip(poses, lines, strict=True):
        x, y, _ = line["pose"]  # type: ignore[misc]
        assert pose.data["frame_id"] == "odom"
        assert [
            pose.data["pose"]["position"]["x"],
            pose.data["pose"]["position"]["y"],
        ] == pytest.approx([x, y])
    edges = {m.data["child_frame_id"]: m.data["parent_frame_id"] for m in _on(messages, "/tf")}
    assert edges == {"laser": "base_link", "camera_optical": "base_link", "base_link": "odom"}
    assert len(_on(messages, "/camera/image")) == len(lines)
    assert len(_on(messages, "/lcfusion/annotated_image")) == len(lines)


@pytest.mark.sim
def test_eval_sim_mcap_writes_one_file_per_scene_and_preset_matching_its_records(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    require_rendering()
    monkeypatch.setattr(
        "lcfusion.app.bootstrap.build_classifier", lambda _config: _carton_classifier()
    )
    out = tmp_path / "eval"
    argv = ["eval", "sim", "--scenes", "1", "--seed", "0", "--out", str(out), "--mcap", "--quiet"]
    assert main(argv) == 0
    (scene,) = sorted((out / "scenes").iterdir())
    for preset in ("thesis", "lcfusion"):
        lines = _lines(scene / f"detections_{preset}.jsonl")
        messages = read_mcap(scene / f"detections_{preset}.mcap")
        scenes = _on(messages, "/lcfusion/detections")
        assert len(lines) > 0
        assert len(scenes) == len(lines)
        for update, line in zip(scenes, lines, strict=True):
            detections = line["detections"]
            assert isinstance(detections, list)
            assert _detected_labels(update) == [d["label"] for d in detections]
        assert len(_on(messages, "/camera/image")) == len(lines)
        assert len(_on(messages, "/lcfusion/image_annotations")) == len(lines)


def test_eval_sim_mcap_without_an_output_folder_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="--mcap needs an output folder"):
        evaluate_sim(EvalSimOptions(scenes=1, out_dir=None, mcap=True))
