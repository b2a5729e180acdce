"""Export torch classifiers to ONNX and check that ONNX Runtime computes the same thing.

The export uses torch's TorchScript-based exporter (``dynamo=False``; the dynamo exporter
needs ``onnxscript``), opset ≥ 17, a dynamic batch axis and a fixed square input of the
model's preprocessing size. The model's :class:`~lcfusion.core.preprocessing.ModelSpec`
(name, labels, preprocessing) is stored as JSON in the file's metadata, so
:class:`~lcfusion.adapters.classifiers.onnx_runtime.OnnxClassifier` needs nothing else.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from lcfusion.adapters.classifiers.onnx_file import SPEC_METADATA_KEY, spec_to_metadata
from lcfusion.adapters.classifiers.onnx_runtime import OnnxClassifier
from lcfusion.adapters.classifiers.torch_models import TorchClassifier
from lcfusion.core.preprocessing import preprocess_batch, softmax
from lcfusion.core.types import UInt8Image
from lcfusion.errors import ClassifierError

__all__ = ["DEFAULT_TOLERANCE", "MIN_OPSET", "ExportReport", "check_crops", "export_onnx"]

#: Oldest opset the exporter accepts.
MIN_OPSET = 17
#: Largest acceptable max-abs difference of probabilities between torch and ONNX Runtime.
DEFAULT_TOLERANCE = 1e-4


@dataclass(frozen=True)
class ExportReport:
    """The outcome of :func:`export_onnx`.

    Attributes:
        path: the written ``.onnx`` file.
        opset: the ONNX opset used.
        n_checked: number of crops in the agreement check (0 when not checked).
        max_abs_prob_diff: largest |p_torch − p_onnx| over the check batch, or ``None``.
        max_abs_logit_diff: largest |logit_torch − logit_onnx|, or ``None``.
        top1_agree: whether both give the same top-1 class on every crop, or ``None``.
        tolerance: the probability tolerance the check was held to.
    """

    path: Path
    opset: int
    n_checked: int = 0
    max_abs_prob_diff: float | None = None
    max_abs_logit_diff: float | None = None
    top1_agree: bool | None = None
    tolerance: float = DEFAULT_TOLERANCE

    @property
    def passed(self) -> bool:
        """True when checked, top-1 agrees everywhere and probabilities are within tolerance."""
        return (
            self.max_abs_prob_diff is not None
            and bool(self.top1_agree)
            and self.max_abs_prob_diff <= self.tolerance
        )


def check_crops(seed: int = 0) -> list[UInt8Image]:
    """The default agreement-check batch: two real photos and two noisy gradients.

    scikit-image's ``coffee`` (400×600) and ``chelsea`` (300×451) give the peaked outputs of
    real inputs; a 120×480 and a 61×97 noisy ramp exercise extreme aspect ratios and
    enlargement.
    """
    from skimage import data

    rng = np.random.default_rng(seed)
    crops: list[UInt8Image] = [data.coffee(), data.chelsea()]  # type: ignore[no-untyped-call]
    for h, w in [(120, 480), (61, 97)]:
        ramp = np.linspace(0, 255, w, dtype=np.float64)[None, :, None]
        noise = rng.normal(0.0, 40.0, size=(h, w, 3))
        crops.append(np.clip(ramp + noise, 0, 255).astype(np.uint8))
    return crops


def export_onnx(
    classifier: TorchClassifier,
    out: Path,
    opset: int = MIN_OPSET,
    check: bool = True,
    crops: Sequence[UInt8Image] | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
) -> ExportReport:
    """Export ``classifier``'s network to ``out`` (written atomically) and optionally check it.

    The check runs torch and ONNX Runtime (CPU) on ``crops`` (default :func:`check_crops`),
    both through the same preprocessing and softmax, and reports the largest differences;
    it does not raise when they disagree — see :attr:`ExportReport.passed`.
    """
    import onnx

    if opset < MIN_OPSET:
        raise ClassifierError(f"opset must be >= {MIN_OPSET}, got {opset}")
    spec = classifier.spec
    size = spec.preprocessing.input_size
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f".{out.name}.{os.getpid()}.partial")
    dummy = torch.zeros((2, 3, size, size), dtype=torch.float32, device=classifier.device)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the legacy exporter's deprecation notice
            torch.onnx.export(
                classifier.module,
                (dummy,),
                str(partial),
                dynamo=False,
                opset_version=opset,
                input_names=["input"],
                output_names=["logits"],
                dynamic_axes={"input": {0: "batch"}, "logits": {0: "batch"}},
            )
        model = onnx.load(str(partial))
        entry = model.metadata_props.add()
        entry.key = SPEC_METADATA_KEY
        entry.value = spec_to_metadata(spec)
        onnx.checker.check_model(model)
        onnx.save(model, str(partial))
        partial.replace(out)
    except Exception as err:  # exporter, checker and file-system errors alike
        partial.unlink(missing_ok=True)
        raise ClassifierError(f"cannot export {spec.name} to ONNX file {out}: {err}") from err
    if not check:
        return ExportReport(path=out, opset=opset, tolerance=tolerance)
    crops = check_crops() if crops is None else crops
    session = OnnxClassifier(out, device="cpu")
    batch = preprocess_batch(crops, spec.preprocessing)
    torch_logits = np.asarray(classifier.forward(batch), dtype=np.float64)
    onnx_logits = np.asarray(session.forward(batch), dtype=np.float64)
    torch_probs, onnx_probs = softmax(torch_logits, axis=1), softmax(onnx_logits, axis=1)
    return ExportReport(
        path=out,
        opset=opset,
        n_checked=len(crops),
        max_abs_prob_diff=float(np.max(np.abs(torch_probs - onnx_probs))),
        max_abs_logit_diff=float(np.max(np.abs(torch_logits - onnx_logits))),
        top1_agree=bool(np.all(torch_probs.argmax(axis=1) == onnx_probs.argmax(axis=1))),
        tolerance=tolerance,
    )
