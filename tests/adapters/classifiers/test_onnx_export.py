"""Exporting the torch models to ONNX: agreement with torch, metadata, the export cache."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
onnx = pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

from lcfusion.adapters import classifiers  # noqa: E402
from lcfusion.adapters.classifiers import cached_onnx_export, export  # noqa: E402
from lcfusion.adapters.classifiers.catalog import (  # noqa: E402
    builtin_spec,
    default_weights_path,
    export_cache_path,
)
from lcfusion.adapters.classifiers.export import ExportReport, export_onnx  # noqa: E402
from lcfusion.adapters.classifiers.onnx_runtime import OnnxClassifier  # noqa: E402
from lcfusion.adapters.classifiers.torch_models import TorchClassifier  # noqa: E402
from lcfusion.core.preprocessing import Preprocessing  # noqa: E402
from lcfusion.errors import ClassifierError  # noqa: E402

pytestmark = pytest.mark.torch


def test_onnx_and_torch_agree_on_the_same_crops(
    effnet_torch: TorchClassifier, effnet_onnx: OnnxClassifier, photo_crops: list[np.ndarray]
) -> None:
    torch_probs = effnet_torch.probabilities(photo_crops)
    onnx_probs = effnet_onnx.probabilities(photo_crops)
    np.testing.assert_array_equal(torch_probs.argmax(axis=1), onnx_probs.argmax(axis=1))
    assert float(np.abs(torch_probs - onnx_probs).max()) < 1e-4


def test_exported_efficientnet_recognises_the_espresso_in_one_run(
    effnet_onnx: OnnxClassifier, photo_crops: list[np.ndarray]
) -> None:
    before = effnet_onnx.forward_calls
    espresso, cat, *_ = effnet_onnx.classify(photo_crops, top_k=1)
    assert espresso.top1 == ("espresso", pytest.approx(0.957, abs=0.01))
    assert cat.top1[0] in {"tabby", "tiger cat", "Egyptian cat"}
    assert effnet_onnx.forward_calls == before + 1


def test_the_export_carries_the_spec_opset_and_a_dynamic_batch_axis(
    effnet_torch: TorchClassifier, effnet_onnx: OnnxClassifier, effnet_onnx_path: Path
) -> None:
    assert effnet_onnx.spec == effnet_torch.spec
    model = onnx.load(str(effnet_onnx_path), load_external_data=False)
    assert max(op.version for op in model.opset_import if op.domain in ("", "ai.onnx")) >= 17
    batch_dim = model.graph.input[0].type.tensor_type.shape.dim[0]
    assert batch_dim.dim_param == "batch"
    assert effnet_onnx.probabilities([np.zeros((9, 9, 3), np.uint8)] * 5).shape == (5, 1000)


def test_the_export_check_reports_the_max_abs_difference(
    effnet_torch: TorchClassifier, tmp_path: Path, photo_crops: list[np.ndarray]
) -> None:
    report = export_onnx(effnet_torch, tmp_path / "lite0.onnx", crops=photo_crops[:2])
    assert report.passed
    assert report.n_checked == 2
    assert report.top1_agree
    assert report.max_abs_prob_diff is not None
    assert 0.0 <= report.max_abs_prob_diff < 1e-4
    assert report.max_abs_logit_diff is not None
    assert report.max_abs_logit_diff < 1e-3
    assert not list(tmp_path.glob(".*partial"))


def test_an_unchecked_export_does_not_pass() -> None:
    assert not ExportReport(Path("x.onnx"), 17).passed
    failing = ExportReport(Path("x.onnx"), 17, 4, 0.2, 3.0, True)
    assert not failing.passed


def test_opsets_below_17_are_refused(effnet_torch: TorchClassifier, tmp_path: Path) -> None:
    with pytest.raises(ClassifierError, match=r"opset must be >= 17, got 16"):
        export_onnx(effnet_torch, tmp_path / "old.onnx", opset=16)


def test_the_cache_is_reused_without_exporting_again(
    effnet_onnx_path: Path, cache_env: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert effnet_onnx_path.parent == cache_env
    assert effnet_onnx_path.name.startswith("efficientnet_lite0-")

    def no_export(*_args: object, **_kwargs: object) -> ExportReport:
        raise AssertionError("exported again despite a cached file")

    monkeypatch.setattr(export, "export_onnx", no_export)
    assert cached_onnx_export("efficientnet_lite0") == effnet_onnx_path


def test_an_export_that_disagrees_with_torch_is_refused_and_removed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("LCFUSION_CACHE", str(tmp_path))

    def bad_export(classifier: TorchClassifier, out: Path, **_kwargs: object) -> ExportReport:
        out.write_bytes(b"onnx")
        return ExportReport(out, 17, 4, 0.25, 2.0, False)

    monkeypatch.setattr(export, "export_onnx", bad_export)
    with pytest.raises(ClassifierError, match=r"disagrees with torch: max \|Δp\| = 0.25"):
        cached_onnx_export("efficientnet_lite0")
    assert not list(tmp_path.iterdir())
    assert classifiers.cache_dir() == tmp_path


def test_another_preprocessing_gets_its_own_cache_entry(
    effnet_onnx_path: Path, cache_env: Path
) -> None:
    spec = builtin_spec("efficientnet_lite0")
    stretched = builtin_spec("efficientnet_lite0", spec.preprocessing.with_resize("stretch"))
    thesis = builtin_spec("efficientnet_lite0", Preprocessing.thesis())
    weights = default_weights_path("efficientnet_lite0")
    assert export_cache_path(spec, weights) == effnet_onnx_path
    assert export_cache_path(stretched, weights) != effnet_onnx_path
    assert export_cache_path(thesis, weights) != export_cache_path(stretched, weights)
