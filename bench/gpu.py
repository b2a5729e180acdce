"""Classifier throughput on a GPU: crops/s and detections/s at batch sizes 1, 8 and 64.

    .venv/bin/python bench/gpu.py [--device auto|cuda|cpu] [--batches 1 8 64] [--repeats 20]
                                  [--warmup 3] [--n-boxes 3] [--no-fp16] [--threads 1]
                                  [--json] [--output FILE]

Times the classifier's forward pass on preprocessed float32 batches of real-looking crops
(the three proposal boxes of objects across ``run.py``'s 640×480 frame: the desk photo of
``../shared/data/objects``, else noise; preprocessing is not timed).
Models:

* **efficientnet_lite0** — lcfusion's default model, built by ``load_classifier`` with the
  torch backend (eager) and, when ONNX Runtime can run on this device, the ONNX backend
  (the cached, checked export).
* **resnet18@256** — the thesis' baseline (``thesis_baseline.py``): torchvision ResNet18,
  random weights (seed 0), 256×256 stretched crops, torch eager. The thesis ran one crop per
  forward pass, so its cost per detection is the batch-1 row.

Devices: ``auto`` (the default) measures CUDA — torch when ``torch.cuda.is_available()``,
ONNX Runtime when its ``CUDAExecutionProvider`` is present and actually taken — and, with
neither, prints that there is nothing to measure and exits 0. ``cpu`` runs the same cases on
the CPU, to exercise the script on a machine without a GPU, with ``--threads`` intra-op
threads for torch and ONNX Runtime (default 1: with 2 on a 2-core machine, torch's OpenMP
pool and ONNX Runtime's spinning pool, interleaved, starve each other — a batch-1 torch
forward took 1.4 s instead of 35 ms).

*forward* is ``classifier.forward(batch)`` as the detector calls it: host float32 batch in,
host logits out (host→device copy, network, device→host copy). On CUDA the torch cases also
report *network*: the module alone on a device-resident batch. CUDA is synchronised before
and after every timed call. On CUDA the torch cases run again under
``torch.autocast("cuda", dtype=torch.float16)`` as separate ``fp16`` rows (``--no-fp16`` skips
them). All cases of one batch size run round-robin, ``--warmup`` rounds first.

One detection is ``--n-boxes`` crops (3: one per proposal box), so detections/s = crops/s /
n_boxes. Prints a table; ``--json`` ends with one JSON line ``{"available": …, "device": …,
"detections_per_s": {case: {batch: …}}, "ms_per_batch": …}`` and ``--output`` writes the full
results (environment, settings, median/p90/p99 per case and batch size).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import json
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

# The scripts of bench/ share small helpers; this folder is on sys.path when run as a script.
sys.path.insert(0, str(Path(__file__).resolve().parent))

from run import CAMERAS, frame_image
from timing_stats import summary

from lcfusion.adapters.classifiers import BatchClassifier, load_classifier
from lcfusion.adapters.classifiers.catalog import resnet18_spec
from lcfusion.adapters.classifiers.torch_models import TorchClassifier
from lcfusion.core.preprocessing import Float32Array, crop_boxes, preprocess_batch
from lcfusion.core.types import BoxProposal, UInt8Image

NO_CUDA = "no CUDA device: nothing to measure (use --device cpu to exercise the script)"
CUDA_PROVIDER = "CUDAExecutionProvider"

Runner = Callable[[], object]


@dataclass(frozen=True)
class Case:
    """One model on one backend, device and precision, ready to run on any batch size."""

    name: str
    model: str
    backend: str
    device: str
    precision: str
    classifier: BatchClassifier

    def runners(self, batch: Float32Array) -> dict[str, Runner]:
        """``forward`` (the library's call) and, for torch on CUDA, ``network`` (resident)."""
        fp16 = self.precision == "fp16"

        def autocast() -> contextlib.AbstractContextManager[object]:
            if fp16:
                return torch.autocast("cuda", dtype=torch.float16)
            return contextlib.nullcontext()

        classifier = self.classifier

        def forward() -> object:
            with autocast():
                return classifier.forward(batch)

        runners: dict[str, Runner] = {"forward": forward}
        if isinstance(classifier, TorchClassifier) and self.device == "cuda":
            module = classifier.module
            resident = torch.from_numpy(batch).to(self.device)

            def network() -> object:
                with torch.inference_mode(), autocast():
                    return module(resident)

            runners["network"] = network
        return runners


def crops(count: int) -> list[UInt8Image]:
    """``count`` crops: three boxes of increasing height per object, objects across the frame."""
    image = frame_image(CAMERAS["640x480"])
    boxes: list[BoxProposal] = []
    for column in range(8):
        x0 = 20 + 70 * column
        for index, height in enumerate((80, 160, 240)):
            boxes.append(BoxProposal(x0, 300 - height, x0 + 110, 300 + height // 4, index=index))
    pool = crop_boxes(image, boxes)
    return [pool[i % len(pool)] for i in range(count)]


def onnx_runtime_cuda() -> bool:
    """True when onnxruntime is installed and lists its CUDA execution provider."""
    if importlib.util.find_spec("onnxruntime") is None:
        return False
    import onnxruntime

    return CUDA_PROVIDER in onnxruntime.get_available_providers()


def onnx_runtime_version() -> str | None:
    """onnxruntime's version, or None when it is not installed."""
    if importlib.util.find_spec("onnxruntime") is None:
        return None
    import onnxruntime

    return str(onnxruntime.__version__)


def session_uses_cuda(path: Path) -> bool:
    """Whether a CUDA session of ``path`` keeps the CUDA provider (ORT falls back silently)."""
    import onnxruntime

    session = onnxruntime.InferenceSession(str(path), providers=[CUDA_PROVIDER])
    return CUDA_PROVIDER in session.get_providers()


def cpu_name() -> str:
    """The CPU model from /proc/cpuinfo, else what ``platform`` says."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def environment(device: str | None, torch_cuda: bool, ort_cuda: bool) -> dict[str, Any]:
    """Versions, the device's name and what this machine offers."""
    import torchvision

    env: dict[str, Any] = {
        "device": device,
        "torch": torch.__version__,
        "torchvision": torchvision.__version__,
        "onnxruntime": onnx_runtime_version(),
        "torch_cuda_build": torch.version.cuda,
        "torch_cuda_available": torch_cuda,
        "onnxruntime_cuda_provider": ort_cuda,
        "cpu": cpu_name(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
    }
    if torch_cuda:
        env["gpu"] = torch.cuda.get_device_name(0)
        cudnn_version: Callable[[], int | None] = torch.backends.cudnn.version  # untyped
        env["cudnn"] = cudnn_version()
        env["cudnn_benchmark"] = bool(torch.backends.cudnn.benchmark)
    return env


def build_cases(
    device: str, torch_cuda: bool, ort_cuda: bool, fp16: bool, threads: int
) -> tuple[list[Case], list[str]]:
    """The cases this device can run, and notes on the ones it cannot."""
    notes: list[str] = []
    cases: list[Case] = []
    if device == "cpu":
        torch.set_num_threads(threads)
    if device == "cpu" or torch_cuda:
        lite0 = load_classifier("efficientnet_lite0", device=device, backend="torch")
        import torchvision

        torch.manual_seed(0)  # the thesis baseline's random weights
        resnet = TorchClassifier(
            torchvision.models.resnet18(weights=None), resnet18_spec(), device=device
        )
        for precision in ["f32", "fp16"] if fp16 and device == "cuda" else ["f32"]:
            name = f"efficientnet_lite0 torch {precision}"
            cases.append(Case(name, "efficientnet_lite0", "torch", device, precision, lite0))
            name = f"resnet18@256 torch {precision} (thesis)"
            cases.append(Case(name, "resnet18", "torch", device, precision, resnet))
    else:
        notes.append("torch sees no CUDA device: torch cases skipped")
    use_onnx = ort_cuda if device == "cuda" else onnx_runtime_version() is not None
    if use_onnx:
        from lcfusion.adapters.classifiers.onnx_runtime import OnnxClassifier

        onnx = load_classifier(
            "efficientnet_lite0",
            device=device,
            backend="onnx",
            threads=threads if device == "cpu" else None,
        )
        if (
            device == "cuda"
            and isinstance(onnx, OnnxClassifier)
            and not session_uses_cuda(onnx.path)
        ):
            notes.append("ONNX Runtime lists CUDA but fell back to the CPU: onnx case skipped")
        else:
            name = "efficientnet_lite0 onnx f32"
            cases.append(Case(name, "efficientnet_lite0", "onnx", device, "f32", onnx))
    else:
        notes.append("ONNX Runtime cannot run on this device: onnx case skipped")
    return cases, notes


def timed_ms(runner: Runner, sync: Callable[[], None]) -> float:
    """Milliseconds of one call, the device synchronised before and after."""
    sync()
    start = time.perf_counter()
    runner()
    sync()
    return (time.perf_counter() - start) * 1e3


def bench_batch(
    cases: Sequence[Case],
    batch_size: int,
    warmup: int,
    repeats: int,
    n_boxes: int,
    sync: Callable[[], None],
) -> list[dict[str, Any]]:
    """Every case on one batch size, round-robin; one result row per case."""
    pool = crops(batch_size)
    batches: dict[int, Float32Array] = {}
    fns: dict[tuple[str, str], Runner] = {}
    for case in cases:
        spec = case.classifier.spec.preprocessing
        key = id(case.classifier)
        if key not in batches:
            batches[key] = preprocess_batch(pool, spec)
        for kind, runner in case.runners(batches[key]).items():
            fns[(case.name, kind)] = runner

    for _ in range(warmup):
        for runner in fns.values():
            timed_ms(runner, sync)
    samples: dict[tuple[str, str], list[float]] = {key: [] for key in fns}
    for _ in range(repeats):
        for name, runner in fns.items():
            samples[name].append(timed_ms(runner, sync))
    rows = []
    for case in cases:
        forward = summary(samples[(case.name, "forward")])
        resident = samples.get((case.name, "network"))
        network = summary(resident) if resident else None
        crops_per_s = batch_size / forward["median"] * 1e3
        row: dict[str, Any] = {
            "case": case.name,
            "model": case.model,
            "backend": case.backend,
            "device": case.device,
            "precision": case.precision,
            "batch": batch_size,
            "input": list(batches[id(case.classifier)].shape),
            "forward_ms": forward,
            "crops_per_s": crops_per_s,
            "detections_per_s": crops_per_s / n_boxes,
            "network_ms": network,
            "network_detections_per_s": (
                batch_size / network["median"] * 1e3 / n_boxes if network else None
            ),
        }
        rows.append(row)
    return rows


def print_table(
    rows: Sequence[dict[str, Any]], env: dict[str, Any], args: argparse.Namespace
) -> None:
    """The results as a fixed-width table."""
    print(
        f"device: {env['device']} — torch {env['torch']}, onnxruntime {env['onnxruntime']}, "
        f"{args.repeats} repeats after {args.warmup} warm-up rounds, "
        f"one detection = {args.n_boxes} crops"
    )
    header = ("case", "batch", "ms", "p90 ms", "crops/s", "det/s", "net ms", "net det/s")
    print(f"{header[0]:36}" + "".join(f"{h:>11}" for h in header[1:]))
    for row in rows:
        net = row["network_ms"]
        extra = (
            f"{net['median']:11.2f}{row['network_detections_per_s']:11.1f}"
            if net
            else f"{'—':>11}{'—':>11}"
        )
        print(
            f"{row['case']:36}{row['batch']:11d}{row['forward_ms']['median']:11.2f}"
            f"{row['forward_ms']['p90']:11.2f}{row['crops_per_s']:11.1f}"
            f"{row['detections_per_s']:11.1f}" + extra
        )


def by_case(
    rows: Sequence[dict[str, Any]], value: Callable[[dict[str, Any]], float]
) -> dict[str, dict[str, float]]:
    """``{case: {batch: value(row)}}`` with the batch size as a string key (JSON)."""
    table: dict[str, dict[str, float]] = {}
    for row in rows:
        table.setdefault(row["case"], {})[str(row["batch"])] = round(value(row), 3)
    return table


def emit(result: dict[str, Any], short: dict[str, Any], args: argparse.Namespace) -> None:
    """Write the full results to ``--output`` and print the JSON line for ``--json``."""
    if args.output is not None:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    if args.json:
        print(json.dumps(short))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument(
        "--device",
        choices=("auto", "cuda", "cpu"),
        default="auto",
        help="auto: CUDA when present, else nothing to measure (default)",
    )
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 8, 64])
    parser.add_argument("--repeats", type=int, default=20, help="timed rounds (default 20)")
    parser.add_argument("--warmup", type=int, default=3, help="untimed rounds (default 3)")
    parser.add_argument("--n-boxes", type=int, default=3, help="crops per detection (default 3)")
    parser.add_argument(
        "--fp16",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also torch.autocast fp16 rows on CUDA (default on)",
    )
    parser.add_argument(
        "--threads", type=int, default=1, help="CPU intra-op threads, cpu only (default 1)"
    )
    parser.add_argument("--json", action="store_true", help="end with one JSON summary line")
    parser.add_argument("--output", type=Path, help="write the full results JSON here")
    args = parser.parse_args(argv)
    if min(args.batches) < 1 or args.repeats < 1 or args.warmup < 0 or args.n_boxes < 1:
        parser.error("batches, repeats and n-boxes must be positive, warmup non-negative")

    torch_cuda = torch.cuda.is_available()
    ort_cuda = onnx_runtime_cuda()
    device = "cuda" if args.device == "auto" else args.device
    if device == "cuda" and not (torch_cuda or ort_cuda):
        if args.device == "cuda":
            parser.error("--device cuda: neither torch nor ONNX Runtime sees a CUDA device")
        print(NO_CUDA)
        env = environment(None, torch_cuda, ort_cuda)
        short = {"available": False, "reason": "no CUDA device", **env}
        emit(short, short, args)
        return 0

    cases, notes = build_cases(device, torch_cuda, ort_cuda, args.fp16, args.threads)
    env = environment(device, torch_cuda, ort_cuda)
    env["device_name"] = (
        env.get("gpu", "CUDA (torch sees none)") if device == "cuda" else env["cpu"]
    )

    def sync() -> None:
        if device == "cuda" and torch_cuda:
            torch.cuda.synchronize()

    rows: list[dict[str, Any]] = []
    for batch_size in args.batches:
        rows += bench_batch(cases, batch_size, args.warmup, args.repeats, args.n_boxes, sync)
    print_table(rows, {**env, "device": env["device_name"]}, args)
    for note in notes:
        print(f"note: {note}")
    settings = {
        "batches": args.batches,
        "repeats": args.repeats,
        "warmup": args.warmup,
        "n_boxes": args.n_boxes,
        "fp16": args.fp16,
        "threads": args.threads if device == "cpu" else None,
        "load_average": os.getloadavg()[0],
    }
    result = {"available": True, **env, "settings": settings, "notes": notes, "results": rows}
    short = {
        "available": True,
        "device": device,
        "device_name": env["device_name"],
        "torch": env["torch"],
        "onnxruntime": env["onnxruntime"],
        "n_boxes": args.n_boxes,
        "batches": args.batches,
        "detections_per_s": by_case(rows, lambda r: float(r["detections_per_s"])),
        "crops_per_s": by_case(rows, lambda r: float(r["crops_per_s"])),
        "ms_per_batch": by_case(rows, lambda r: float(r["forward_ms"]["median"])),
    }
    emit(result, short, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
