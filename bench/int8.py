"""Int8 EfficientNet-Lite0 (``precision: int8``) against f32: accuracy and agreement.

    .venv/bin/python bench/int8.py [--json]

Both through OpenVINO (f32: the default; int8: :mod:`lcfusion.app.int8_model`'s model,
built first if missing, ≈ 1 min). Reports

* **top-1 on the 36 photos** of ``../shared/data/objects`` (each file is named by its ImageNet
  class, ``<wnid>_<class>.JPEG``): the share whose top-1 label is that class, f32 and int8;
* **agreement with f32** on real crops: the 36 photos with 27 seeded random crops each
  (1008) and every box the pipeline proposes on the five ACFR camera + lidar frames (64),
  1072 crops — top-1 equal, top-5 set equal, top-1 equal where f32 is at least 50 % sure,
  largest |Δp| (``precision.py``'s :func:`agreement`).

None of these photos or frames is in int8's calibration set (the simulator's crops and
scikit-image's photos). ``bench/run.py`` runs :func:`int8_accuracy` and times the
all-objects frame with int8.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np
from precision import acfr_crops, agreement, probabilities
from reduced_models import PHOTOS, photos_and_crops

from lcfusion.adapters.classifiers import BatchClassifier
from lcfusion.app.bootstrap import build_classifier
from lcfusion.app.config import ModelConfig

#: Random crops per photo in the agreement set (36 × 28 = 1008 photo crops).
CROPS_PER_PHOTO = 27


def photo_classes() -> list[str]:
    """The ImageNet class of each photo, in :func:`photos_and_crops`' order."""
    return [p.stem.split("_", 1)[1].replace("_", " ") for p in sorted(PHOTOS.glob("*.JPEG"))]


def top1_accuracy(classifier: BatchClassifier, photos: list[Any], classes: list[str]) -> float:
    """Share of ``photos`` whose top-1 label is their class."""
    best = probabilities(classifier, photos).argmax(axis=1)
    return float(np.mean([classifier.labels[i] == c for i, c in zip(best, classes, strict=True)]))


def int8_accuracy(f32: BatchClassifier, int8: BatchClassifier) -> dict[str, Any]:
    """Top-1 on the photos (both models) and int8's agreement with f32 on the real crops."""
    photos, crops = photos_and_crops(per_photo=CROPS_PER_PHOTO)
    classes = photo_classes()
    crops = crops + acfr_crops(f32)
    return {
        "top1_photos": {
            "n": len(photos),
            "f32": top1_accuracy(f32, photos, classes),
            "int8": top1_accuracy(int8, photos, classes),
        },
        "agreement_with_f32": agreement(probabilities(f32, crops), probabilities(int8, crops)),
    }


def main() -> int:
    """Print the figures (and, with ``--json``, one JSON line)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="end with one JSON line")
    parser.add_argument("--threads", type=int, default=2, help="inference threads (2)")
    args = parser.parse_args()
    f32 = build_classifier(ModelConfig(backend="openvino", threads=args.threads))
    int8 = build_classifier(ModelConfig(precision="int8", threads=args.threads))
    figures = int8_accuracy(f32, int8)
    top1, agree = figures["top1_photos"], figures["agreement_with_f32"]
    print(f"top-1 on {top1['n']} photos: f32 {top1['f32']:.1%}, int8 {top1['int8']:.1%}")
    print(
        f"agreement with f32 on {agree['n']} real crops: top-1 {agree['top1_agreement']:.1%}, "
        f"top-5 set {agree['top5_set_agreement']:.1%}, top-1 where f32 ≥ 0.5 "
        f"{agree['top1_agreement_confident']:.1%} ({agree['n_confident']}), "
        f"max |Δp| {agree['max_abs_prob_diff']:.3f}"
    )
    if args.json:
        print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
