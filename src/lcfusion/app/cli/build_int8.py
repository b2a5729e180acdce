"""``lcfusion build-int8``: build the int8 model of ``precision: int8`` ahead of its first use."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["build_int8_command", "register"]


def register(subparsers: Any) -> None:
    """Add ``build-int8`` to the ``lcfusion`` parser."""
    parser = subparsers.add_parser(
        "build-int8",
        help="quantise the built-in classifier to int8 (precision: int8), once",
        description=(
            "Quantise the built-in model's f32 export to int8 with NNCF, calibrated on the "
            "crops of the bundled simulator missions and scikit-image's photos, and cache it "
            "beside the export (about a minute; needs the [int8] extra). Prints the file; "
            "an existing one is kept."
        ),
    )
    parser.add_argument("--config", type=Path, help="detector settings YAML (its model: block)")
    parser.add_argument("--model", help="efficientnet_lite0 (default) or resnet18")
    parser.set_defaults(handler=build_int8_command)


def build_int8_command(args: argparse.Namespace) -> int:
    """Build (or find) the int8 model and print its path."""
    from lcfusion.app.config import detector_config_with_overrides
    from lcfusion.app.int8_model import ensure_int8_model

    config = detector_config_with_overrides(args.config, model={"name": args.model})
    print(ensure_int8_model(config.model))
    return 0
