"""The load_classifier factory: names, paths, backend choice, the ONNX default, fallbacks."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lcfusion.adapters import classifiers
from lcfusion.adapters.classifiers import load_classifier
from lcfusion.errors import ClassifierError

needs_torch = pytest.mark.torch


def test_unknown_models_and_backends_are_classifier_errors() -> None:
    with pytest.raises(ClassifierError, match=r"unknown model 'vgg16': use one of"):
        load_classifier("vgg16")
    with pytest.raises(ClassifierError, match=r"backend must be one of .* got 'tensorrt'"):
        load_classifier("efficientnet_lite0", backend="tensorrt")
    with pytest.raises(ClassifierError, match=r"model.onnx is an ONNX file.*'torch'"):
        load_classifier("model.onnx", backend="torch")


def test_an_onnx_path_loads_an_onnx_runtime_session(tmp_path: Path) -> None:
    pytest.importorskip("onnx")
    pytest.importorskip("onnxruntime")
    from tests.adapters.classifiers.onnx_models import colour_metadata, mean_colour_model

    path = mean_colour_model(tmp_path / "colours.onnx", metadata=colour_metadata())
    classifier = load_classifier(path, device="cpu", threads=1)
    assert classifier.backend == "onnx"
    assert classifier.name == "colours"
    with pytest.raises(ClassifierError, match=r"ONNX model .*missing.onnx does not exist"):
        load_classifier(str(tmp_path / "missing.onnx"))


@needs_torch
def test_auto_uses_onnx_runtime_from_the_validated_cache(
    effnet_onnx_path: Path, cache_env: Path
) -> None:
    classifier = load_classifier("efficientnet_lite0", device="cpu")
    assert classifier.backend == "onnx"
    assert getattr(classifier, "path", None) == effnet_onnx_path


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
    assert result.stdout.split() == ["onnx", "False"]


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
    for backend in ("torch", "onnx", "auto"):
        with pytest.raises(ClassifierError, match=r"cannot read weights file .*bad.pth"):
            load_classifier("resnet18", weights=bad, backend=backend, device="cpu")
