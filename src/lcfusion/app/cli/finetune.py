"""``lcfusion finetune``: teach the classifier new objects from a folder of sorted crops."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

__all__ = ["finetune_command", "register"]


def register(subparsers: Any) -> None:
    """Add the ``finetune`` command."""
    parser = subparsers.add_parser(
        "finetune",
        help="train a classifier for new objects from one folder of crops per class",
        description=(
            "Train a linear head on frozen EfficientNet-Lite0 features (cached) of the images "
            "in DATA_DIR/<class>/, augmented like robot crops, with a stratified validation "
            "split; write MODEL_DIR/model.onnx (checked against torch), model.json (classes, "
            "preprocessing, open-set threshold) and the report (report.md, report.json, "
            "confusion.png). With --unfreeze-blocks N the last N stages of the network are "
            "then fine-tuned with the head (slower; not with --keep-imagenet). Run it with "
            "--model MODEL_DIR. With --json the last line is "
            '{"classes": [...], "val_accuracy": ..., "train_images": ..., "val_images": ..., '
            '"seconds": ..., "model": ...}.'
        ),
    )
    parser.add_argument("data_dir", type=Path, metavar="DATA_DIR", help="one folder per class")
    parser.add_argument("--out", type=Path, required=True, metavar="MODEL_DIR")
    parser.add_argument("--epochs", type=int, default=1000, help="head training steps (1000)")
    parser.add_argument(
        "--val-fraction", type=float, default=0.2, help="share of each class held out (0.2)"
    )
    parser.add_argument(
        "--keep-imagenet",
        action="store_true",
        help="keep the 1000 ImageNet classes beside the new ones (no open-set threshold)",
    )
    parser.add_argument(
        "--augmentations", type=int, default=4, help="augmented copies per training image (4)"
    )
    parser.add_argument("--seed", type=int, default=0, help="split, augmentation, head (0)")
    parser.add_argument(
        "--unfreeze-blocks",
        type=int,
        default=0,
        metavar="N",
        help=(
            "fine-tune EfficientNet-Lite0's last N stages after the head: 0 keeps the backbone "
            "frozen (default), 1 the final 1x1 convolution, 2 also the last MBConv stage "
            "(blocks.6), ... 8 every stage after the stem"
        ),
    )
    parser.add_argument(
        "--unfreeze-epochs",
        type=int,
        default=5,
        metavar="E",
        help="passes over the augmented crops while the unfrozen stages train (5)",
    )
    parser.add_argument("--json", action="store_true", help="end with the summary as JSON")
    parser.set_defaults(handler=finetune_command)


def finetune_command(args: argparse.Namespace) -> int:
    """Fine-tune; print the summary (and the JSON line with ``--json``)."""
    from lcfusion.app.bootstrap import finetune_tools
    from lcfusion.app.finetune import FinetuneSettings, finetune

    result = finetune(
        args.data_dir,
        args.out,
        finetune_tools,
        FinetuneSettings(
            epochs=args.epochs,
            val_fraction=args.val_fraction,
            keep_imagenet=args.keep_imagenet,
            augmentations=args.augmentations,
            seed=args.seed,
            unfreeze_blocks=args.unfreeze_blocks,
            unfreeze_epochs=args.unfreeze_epochs,
        ),
    )
    threshold = (
        "none (ImageNet classes kept)"
        if result.unknown_threshold is None
        else f"{result.unknown_threshold:.3f}"
    )
    print(
        f"{len(result.classes)} classes ({', '.join(result.classes)}): "
        f"{result.train_images} images to train on, {result.val_images} to validate with; "
        f"validation accuracy {result.val_accuracy:.3f}, unknown below {threshold}; "
        f"{result.seconds:.1f} s"
    )
    if result.unfrozen:
        print(f"unfrozen blocks: {len(result.unfrozen)} ({', '.join(result.unfrozen)})")
    print(f"wrote {result.model_dir} (model.onnx, model.json, report.md, confusion.png)")
    if args.json:
        print(json.dumps(result.summary()))
    return 0
