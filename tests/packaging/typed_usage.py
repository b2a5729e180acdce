"""A robot stack's use of lcfusion: type-checked with ``mypy --strict`` against the wheel.

Run: ``python typed_usage.py FRAME_DIR MODEL.onnx``. It detects every object of the example
frame (``scan.json``, ``image.png``, ``camera.yaml``, ``extrinsic.yaml``) with an ONNX
classifier and prints one ``label distance_m`` line per detection.
"""

from __future__ import annotations

import sys
from pathlib import Path

import lcfusion


def detect_all(frame: Path, model: Path) -> list[lcfusion.Detection]:
    """Every detection of one scan + image pair, in the order of the laser's clusters."""
    camera: lcfusion.CameraModel = lcfusion.load_camera_info(frame / "camera.yaml")
    extrinsic: lcfusion.Extrinsic = lcfusion.load_extrinsic(frame / "extrinsic.yaml")
    config = lcfusion.DetectorConfig(
        model=lcfusion.ModelConfig(name=str(model), backend="onnx"),
        pipeline=lcfusion.PipelineConfig(selection=lcfusion.SelectionMode.ALL),
    )
    pipeline: lcfusion.DetectionPipeline = lcfusion.build_pipeline(camera, extrinsic, config)
    scan: lcfusion.LaserScan = lcfusion.load_scan(frame / "scan.json")
    image = lcfusion.load_image_rgb(frame / "image.png")
    result: lcfusion.FrameResult = pipeline.detect(scan, image)
    return list(result.detections)


def main(argv: list[str]) -> int:
    """Print ``label distance_m`` for each detection of the frame in ``argv[0]``."""
    frame, model = Path(argv[0]), Path(argv[1])
    for detection in detect_all(frame, model):
        distance: float = detection.distance_m
        print(f"{detection.label} {distance:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
