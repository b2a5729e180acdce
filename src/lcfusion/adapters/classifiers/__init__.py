"""Classifier adapters: torch (EfficientNet-Lite0, ResNet18), ONNX Runtime and OpenVINO.

:func:`load_classifier` is the one entry point. This module stays light: torch, timm,
onnxruntime and openvino are imported inside the functions, only for the backend used.

Backend choice (``backend="auto"``), first that is installed and loads: OpenVINO on the CPU
(skipped for ``device="cuda"``), then ONNX Runtime, then torch. A built-in model runs
through either ONNX engine from an export cached in :func:`~.catalog.cache_dir`
(``$LCFUSION_CACHE`` or ``~/.cache/lcfusion``). The first use exports it from torch and
accepts the file only if ONNX Runtime agrees with torch (top-1 equal, max |Δp| ≤ 1e-4);
later uses load the cached file without importing torch. ``device="cuda"`` with an
onnxruntime that has no CUDA provider selects torch. When a backend fails to load, ``auto``
logs a warning and tries the next; a named backend raises instead.

Precision (``precision``): ``"auto"`` and ``"f32"`` run f32 with every backend; ``"bf16"``
runs only with OpenVINO on a CPU with native bf16 (:mod:`.openvino_runtime`: faster, and it
changes some answers, so ``"auto"`` does not choose it); ``"int8"`` runs a built-in model's
int8 quantisation with OpenVINO (:mod:`.openvino_int8`, cached beside the ONNX export; built by
``lcfusion build-int8`` or the first use through ``lcfusion.app.bootstrap.build_classifier``;
opt-in for the same reason).

Who imports it: the composition root (:mod:`lcfusion.app.bootstrap`), the public API's
``load_classifier``, benchmarks and tests; it imports only ``lcfusion.core``.
"""

from __future__ import annotations

import importlib.util
import logging
from pathlib import Path

from lcfusion.adapters.classifiers.base import PRECISIONS, BatchClassifier
from lcfusion.adapters.classifiers.catalog import (
    BUILTIN_MODELS,
    builtin_spec,
    cache_dir,
    default_weights_path,
    export_cache_path,
    imagenet_labels,
)
from lcfusion.adapters.classifiers.model_dir import read_model_dir
from lcfusion.core.preprocessing import ModelSpec, Preprocessing
from lcfusion.errors import ClassifierError

__all__ = [
    "BACKENDS",
    "BUILTIN_MODELS",
    "PRECISIONS",
    "BatchClassifier",
    "cache_dir",
    "cached_onnx_export",
    "describe_classifier",
    "imagenet_labels",
    "load_classifier",
    "onnx_runtime_available",
    "openvino_available",
]

#: Accepted values of ``backend``.
BACKENDS: tuple[str, ...] = ("auto", "torch", "onnx", "openvino")

_log = logging.getLogger(__name__)

#: The precisions only OpenVINO runs (on the CPU).
OPENVINO_PRECISIONS = ("bf16", "int8")


def onnx_runtime_available() -> bool:
    """True when ``onnxruntime`` can be imported (without importing it)."""
    return importlib.util.find_spec("onnxruntime") is not None


def openvino_available() -> bool:
    """True when ``openvino`` can be imported (without importing it)."""
    return importlib.util.find_spec("openvino") is not None


def describe_classifier(classifier: object) -> str:
    """A one-line description, e.g. ``"efficientnet_lite0 (openvino, bf16, cpu)"``.

    Works on any :class:`~lcfusion.core.ports.Classifier`; the backend, precision and device
    are shown where the object has them (a :class:`BatchClassifier` has all three).
    """
    name = getattr(classifier, "name", type(classifier).__name__)
    details = [
        str(getattr(classifier, attr))
        for attr in ("backend", "precision", "device")
        if hasattr(classifier, attr)
    ]
    return f"{name} ({', '.join(details)})" if details else str(name)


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
    try:
        from lcfusion.adapters.classifiers.export import export_onnx
        from lcfusion.adapters.classifiers.torch_models import load_torch_classifier
    except ImportError as err:
        raise ClassifierError(
            f"exporting {name} to ONNX needs torch, onnx and onnxruntime "
            f"(pip install 'lcfusion[torch,onnx]'): {err}"
        ) from err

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
    precision: str = "auto",
) -> BatchClassifier:
    """Build a classifier implementing the :class:`~lcfusion.core.ports.Classifier` port.

    Args:
        name_or_path: ``"efficientnet_lite0"`` (default model, offline ImageNet weights),
            ``"resnet18"`` (the thesis' model; needs ``weights`` or torchvision's cache),
            a path to an ``.onnx`` classifier, or a model directory (``model.onnx`` +
            ``model.json``, :mod:`.model_dir`).
        device: ``"auto"`` (GPU when the chosen backend sees one), ``"cpu"`` or ``"cuda"``
            (OpenVINO runs on the CPU only).
        backend: ``"auto"`` (OpenVINO, else ONNX Runtime, else torch; see the module
            docstring), ``"torch"``, ``"onnx"`` (ONNX Runtime) or ``"openvino"``.
        threads: intra-op threads of ONNX Runtime or OpenVINO (default 2), or
            ``torch.set_num_threads``.
        weights: a state-dict file replacing the built-in model's default weights.
        preprocessing: replaces the model's default preprocessing (e.g.
            ``Preprocessing.thesis()``, the stretch-to-256 policy).
        download: let ResNet18 download torchvision's ImageNet weights when not cached.
        precision: ``"auto"``, ``"f32"``, ``"bf16"`` or ``"int8"`` (the last two: OpenVINO
            only; ``"int8"``: a built-in model whose int8 file is built, see the module
            docstring).

    Raises:
        ClassifierError: unknown model, backend or precision, bf16 without OpenVINO (or on a
            CPU without native bf16), missing or mismatched weights, a file the runtime
            cannot load, or a failed export check with a named ONNX backend.
    """
    if backend not in BACKENDS:
        raise ClassifierError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if precision not in PRECISIONS:
        raise ClassifierError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    if precision in OPENVINO_PRECISIONS and backend in ("torch", "onnx"):
        raise ClassifierError(
            f"precision {precision!r} needs the OpenVINO backend; backend {backend!r} runs f32 only"
        )
    text = str(name_or_path)
    spec = None
    if Path(text).is_dir():
        # A model directory (lcfusion finetune): its model.json gives the spec.
        model_dir = read_model_dir(Path(text))
        text, spec = str(model_dir.onnx_path), model_dir.spec
    is_file = text.lower().endswith(".onnx")
    if is_file:
        if precision == "int8":
            raise ClassifierError(
                f"precision 'int8' runs a built-in model's quantisation, not a file ({text})"
            )
        if backend == "torch":
            raise ClassifierError(f"{text} is an ONNX file; it cannot run with backend 'torch'")
        if not Path(text).is_file():
            raise ClassifierError(f"ONNX model {text} does not exist")
    elif text not in BUILTIN_MODELS:
        raise ClassifierError(
            f"unknown model {text!r}: use one of {', '.join(BUILTIN_MODELS)}, "
            "a .onnx file or a model directory"
        )
    order = _auto_order(device, precision, is_file) if backend == "auto" else [backend]
    if not order:
        needs = (
            "openvino, on the CPU"
            if precision in OPENVINO_PRECISIONS
            else "openvino or onnxruntime"
        )
        raise ClassifierError(
            f"{text} with device {device!r} and precision {precision!r} needs {needs} "
            "(pip install 'lcfusion[openvino]')"
        )
    for candidate in order[:-1]:
        try:
            return _load(
                candidate, text, device, threads, weights, preprocessing, download, precision, spec
            )
        except ClassifierError as err:
            _log.warning("backend %s failed for %s (%s); trying the next", candidate, text, err)
    return _load(
        order[-1], text, device, threads, weights, preprocessing, download, precision, spec
    )


def _built_int8_model(name: str, f32_model: Path) -> Path:
    """The int8 IR of a built-in model's export; an error saying how to build it if missing."""
    from lcfusion.adapters.classifiers.openvino_int8 import int8_model_path

    path = int8_model_path(f32_model)
    if not path.is_file():
        raise ClassifierError(
            f"the int8 model of {name} is not built yet ({path}): run `lcfusion build-int8`, "
            "or let `lcfusion.app.bootstrap.build_classifier` build it on first use"
        )
    return path


def _auto_order(device: str, precision: str, is_file: bool) -> list[str]:
    """The backends ``backend="auto"`` tries, in order, for this device and precision."""
    order = []
    if device != "cuda" and openvino_available():
        order.append("openvino")
    if precision not in OPENVINO_PRECISIONS:
        if onnx_runtime_available() and (device != "cuda" or _onnx_runtime_has_cuda()):
            order.append("onnx")
        if not is_file:
            order.append("torch")
    return order


def _load(
    backend: str,
    name_or_path: str,
    device: str,
    threads: int | None,
    weights: Path | None,
    preprocessing: Preprocessing | None,
    download: bool,
    precision: str,
    spec: ModelSpec | None = None,
) -> BatchClassifier:
    """One backend's classifier for a built-in model name or an ``.onnx`` path (``spec``:
    a model directory's, instead of the file's metadata)."""
    if backend == "torch":
        try:
            from lcfusion.adapters.classifiers.torch_models import load_torch_classifier
        except ImportError as err:
            raise ClassifierError(
                f"model {name_or_path} needs torch, torchvision and timm "
                f"(pip install 'lcfusion[torch]'): {err}"
            ) from err
        return load_torch_classifier(
            name_or_path,
            weights,
            device=device,
            threads=threads,
            preprocessing=preprocessing,
            download=download,
        )
    if backend == "openvino" and not openvino_available():
        raise ClassifierError(
            "backend 'openvino' needs openvino (pip install 'lcfusion[openvino]')"
        )
    if backend == "onnx" and not onnx_runtime_available():
        raise ClassifierError("backend 'onnx' needs onnxruntime (pip install 'lcfusion[onnx]')")
    if name_or_path in BUILTIN_MODELS:
        # The export carries the preprocessing in its metadata.
        path = cached_onnx_export(name_or_path, weights, preprocessing, download)
        preprocessing = None
        if precision == "int8":
            path = _built_int8_model(name_or_path, path)
    else:
        path = Path(name_or_path)
    if backend == "openvino":
        from lcfusion.adapters.classifiers.openvino_runtime import OpenVinoClassifier

        return OpenVinoClassifier(
            path,
            spec=spec,
            threads=threads,
            device=device,
            precision=precision,
            preprocessing=preprocessing,
        )
    from lcfusion.adapters.classifiers.onnx_runtime import OnnxClassifier

    return OnnxClassifier(
        path, spec=spec, threads=threads, device=device, preprocessing=preprocessing
    )
