"""Cheaper EfficientNet-Lite0 variants for the all-objects mode: speed and top-1 agreement.

    .venv/bin/python bench/reduced_models.py [--threads 2] [--repeats 7] [--json]

Compares, against the default (fp32, 224×224 input, ONNX Runtime):

* smaller inputs (``model.input_size`` 192, 160, 128: the same weights, the short side
  before the centre crop scaled by 256/224);
* static int8 quantisation (ONNX Runtime QDQ, per-channel weights, MinMax calibration on
  crops of half of the photos), at 224.

Speed: one forward pass on 15 crops (5 objects × 3 boxes, the all-objects frame), all
variants interleaved in one process. Agreement: the share of real photos (and of random
crops of them) on which the variant's top-1 label equals the default's, on
``../shared/data/objects`` (ImageNet-class photos). Agreement measures how much a variant
changes the detector's answers, not accuracy. Quantised files go to a temporary directory.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from lcfusion.adapters.classifiers import load_classifier
from lcfusion.adapters.classifiers.onnx_runtime import OnnxClassifier
from lcfusion.core.preprocessing import preprocess_batch
from lcfusion.core.types import UInt8Image

REPO = Path(__file__).resolve().parents[1]
PHOTOS = REPO / ".." / "shared" / "data" / "objects"


def photos_and_crops(
    per_photo: int = 4, seed: int = 0
) -> tuple[list[UInt8Image], list[UInt8Image]]:
    """The RGB photos and, for each, itself plus ``per_photo`` random crops (30–100 % sides)."""
    rng = np.random.default_rng(seed)
    photos = []
    for path in sorted(PHOTOS.glob("*.JPEG")):
        bgr = cv2.imread(str(path))
        if bgr is not None:
            photos.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    crops: list[UInt8Image] = []
    for photo in photos:
        height, width = photo.shape[:2]
        crops.append(photo)
        for _ in range(per_photo):
            w, h = int(rng.uniform(0.3, 1.0) * width), int(rng.uniform(0.3, 1.0) * height)
            x0, y0 = int(rng.integers(0, width - w + 1)), int(rng.integers(0, height - h + 1))
            crops.append(photo[y0 : y0 + h, x0 : x0 + w])
    return photos, crops


def quantised(default: OnnxClassifier, calibration: list[UInt8Image], folder: Path) -> Path:
    """Static int8 QDQ quantisation of the default model, calibrated on ``calibration``."""
    import onnxruntime
    from onnxruntime.quantization import (
        CalibrationDataReader,
        QuantFormat,
        QuantType,
        quantize_static,
    )
    from onnxruntime.quantization.shape_inference import quant_pre_process

    batch = preprocess_batch(calibration, default.spec.preprocessing)
    session = onnxruntime.InferenceSession(str(default.path), providers=["CPUExecutionProvider"])
    input_name = session.get_inputs()[0].name

    class Reader(CalibrationDataReader):  # type: ignore[misc]
        def __init__(self) -> None:
            self._rows = iter(range(batch.shape[0]))

        def get_next(self) -> dict[str, np.ndarray] | None:
            row = next(self._rows, None)
            return None if row is None else {input_name: batch[row : row + 1]}

    prepared, output = folder / "prepared.onnx", folder / "int8_qdq.onnx"
    quant_pre_process(str(default.path), str(prepared))
    quantize_static(
        str(prepared),
        str(output),
        Reader(),
        quant_format=QuantFormat.QDQ,
        per_channel=True,
        activation_type=QuantType.QUInt8,
        weight_type=QuantType.QInt8,
    )
    return output


def interleaved_ms(functions: dict[str, Callable[[], object]], repeats: int) -> dict[str, float]:
    """Median milliseconds of each function, run round-robin after one warm-up call each."""
    for function in functions.values():
        function()
    laps: dict[str, list[float]] = {name: [] for name in functions}
    for _ in range(repeats):
        for name, function in functions.items():
            start = time.perf_counter()
            function()
            laps[name].append((time.perf_counter() - start) * 1e3)
    return {name: statistics.median(values) for name, values in laps.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2, help="ONNX Runtime intra-op threads")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--json", action="store_true", help="print a JSON line at the end")
    args = parser.parse_args()

    photos, crops = photos_and_crops()
    if not photos:
        raise SystemExit(f"no photos in {PHOTOS}")
    default = load_classifier("efficientnet_lite0", backend="onnx", threads=args.threads)
    assert isinstance(default, OnnxClassifier)
    variants: dict[str, OnnxClassifier] = {"fp32 224 (default)": default}
    for size in (192, 160, 128):
        preprocessing = dataclasses.replace(
            default.spec.preprocessing, input_size=size, resize_size=round(size * 256 / 224)
        )
        variant = load_classifier(
            "efficientnet_lite0", backend="onnx", threads=args.threads, preprocessing=preprocessing
        )
        assert isinstance(variant, OnnxClassifier)
        variants[f"fp32 {size}"] = variant
    with tempfile.TemporaryDirectory() as folder:
        calibration = [c for k, c in enumerate(crops) if (k // 5) % 2 == 0]
        path = quantised(default, calibration, Path(folder))
        variants["int8 224 (static QDQ)"] = OnnxClassifier(
            path, spec=default.spec, threads=args.threads, device="cpu"
        )
        reference_photos = default.probabilities(photos).argmax(axis=1)
        reference_crops = default.probabilities(crops).argmax(axis=1)
        frame = crops[:15]
        batches = {n: preprocess_batch(frame, v.spec.preprocessing) for n, v in variants.items()}
        speed = interleaved_ms(
            {n: (lambda v=v, b=batches[n]: v.forward(b)) for n, v in variants.items()},
            args.repeats,
        )
        report: dict[str, Any] = {"photos": len(photos), "crops": len(crops), "variants": {}}
        print(f"{len(photos)} photos, {len(crops)} photos+crops; forward pass on 15 crops")
        print(f"  {'variant':<24s} {'15 crops ms':>12s} {'top-1 = default':>18s}")
        for name, variant in variants.items():
            photo_agree = float(
                np.mean(variant.probabilities(photos).argmax(axis=1) == reference_photos)
            )
            crop_agree = float(
                np.mean(variant.probabilities(crops).argmax(axis=1) == reference_crops)
            )
            report["variants"][name] = {
                "forward_15_crops_ms": speed[name],
                "top1_agreement_photos": photo_agree,
                "top1_agreement_photos_and_crops": crop_agree,
            }
            print(
                f"  {name:<24s} {speed[name]:12.1f} "
                f"{photo_agree:8.1%} photos, {crop_agree:6.1%} with crops"
            )
    if args.json:
        print(json.dumps(report))


if __name__ == "__main__":
    main()
