"""The bag runner: outputs, synchronisation, bad messages, interruption and resume."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from tests.bag_scenes import (
    CAMERA,
    EXTRINSIC,
    OBJECT_X_M,
    scene_image,
    scene_scan,
    write_messy_bag,
    write_scene_bag,
)
from tests.fakes import FakeClassifier

from lcfusion.adapters.rosbag import BagWriter
from lcfusion.app.bag_run import BagRunOptions, BagRunSummary, latency_percentiles
from lcfusion.app.bootstrap import detect_bag
from lcfusion.app.pipeline import LocalisationDetector
from lcfusion.core.frames import FrameResult, SensorFrame
from lcfusion.core.ports import FrameDetector
from lcfusion.core.types import CameraModel, Extrinsic, Prediction, UInt8Image
from lcfusion.errors import BagError, ConfigError


def _carton(_: UInt8Image) -> Prediction:
    return Prediction((("carton", 0.8), ("crate", 0.15)))


def _run_carton(bag_path: Path, options: BagRunOptions) -> BagRunSummary:
    """Run ``bag_path`` through the full pipeline with a classifier that always says carton."""
    return detect_bag(bag_path, options, classifier=FakeClassifier(_carton))


def _lines(out: Path) -> list[dict[str, object]]:
    text = (out / "detections.jsonl").read_text(encoding="utf-8")
    return [json.loads(line) for line in text.splitlines()]


def _summary(out: Path) -> dict[str, object]:
    return json.loads((out / "summary.json").read_text(encoding="utf-8"))  # type: ignore[no-any-return]


def test_detection_run_finds_the_object_in_every_pair(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=8)
    fake = FakeClassifier(_carton)
    out = tmp_path / "out"
    summary = detect_bag(bag.path, BagRunOptions(out_dir=out), classifier=fake)
    lines = _lines(out)
    assert [line["index"] for line in lines] == list(range(8))
    assert [line["stamp"] for line in lines] == pytest.approx(bag.scan_stamps_s)
    for line in lines:
        (detection,) = line["detections"]  # type: ignore[misc]
        assert detection["label"] == "carton"
        assert detection["distance_m"] == pytest.approx(OBJECT_X_M, abs=0.02)
        assert detection["bearing_rad"] == pytest.approx(0.0, abs=0.01)
        x0, _, x1, _ = detection["box_xyxy"]
        assert x0 < CAMERA.cx < x1
        assert (out / str(line["frame"])).is_file()
    assert len(fake.calls) == 8  # one forward pass per pair
    assert summary.status == "complete"
    assert summary.mode == "detection"
    assert summary.label_counts == {"carton": 8}
    assert summary.sync["pairs"] == 8
    assert {"localise", "classify", "total", "render"} <= set(summary.latency_ms)
    assert _summary(out)["label_counts"] == {"carton": 8}


def test_bag_without_images_is_localisation_only_and_clusters_every_scan(tmp_path: Path) -> None:
    path = tmp_path / "scans.bag"
    with BagWriter(path) as writer:
        for k in range(6):
            writer.write_scan(scene_scan(50.0 + 0.1 * k))
    out = tmp_path / "out"
    summary = detect_bag(path, BagRunOptions(out_dir=out))
    lines = _lines(out)
    assert len(lines) == 6
    for line in lines:
        nearest = line["clusters"][0]  # type: ignore[index]
        assert nearest["centroid"] == pytest.approx([OBJECT_X_M, 0.0], abs=0.01)
        assert line["detections"] == []
        assert line["image_stamp"] is None
    assert summary.mode == "localisation"
    assert (out / "frames" / "000005.png").is_file()


def test_no_camera_ignores_the_images(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=4)
    summary = detect_bag(bag.path, BagRunOptions(out_dir=tmp_path / "out", no_camera=True))
    assert summary.mode == "localisation"
    assert summary.frames_processed == 4


def test_corrupt_compressed_image_mid_bag_is_a_counted_warning(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "c.bag", n_scans=6, compressed=True, corrupt_image_at=3)
    out = tmp_path / "out"
    summary = _run_carton(bag.path, BagRunOptions(out_dir=out))
    assert [line["index"] for line in _lines(out)] == [0, 1, 2, 4, 5]
    assert summary.warnings == {"bad_image": 1}
    (warning,) = (out / "warnings.jsonl").read_text().splitlines()
    assert "could not be decoded" in json.loads(warning)["message"]
    assert summary.status == "complete"


def test_depth_image_mid_bag_is_a_counted_warning(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "d.bag", n_scans=4, corrupt_image_at=1)
    out = tmp_path / "out"
    summary = _run_carton(bag.path, BagRunOptions(out_dir=out))
    assert summary.warnings == {"bad_image": 1}
    assert "16UC1" in (out / "warnings.jsonl").read_text()
    assert summary.frames_processed == 3


@pytest.mark.parametrize("encoding", ["bgr8", "mono8", "bayer_grbg8"])
def test_other_encodings_run_end_to_end(tmp_path: Path, encoding: str) -> None:
    bag = write_scene_bag(tmp_path / "e.bag", n_scans=2, encoding=encoding)
    summary = _run_carton(bag.path, BagRunOptions(out_dir=tmp_path / "out", write_frames=False))
    assert summary.label_counts == {"carton": 2}
    assert summary.warnings == {}


def test_image_size_disagreeing_with_camera_info_is_warned_per_pair(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "s.bag", n_scans=4, image_size=(160, 120))
    out = tmp_path / "out"
    with pytest.raises(BagError, match=r"not one frame .* \{'image_size_mismatch': 4\}"):
        _run_carton(bag.path, BagRunOptions(out_dir=out))
    summary = _summary(out)
    assert (summary["status"], summary["frames_processed"]) == ("failed", 0)
    assert summary["warnings"] == {"image_size_mismatch": 4}
    assert "160x120 but camera_info says 320x240" in (out / "warnings.jsonl").read_text()


def test_a_bag_with_some_usable_frames_is_complete(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "s.bag", n_scans=4, corrupt_image_at=2, compressed=True)
    summary = _run_carton(bag.path, BagRunOptions(out_dir=tmp_path / "out"))
    assert (summary.status, summary.frames_processed) == ("complete", 3)


def test_missing_tf_needs_an_extrinsic(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "t.bag", n_scans=3, with_tf=False)
    with pytest.raises(BagError, match=r"not one frame .* \{'no_extrinsic': 3\}"):
        _run_carton(bag.path, BagRunOptions(out_dir=tmp_path / "a"))
    second = _run_carton(bag.path, BagRunOptions(out_dir=tmp_path / "b", extrinsic=EXTRINSIC))
    assert second.label_counts == {"carton": 3}


def test_messages_recorded_out_of_stamp_order_are_still_paired(tmp_path: Path) -> None:
    path = tmp_path / "ooo.bag"
    image = scene_image()
    order = [0, 2, 1, 3, 5, 4, 6, 7]  # recording order of scans; images in stamp order
    with BagWriter(path) as writer:
        writer.write_camera_info(CAMERA, 10.0)
        writer.write_transforms([EXTRINSIC.laser_to_camera.inverse()], 10.0, static=True)
        for k, scan_k in enumerate(order):
            t_log = 10.0 + 0.1 * k + 0.05
            writer.write_scan(scene_scan(10.0 + 0.1 * scan_k), log_time_s=t_log)
            writer.write_image(image, 10.0 + 0.1 * k + 0.01, log_time_s=t_log + 0.001)
    out = tmp_path / "out"
    summary = _run_carton(path, BagRunOptions(out_dir=out))
    assert summary.sync["pairs"] == 8
    stamps = [line["stamp"] for line in _lines(out)]
    assert stamps == sorted(stamps)
    for line in _lines(out):
        assert abs(float(line["image_stamp"]) - float(line["stamp"])) < 0.02  # type: ignore[arg-type]


def test_bag_without_laser_scan_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "cam.bag"
    with BagWriter(path) as writer:
        writer.write_camera_info(CAMERA, 1.0)
    with pytest.raises(BagError, match=r"no sensor_msgs/LaserScan topic in .*cam\.bag"):
        detect_bag(path, BagRunOptions(out_dir=tmp_path / "out"))


def test_images_without_camera_info_are_rejected(tmp_path: Path) -> None:
    path = tmp_path / "nocal.bag"
    with BagWriter(path) as writer:
        writer.write_scan(scene_scan(1.0))
        writer.write_image(scene_image(), 1.0)
    with pytest.raises(BagError, match="no sensor_msgs/CameraInfo topic"):
        _run_carton(path, BagRunOptions(out_dir=tmp_path / "out"))


def test_camera_model_can_come_from_outside_the_bag(tmp_path: Path) -> None:
    path = tmp_path / "nocal.bag"
    with BagWriter(path) as writer:
        writer.write_transforms([EXTRINSIC.laser_to_camera.inverse()], 1.0, static=True)
        writer.write_scan(scene_scan(1.0))
        writer.write_image(scene_image(), 1.0)
    summary = _run_carton(path, BagRunOptions(out_dir=tmp_path / "out", camera=CAMERA))
    assert summary.label_counts == {"carton": 1}


def test_every_and_time_window_select_frames(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "w.bag", n_scans=10, t0_s=200.0)
    out = tmp_path / "every"
    detect_bag(bag.path, BagRunOptions(out_dir=out, every=3, no_camera=True, write_frames=False))
    assert [line["index"] for line in _lines(out)] == [0, 3, 6, 9]
    window = tmp_path / "window"
    detect_bag(
        bag.path,
        BagRunOptions(out_dir=window, start_s=0.25, end_s=0.55, no_camera=True, write_frames=False),
    )
    assert [line["stamp"] for line in _lines(window)] == pytest.approx([200.3, 200.4, 200.5])


class _InterruptAt:
    """A localisation detector that raises ``error`` on its ``at``-th call."""

    def __init__(self, at: int, error: BaseException) -> None:
        self.calls = 0
        self.at = at
        self.error = error
        self.inner = LocalisationDetector()

    def __call__(self, frame: SensorFrame, /) -> FrameResult:
        self.calls += 1
        if self.calls == self.at:
            raise self.error
        return self.inner(frame)


def _factory(detector: FrameDetector):  # type: ignore[no-untyped-def]
    def build(camera: CameraModel, extrinsic: Extrinsic) -> FrameDetector:
        return detector

    return build


def test_ctrl_c_keeps_what_was_written_and_resume_completes_the_run(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "r.bag", n_scans=10)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        detect_bag(
            bag.path,
            BagRunOptions(out_dir=out),
            detectors=_factory(_InterruptAt(5, KeyboardInterrupt())),
        )
    assert [line["index"] for line in _lines(out)] == [0, 1, 2, 3]
    assert _summary(out)["status"] == "interrupted"
    # A crash while a line was half-written: resume must cut it off, not choke on it.
    with (out / "detections.jsonl").open("a") as handle:
        handle.write('{"index": 4, "stamp": 1000.4, "clus')
    with pytest.raises(ConfigError, match="already exists; pass --resume"):
        detect_bag(bag.path, BagRunOptions(out_dir=out), detectors=_factory(LocalisationDetector()))
    summary = detect_bag(
        bag.path,
        BagRunOptions(out_dir=out, resume=True),
        detectors=_factory(LocalisationDetector()),
    )
    assert [line["index"] for line in _lines(out)] == list(range(10))
    assert summary.status == "complete"
    assert summary.frames_this_run == 6
    assert summary.frames_processed == 10


@pytest.mark.parametrize("stop_at", [3, 12, 27])
def test_a_resumed_run_writes_each_warning_once(tmp_path: Path, stop_at: int) -> None:
    bag = write_messy_bag(tmp_path / "messy.bag")
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    detect_bag(bag, BagRunOptions(out_dir=whole), detectors=_factory(LocalisationDetector()))
    with pytest.raises(KeyboardInterrupt):
        detect_bag(
            bag,
            BagRunOptions(out_dir=cut),
            detectors=_factory(_InterruptAt(stop_at, KeyboardInterrupt())),
        )
    written = (cut / "warnings.jsonl").read_text(encoding="utf-8").splitlines()
    assert len(written) == {3: 1, 12: 2, 27: 3}[stop_at]  # cut between the warnings
    detect_bag(
        bag, BagRunOptions(out_dir=cut, resume=True), detectors=_factory(LocalisationDetector())
    )
    assert (cut / "warnings.jsonl").read_text() == (whole / "warnings.jsonl").read_text()
    assert _summary(cut)["warnings"] == {"bad_image": 2, "bad_scan": 2}
    assert [line["index"] for line in _lines(cut)] == [line["index"] for line in _lines(whole)]


def test_crash_keeps_the_lines_and_writes_a_failed_summary(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "r.bag", n_scans=5)
    out = tmp_path / "out"
    with pytest.raises(RuntimeError, match="boom"):
        detect_bag(
            bag.path,
            BagRunOptions(out_dir=out),
            detectors=_factory(_InterruptAt(3, RuntimeError("boom"))),
        )
    assert len(_lines(out)) == 2
    assert _summary(out)["status"] == "failed"


def test_video_holds_one_frame_per_processed_pair(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "v.bag", n_scans=5)
    out = tmp_path / "out"
    _run_carton(bag.path, BagRunOptions(out_dir=out, write_frames=False, video_fps=10.0))
    capture = cv2.VideoCapture(str(out / "video_000000.mp4"))
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    capture.release()
    assert len(frames) == 5
    assert frames[0].shape == (CAMERA.height_px, CAMERA.width_px, 3)
    assert not (out / "frames" / "000000.png").exists()


def test_invalid_options_raise_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="--every must be >= 1, got 0"):
        BagRunOptions(out_dir=tmp_path, every=0)
    with pytest.raises(ConfigError, match=r"--end \(1.0 s\) must be after --start \(2.0 s\)"):
        BagRunOptions(out_dir=tmp_path, start_s=2.0, end_s=1.0)
    with pytest.raises(ConfigError, match=r"fps must be positive, got 0\.0"):
        BagRunOptions(out_dir=tmp_path, video_fps=0.0)


def test_latency_percentiles_of_known_samples() -> None:
    stats = latency_percentiles({"a": [float(v) for v in range(1, 101)], "empty": []})
    assert set(stats) == {"a"}
    assert stats["a"]["p50"] == pytest.approx(50.5)
    assert stats["a"]["max"] == 100.0
    assert stats["a"]["count"] == 100.0
    assert np.isclose(stats["a"]["mean"], 50.5)
