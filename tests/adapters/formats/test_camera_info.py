"""ROS camera_info YAML: exact layout, lossless round trip, typed errors naming the field."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from lcfusion.adapters.formats.camera_info import (
    load_camera_info,
    read_camera_info,
    save_camera_info,
)
from lcfusion.core.types import CameraModel, DistortionModel
from lcfusion.errors import CameraModelError, FormatError

# Written by ROS camera_calibration (cameracalibrator.py, mono) for a 640x480 camera.
ROS_FILE = """\
image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [519.26845842, 0.0, 331.11197675, 0.0, 518.89359517, 229.43433605, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.11418155, 0.19343114, -0.00268067, 0.00371577, -1.09539701]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [530.1, 0.0, 332.0, 0.0, 0.0, 529.8, 229.0, 0.0, 0.0, 0.0, 1.0, 0.0]
"""


def _camera(model: DistortionModel = DistortionModel.PLUMB_BOB) -> CameraModel:
    dist = (
        [0.1, -0.05, 0.01, 0.02]
        if model is DistortionModel.EQUIDISTANT
        else [0.1, -0.2, 0.001, -0.002, 0.05]
    )
    return CameraModel(
        np.array([[520.123456789, 0.0, 320.5], [0.0, 519.987654321, 240.25], [0.0, 0.0, 1.0]]),
        np.array(dist),
        640,
        480,
        "cam0",
        model,
    )


def test_reads_the_file_ros_camera_calibration_writes(tmp_path: Path) -> None:
    path = tmp_path / "ost.yaml"
    path.write_text(ROS_FILE)
    camera = load_camera_info(path)
    assert (camera.width_px, camera.height_px) == (640, 480)
    assert camera.fx == 519.26845842
    assert camera.cy == 229.43433605
    assert camera.frame_id == "narrow_stereo"
    assert camera.distortion_model is DistortionModel.PLUMB_BOB
    np.testing.assert_array_equal(camera.distortion[[0, 4]], [0.11418155, -1.09539701])
    info = read_camera_info(path)
    assert info.projection_matrix.as_array()[0, 0] == 530.1


@pytest.mark.parametrize("model", [DistortionModel.PLUMB_BOB, DistortionModel.EQUIDISTANT])
def test_round_trip_is_lossless(tmp_path: Path, model: DistortionModel) -> None:
    camera = _camera(model)
    path = save_camera_info(camera, tmp_path / "sub" / "camera.yaml")
    again = load_camera_info(path)
    np.testing.assert_array_equal(again.K, camera.K)
    np.testing.assert_array_equal(again.distortion, camera.distortion)
    assert (again.width_px, again.height_px, again.frame_id) == (640, 480, "cam0")
    assert again.distortion_model is model


def test_written_file_has_the_ros_layout(tmp_path: Path) -> None:
    path = save_camera_info(_camera(DistortionModel.EQUIDISTANT), tmp_path / "c.yaml", "front")
    raw = yaml.safe_load(path.read_text())
    assert list(raw) == [
        "image_width",
        "image_height",
        "camera_name",
        "camera_matrix",
        "distortion_model",
        "distortion_coefficients",
        "rectification_matrix",
        "projection_matrix",
    ]
    assert raw["camera_name"] == "front"
    assert raw["distortion_model"] == "equidistant"
    assert raw["distortion_coefficients"] == {
        "rows": 1,
        "cols": 4,
        "data": [0.1, -0.05, 0.01, 0.02],
    }
    assert raw["rectification_matrix"]["data"] == [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    projection = np.asarray(raw["projection_matrix"]["data"]).reshape(3, 4)
    np.testing.assert_array_equal(projection[:, 3], 0.0)
    assert projection[2, 2] == 1.0


def test_projection_without_distortion_is_k(tmp_path: Path) -> None:
    camera = CameraModel.from_intrinsics(500.0, 501.0, 320.0, 240.0, 640, 480, [0.0] * 5)
    info = read_camera_info(save_camera_info(camera, tmp_path / "c.yaml"))
    np.testing.assert_array_equal(info.projection_matrix.as_array()[:, :3], camera.K)


@settings(max_examples=40, deadline=None)
@given(
    fx=st.floats(1.0, 5000.0),
    cx=st.floats(-100.0, 2000.0),
    k=st.lists(st.floats(-2.0, 2.0), min_size=5, max_size=5),
)
def test_round_trip_holds_for_any_finite_values(fx: float, cx: float, k: list[float]) -> None:
    camera = CameraModel.from_intrinsics(fx, fx * 1.01, cx, cx / 3, 1920, 1080, k)
    from lcfusion.adapters.formats.camera_info import CameraInfo, camera_info_yaml

    text = camera_info_yaml(camera, projection=np.zeros(12))
    again = CameraInfo.model_validate(yaml.safe_load(text)).to_camera_model()
    np.testing.assert_array_equal(again.K, camera.K)
    np.testing.assert_array_equal(again.distortion, camera.distortion)


def _write_modified(tmp_path: Path, old: str, new: str) -> Path:
    path = tmp_path / "bad.yaml"
    assert old in ROS_FILE
    path.write_text(ROS_FILE.replace(old, new))
    return path


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("image_width: 640\n", "", "image_width"),
        ("data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0", "data: [.nan, 0.0, 0.0, 0.0, 1.0, 0.0", "finite"),
        ("distortion_model: plumb_bob", "distortion_model: pinhole", "distortion_model"),
        ("  rows: 1\n  cols: 5", "  rows: 1\n  cols: 4", "distortion_coefficients"),
        ("image_height: 480", "image_height: tall", "image_height"),
        (
            "projection_matrix:\n  rows: 3\n  cols: 4",
            "projection_matrix:\n  rows: 4\n  cols: 3",
            "projection_matrix",
        ),
    ],
)
def test_malformed_files_name_the_field_and_file(
    tmp_path: Path, old: str, new: str, match: str
) -> None:
    path = _write_modified(tmp_path, old, new)
    with pytest.raises(FormatError, match=match) as info:
        load_camera_info(path)
    assert str(path) in str(info.value)


def test_invalid_camera_values_raise_camera_model_error(tmp_path: Path) -> None:
    path = _write_modified(tmp_path, "data: [519.26845842,", "data: [-519.26845842,")
    with pytest.raises(CameraModelError, match=r"focal lengths must be positive.*") as info:
        load_camera_info(path)
    assert str(path) in str(info.value)


def test_fisheye_needs_four_coefficients(tmp_path: Path) -> None:
    path = _write_modified(tmp_path, "distortion_model: plumb_bob", "distortion_model: equidistant")
    with pytest.raises(CameraModelError, match="equidistant distortion needs"):
        load_camera_info(path)


@pytest.mark.parametrize(
    ("text", "match"),
    [("camera_matrix: [1, 2\n", "not valid YAML"), ("- 1\n- 2\n", "mapping")],
)
def test_non_mapping_or_broken_yaml_raises(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text(text)
    with pytest.raises(FormatError, match=match):
        load_camera_info(path)


def test_missing_file_raises_format_error(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="cannot read camera_info file"):
        load_camera_info(tmp_path / "absent.yaml")
