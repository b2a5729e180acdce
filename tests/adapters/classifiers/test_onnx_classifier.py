"""The .onnx-file adapters (ONNX Runtime, OpenVINO) on small hand-built graphs (no torch).

The behaviour both share (spec resolution, batching, errors for bad files) runs against each
installed runtime; what is specific to one has its own tests (OpenVINO's precision, dynamic
batch and devices: ``test_openvino_classifier.py``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

onnx = pytest.importorskip("onnx")

from tests.adapters.classifiers.onnx_models import (  # noqa: E402
    COLOURS,
    IDENTITY_8,
    colour_metadata,
    mean_colour_model,
)

from lcfusion.adapters.classifiers.base import BatchClassifier  # noqa: E402
from lcfusion.core.ports import Classifier  # noqa: E402
from lcfusion.core.preprocessing import ModelSpec, Preprocessing  # noqa: E402
from lcfusion.errors import ClassifierError  # noqa: E402

Runtime = Callable[..., BatchClassifier]


@pytest.fixture(params=["onnx", "openvino"])
def runtime(request: pytest.FixtureRequest) -> Runtime:
    """The classifier class of one runtime (OpenVINO in f32, so the hand-worked numbers hold)."""
    if request.param == "onnx":
        pytest.importorskip("onnxruntime")
        from lcfusion.adapters.classifiers.onnx_runtime import OnnxClassifier

        return OnnxClassifier
    pytest.importorskip("openvino")
    from lcfusion.adapters.classifiers.openvino_runtime import OpenVinoClassifier

    return functools.partial(OpenVinoClassifier, precision="f32")


@pytest.fixture
def colour_model(tmp_path: Path) -> Path:
    return mean_colour_model(tmp_path / "colours.onnx", metadata=colour_metadata())


def solid(rgb: tuple[int, int, int], height: int = 20, width: int = 30) -> np.ndarray:
    crop = np.empty((height, width, 3), dtype=np.uint8)
    crop[...] = rgb
    return crop


def test_any_onnx_classifier_runs_with_the_spec_stored_in_its_metadata(
    runtime: Runtime,
    colour_model: Path,
) -> None:
    classifier = runtime(colour_model, device="cpu")
    assert isinstance(classifier, Classifier)
    assert (classifier.name, tuple(classifier.labels)) == ("colours", COLOURS)
    assert classifier.spec.preprocessing == IDENTITY_8
    (red,) = classifier.classify([solid((255, 0, 0))], top_k=2)
    z = math.e + 2.0 + math.exp(1.0 / 3.0)
    assert red.top_k[0] == ("red", pytest.approx(math.e / z, rel=1e-5))
    assert red.top_k[1] == ("grey", pytest.approx(math.exp(1.0 / 3.0) / z, rel=1e-5))


def test_a_batch_of_crops_is_one_session_run(runtime: Runtime, colour_model: Path) -> None:
    classifier = runtime(colour_model, device="cpu")
    crops = [solid((0, 255, 0)), solid((0, 0, 255), 5, 90), solid((255, 0, 0), 64, 8)]
    labels = [p.top1[0] for p in classifier.classify(crops)]
    assert labels == ["green", "blue", "red"]
    assert classifier.forward_calls == 1
    assert classifier.classify([]) == []
    assert classifier.forward_calls == 1


def test_session_threads_default_to_two_and_are_configurable(
    runtime: Runtime, colour_model: Path
) -> None:
    assert getattr(runtime(colour_model, device="cpu"), "threads", None) == 2
    assert getattr(runtime(colour_model, threads=1, device="cpu"), "threads", None) == 1
    with pytest.raises(ClassifierError, match=r"threads must be positive, got 0"):
        runtime(colour_model, threads=0)


def test_a_given_spec_replaces_the_metadata(runtime: Runtime, tmp_path: Path) -> None:
    path = mean_colour_model(tmp_path / "plain.onnx")
    spec = ModelSpec("mine", ("r", "g", "b", "k"), IDENTITY_8)
    classifier = runtime(path, spec=spec, device="cpu")
    assert classifier.classify([solid((0, 0, 255))])[0].top1[0] == "b"


def test_a_foreign_imagenet_model_gets_the_standard_policy_at_its_input_size(
    runtime: Runtime,
    tmp_path: Path,
) -> None:
    path = mean_colour_model(tmp_path / "foreign.onnx", n_classes=1000, side=112)
    classifier = runtime(path, device="cpu")
    assert classifier.name == "foreign"
    assert classifier.labels[0] == "tench"
    assert classifier.spec.preprocessing == Preprocessing.imagenet(128, 112)


def test_a_foreign_model_without_imagenet_outputs_needs_a_spec(
    runtime: Runtime, tmp_path: Path
) -> None:
    path = mean_colour_model(tmp_path / "four.onnx")
    with pytest.raises(ClassifierError, match=r"four.onnx has 4 outputs and no lcfusion"):
        runtime(path)


def test_preprocessing_must_produce_the_models_input_size(runtime: Runtime, tmp_path: Path) -> None:
    path = mean_colour_model(tmp_path / "fixed.onnx", side=8, metadata=colour_metadata())
    with pytest.raises(ClassifierError, match=r"takes 8×8 inputs .* makes 224×224"):
        runtime(path, preprocessing=Preprocessing.imagenet())


def test_labels_must_match_the_outputs(runtime: Runtime, tmp_path: Path) -> None:
    path = mean_colour_model(tmp_path / "five.onnx", n_classes=5, metadata=colour_metadata())
    with pytest.raises(ClassifierError, match=r"five.onnx has 5 outputs but 4 labels"):
        runtime(path)


def test_malformed_metadata_names_the_file(runtime: Runtime, tmp_path: Path) -> None:
    path = mean_colour_model(tmp_path / "meta.onnx", metadata='{"name": "x"}')
    with pytest.raises(ClassifierError, match=r"malformed lcfusion.model_spec metadata in .*meta"):
        runtime(path)


def test_corrupt_and_missing_files_are_classifier_errors(runtime: Runtime, tmp_path: Path) -> None:
    corrupt = tmp_path / "corrupt.onnx"
    corrupt.write_bytes(b"\x08\x01garbage")
    with pytest.raises(ClassifierError, match=r"cannot load ONNX model .*corrupt.onnx"):
        runtime(corrupt)
    with pytest.raises(ClassifierError, match=r"ONNX model .*absent.onnx does not exist"):
        runtime(tmp_path / "absent.onnx")


def test_unknown_device_and_missing_cuda_are_rejected(colour_model: Path) -> None:
    onnxruntime = pytest.importorskip("onnxruntime")
    from lcfusion.adapters.classifiers.onnx_runtime import OnnxClassifier

    with pytest.raises(ClassifierError, match=r"got 'tpu'"):
        OnnxClassifier(colour_model, device="tpu")
    if "CUDAExecutionProvider" not in onnxruntime.get_available_providers():
        with pytest.raises(ClassifierError, match=r"ONNX Runtime has no CUDA provider"):
            OnnxClassifier(colour_model, device="cuda")
