"""``lcfusion classify``: whole images (each one crop) through any model, to check it by hand."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

__all__ = ["classify_command", "register"]


def register(subparsers: Any) -> None:
    """Add the ``classify`` command."""
    parser = subparsers.add_parser(
        "classify",
        help="classify whole images (each one crop) with any model",
        description=(
            "Run each image, whole, through the classifier as one crop and print its top-k. "
            "Files keep the order given; a folder's images are taken sorted by name. With "
            '--json the last line is {"results": [{"file": ..., "top": [[label, p], ...]}]}.'
        ),
    )
    parser.add_argument("paths", nargs="+", type=Path, metavar="IMAGE_OR_DIR")
    parser.add_argument(
        "--model",
        help="efficientnet_lite0 (default), resnet18, a .onnx file or a model directory",
    )
    parser.add_argument("--top-k", type=int, default=5, help="labels per image (default 5)")
    parser.add_argument("--device", choices=("auto", "cpu", "cuda"))
    parser.add_argument("--backend", choices=("auto", "torch", "onnx", "openvino"))
    parser.add_argument(
        "--precision", choices=("auto", "f32", "bf16"), help="bf16: OpenVINO backend only"
    )
    parser.add_argument("--threads", type=int, help="inference threads")
    parser.add_argument("--json", action="store_true", help="print the results as one JSON line")
    parser.set_defaults(handler=classify_command)


def classify_command(args: argparse.Namespace) -> int:
    """Classify the images; print one line per image, or the JSON results with ``--json``."""
    from lcfusion.app.bootstrap import build_classifier
    from lcfusion.app.classify_images import classify_images, expand_image_paths
    from lcfusion.app.config import detector_config_with_overrides

    settings = detector_config_with_overrides(
        None,
        model={
            "name": args.model,
            "device": args.device,
            "backend": args.backend,
            "precision": args.precision,
            "threads": args.threads,
        },
    )
    files = expand_image_paths(args.paths)
    classifier = build_classifier(settings.model)
    results = classify_images(classifier, files, top_k=args.top_k)
    if args.json:
        payload = {
            "results": [
                {"file": str(r.file), "top": [[label, p] for label, p in r.top]} for r in results
            ]
        }
        print(json.dumps(payload))
        return 0
    for r in results:
        answers = ", ".join(f"{label} {p:.3f}" for label, p in r.top)
        print(f"{r.file}: {answers}")
    return 0
