"""Int8 quantisation with NNCF: a reproducible file, loaded as ``precision: int8``; errors."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("openvino")
pytest.importorskip("nncf")

from tests.adapters.classifiers.onnx_models import (
    colour_metadata,
    mean_colour_model,
)

from lcfusion.adapters.classifiers import load_classifier, openvino_int8
from lcfusion.adapters.classifiers.calibration_photos import photo_crops
from lcfusion.adapters.classifiers.openvino_int8 import (
    int8_model_path,
    quantise_int8,
)
from lcfusion.adapters.classifiers.openvino_runtime import OpenVinoClassifier
from lcfusion.core.preprocessing import preprocess_batch
from lcfusion.errors import ClassifierError


def _digest(xml: Path) -> str:
    """The weights' bytes and the graph, less the numbers OpenVINO appends to generated node
    names (a per-process counter: a new process writes the same file byte for byte)."""
    graph = re.sub(r"_\d+\b", "_N", xml.read_text(encoding="utf-8"))
    return hashlib.sha256(xml.with_suffix(".bin").read_bytes() + graph.encode()).hexdigest()


@pytest.fixture(scope="module")
def quantised(
    effnet_onnx_path: Path, tmp_path_factory: pytest.TempPathFactory
) -> tuple[Path, Path, list[np.ndarray]]:
    """Two quantisations of the session's EfficientNet-Lite0 export on the same 12 photos."""
    spec = OpenVinoClassifier(effnet_onnx_path).spec.preprocessing
    batches = [preprocess_batch([crop], spec) for crop in photo_crops(per_photo=1)[:12]]
    folder = tmp_path_factory.mktemp("int8")
    first = quantise_int8(effnet_onnx_path, batches, folder / "a" / "model.xml")
    second = quantise_int8(effnet_onnx_path, batches, folder / "b" / "model.xml")
    return first, second, photo_crops(per_photo=0)


@pytest.mark.slow
@pytest.mark.torch
def test_the_same_calibration_gives_the_same_file_and_it_runs_as_int8(
    quantised: tuple[Path, Path, list[np.ndarray]], effnet_onnx_path: Path
) -> None:
    first, second, photos = quantised
    assert first.with_suffix(".bin").is_file()
    assert _digest(first) == _digest(second)
    int8 = OpenVinoClassifier(first, precision="int8")
    f32 = OpenVinoClassifier(effnet_onnx_path)
    assert int8.precision == "int8"
    assert int8.labels == f32.labels
    assert int8.spec == f32.spec  # name, labels and preprocessing travel in the IR
    p8, p32 = int8.probabilities(photos), f32.probabilities(photos)
    assert p8.shape == p32.shape
    np.testing.assert_allclose(p8.sum(axis=1), 1.0, atol=1e-4)
    assert not np.allclose(p8, p32, atol=1e-6)  # it is another model, not f32 again


@pytest.mark.slow
@pytest.mark.torch
def test_the_cache_name_follows_the_f32_file_and_the_recipe(effnet_onnx_path: Path) -> None:
    path = int8_model_path(effnet_onnx_path)
    assert path.suffix == ".xml"
    assert path.name.startswith(effnet_onnx_path.stem + "-int8-")
    assert int8_model_path(effnet_onnx_path.with_name("other.onnx")) != path


def test_a_model_without_quantised_layers_is_refused_as_int8(tmp_path: Path) -> None:
    model = mean_colour_model(tmp_path / "colours.onnx", metadata=colour_metadata())
    with pytest.raises(ClassifierError, match="precision 'int8' needs a quantised model"):
        OpenVinoClassifier(model, precision="int8")


def test_no_calibration_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(ClassifierError, match="at least one calibration batch"):
        quantise_int8(tmp_path / "model.onnx", [])


def test_int8_needs_openvino_and_a_built_in_model(tmp_path: Path) -> None:
    with pytest.raises(ClassifierError, match="precision 'int8' needs the OpenVINO backend"):
        load_classifier("efficientnet_lite0", backend="onnx", precision="int8")
    model = mean_colour_model(tmp_path / "colours.onnx", metadata=colour_metadata())
    with pytest.raises(ClassifierError, match="not a file"):
        load_classifier(model, precision="int8")


@pytest.mark.torch
def test_a_missing_int8_model_says_how_to_build_it(
    effnet_onnx_path: Path, cache_env: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setattr(openvino_int8, "int8_model_path", lambda f32: tmp_path / "none.xml")
    with pytest.raises(ClassifierError, match=r"not built yet.*lcfusion build-int8"):
        load_classifier("efficientnet_lite0", precision="int8")
