"""Int8 post-training quantisation of an ONNX classifier with NNCF, for OpenVINO.

:func:`quantise_int8` turns the f32 ONNX export of a built-in model into an OpenVINO IR
(``.xml`` + ``.bin``) whose convolutions run in int8: NNCF's post-training quantisation
(``nncf.quantize``, the symmetric ``PERFORMANCE`` preset, statistics of every calibration
batch given, in order, fast bias correction), the first convolution and the classifier
layer kept in f32 (:data:`KEPT_IN_F32`: in trials, quantising them too cost agreement with
f32, and the ``MIXED`` preset agreed less than ``PERFORMANCE``). The same calibration
batches give the same file (in a new process byte for byte; within one, OpenVINO numbers
generated node names from a counter). :func:`int8_model_path` is where the cache keeps it,
keyed by the f32 file (itself keyed by the weights' content) and :data:`RECIPE`.

Calibration crops are the caller's (``lcfusion.app.int8_model``: the simulator's missions and
:func:`~.calibration_photos.photo_crops`). Needs ``nncf`` (extra ``[int8]``); nncf and openvino
are imported inside the functions, and only here and in :mod:`.openvino_runtime`.
"""

from __future__ import annotations

import hashlib
import importlib.util
import tempfile
from collections.abc import Sequence
from pathlib import Path

from lcfusion.adapters.classifiers.catalog import cache_dir
from lcfusion.core.preprocessing import Float32Array
from lcfusion.errors import ClassifierError

__all__ = ["KEPT_IN_F32", "RECIPE", "check_int8_available", "int8_model_path", "quantise_int8"]

#: Layers left in f32 when the model has them (EfficientNet-Lite0's stem and classifier).
KEPT_IN_F32 = ("/conv_stem/Conv/WithoutBiases", "/classifier/Gemm/WithoutBiases")
#: What the cache key names: a change of any setting here makes a new file.
RECIPE = "nncf-ptq performance-preset fast-bias-correction f32:stem,classifier calib:v1"


def check_int8_available() -> None:
    """Raise :class:`ClassifierError` naming the extra unless nncf and openvino are installed.

    (Checked before a build spends its time on calibration.)
    """
    missing = [m for m in ("nncf", "openvino") if importlib.util.find_spec(m) is None]
    if missing:
        raise ClassifierError(
            f"int8 quantisation needs nncf and openvino (pip install 'lcfusion[int8]'): "
            f"{', '.join(missing)} not installed"
        )


def int8_model_path(f32_model: Path) -> Path:
    """The cached int8 IR (``.xml``; its weights beside it as ``.bin``) of ``f32_model``."""
    digest = hashlib.sha256(f"{f32_model.name}|{RECIPE}".encode()).hexdigest()[:12]
    return cache_dir() / f"{f32_model.stem}-int8-{digest}.xml"


def quantise_int8(
    f32_model: Path, calibration: Sequence[Float32Array], out: Path | None = None
) -> Path:
    """Quantise ``f32_model`` (an ``.onnx`` file) to int8, calibrated on ``calibration``.

    Args:
        f32_model: the f32 ONNX classifier (its metadata, name, labels and preprocessing,
            are kept in the IR).
        calibration: preprocessed batches (N, 3, H, W) as the model takes them.
        out: the ``.xml`` to write (default :func:`int8_model_path`); written to a temporary
            name and renamed, ``.bin`` first, so a file at ``out`` is always complete.

    Raises:
        ClassifierError: nncf is not installed, no calibration batch, or the quantisation
            or the writing failed.
    """
    if not calibration:
        raise ClassifierError("int8 quantisation needs at least one calibration batch")
    try:
        import nncf
        import openvino as ov
    except ImportError as err:
        raise ClassifierError(
            f"int8 quantisation needs nncf and openvino (pip install 'lcfusion[int8]'): {err}"
        ) from err
    out = out if out is not None else int8_model_path(f32_model)
    try:
        model = ov.Core().read_model(str(f32_model))
        present = {op.get_friendly_name() for op in model.get_ordered_ops()}
        kept = [name for name in KEPT_IN_F32 if name in present]
        quantised = nncf.quantize(
            model,
            nncf.Dataset(list(calibration)),
            preset=nncf.QuantizationPreset.PERFORMANCE,
            subset_size=len(calibration),
            ignored_scope=nncf.IgnoredScope(names=kept),
        )
        out.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=out.parent, prefix=".int8-") as folder:
            staged = Path(folder) / "model.xml"
            ov.save_model(quantised, str(staged), compress_to_fp16=False)
            staged.with_suffix(".bin").replace(out.with_suffix(".bin"))
            staged.replace(out)
    except Exception as err:  # nncf's errors share no base; OpenVINO raises RuntimeError
        raise ClassifierError(f"int8 quantisation of {f32_model} failed: {err}") from err
    return out
