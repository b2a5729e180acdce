"""``lcfusion detect``: recognise the objects of one (scan, image) pair and write the results."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lcfusion.app.config import DetectorConfig

__all__ = ["detect_command", "register"]


def register(subparsers: Any) -> None:
    """Add the ``detect`` command."""
    parser = subparsers.add_parser(
        "detect",
        help="detect objects in one scan + image pair",
        description=(
            "Cluster the scan, propose boxes for the closest (or every) object in view, "
            "classify all boxes in one forward pass, vote, and write detections.json, "
            "annotated.png and topdown.png into --out."
        ),
    )
    parser.add_argument("--scan", type=Path, required=True, help="scan .json or .pcd")
    parser.add_argument("--image", type=Path, required=True, help="RGB image (png, jpg, ...)")
    parser.add_argument("--camera", type=Path, required=True, help="ROS camera_info YAML")
    parser.add_argument("--extrinsic", type=Path, required=True, help="laser→camera YAML")
    parser.add_argument("--config", type=Path, help="detector settings YAML (see docs)")
    parser.add_argument(
        "--model",
        help="efficientnet_lite0 (default), resnet18, an .onnx file or a model directory",
    )
    parser.add_argument("--weights", type=Path, help="state-dict file for the built-in model")
    parser.add_argument("--device", choices=("auto", "cpu", "cuda"))
    parser.add_argument("--backend", choices=("auto", "torch", "onnx", "openvino"))
    parser.add_argument(
        "--precision",
        choices=("auto", "f32", "bf16", "int8"),
        help="bf16, int8: OpenVINO backend only (int8: built on first use, see build-int8)",
    )
    parser.add_argument("--threads", type=int, help="inference threads")
    parser.add_argument("--all", action="store_true", help="every cluster in view, not the closest")
    parser.add_argument("--voting", choices=("cumulative", "simple"))
    parser.add_argument(
        "--interest", action="append", metavar="LABEL", help="keep only this label (repeatable)"
    )
    parser.add_argument("--min-score", type=float, help="drop detections scoring below this")
    parser.add_argument(
        "--out", type=Path, default=Path("out/detect"), help="output folder (out/detect)"
    )
    parser.add_argument(
        "--json", action="store_true", help="print the detections as JSON on stdout"
    )
    parser.set_defaults(handler=detect_command)


def _settings(args: argparse.Namespace) -> DetectorConfig:
    """The detector settings: the --config file (or defaults), then the options given."""
    from lcfusion.app.config import detector_config_with_overrides

    return detector_config_with_overrides(
        args.config,
        model={
            "name": args.model,
            "weights": args.weights,
            "device": args.device,
            "backend": args.backend,
            "precision": args.precision,
            "threads": args.threads,
        },
        pipeline={
            "selection": "all" if args.all else None,
            "voting": args.voting,
            "interest_labels": tuple(args.interest) if args.interest else None,
            "min_score": args.min_score,
        },
    )


def detect_command(args: argparse.Namespace) -> int:
    """Run one detection; print a table (or JSON with --json) and write the output files."""
    from lcfusion.adapters.classifiers import describe_classifier
    from lcfusion.adapters.formats.records import frame_json
    from lcfusion.app.bootstrap import build_pipeline
    from lcfusion.app.detect_files import load_detect_inputs, write_detect_outputs

    settings = _settings(args)
    inputs = load_detect_inputs(args.scan, args.image, args.camera, args.extrinsic)
    pipeline = build_pipeline(inputs.camera, inputs.extrinsic, settings)
    result = pipeline.detect(inputs.scan, inputs.image)
    outputs = write_detect_outputs(result, inputs, args.out)
    if args.json:
        print(frame_json(result))
        return 0
    print(
        f"{len(result.clusters)} clusters, {len(result.selected)} selected, "
        f"{len(result.detections)} detections; {describe_classifier(pipeline.classifier)}: "
        f"{result.timing_ms['total']:.1f} ms, network {result.timing_ms['classify']:.1f} ms"
    )
    if result.detections:
        print(f"{'#':>2}  {'label':<24} {'score':>6} {'p':>5} {'dist m':>7} {'bear deg':>8}  box")
        for i, d in enumerate(result.detections):
            print(
                f"{i:>2}  {d.label[:24]:<24} {d.score:6.3f} {d.probability:5.3f} "
                f"{d.distance_m:7.3f} {math.degrees(d.bearing_rad):8.2f}  {d.box.as_xyxy()}"
            )
    for path in (outputs.detections_json, outputs.annotated_png, outputs.topdown_png):
        print(f"wrote {path}", file=sys.stderr)
    return 0
