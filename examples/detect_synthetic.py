"""Detect real photos in a generated scene with the real offline model, and write the outputs.

Run: ``python examples/detect_synthetic.py [--out out/examples/synthetic] [--model NAME]``.
``--inputs-only`` writes the input files and stops (no classifier needed): the example frame
committed in ``examples/data/two_posters/`` is
``python examples/detect_synthetic.py --inputs examples/data/two_posters --inputs-only``.

It stands two "posters" on the floor in front of a 361-beam laser (180°, 0.5°) and a 640×480
camera 0.2 m above it: scikit-image's coffee photo 1.5 m away at +15° and its cat photo
2.5 m away at −12°. It writes the scene's input files (``scan.json``, ``image.png``,
``camera.yaml``, ``extrinsic.yaml``; into ``--inputs``, by default ``OUT/inputs``) so that
``lcfusion detect`` can be run on them, runs the detector in "all objects" mode (one forward
pass for the six boxes), prints each detection against the ground truth, and writes
``detections.json``, ``annotated.png`` and ``topdown.png``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from skimage import data

from lcfusion.adapters.sim.synthetic_scene import Poster, make_scene
from lcfusion.app.bootstrap import build_pipeline
from lcfusion.app.config import DetectorConfig
from lcfusion.app.detect_files import DetectInputs, write_detect_outputs
from lcfusion.core.types import UInt8Image


def centre_square(photo: UInt8Image) -> UInt8Image:
    """The largest centred square of a photo (the posters are square)."""
    height, width = photo.shape[:2]
    side = min(height, width)
    top, left = (height - side) // 2, (width - side) // 2
    return photo[top : top + side, left : left + side]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/examples/synthetic"))
    parser.add_argument("--model", default="efficientnet_lite0")
    parser.add_argument("--backend", default="auto", choices=("auto", "torch", "onnx", "openvino"))
    parser.add_argument("--precision", default="auto", choices=("auto", "f32", "bf16"))
    parser.add_argument("--inputs", type=Path, help="folder for the input files (OUT/inputs)")
    parser.add_argument("--inputs-only", action="store_true", help="write the inputs and stop")
    args = parser.parse_args()

    scene = make_scene(
        [
            Poster(centre_square(data.coffee()), 1.5, math.radians(15.0), 0.5, 0.5),
            Poster(centre_square(data.chelsea()), 2.5, math.radians(-12.0), 0.5, 0.5),
        ],
        range_noise_m=0.003,
    )
    files = scene.save(args.inputs or args.out / "inputs")
    if args.inputs_only:
        print(f"wrote {files.scan}, {files.image}, {files.camera}, {files.extrinsic}")
        return
    config = DetectorConfig.model_validate(
        {
            "model": {"name": args.model, "backend": args.backend, "precision": args.precision},
            "pipeline": {"selection": "all"},
        }
    )
    pipeline = build_pipeline(scene.camera, scene.extrinsic, config)
    pipeline.detect(scene.scan, scene.image)  # warm-up: the first pass allocates
    result = pipeline.detect(scene.scan, scene.image)
    for detection, truth in zip(result.detections, scene.truths, strict=False):
        print(
            f"{detection.label:<16} p={detection.probability:.2f} score={detection.score:.2f} "
            f"distance {detection.distance_m:.3f} m (true {truth.nearest_m:.3f} m) "
            f"bearing {math.degrees(detection.bearing_rad):+.1f} deg "
            f"box {detection.box.as_xyxy()} (poster {list(truth.box_xyxy)})"
        )
    timing = ", ".join(f"{stage} {ms:.1f}" for stage, ms in result.timing_ms.items())
    print(f"timing ms: {timing}")
    outputs = write_detect_outputs(
        result, DetectInputs(scene.scan, scene.image, scene.camera, scene.extrinsic), args.out
    )
    print(f"wrote {outputs.detections_json}, {outputs.annotated_png}, {outputs.topdown_png}")
    print(
        f"same scene from the CLI: lcfusion detect --all --scan {files.scan} "
        f"--image {files.image} --camera {files.camera} --extrinsic {files.extrinsic}"
    )


if __name__ == "__main__":
    main()
