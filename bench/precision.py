"""OpenVINO bf16 against f32 for EfficientNet-Lite0: speed, agreement on real crops, demo runs.

    MUJOCO_GL=egl .venv/bin/python bench/precision.py [--threads 2] [--repeats 20] [--no-sim]
                                                      [--json]

Backends, all on the same cached ONNX export (224×224, the default model):
ONNX Runtime f32 (the reference), OpenVINO f32, OpenVINO bf16.

* **Speed** — one forward pass (preprocessed batch, milliseconds, median) on 1, 3 and 15
  crops (one object, the all-objects frame of 5 objects), each backend **alone in a fresh
  process** (``--speed-of BACKEND PRECISION``): in one process ONNX Runtime's worker threads
  keep spinning after each run and slow whatever runs next (OpenVINO f32 measured 30–50 %
  slower interleaved with ONNX Runtime than alone).
* **Agreement with ONNX Runtime f32** — share of crops with the same top-1 label, share
  with the same top-5 set, and the largest |Δp| over all classes and crops, on three sets:
  the 36 photos of ``../shared/data/objects`` with four random crops each; every box the
  pipeline proposes (all clusters) on the five real ACFR camera + lidar frames of
  ``../shared/data/laser_camera``; and every crop the demo's pipeline classifies in the
  three bundled simulator scenarios.
* **Demo runs** — each bundled scenario's mission (``lcfusion demo`` headless) with ONNX
  Runtime f32 and with each OpenVINO precision: frames whose detections (label and box)
  differ from the reference run, the stops' labels, and whether every check passed.

The real bags of ``../shared/data/bags`` hold laser scans only (no images), so they add no
crops. ``--no-sim`` skips the simulator parts (they need MuJoCo and headless OpenGL).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

REPO = Path(__file__).resolve().parents[1]
# The ACFR camera model and the guessed extrinsic live in the example that runs on that data.
sys.path.insert(0, str(REPO / "examples"))

from detect_acfr import (  # noqa: E402
    ACFR_CAMERA,
    GUESSED_EXTRINSIC,
    GUESSED_LASER_HEIGHT_M,
    pairs,
)
from reduced_models import interleaved_ms, photos_and_crops  # noqa: E402

from lcfusion.adapters.classifiers import BatchClassifier, load_classifier  # noqa: E402
from lcfusion.adapters.formats.image import load_image_rgb  # noqa: E402
from lcfusion.adapters.formats.scan_file import load_scan  # noqa: E402
from lcfusion.app.int8_model import CropRecorder  # noqa: E402
from lcfusion.app.pipeline import DetectionPipeline, PipelineConfig  # noqa: E402
from lcfusion.core.preprocessing import preprocess_batch  # noqa: E402
from lcfusion.core.types import UInt8Image  # noqa: E402

SCENARIOS = ("thesis_lab", "corridor", "cluttered_room")
#: The backend every other is compared with.
REFERENCE = "onnx f32"


def probabilities(classifier: BatchClassifier, crops: list[UInt8Image]) -> NDArray[np.float64]:
    """(N, 1000) probabilities, in batches of 32 crops (bounded memory)."""
    parts = [classifier.probabilities(crops[i : i + 32]) for i in range(0, len(crops), 32)]
    return np.concatenate(parts) if parts else np.zeros((0, len(classifier.labels)))


def agreement(reference: NDArray[np.float64], other: NDArray[np.float64]) -> dict[str, float]:
    """Agreement of ``other`` with ``reference`` ((N, C) probabilities of the same crops).

    Top-1 and top-5-set agreement (fractions), top-1 agreement on the crops whose reference
    top-1 probability is at least 0.5 (``confident``), and the largest |Δp| over all classes.
    """
    top5_ref = np.sort(np.argsort(-reference, axis=1)[:, :5], axis=1)
    top5_other = np.sort(np.argsort(-other, axis=1)[:, :5], axis=1)
    same_top1 = reference.argmax(axis=1) == other.argmax(axis=1)
    confident = reference.max(axis=1) >= 0.5
    return {
        "n": len(reference),
        "top1_agreement": float(np.mean(same_top1)),
        "top5_set_agreement": float(np.mean(np.all(top5_ref == top5_other, axis=1))),
        "n_confident": int(confident.sum()),
        "top1_agreement_confident": float(np.mean(same_top1[confident])),
        "max_abs_prob_diff": float(np.max(np.abs(reference - other))),
    }


def acfr_crops(classifier: BatchClassifier) -> list[UInt8Image]:
    """Every box the pipeline classifies (all clusters in view) on the five ACFR frames."""
    recorder = CropRecorder(classifier)
    config = PipelineConfig.model_validate(
        {"selection": "all", "proposals": {"laser_height_m": GUESSED_LASER_HEIGHT_M}}
    )
    pipeline = DetectionPipeline(recorder, ACFR_CAMERA, GUESSED_EXTRINSIC, config)
    for image_path, scan_path in pairs():
        pipeline.detect(load_scan(scan_path), load_image_rgb(image_path))
    return recorder.crops


def demo_run(scenario: str, classifier: Any, out: Path) -> dict[str, Any]:
    """One headless demo mission: per-frame (label, box) lists, stop labels, checks passed."""
    from lcfusion.app.bootstrap import run_demo
    from lcfusion.app.demo import DemoOptions

    options = DemoOptions(scenario=scenario, out_dir=out, video=False, progress=False)
    result = run_demo(options, classifier=classifier)
    lines = (out / "detections.jsonl").read_text(encoding="utf-8").splitlines()
    frames = [
        [(d["label"], tuple(d["box_xyxy"])) for d in json.loads(line)["detections"]]
        for line in lines
    ]
    return {
        "frames": frames,
        "stops": [stop.label for stop in result.mission.stops],
        "passed": result.passed,
        "goal_reached": result.mission.goal_reached,
    }


BATCH_SIZES = (1, 3, 15)


def speed_of(backend: str, precision: str, threads: int, repeats: int) -> dict[str, float]:
    """Median forward-pass milliseconds of one backend, per batch size (this process only)."""
    classifier = load_classifier(
        "efficientnet_lite0", device="cpu", backend=backend, threads=threads, precision=precision
    )
    _, crops = photos_and_crops()
    result = {}
    for size in BATCH_SIZES:
        batch = preprocess_batch(crops[:size], classifier.spec.preprocessing)
        for _ in range(3):  # OpenVINO compiles a model for a batch size seen 3 times
            classifier.forward(batch)
        getattr(classifier, "wait_for_compilation", lambda: None)()

        def forward(batch: NDArray[np.float32] = batch) -> object:
            return classifier.forward(batch)

        result[str(size)] = interleaved_ms({"forward": forward}, repeats)["forward"]
    return result


def speed_ms(names: Sequence[str], threads: int, repeats: int) -> dict[str, dict[str, float]]:
    """:func:`speed_of` for each ``"backend precision"`` name, each in a fresh process."""
    print(f"forward pass, median of {repeats} rounds, each backend alone in its process (ms)")
    print(f"  {'batch':>5s} " + " ".join(f"{name:>14s}" for name in names))
    per_backend = {}
    for name in names:
        backend, precision = name.split()
        command = [sys.executable, __file__, "--speed-of", backend, precision]
        command += ["--threads", str(threads), "--repeats", str(repeats)]
        done = subprocess.run(command, capture_output=True, text=True, check=True)
        per_backend[name] = json.loads(done.stdout.strip().splitlines()[-1])
    result = {
        str(size): {name: per_backend[name][str(size)] for name in names} for size in BATCH_SIZES
    }
    for size in BATCH_SIZES:
        row = result[str(size)]
        print(f"  {size:>5d} " + " ".join(f"{row[name]:14.1f}" for name in names))
    return result


def demo_runs(
    backends: dict[str, BatchClassifier], folder: Path
) -> tuple[list[UInt8Image], dict[str, dict[str, dict[str, Any]]]]:
    """Every scenario's mission with each backend; the crops the reference run classified."""
    crops: list[UInt8Image] = []
    runs: dict[str, dict[str, dict[str, Any]]] = {}
    for scenario in SCENARIOS:
        runs[scenario] = {}
        for name, classifier in backends.items():
            recorder = CropRecorder(classifier)
            out = folder / scenario / name.replace(" ", "_")
            runs[scenario][name] = demo_run(scenario, recorder, out)
            if name == REFERENCE:
                crops += recorder.crops
    return crops, runs


def print_agreement(
    backends: dict[str, BatchClassifier], sets: dict[str, list[UInt8Image]]
) -> dict[str, dict[str, dict[str, float]]]:
    """Agreement of each OpenVINO precision with the reference, per crop set and pooled."""
    print(
        "\nagreement with ONNX Runtime f32 (top-1, top-1 where the reference p >= 0.5, top-5 set)"
    )
    print(
        f"  {'crop set':<36s} {'backend':<14s} {'n':>5s} {'top-1':>7s} {'conf.':>13s} "
        f"{'top-5':>7s} {'max |Δp|':>9s}"
    )
    pooled: dict[str, list[NDArray[np.float64]]] = {name: [] for name in backends}
    for crops in sets.values():
        for name, classifier in backends.items():
            pooled[name].append(probabilities(classifier, crops))
    report: dict[str, dict[str, dict[str, float]]] = {}
    for index, set_name in enumerate([*sets, "all"]):
        report[set_name] = {}
        for name in backends:
            if name == REFERENCE:
                continue
            if set_name == "all":
                figures = agreement(np.concatenate(pooled[REFERENCE]), np.concatenate(pooled[name]))
            else:
                figures = agreement(pooled[REFERENCE][index], pooled[name][index])
            report[set_name][name] = figures
            confident = f"{figures['top1_agreement_confident']:6.2%} of {figures['n_confident']:4d}"
            print(
                f"  {set_name:<36s} {name:<14s} {figures['n']:5d} {figures['top1_agreement']:7.2%} "
                f"{confident:>13s} {figures['top5_set_agreement']:7.2%} "
                f"{figures['max_abs_prob_diff']:9.2g}"
            )
    return report


def print_demo(runs: dict[str, dict[str, dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """Per scenario and backend: frames whose detections or labels differ from the reference."""
    print("\ndemo missions against the ONNX Runtime f32 run (frames differing: label+box, labels)")
    report: dict[str, dict[str, Any]] = {}
    for scenario, by_backend in runs.items():
        base = by_backend[REFERENCE]
        report[scenario] = {REFERENCE: {"stops": base["stops"], "passed": base["passed"]}}
        for name, run in by_backend.items():
            if name == REFERENCE:
                continue
            matched = list(zip(base["frames"], run["frames"], strict=False))
            extra = abs(len(base["frames"]) - len(run["frames"]))
            differing = sum(a != b for a, b in matched) + extra
            labels = sum([d[0] for d in a] != [d[0] for d in b] for a, b in matched) + extra
            report[scenario][name] = {
                "frames": len(run["frames"]),
                "frames_differing": differing,
                "frames_with_other_labels": labels,
                "stops": run["stops"],
                "passed": run["passed"],
            }
            print(
                f"  {scenario:<15s} {name:<14s} {differing:3d} / {labels:3d} of "
                f"{len(base['frames'])} frames; stops {run['stops']} (reference "
                f"{base['stops']}); checks passed {run['passed']} (reference {base['passed']})"
            )
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2, help="inference threads")
    parser.add_argument("--repeats", type=int, default=20, help="timed rounds per batch size")
    parser.add_argument("--no-sim", action="store_true", help="skip the simulator crops and runs")
    parser.add_argument("--json", action="store_true", help="print a JSON line at the end")
    parser.add_argument(
        "--speed-of",
        nargs=2,
        metavar=("BACKEND", "PRECISION"),
        help="only time this backend (what the main run starts in a subprocess); prints JSON",
    )
    args = parser.parse_args()
    if args.speed_of:
        backend, precision = args.speed_of
        print(json.dumps(speed_of(backend, precision, args.threads, args.repeats)))
        return

    backends = {
        f"{backend} {precision}": load_classifier(
            "efficientnet_lite0",
            device="cpu",
            backend=backend,
            threads=args.threads,
            precision=precision,
        )
        for backend, precision in (("onnx", "f32"), ("openvino", "f32"), ("openvino", "bf16"))
    }
    _, photo_crops = photos_and_crops()
    report: dict[str, Any] = {
        "threads": args.threads,
        "speed_ms": speed_ms(list(backends), args.threads, args.repeats),
    }
    sets = {
        "photos + random crops (objects)": photo_crops,
        "ACFR frames, all boxes": acfr_crops(backends[REFERENCE]),
    }
    if not args.no_sim:
        with tempfile.TemporaryDirectory() as folder:
            sets["simulator demo crops (3 scenarios)"], runs = demo_runs(backends, Path(folder))
    report["agreement"] = print_agreement(backends, sets)
    if not args.no_sim:
        report["demo"] = print_demo(runs)
    if args.json:
        print(json.dumps(report))


if __name__ == "__main__":
    main()
