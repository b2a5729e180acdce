"""The load_classifier factory: names, paths, backend choice, precision, defaults, fallbacks."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lcfusion.adapters import classifiers
from lcfusion.adapters.classifiers import describe_classifier, load_classifier
from lcfusion.errors import ClassifierError

needs_torch = pytest.mark.torch
#: The backend ``auto`` picks first for an ONNX file on the CPU, in this environment.
AUTO_ONNX_BACKEND = "openvino" if classifiers.openvino_available() else "onnx"


def test_unknown_models_backends_and_precisions_are_classifier_errors() -> None:
    with pytest.raises(ClassifierError, match=r"unknown model 'vgg16': use one of"):
        load_classifier("vgg16")
    with pytest.raises(ClassifierError, match=r"backend must be one of .* got 'tensorrt'"):
        load_classifier("efficientnet_lite0", backend="tensorrt")
    with pytest.raises(ClassifierError, match=r"model.onnx is an ONNX file.*'torch'"):
        load_classifier("model.onnx", backend="torch")
    with pytest.raises(ClassifierError, match=r"precision must be one of .* got 'fp16'"):
        load_classifier("efficientnet_lite0", precision="fp16")
    for backend in ("torch", "onnx"):
        with pytest.raises(ClassifierError, match=rf"'bf16' needs the OpenVINO .* '{backend}'"):
            load_classifier("efficientnet_lite0", backend=backend, precision="bf16")


def test_bf16_without_openvino_on_the_cpu_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ClassifierError, match=r"precision 'bf16' needs openvino, on the CPU"):
        load_classifier("efficientnet_lite0", device="cuda", precision="bf16")
    monkeypatch.setattr(classifiers, "openvino_available", lambda: False)
    with pytest.raises(ClassifierError, match=r"precision 'bf16' needs openvino, on the CPU"):
        load_classifier("efficientnet_lite0", precision="bf16")
    with pytest.raises(ClassifierError, match=r"backend 'openvino' needs openvino"):
        load_classifier("efficientnet_lite0", backend="openvino")


@pytest.mark.parametrize("backend", ["auto", "onnx", "openvino"])
def test_an_onnx_path_loads_with_either_onnx_runtime(tmp_path: Path, backend: str) -> None:
    pytest.importorskip("onnx")
    expected = AUTO_ONNX_BACKEND if backend == "auto" else backend
    pytest.importorskip("onnxruntime" if expected == "onnx" else "openvino")
    from tests.adapters.classifiers.onnx_models import colour_metadata, mean_colour_model

    path = mean_colour_model(tmp_path / "colours.onnx", metadata=colour_metadata())
    classifier = load_classifier(path, device="cpu", backend=backend, threads=1, precision="f32")
    assert (classifier.backend, classifier.name, classifier.precision) == (
        expected,
        "colours",
        "f32",
    )
    assert describe_classifier(classifier) == f"colours ({expected}, f32, cpu)"
    with pytest.raises(ClassifierError, match=r"ONNX model .*missing.onnx does not exist"):
        load_classifier(str(tmp_path / "missing.onnx"), backend=backend)


def test_describe_classifier_shows_what_a_port_implementation_has() -> None:
    from tests.fakes import FakeClassifier

    assert describe_classifier(FakeClassifier([])) == "fake"


@needs_torch
def test_auto_uses_the_first_installed_onnx_runtime_on_the_validated_cache(
    effnet_onnx_path: Path, cache_env: Path
) -> None:
    classifier = load_classifier("efficientnet_lite0", device="cpu")
    assert (classifier.backend, classifier.precision) == (AUTO_ONNX_BACKEND, "f32")
    assert getattr(classifier, "path", None) == effnet_onnx_path


@needs_torch
def test_auto_order_is_openvino_then_onnx_runtime_then_torch(
    effnet_onnx_path: Path, cache_env: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("openvino")
    pytest.importorskip("onnxruntime")
    assert load_classifier("efficientnet_lite0", device="cpu").backend == "openvino"
    monkeypatch.setattr(classifiers, "openvino_available", lambda: False)
    assert load_classifier("efficientnet_lite0", device="cpu").backend == "onnx"
    monkeypatch.setattr(classifiers, "onnx_runtime_available", lambda: False)
    assert load_classifier("efficientnet_lite0", device="cpu").backend == "torch"


@needs_torch
def test_auto_falls_back_to_onnx_runtime_when_openvino_fails(
    effnet_onnx_path: Path,
    cache_env: Path,
    monkeypatch: pytest.MonkeyPatch,
    caplog: pytest.LogCaptureFixture,
) -> None:
    pytest.importorskip("openvino")
    pytest.importorskip("onnxruntime")
    from lcfusion.adapters.classifiers import openvino_runtime

    def failing(path: Path, **_options: object) -> None:
        raise ClassifierError(f"OpenVINO cannot compile ONNX model {path}")

    monkeypatch.setattr(openvino_runtime, "OpenVinoClassifier", failing)
    with caplog.at_level(logging.WARNING, logger="lcfusion.adapters.classifiers"):
        classifier = load_classifier("efficientnet_lite0", device="cpu")
    assert classifier.backend == "onnx"
    assert "backend openvino failed" in caplog.text
    with pytest.raises(ClassifierError, match=r"OpenVINO cannot compile"):
        load_classifier("efficientnet_lite0", device="cpu", backend="openvino")


@needs_torch
def test_a_cached_export_runs_without_importing_torch(
    effnet_onnx_path: Path, lcfusion_cache: Path
) -> None:
    code = (
        "import sys\n"
        "import numpy as np\n"
        "from lcfusion.adapters.classifiers import load_classifier\n"
        "c = load_classifier('efficientnet_lite0', device='cpu')\n"
        "c.classify([np.zeros((50, 60, 3), np.uint8)])\n"
        "print(c.backend, 'torch' in sys.modules)\n"
    )
    env = {**os.environ, "LCFUSION_CACHE": str(lcfusion_cache)}
    result = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert result.stdout.split() == [AUTO_ONNX_BACKEND, "False"]


@needs_torch
def test_backend_torch_gives_the_torch_model() -> None:
    classifier = load_classifier("efficientnet_lite0", device="cpu", backend="torch")
    assert (classifier.backend, classifier.device) == ("torch", "cpu")


@needs_torch
def test_auto_falls_back_to_torch_when_the_export_fails(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture, cache_env: Path
) -> None:
    pytest.importorskip("onnxruntime")

    def failing_export(name: str, *_args: object) -> Path:
        raise ClassifierError(f"cannot export {name}")

    monkeypatch.setattr(classifiers, "cached_onnx_export", failing_export)
    with caplog.at_level(logging.WARNING, logger="lcfusion.adapters.classifiers"):
        classifier = load_classifier("efficientnet_lite0", device="cpu")
    assert classifier.backend == "torch"
    assert "cannot export efficientnet_lite0" in caplog.text
    with pytest.raises(ClassifierError, match=r"cannot export efficientnet_lite0"):
        load_classifier("efficientnet_lite0", device="cpu", backend="onnx")


@needs_torch
def test_auto_with_cuda_uses_torch_when_onnx_runtime_has_no_cuda(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import torch

    monkeypatch.setattr(classifiers, "_onnx_runtime_has_cuda", lambda: False)
    if torch.cuda.is_available():
        assert load_classifier("efficientnet_lite0", device="cuda").backend == "torch"
    else:
        with pytest.raises(ClassifierError, match=r"torch sees no CUDA GPU"):
            load_classifier("efficientnet_lite0", device="cuda")


@needs_torch
def test_wrong_weights_are_reported_through_either_backend(tmp_path: Path, cache_env: Path) -> None:
    bad = tmp_path / "bad.pth"
    bad.write_bytes(b"not weights")
    for backend in ("torch", "onnx", "openvino", "auto"):
        with pytest.raises(ClassifierError, match=r"cannot read weights file .*bad.pth"):
            load_classifier("resnet18", weights=bad, backend=backend, device="cpu")
