"""Recognition timings: EfficientNet-Lite0 in torch eager vs ONNX Runtime, and ResNet18 at 256².

Times ``classifier.classify(crops)`` (crop preprocessing + one forward pass + softmax/top-k) on
three crops of a 640×480 frame, as the detector runs it per object, plus the forward pass and
the preprocessing alone. Every backend runs in the same process, round-robin, with the same
thread count, so their ratio is meaningful on a noisy machine.

    .venv/bin/python bench/recognition.py [--threads 2] [--repeats 20] [--json]

ResNet18 uses random weights (timing only). The ONNX files are exported into a temporary
directory, never into the user's cache.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from skimage import data

from lcfusion.core.preprocessing import crop_boxes, preprocess_batch
from lcfusion.core.types import BoxProposal


def frame_and_boxes() -> tuple[np.ndarray, list[BoxProposal]]:
    """A 640×480 frame (coffee photo pasted in) and the detector's three increasing boxes."""
    frame = np.full((480, 640, 3), 90, dtype=np.uint8)
    frame[40:440, 20:620] = data.coffee()
    boxes = [
        BoxProposal(200, 300 - h, 440, 300 + h // 4, index=i) for i, h in enumerate((80, 160, 240))
    ]
    return frame, boxes


def interleaved_ms(
    fns: dict[str, Callable[[], object]], repeats: int, warmup: int = 3
) -> dict[str, dict[str, float]]:
    """Per function: median, p90 and p99 wall time and median process CPU time, in ms.

    The functions run round-robin (one call of each per round), so a burst of load on a
    shared machine hits all of them alike and their ratios stay meaningful. The CPU time of a
    single-threaded run is the steadier figure: it does not count waiting for a core.
    """
    for _ in range(warmup):
        for fn in fns.values():
            fn()
    wall: dict[str, list[float]] = {name: [] for name in fns}
    cpu: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            fn()
            wall[name].append((time.perf_counter() - start) * 1e3)
            cpu[name].append((time.process_time() - start_cpu) * 1e3)
    return {
        name: {
            "median": statistics.median(wall[name]),
            "p90": float(np.percentile(wall[name], 90)),
            "p99": float(np.percentile(wall[name], 99)),
            "cpu_median": statistics.median(cpu[name]),
        }
        for name in fns
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2, help="torch and ORT intra-op threads")
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--json", action="store_true", help="print a JSON line at the end")
    args = parser.parse_args()

    import torch
    import torchvision

    from lcfusion.adapters.classifiers.export import export_onnx
    from lcfusion.adapters.classifiers.onnx_runtime import OnnxClassifier
    from lcfusion.adapters.classifiers.torch_models import load_torch_classifier

    torch.set_num_threads(args.threads)
    frame, boxes = frame_and_boxes()
    crops = crop_boxes(frame, boxes)
    results: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        lite0 = load_torch_classifier("efficientnet_lite0", device="cpu")
        report = export_onnx(lite0, Path(tmp) / "lite0.onnx", crops=crops)
        lite0_onnx = OnnxClassifier(report.path, threads=args.threads, device="cpu")
        weights = Path(tmp) / "resnet18-random.pth"
        torch.save(torchvision.models.resnet18(weights=None).state_dict(), weights)
        resnet = load_torch_classifier("resnet18", weights, device="cpu")
        resnet_onnx = OnnxClassifier(
            export_onnx(resnet, Path(tmp) / "r18.onnx", check=False).path,
            threads=args.threads,
            device="cpu",
        )
        cases = {
            "efficientnet_lite0 torch": lite0,
            "efficientnet_lite0 onnx": lite0_onnx,
            "resnet18@256 torch (thesis)": resnet,
            "resnet18@256 onnx": resnet_onnx,
        }
        fns: dict[str, Callable[[], object]] = {}
        for name, classifier in cases.items():
            batch = preprocess_batch(crops, classifier.spec.preprocessing)
            fns[f"{name}/classify"] = lambda c=classifier: c.classify(crops)
            fns[f"{name}/forward"] = lambda c=classifier, b=batch: c.forward(b)
            fns[f"{name}/preprocess"] = lambda c=classifier: preprocess_batch(
                crops, c.spec.preprocessing
            )
        timed = interleaved_ms(fns, args.repeats)
        for name in cases:
            classify = timed[f"{name}/classify"]
            results[name] = {
                "classify_ms": classify["median"],
                "classify_p90_ms": classify["p90"],
                "classify_cpu_ms": classify["cpu_median"],
                "forward_ms": timed[f"{name}/forward"]["median"],
                "preprocess_ms": timed[f"{name}/preprocess"]["median"],
            }
    load = os.getloadavg()[0]
    print(
        f"3 crops of a 640×480 frame, {args.threads} threads, median of {args.repeats} runs, "
        f"load average {load:.1f} on {os.cpu_count()} CPUs"
    )
    header = ("model / backend", "classify", "p90", "cpu", "forward", "preproc")
    print(f"{header[0]:30}" + "".join(f"{h + ' ms':>13}" for h in header[1:]))
    for name, row in results.items():
        keys = ("classify_ms", "classify_p90_ms", "classify_cpu_ms", "forward_ms", "preprocess_ms")
        print(f"{name:30}" + "".join(f"{row[k]:13.1f}" for k in keys))
    print(
        f"export check (lite0, these crops): max |Δp| = {report.max_abs_prob_diff:.2g}, "
        f"top-1 equal: {report.top1_agree}"
    )
    torch_ms = results["efficientnet_lite0 torch"]["classify_ms"]
    onnx_ms = results["efficientnet_lite0 onnx"]["classify_ms"]
    print(f"lite0 ONNX Runtime speed-up over torch eager: {torch_ms / onnx_ms:.1f}×")
    if args.json:
        print(json.dumps({"threads": args.threads, "load_average": load, "results": results}))


if __name__ == "__main__":
    main()
