"""The torch side of fine-tuning: the head, ImageNet's outputs kept, the gate, the export check."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from lcfusion.adapters.classifiers import finetune_torch  # noqa: E402
from lcfusion.adapters.classifiers.export import ExportReport  # noqa: E402
from lcfusion.adapters.classifiers.finetune_torch import (  # noqa: E402
    GRID,
    HeadWeights,
    _Finetuned,
    export_finetuned,
    train_head,
)
from lcfusion.core.preprocessing import ModelSpec, Preprocessing  # noqa: E402
from lcfusion.errors import ClassifierError  # noqa: E402

pytestmark = pytest.mark.torch


def blobs(rng: np.random.Generator, n: int, dim: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Three well-separated clusters of positive features (like pooled activations)."""
    centres = np.eye(3, dim) * 4.0 + 1.0
    labels = np.arange(n) % 3
    return (centres[labels] + rng.normal(0, 0.3, (n, dim))).astype(np.float32), labels


def test_a_head_learns_separable_classes() -> None:
    rng = np.random.default_rng(0)
    x, y = blobs(rng, 60)
    head = train_head(x, y, 3, epochs=200)
    test_x, test_y = blobs(rng, 30)
    assert np.array_equal(head.logits(test_x).argmax(axis=1), test_y)


def test_keeping_imagenet_leaves_the_base_outputs_as_they_were() -> None:
    rng = np.random.default_rng(1)
    x, y = blobs(rng, 60)
    base = HeadWeights(
        rng.normal(0, 0.1, (5, 8)).astype(np.float32), rng.normal(0, 0.1, 5).astype(np.float32)
    )
    negatives = rng.normal(0, 0.3, (40, 8)).astype(np.float32)
    head = train_head(x, y, 3, epochs=200, base=base, negatives=negatives)
    assert head.weight.shape == (8, 8)
    np.testing.assert_array_equal(head.weight[:5], base.weight)
    np.testing.assert_array_equal(head.bias[:5], base.bias)
    assert np.array_equal(head.logits(x).argmax(axis=1), y + 5)
    # The negatives keep the base head's answer: the new outputs stay below.
    assert np.array_equal(head.logits(negatives).argmax(axis=1), base.logits(negatives).argmax(1))


class MapsBackbone(torch.nn.Module):  # type: ignore[misc]
    """Stands in for EfficientNet: its input is already the feature map."""

    def forward_features(self, x: torch.Tensor) -> torch.Tensor:
        return x


def test_the_exported_network_computes_what_the_head_computes_gate_included() -> None:
    rng = np.random.default_rng(2)
    channels, k = 4, 2
    dim = channels * GRID * GRID
    maps = rng.uniform(0, 1, (6, channels, 7, 7)).astype(np.float32)
    maps[:3, :, :, :] *= np.array([1, 0, 0, 0], np.float32)[None, :, None, None]  # like class 0
    features = torch.nn.functional.adaptive_avg_pool2d(torch.from_numpy(maps), GRID).flatten(1)
    prototypes = np.zeros((k, dim), np.float32)
    prototypes[0, :4] = 0.5  # channel 0's four cells
    prototypes[1, 4:8] = 0.5
    head = HeadWeights(
        rng.normal(0, 1, (3 + k, dim)).astype(np.float32),
        rng.normal(0, 1, 3 + k).astype(np.float32),
        prototypes=prototypes,
        gate=0.9,
    )
    expected = head.logits(features.numpy())
    with torch.inference_mode():
        got = _Finetuned(MapsBackbone(), head)(torch.from_numpy(maps)).numpy()
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-3)
    # Crops like class 0 pass the gate; the others lose their new outputs.
    assert np.all(expected[:3, -k:] > -100)
    assert np.all(expected[3:, -k:] < -50)
    base = features.numpy() @ head.weight[:3].T + head.bias[:3]
    np.testing.assert_allclose(expected[:, :3], base, rtol=1e-5)


def test_an_export_that_disagrees_with_torch_is_not_kept(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "model.onnx"

    def fake_export(classifier: object, path: Path, **_: object) -> ExportReport:
        path.write_bytes(b"onnx")
        return ExportReport(path, 17, 4, 0.2, 1.0, top1_agree=False)

    class Features:
        def classifier(self, head: HeadWeights, spec: ModelSpec) -> object:
            return object()

    monkeypatch.setattr(finetune_torch, "export_onnx", fake_export)
    monkeypatch.setattr(finetune_torch, "check_crops", list)
    spec = ModelSpec("m", ("a", "b"), Preprocessing.imagenet())
    head = HeadWeights(np.zeros((2, 4), np.float32), np.zeros(2, np.float32))
    with pytest.raises(ClassifierError, match="disagrees with torch"):
        export_finetuned(Features(), head, spec, out, [])  # type: ignore[arg-type]
    assert not out.exists()
