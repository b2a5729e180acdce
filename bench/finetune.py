"""Fine-tuning figures: accuracy on held-out views, training time, inference cost.

Generates ``--classes`` new classes (boxes marked with ArUco markers 0…N−1, all on the same
cardboard: only the printed pattern differs, the hard case) with ``--per-class`` crops each
to train on and ``--held-out`` other views each, runs ``lcfusion finetune`` on them with an
empty feature cache (everything computed), classifies the held-out views with the model
directory, then times ``classify()`` of the base EfficientNet-Lite0 and of the fine-tuned
model on the same three crops, round-robin, same backend and threads.

    .venv/bin/python bench/finetune.py [--classes 5] [--per-class 50] [--held-out 20]
        [--repeats 30] [--keep-imagenet] [--unfreeze-blocks N] [--unfreeze-epochs E] [--json]

``--unfreeze-blocks N`` (and ``--unfreeze-epochs``) are passed to ``lcfusion finetune``: the
network's last N stages fine-tuned after the head, for the row beside the frozen default.

With ``--keep-imagenet`` the model keeps the 1000 ImageNet classes, and the JSON also
gives ``objects_top1_unchanged``: of the photos in ``../shared/data/objects`` (when present),
how many get the same top-1 label from both models.

Ends with one JSON line: seconds (the whole finetune command: feature export and feature
extraction included), val_accuracy, held_out_accuracy (closed set: top-1 of the classes,
``unknown`` ignored), held_out_open_set_accuracy (``unknown`` counts as wrong), the median
classify ms of both models and their ratio, and the host's load average.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # for tests.marker_crops, the crops the test suite uses too

from tests.marker_crops import write_marker_folder  # noqa: E402

from lcfusion.adapters.classifiers import load_classifier  # noqa: E402
from lcfusion.adapters.classifiers.catalog import CACHE_ENV  # noqa: E402
from lcfusion.adapters.formats.image import load_image_rgb  # noqa: E402
from lcfusion.app.classify_images import classify_images  # noqa: E402

#: The 36 photos of everyday objects (ImageNet classes) beside the checkout.
OBJECTS = Path(__file__).resolve().parents[2] / "shared" / "data" / "objects"


def accuracy(answers: list[str], truth: list[str]) -> float:
    """Fraction of answers equal to the truth."""
    return float(np.mean([a == t for a, t in zip(answers, truth, strict=True)]))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--classes", type=int, default=5)
    parser.add_argument("--per-class", type=int, default=50)
    parser.add_argument("--held-out", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--keep-imagenet", action="store_true")
    parser.add_argument("--unfreeze-blocks", type=int, default=0)
    parser.add_argument("--unfreeze-epochs", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        ids = list(range(args.classes))
        data = write_marker_folder(root / "data", ids, args.per_class, seed=1)
        held = write_marker_folder(root / "held_out", ids, args.held_out, seed=99)
        env = {**os.environ, CACHE_ENV: str(root / "cache")}
        start = time.perf_counter()
        run = subprocess.run(
            [sys.executable, "-m", "lcfusion", "finetune", str(data), "--out", str(root / "m"),
             "--json", *(["--keep-imagenet"] if args.keep_imagenet else []),
             "--unfreeze-blocks", str(args.unfreeze_blocks),
             "--unfreeze-epochs", str(args.unfreeze_epochs)],
            env=env, capture_output=True, text=True, check=True,
        )  # fmt: skip
        wall = time.perf_counter() - start
        summary = json.loads(run.stdout.strip().splitlines()[-1])
        tuned = load_classifier(root / "m")
        files = sorted(held.glob("*/*.png"))
        answers = [r.top[0][0] for r in classify_images(tuned, files, top_k=1)]
        truth = [f.parent.name for f in files]
        closed = [r.top for r in classify_images(tuned, files, top_k=2)]
        closed_answers = [next(label for label, _ in top if label != "unknown") for top in closed]
        base = load_classifier("efficientnet_lite0", backend=tuned.backend)
        objects = sorted(OBJECTS.glob("*.JPEG")) if OBJECTS.is_dir() else []
        unchanged = None
        if args.keep_imagenet and objects:
            before = classify_images(base, objects, top_k=1)
            after = classify_images(tuned, objects, top_k=1)
            unchanged = sum(a.top[0][0] == b.top[0][0] for a, b in zip(after, before, strict=True))
        crops = [load_image_rgb(f) for f in files[:3]]
        times: dict[str, list[float]] = {"base": [], "finetuned": []}
        for classifier in (base, tuned):
            classifier.classify(crops)  # warm-up
        for _ in range(args.repeats):
            for name, classifier in (("base", base), ("finetuned", tuned)):
                t0 = time.perf_counter()
                classifier.classify(crops)
                times[name].append((time.perf_counter() - t0) * 1000.0)
    base_ms = statistics.median(times["base"])
    tuned_ms = statistics.median(times["finetuned"])
    result = {
        "classes": args.classes,
        "per_class": args.per_class,
        "seconds": summary["seconds"],
        "command_wall_s": round(wall, 2),
        "val_accuracy": summary["val_accuracy"],
        "held_out_accuracy": accuracy(closed_answers, truth),
        "held_out_open_set_accuracy": accuracy(answers, truth),
        "held_out_images": len(files),
        "backend": tuned.backend,
        "classify_ms_base": round(base_ms, 2),
        "classify_ms_finetuned": round(tuned_ms, 2),
        "cost_ratio": round(tuned_ms / base_ms, 3),
        "keep_imagenet": args.keep_imagenet,
        "unfreeze_blocks": args.unfreeze_blocks,
        "unfreeze_epochs": args.unfreeze_epochs if args.unfreeze_blocks else None,
        "objects_top1_unchanged": unchanged,
        "objects": len(objects),
        "load_average": [round(x, 2) for x in os.getloadavg()],
    }
    if not args.json:
        for key, value in result.items():
            print(f"{key}: {value}")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
