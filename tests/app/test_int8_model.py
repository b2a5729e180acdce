"""``precision: int8``: the model is built once, from the f32 export and the calibration crops."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from tests.fakes import FakeClassifier

from lcfusion.adapters.classifiers import openvino_int8
from lcfusion.app import bootstrap, int8_model
from lcfusion.app.cli import build_parser
from lcfusion.app.config import ModelConfig
from lcfusion.core.preprocessing import Preprocessing
from lcfusion.core.types import Prediction
from lcfusion.errors import ClassifierError


@pytest.fixture
def build_parts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """The f32 export, the f32 classifier and the quantiser replaced by recorders."""
    parts: dict[str, Any] = {"quantised": [], "calibrated": 0}
    f32_file = tmp_path / "model-f32.onnx"
    int8_file = tmp_path / "model-f32-int8.xml"
    f32 = SimpleNamespace(spec=SimpleNamespace(preprocessing=Preprocessing(input_size=32)))

    def calibration(classifier: object) -> list[np.ndarray]:
        assert classifier is f32
        parts["calibrated"] += 1
        return [np.full((40, 30, 3), value, dtype=np.uint8) for value in (0, 128, 255)]

    def quantise(f32_model: Path, batches: list[np.ndarray], out: Path) -> Path:
        parts["quantised"].append((f32_model, [b.shape for b in batches], out))
        out.write_text("<net/>", encoding="utf-8")
        return out

    monkeypatch.setattr(int8_model, "cached_onnx_export", lambda name, weights, pre: f32_file)
    monkeypatch.setattr(int8_model, "int8_model_path", lambda path: int8_file)
    monkeypatch.setattr(int8_model, "load_classifier", lambda *args, **kwargs: f32)
    monkeypatch.setattr(int8_model, "calibration_crops", calibration)
    monkeypatch.setattr(int8_model, "quantise_int8", quantise)
    monkeypatch.setattr(int8_model, "check_int8_available", lambda: None)
    parts.update(f32_file=f32_file, int8_file=int8_file)
    return parts


def test_a_missing_int8_model_is_built_from_the_f32_export_once(
    build_parts: dict[str, Any],
) -> None:
    path = int8_model.ensure_int8_model(ModelConfig(precision="int8"))
    assert path == build_parts["int8_file"]
    assert build_parts["quantised"] == [
        (build_parts["f32_file"], [(1, 3, 32, 32)] * 3, build_parts["int8_file"])
    ]
    assert int8_model.ensure_int8_model(ModelConfig(precision="int8")) == path
    assert build_parts["calibrated"] == 1  # the second call found the file


def test_without_nncf_the_build_stops_before_calibrating(
    build_parts: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "nncf", None)
    monkeypatch.setattr(int8_model, "check_int8_available", openvino_int8.check_int8_available)
    with pytest.raises(ClassifierError, match=r"pip install 'lcfusion\[int8\]'\): nncf not"):
        int8_model.ensure_int8_model(ModelConfig(precision="int8"))
    assert build_parts["calibrated"] == 0


def test_build_classifier_with_int8_builds_the_model_first(
    build_parts: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    loaded: list[dict[str, Any]] = []
    monkeypatch.setattr(
        bootstrap,
        "load_classifier",
        lambda name, **kwargs: loaded.append(kwargs) or FakeClassifier([Prediction((("a", 1.0),))]),
    )
    bootstrap.build_classifier(ModelConfig(precision="int8"))
    assert build_parts["int8_file"].is_file()
    assert loaded[0]["precision"] == "int8"
    bootstrap.build_classifier(ModelConfig(precision="f32"))
    assert build_parts["calibrated"] == 1  # f32 needs no int8 model


def test_the_cli_offers_int8_and_build_int8(build_parts: dict[str, Any]) -> None:
    common = ["detect", "--scan", "s.json", "--image", "x.png", "--camera", "c", "--extrinsic", "e"]
    parsed = build_parser().parse_args([*common, "--precision", "int8"])
    assert isinstance(parsed, argparse.Namespace)
    assert parsed.precision == "int8"
    build = build_parser().parse_args(["build-int8"])
    assert build.handler(build) == 0
    assert build_parts["int8_file"].is_file()


@pytest.mark.slow
@pytest.mark.sim
def test_calibration_crops_come_from_the_missions_then_the_photos() -> None:
    pytest.importorskip("mujoco")
    from lcfusion.adapters.classifiers.calibration_photos import photo_crops

    recorded: list[int] = []

    def classify(crop: np.ndarray) -> Prediction:
        recorded.append(crop.size)
        return Prediction((("espresso", 0.9),))

    crops = int8_model.calibration_crops(FakeClassifier(classify, labels=["espresso"]))
    photos = photo_crops()
    assert len(crops) == len(recorded) + len(photos)
    assert len(recorded) > 50
    for ours, theirs in zip(crops[len(recorded) :], photos, strict=True):
        np.testing.assert_array_equal(ours, theirs)
