"""The int8 model of a built-in classifier: calibrated on the simulator's crops, built once.

:func:`ensure_int8_model` returns the cached int8 file of ``precision: int8`` and builds it
when it is missing (``lcfusion build-int8``, or the first
:func:`~lcfusion.app.bootstrap.build_classifier` with that precision): the f32 export of the
shipped weights, quantised by :func:`~lcfusion.adapters.classifiers.openvino_int8.quantise_int8`
on :func:`calibration_crops`. Nothing is downloaded; with the same MuJoCo renderer the same
crops, hence the same file, come out every time.

Calibration crops (in this order): every crop the f32 pipeline classifies in the first
:data:`CALIBRATION_SECONDS` simulated seconds of each bundled scenario's mission
(:data:`CALIBRATION_SCENARIOS`), then scikit-image's bundled photos with seeded random crops
(:func:`~lcfusion.adapters.classifiers.calibration_photos.photo_crops`): the simulator's
renderings alone leave real photos' wider ranges clipped. The real bags of the shared data
hold laser scans only, so they add no crop; the photos of ``../shared/data/objects``, on
which int8's accuracy is measured, are not used.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lcfusion.adapters.classifiers import cached_onnx_export, load_classifier
from lcfusion.adapters.classifiers.calibration_photos import photo_crops
from lcfusion.adapters.classifiers.openvino_int8 import (
    check_int8_available,
    int8_model_path,
    quantise_int8,
)
from lcfusion.app.config import ModelConfig
from lcfusion.core.ports import Classifier
from lcfusion.core.preprocessing import preprocess_batch
from lcfusion.core.types import Prediction, UInt8Image

__all__ = [
    "CALIBRATION_SCENARIOS",
    "CALIBRATION_SECONDS",
    "CropRecorder",
    "calibration_crops",
    "ensure_int8_model",
]

_LOG = logging.getLogger(__name__)

#: The bundled scenarios whose missions give the simulator's calibration crops.
CALIBRATION_SCENARIOS = ("thesis_lab", "corridor", "cluttered_room")
#: Simulated seconds of each mission (≈ 170 crops in all, ≈ 15 s of wall time here).
CALIBRATION_SECONDS = 8.0


class CropRecorder:
    """A classifier's stand-in that keeps a copy of every crop passed to :meth:`classify`."""

    def __init__(self, inner: Classifier) -> None:
        self.inner = inner
        self.crops: list[UInt8Image] = []

    def __getattr__(self, attribute: str) -> Any:
        """Everything else (name, labels, backend …) is the wrapped classifier's."""
        return getattr(self.inner, attribute)

    def classify(self, crops: Sequence[UInt8Image], top_k: int = 5) -> list[Prediction]:
        """Copy the crops (they are views into the frame), then classify them."""
        self.crops.extend(np.array(crop) for crop in crops)
        return self.inner.classify(crops, top_k)


def calibration_crops(classifier: Classifier) -> list[UInt8Image]:
    """The simulator's crops (missions driven by ``classifier``), then the bundled photos'.

    Raises:
        SimulationError: MuJoCo or its renderer is unavailable.
    """
    from lcfusion.app.bootstrap import run_demo
    from lcfusion.app.demo import DemoOptions

    recorder = CropRecorder(classifier)
    for scenario in CALIBRATION_SCENARIOS:
        options = DemoOptions(
            scenario=scenario,
            out_dir=None,
            seconds=CALIBRATION_SECONDS,
            video=False,
            progress=False,
            tracks=False,
        )
        run_demo(options, classifier=recorder)
    return recorder.crops + photo_crops()


def ensure_int8_model(config: ModelConfig | None = None) -> Path:
    """The int8 model file of ``config``'s built-in model, built first when missing.

    Raises:
        ClassifierError: not a built-in model, no OpenVINO or nncf, or the build failed.
        SimulationError: building needs the simulator, and MuJoCo is unavailable.
    """
    from lcfusion.app.bootstrap import model_preprocessing

    config = config if config is not None else ModelConfig()
    preprocessing = model_preprocessing(config)
    f32_model = cached_onnx_export(config.name, config.weights, preprocessing)
    path = int8_model_path(f32_model)
    if path.is_file():
        return path
    check_int8_available()
    _LOG.warning("building the int8 model of %s (once, about a minute): %s", config.name, path)
    f32 = load_classifier(
        config.name,
        backend="openvino",
        precision="f32",
        weights=config.weights,
        preprocessing=preprocessing,
    )
    spec = f32.spec.preprocessing
    batches = [preprocess_batch([crop], spec) for crop in calibration_crops(f32)]
    return quantise_int8(f32_model, batches, path)
