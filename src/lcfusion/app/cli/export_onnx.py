"""``lcfusion export-onnx``: export a built-in torch classifier to ONNX, optionally checked."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from lcfusion.errors import ClassifierError, ConfigError

__all__ = ["export_onnx_command", "register"]


def register(subparsers: Any) -> None:
    """Add ``export-onnx`` to the ``lcfusion`` parser."""
    parser = subparsers.add_parser(
        "export-onnx",
        help="export efficientnet_lite0 or resnet18 to an ONNX file",
        description=(
            "Export a built-in torch classifier to ONNX (legacy exporter, dynamic batch axis, "
            "its name, labels and preprocessing stored in the file's metadata). With --check, "
            "run torch and ONNX Runtime on the same test crops and report the largest "
            "probability difference; exit 1 if it exceeds the tolerance or top-1 differs."
        ),
    )
    parser.add_argument("model", help="efficientnet_lite0 or resnet18")
    parser.add_argument("--out", type=Path, required=True, help="the .onnx file to write")
    parser.add_argument("--check", action="store_true", help="compare with torch on a batch")
    parser.add_argument("--weights", type=Path, help="state-dict file (default: built-in)")
    parser.add_argument("--download", action="store_true", help="allow ResNet18's download")
    parser.add_argument(
        "--resize",
        choices=["stretch", "short_side_center_crop"],
        help="resize policy stored with the model (default: the model's own)",
    )
    parser.add_argument("--opset", type=int, default=17, help="ONNX opset, >= 17 (default 17)")
    parser.add_argument(
        "--tolerance", type=float, default=1e-4, help="max |Δp| accepted by --check"
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.set_defaults(handler=export_onnx_command)


def export_onnx_command(args: argparse.Namespace) -> int:
    """Export ``args.model`` to ``args.out``; 0 on success, 1 when ``--check`` fails."""
    from lcfusion.adapters.classifiers.catalog import builtin_spec

    if not (math.isfinite(args.tolerance) and args.tolerance >= 0.0):
        raise ConfigError(
            f"--tolerance must be a probability difference >= 0, got {args.tolerance}"
        )
    spec = builtin_spec(args.model)  # checks the name before the heavy imports
    preprocessing = None if args.resize is None else spec.preprocessing.with_resize(args.resize)

    try:
        from lcfusion.adapters.classifiers.export import export_onnx
        from lcfusion.adapters.classifiers.torch_models import load_torch_classifier
    except ImportError as err:
        raise ClassifierError(
            f"export-onnx needs torch, timm and onnx (pip install 'lcfusion[torch,onnx]'): {err}"
        ) from err
    classifier = load_torch_classifier(
        args.model,
        args.weights,
        device="cpu",
        preprocessing=preprocessing,
        download=args.download,
    )
    report = export_onnx(
        classifier, args.out, opset=args.opset, check=args.check, tolerance=args.tolerance
    )
    if args.json:
        print(
            json.dumps(
                {
                    "path": str(report.path),
                    "opset": report.opset,
                    "n_checked": report.n_checked,
                    "max_abs_prob_diff": report.max_abs_prob_diff,
                    "max_abs_logit_diff": report.max_abs_logit_diff,
                    "top1_agree": report.top1_agree,
                    "passed": report.passed if args.check else None,
                }
            )
        )
    else:
        print(f"wrote {report.path} ({args.model}, opset {report.opset})")
        if args.check:
            print(
                f"check on {report.n_checked} crops: max |Δp| = {report.max_abs_prob_diff:.3g}, "
                f"max |Δlogit| = {report.max_abs_logit_diff:.3g}, "
                f"top-1 equal: {'yes' if report.top1_agree else 'no'} -> "
                f"{'passed' if report.passed else 'FAILED'} (tolerance {report.tolerance:.1g})"
            )
    return 0 if not args.check or report.passed else 1
