"""Extrinsic YAML: optical (translation + quaternion) and thesis forms, typed errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lcfusion.adapters.formats.extrinsic import load_extrinsic, save_extrinsic
from lcfusion.core.types import Extrinsic, ProjectionConvention, Transform3D
from lcfusion.errors import FormatError


def test_reads_the_optical_form(tmp_path: Path) -> None:
    path = tmp_path / "e.yaml"
    # 90° about x: laser z (up) goes to camera -y (up in the optical frame).
    path.write_text(
        "translation: [0.1, -0.2, 0.3]\nrotation: [0.7071067811865476, 0, 0, 0.7071067811865476]\n"
    )
    extrinsic = load_extrinsic(path)
    assert extrinsic.convention is ProjectionConvention.OPTICAL
    np.testing.assert_allclose(
        extrinsic.laser_to_camera.apply(np.array([[0, 0, 1.0]])), [[0.1, -1.2, 0.3]], atol=1e-12
    )


def test_reads_the_thesis_form(tmp_path: Path) -> None:
    path = tmp_path / "e.yaml"
    path.write_text("convention: thesis\ntranslation: [0.0, 0.015, 0.591]\n")
    extrinsic = load_extrinsic(path)
    assert extrinsic.convention is ProjectionConvention.THESIS
    np.testing.assert_array_equal(extrinsic.laser_to_camera.rotation, np.eye(3))
    np.testing.assert_array_equal(
        extrinsic.laser_to_camera.translation_m, Extrinsic.thesis().laser_to_camera.translation_m
    )


def test_json_output_of_calibrate_extrinsic_is_a_valid_file(tmp_path: Path) -> None:
    path = tmp_path / "e.json"
    path.write_text(
        json.dumps({"translation": [1, 2, 3], "rotation": [0, 0, 0, 1], "rmse_px": 0.4, "n": 9})
    )
    np.testing.assert_array_equal(load_extrinsic(path).laser_to_camera.translation_m, [1, 2, 3])


@settings(max_examples=40, deadline=None)
@given(
    rpy=st.tuples(*(st.floats(-3.1, 3.1) for _ in range(3))),
    t=st.tuples(*(st.floats(-10.0, 10.0) for _ in range(3))),
)
def test_optical_round_trip_is_lossless(
    tmp_path_factory: pytest.TempPathFactory,
    rpy: tuple[float, float, float],
    t: tuple[float, float, float],
) -> None:
    transform = Transform3D.from_rpy(*rpy, t, source="base_laser", target="cam_optical")
    path = save_extrinsic(Extrinsic(transform), tmp_path_factory.mktemp("e") / "e.yaml")
    again = load_extrinsic(path)
    np.testing.assert_array_equal(again.laser_to_camera.translation_m, transform.translation_m)
    np.testing.assert_allclose(again.laser_to_camera.rotation, transform.rotation, atol=1e-14)
    assert (again.laser_to_camera.source, again.laser_to_camera.target) == (
        "base_laser",
        "cam_optical",
    )


def test_thesis_round_trip(tmp_path: Path) -> None:
    again = load_extrinsic(save_extrinsic(Extrinsic.thesis((0.1, 0.2, 0.3)), tmp_path / "e.yaml"))
    assert again.convention is ProjectionConvention.THESIS
    np.testing.assert_array_equal(again.laser_to_camera.translation_m, [0.1, 0.2, 0.3])


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("rotation: [0, 0, 0, 1]\n", "field 'translation'"),
        ("translation: [0, 0, 1]\n", "rotation .* is required"),
        ("translation: [0, 0]\nrotation: [0, 0, 0, 1]\n", "3 values"),
        ("translation: [0, .nan, 1]\nrotation: [0, 0, 0, 1]\n", "finite"),
        ("translation: [0, 0, 1]\nrotation: [0, 0, 0, 2]\n", "unit quaternion"),
        ("translation: [0, 0, 1]\nrotation: [0, 0, 0, 1]\nconvention: weird\n", "convention"),
        (
            "convention: thesis\ntranslation: [0, 0, 1]\nrotation: [0, 0.6, 0, 0.8]\n",
            "translation-only",
        ),
        ("translation: [0, 0, 1\n", "not valid YAML"),
        ("42\n", "mapping"),
    ],
)
def test_malformed_files_raise_format_error_naming_file(
    tmp_path: Path, text: str, match: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(FormatError, match=match) as info:
        load_extrinsic(path)
    assert str(path) in str(info.value)


def test_missing_file_raises_format_error(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="cannot read extrinsic file"):
        load_extrinsic(tmp_path / "none.yaml")
