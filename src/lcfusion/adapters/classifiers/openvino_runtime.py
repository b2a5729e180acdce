"""OpenVINO classifier: runs an ImageNet-style ``.onnx`` classifier on OpenVINO's CPU plugin.

The same files as :class:`~lcfusion.adapters.classifiers.onnx_runtime.OnnxClassifier`, with
the same spec resolution (:func:`~.onnx_file.onnx_model_spec`; OpenVINO's ONNX reader keeps
the file's metadata under ``rt_info["framework"]``).

Batch sizes: one compiled model with a dynamic batch axis runs any batch. A batch size that
recurs (seen :data:`HOT_AFTER` times) also gets a model compiled for exactly that size, which
is faster (14 crops: ≈ 56 ms against ≈ 65 ms on this project's 2-core machine); it takes
≈ 0.13 s to compile, once, on a background thread, while the batches keep running on the
dynamic model. At most :data:`SHAPE_CACHE` of them are kept, those of the most
frequent sizes (counts halve every :data:`COUNT_HALF_LIFE` calls, so the set follows the
scene). A size seen once or twice, as when the number of objects changes from frame to frame,
never waits for a compilation; memory stays bounded (each static model holds its own weights
and activations: ≈ 40–60 MB for batches of 2–8 crops here).

Precision (``precision``): ``"f32"``; ``"bf16"`` (most layers take bfloat16 inputs and
weights, 8 bits of mantissa, and accumulate in f32), which needs a CPU with native bf16
arithmetic (AVX512-BF16 or AMX: OpenVINO lists ``"BF16"`` in the CPU's
``OPTIMIZATION_CAPABILITIES``); or ``"auto"``, which is :data:`AUTO_PRECISION` (f32). The
precision OpenVINO compiled for is read back and reported by
:attr:`OpenVinoClassifier.precision`.

bf16 is opt-in because it changes answers: on 1119 real crops it ran the all-objects batch
≈ 2.2× faster than f32 but gave another top-1 label than f32 on 13 % of them, and changed the
detections of 27 of 168 frames of the default demo mission (``bench/precision.py``,
``docs/performance.md``, "OpenVINO / bf16").

openvino is imported only in this module.
"""

from __future__ import annotations

import atexit
import logging
import os
import threading
import weakref
from collections import Counter
from pathlib import Path

import numpy as np
import openvino as ov
from numpy.typing import NDArray

from lcfusion.adapters.classifiers.base import PRECISIONS
from lcfusion.adapters.classifiers.onnx_file import (
    SPEC_METADATA_KEY,
    Dims,
    OnnxFileClassifier,
    checked_threads,
    onnx_model_spec,
)
from lcfusion.core.preprocessing import Float32Array, ModelSpec, Preprocessing
from lcfusion.errors import ClassifierError

__all__ = [
    "AUTO_PRECISION",
    "COUNT_HALF_LIFE",
    "HOT_AFTER",
    "SHAPE_CACHE",
    "OpenVinoClassifier",
    "cpu_has_native_bf16",
]

#: Most models compiled for one batch size kept (besides the dynamic-batch model).
SHAPE_CACHE = 6
#: Calls of one batch size after which it gets a model compiled for it.
HOT_AFTER = 3
#: Calls after which every batch size's count is halved.
COUNT_HALF_LIFE = 256

_log = logging.getLogger(__name__)

#: What ``precision="auto"`` runs: f32 (bf16 changes too many answers; module docstring).
AUTO_PRECISION = "f32"


def cpu_has_native_bf16(core: ov.Core | None = None) -> bool:
    """True when OpenVINO's CPU plugin lists ``"BF16"`` among the CPU's capabilities."""
    core = ov.Core() if core is None else core
    return "BF16" in core.get_property("CPU", "OPTIMIZATION_CAPABILITIES")


def _dims(shape: ov.PartialShape) -> Dims:
    """An OpenVINO partial shape as :data:`Dims` (``None`` for a dynamic axis)."""
    return [d.get_length() if d.is_static else None for d in shape]


def _resolve_precision(precision: str, core: ov.Core) -> str:
    """The precision hint to compile with: ``"f32"`` or ``"bf16"`` (``"int8"``: the quantised
    layers run in int8 whatever the hint, the others in f32); checks the CPU can do bf16."""
    if precision not in PRECISIONS:
        raise ClassifierError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    if precision in ("auto", "int8"):
        return AUTO_PRECISION
    if precision == "bf16" and not cpu_has_native_bf16(core):
        raise ClassifierError(
            "precision 'bf16' needs a CPU with native bf16 arithmetic (AVX512-BF16 or AMX), "
            "which OpenVINO does not report here; use 'f32' or 'auto'"
        )
    return precision


#: Every live classifier, so that their background compilations finish before the
#: interpreter exits (see :func:`_finish_compilations`).
_LIVE: weakref.WeakSet[OpenVinoClassifier] = weakref.WeakSet()


@atexit.register
def _finish_compilations() -> None:
    """Join every background compilation still running when the interpreter exits.

    A daemon thread left inside OpenVINO's compiler when Python shuts down is torn down with
    the threads OpenVINO started still joinable, and the C++ runtime aborts the process
    ("terminate called without an active exception", exit 134) after an otherwise complete
    run. Waiting for the compilation (a second or so) gives a clean exit instead.
    """
    for classifier in list(_LIVE):
        classifier.wait_for_compilation()


class OpenVinoClassifier(OnnxFileClassifier):
    """An OpenVINO compiled model (CPU plugin, latency hint) behind the Classifier port.

    Args:
        path: the ``.onnx`` file (or an OpenVINO IR ``.xml``, as the int8 model is).
        spec: name, labels and preprocessing; read from the file's metadata when omitted.
        threads: inference threads (``INFERENCE_NUM_THREADS``, default
            :data:`~.base.DEFAULT_THREADS`); they are pinned to cores only when there are
            as many as the machine has cores.
        device: ``"auto"`` or ``"cpu"`` (both the CPU plugin).
        precision: ``"auto"``, ``"f32"``, ``"bf16"`` or ``"int8"`` (see the module docstring).
        preprocessing: replaces the spec's preprocessing (e.g. another resize policy).

    Raises:
        ClassifierError: a missing or unreadable file, a file that is not a classifier of
            one (N, 3, H, W) input, bad ``threads``, ``device`` or ``precision``, bf16 on a
            CPU without it, or a model the CPU plugin cannot compile.
    """

    def __init__(
        self,
        path: Path,
        spec: ModelSpec | None = None,
        threads: int | None = None,
        device: str = "auto",
        precision: str = "auto",
        preprocessing: Preprocessing | None = None,
    ) -> None:
        threads = checked_threads(path, threads)
        if device not in ("auto", "cpu"):
            raise ClassifierError(
                f"device must be 'auto' or 'cpu' with the OpenVINO backend, got {device!r}"
            )
        core = ov.Core()
        wanted = _resolve_precision(precision, core)
        try:
            model = core.read_model(str(path))
        except Exception as err:  # OpenVINO raises untyped RuntimeErrors for bad files
            raise ClassifierError(f"cannot load ONNX model {path}: {err}") from err
        if precision == "int8" and not any(
            op.get_type_name() == "FakeQuantize" for op in model.get_ordered_ops()
        ):
            raise ClassifierError(
                f"precision 'int8' needs a quantised model; {path} has no quantised layer"
            )
        key = ["framework", SPEC_METADATA_KEY]
        metadata = model.get_rt_info(key).astype(str) if model.has_rt_info(key) else None
        spec = onnx_model_spec(
            path,
            [(i.get_any_name(), _dims(i.partial_shape)) for i in model.inputs],
            _dims(model.output(0).partial_shape),
            metadata,
            spec,
            preprocessing,
        )
        self._core, self._model, self._path_text = core, model, str(path)
        self._side = (spec.preprocessing.input_size,) * 2
        self._config = {
            "INFERENCE_NUM_THREADS": threads,
            "INFERENCE_PRECISION_HINT": wanted,
            "PERFORMANCE_HINT": "LATENCY",
            # Pinning binds the threads to the first cores: right for a process that owns
            # the machine, but classifiers of several worker processes (Ray actors with one
            # thread each) would all share core 0 and run at a fraction of their speed.
            "ENABLE_CPU_PINNING": threads >= (os.cpu_count() or 1),
        }
        # At load time: a model OpenVINO cannot run fails here.
        dynamic = self._compile(ov.PartialShape([-1, 3, *self._side]), "any batch size")
        self._dynamic = dynamic.create_infer_request()
        self._static: dict[int, ov.InferRequest] = {}
        self._counts: Counter[int] = Counter()
        self._calls = 0
        self._lock = threading.Lock()
        self._compiler: threading.Thread | None = None
        self._failed: set[int] = set()
        compiled_for = dynamic.get_property("INFERENCE_PRECISION_HINT")
        self._precision = "int8" if precision == "int8" else str(compiled_for.get_type_name())
        super().__init__(spec, path, threads)
        _LIVE.add(self)

    def _compile(self, shape: ov.PartialShape, what: str) -> ov.CompiledModel:
        """The model compiled for input ``shape`` (``what`` names it in the error)."""
        model = self._model.clone()
        try:
            model.reshape(shape)
            return self._core.compile_model(model, "CPU", self._config)
        except Exception as err:  # shape inference or unsupported operators surface here
            raise ClassifierError(
                f"OpenVINO cannot compile ONNX model {self._path_text} for {what}: {err}"
            ) from err

    def _request(self, batch_size: int) -> ov.InferRequest:
        """The infer request for a batch: a static model for a frequent size, else dynamic.

        A size that has become frequent is compiled on a background thread (one at a time;
        OpenVINO releases the GIL while it compiles): until that model is ready the batch
        runs on the dynamic model, so no call waits for a compilation.
        """
        self._calls += 1
        if self._calls % COUNT_HALF_LIFE == 0:
            self._counts = Counter({n: c // 2 for n, c in self._counts.items() if c > 1})
        self._counts[batch_size] += 1
        with self._lock:
            request = self._static.get(batch_size)
            if request is not None:
                return request
            if (
                self._counts[batch_size] >= HOT_AFTER
                and batch_size not in self._failed
                and not (self._compiler is not None and self._compiler.is_alive())
                and self._earns_a_place(batch_size)
            ):
                self._compiler = threading.Thread(
                    target=self._compile_static,
                    args=(batch_size,),
                    name=f"openvino-compile-{batch_size}",
                    daemon=True,
                )
                self._compiler.start()
        return self._dynamic

    def _earns_a_place(self, batch_size: int) -> bool:
        """Room for one more static model, or ``batch_size`` more frequent than the rarest."""
        if len(self._static) < SHAPE_CACHE:
            return True
        return min(self._counts[n] for n in self._static) < self._counts[batch_size]

    def _compile_static(self, batch_size: int) -> None:
        """(Background thread.) Compile a model for ``batch_size`` and make room for it."""
        try:
            compiled = self._compile(
                ov.PartialShape([batch_size, 3, *self._side]), f"a batch of {batch_size}"
            )
            request = compiled.create_infer_request()
        except ClassifierError as err:
            _log.warning("%s; batches of %d stay on the dynamic model", err, batch_size)
            with self._lock:
                self._failed.add(batch_size)
            return
        with self._lock:
            if len(self._static) >= SHAPE_CACHE:
                del self._static[min(self._static, key=lambda n: self._counts[n])]
            self._static[batch_size] = request

    def wait_for_compilation(self) -> None:
        """Block until the background compilation in progress, if any, has finished."""
        compiler = self._compiler
        if compiler is not None:
            compiler.join()

    @property
    def backend(self) -> str:
        """Always ``"openvino"``."""
        return "openvino"

    @property
    def device(self) -> str:
        """Always ``"cpu"``."""
        return "cpu"

    @property
    def compiled_batch_sizes(self) -> tuple[int, ...]:
        """Batch sizes that have a model compiled for exactly them, ascending."""
        with self._lock:
            return tuple(sorted(self._static))

    @property
    def precision(self) -> str:
        """The inference precision OpenVINO compiled the model for: ``"f32"`` or ``"bf16"``,
        or ``"int8"`` for a quantised model."""
        return self._precision

    def forward(self, batch: Float32Array) -> NDArray[np.floating]:
        """One synchronous inference on the batch; returns (N, n_classes) logits (a copy)."""
        outputs = self._request(batch.shape[0]).infer({0: batch})
        result: NDArray[np.floating] = np.array(outputs[0])
        return result
