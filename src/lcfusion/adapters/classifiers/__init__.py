"""Classifier adapters: torch (EfficientNet-Lite0, ResNet18) and ONNX Runtime.

:func:`load_classifier` is the one entry point. This module stays light: torch, timm and
onnxruntime are imported inside the function, only for the backend actually used.

Backend choice (``backend="auto"``): when ``onnxruntime`` is installed, a built-in model runs
through ONNX Runtime from an export cached in :func:`~.catalog.cache_dir`
(``$LCFUSION_CACHE`` or ``~/.cache/lcfusion``). The first use exports it from torch and
accepts the file only if ONNX Runtime agrees with torch (top-1 equal, max |Δp| ≤ 1e-4);
later uses load the cached file without importing torch. ``device="cuda"`` with an
onnxruntime that has no CUDA provider selects torch instead.
"""

from __future__ import annotations

import importlib.util
import logging
from pathlib import Path

from lcfusion.adapters.classifiers.base import BatchClassifier
from lcfusion.adapters.classifiers.catalog import (
    BUILTIN_MODELS,
    builtin_spec,
    cache_dir,
    default_weights_path,
    export_cache_path,
    imagenet_labels,
)
from lcfusion.core.preprocessing import Preprocessing
from lcfusion.errors import ClassifierError

__all__ = [
    "BACKENDS",
    "BUILTIN_MODELS",
    "BatchClassifier",
    "cache_dir",
    "cached_onnx_export",
    "imagenet_labels",
    "load_classifier",
    "onnx_runtime_available",
]

#: Accepted values of ``backend``.
BACKENDS: tuple[str, ...] = ("auto", "torch", "onnx")

_log = logging.getLogger(__name__)


def onnx_runtime_available() -> bool:
    """True when ``onnxruntime`` can be imported (without importing it)."""
    return importlib.util.find_spec("onnxruntime") is not None


def _onnx_runtime_has_cuda() -> bool:
    import onnxruntime

    return "CUDAExecutionProvider" in onnxruntime.get_available_providers()


def cached_onnx_export(
    name: str,
    weights: Path | None = None,
    preprocessing: Preprocessing | None = None,
    download: bool = False,
) -> Path:
    """The cached, validated ONNX export of a built-in model, exporting it on first use.

    The cache file is keyed by the weights' content and the preprocessing
    (:func:`~.catalog.export_cache_path`). A fresh export is checked against torch on a batch
    of test crops; a disagreement raises ClassifierError and leaves no file behind.
    """
    spec = builtin_spec(name, preprocessing)
    weights_path = weights if weights is not None else default_weights_path(name)
    torch_classifier = None
    if not weights_path.is_file():
        # Let the torch builder produce its own error (or download ResNet18's weights).
        from lcfusion.adapters.classifiers.torch_models import load_torch_classifier

        torch_classifier = load_torch_classifier(
            name, weights, device="cpu", preprocessing=preprocessing, download=download
        )
    path = export_cache_path(spec, weights_path)
    if path.is_file():
        return path
    from lcfusion.adapters.classifiers.export import export_onnx
    from lcfusion.adapters.classifiers.torch_models import load_torch_classifier

    if torch_classifier is None:
        torch_classifier = load_torch_classifier(
            name, weights, device="cpu", preprocessing=preprocessing
        )
    report = export_onnx(torch_classifier, path, check=True)
    if not report.passed:
        path.unlink(missing_ok=True)
        raise ClassifierError(
            f"ONNX export of {name} disagrees with torch: max |Δp| = "
            f"{report.max_abs_prob_diff:.3g} (tolerance {report.tolerance:.1g}), "
            f"top-1 equal: {report.top1_agree}"
        )
    _log.info("exported %s to %s (max |Δp| = %.3g)", name, path, report.max_abs_prob_diff)
    return path


def load_classifier(
    name_or_path: str | Path,
    device: str = "auto",
    backend: str = "auto",
    threads: int | None = None,
    weights: Path | None = None,
    preprocessing: Preprocessing | None = None,
    download: bool = False,
) -> BatchClassifier:
    """Build a classifier implementing the :class:`~lcfusion.core.ports.Classifier` port.

    Args:
        name_or_path: ``"efficientnet_lite0"`` (default model, offline ImageNet weights),
            ``"resnet18"`` (the thesis' model; needs ``weights`` or torchvision's cache), or
            a path to an ``.onnx`` classifier.
        device: ``"auto"`` (GPU when the chosen backend sees one), ``"cpu"`` or ``"cuda"``.
        backend: ``"auto"`` (ONNX Runtime when installed, see the module docstring),
            ``"torch"`` or ``"onnx"``.
        threads: ONNX Runtime intra-op threads (default 2), or ``torch.set_num_threads``.
        weights: a state-dict file replacing the built-in model's default weights.
        preprocessing: replaces the model's default preprocessing (e.g.
            ``Preprocessing.thesis()``, the stretch-to-256 policy).
        download: let ResNet18 download torchvision's ImageNet weights when not cached.

    Raises:
        ClassifierError: unknown model or backend, missing or mismatched weights, a file
            ONNX Runtime cannot load, or a failed export check with ``backend="onnx"``.
    """
    if backend not in BACKENDS:
        raise ClassifierError(f"backend must be one of {BACKENDS}, got {backend!r}")
    text = str(name_or_path)
    if text.lower().endswith(".onnx"):
        if backend == "torch":
            raise ClassifierError(f"{text} is an ONNX file; it cannot run with backend 'torch'")
        if not onnx_runtime_available():
            raise ClassifierError(f"{text} needs onnxruntime (pip install 'lcfusion[onnx]')")
        from lcfusion.adapters.classifiers.onnx_runtime import OnnxClassifier

        return OnnxClassifier(
            Path(text), threads=threads, device=device, preprocessing=preprocessing
        )
    if text not in BUILTIN_MODELS:
        raise ClassifierError(
            f"unknown model {text!r}: use one of {', '.join(BUILTIN_MODELS)} or a .onnx file"
        )
    if backend == "auto":
        use_onnx = onnx_runtime_available() and (device != "cuda" or _onnx_runtime_has_cuda())
        backend = "onnx" if use_onnx else "torch"
        if use_onnx:
            try:
                return _load_onnx(text, device, threads, weights, preprocessing, download)
            except ClassifierError as err:
                _log.warning(
                    "ONNX Runtime path failed for %s (%s); falling back to torch", text, err
                )
                backend = "torch"
    if backend == "onnx":
        if not onnx_runtime_available():
            raise ClassifierError("backend 'onnx' needs onnxruntime (pip install 'lcfusion[onnx]')")
        return _load_onnx(text, device, threads, weights, preprocessing, download)
    try:
        from lcfusion.adapters.classifiers.torch_models import load_torch_classifier
    except ImportError as err:
        raise ClassifierError(
            f"model {text} needs torch, torchvision and timm (pip install 'lcfusion[torch]'): {err}"
        ) from err
    return load_torch_classifier(
        text,
        weights,
        device=device,
        threads=threads,
        preprocessing=preprocessing,
        download=download,
    )


def _load_onnx(
    name: str,
    device: str,
    threads: int | None,
    weights: Path | None,
    preprocessing: Preprocessing | None,
    download: bool,
) -> BatchClassifier:
    from lcfusion.adapters.classifiers.onnx_runtime import OnnxClassifier

    path = cached_onnx_export(name, weights, preprocessing, download)
    return OnnxClassifier(path, threads=threads, device=device)
