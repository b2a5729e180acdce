"""Throughput of ``detect-bag`` over a batch of bags: one worker against two Ray workers.

Usage::

    .venv/bin/python bench/bag_batch.py [--bags 8] [--pairs 100] [--workers 2] [--window S]
        [--json]

Writes ``--bags`` bags of the test suite's scene (``tests/bag_scenes.py``: 181-beam scans at
10 Hz, 320×240 JPEG images 10 ms after each, camera_info, a static TF) with ``--pairs``
scan/image pairs each, then runs the whole batch with the real classifier (the default
EfficientNet-Lite0 and back end), first on one worker in this process (the serial path, the
baseline) and then on ``--workers`` Ray workers (a local instance started for the run, its
start-up included in the time), into fresh folders. Each worker's classifier gets
``cores // workers`` inference threads (at least one), the serial one all cores. With
``--window S`` the workers take each bag in windows of about S seconds (``detect-bag
--window``), and a third run takes them in windows on one worker, which measures what the
windows cost (each reads its bag from the start). Prints the rates, the ratio to the serial
run, and whether the outputs are identical (``detections.jsonl`` apart from
``timing_ms``); ``--json`` prints them as the last line.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # for tests.bag_scenes, the scene the test suite uses too

from tests.bag_scenes import write_scene_bag  # noqa: E402

from lcfusion.app.bag_run import BagRunOptions  # noqa: E402
from lcfusion.app.bootstrap import detect_bags  # noqa: E402
from lcfusion.app.config import DetectorConfig, ModelConfig  # noqa: E402


def _records(folder: Path) -> list[dict[str, object]]:
    lines = (folder / "detections.jsonl").read_text(encoding="utf-8").splitlines()
    return [{k: v for k, v in json.loads(x).items() if k != "timing_ms"} for x in lines]


def main() -> None:
    """Write the bags, run the batch serially and on Ray workers, print the comparison."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bags", type=int, default=8)
    parser.add_argument("--pairs", type=int, default=100)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--window", type=float, help="windows of about this many seconds")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "bags"
        folder.mkdir()
        bags = [
            write_scene_bag(folder / f"bag_{i:02d}.bag", n_scans=args.pairs, compressed=True).path
            for i in range(args.bags)
        ]
        plans = {"serial": (1, None), "parallel": (args.workers, args.window)}
        if args.window is not None:
            plans["serial_windowed"] = (1, args.window)
        runs = {}
        for name, (workers, window_s) in plans.items():
            threads = max(1, cores // workers)
            config = DetectorConfig(model=ModelConfig(threads=threads))
            out = Path(tmp) / f"out_{name}"
            options = BagRunOptions(out_dir=out, write_frames=False)
            tasks, outcomes, seconds = detect_bags(
                bags, options, config, workers, window_s=window_s
            )
            assert all(o.ok for o in outcomes), [o.error for o in outcomes if not o.ok]
            frames = sum(len(_records(Path(t.options.out_dir))) for t in tasks)
            runs[name] = (seconds, frames, out, threads)
        serial, parallel = runs["serial"], runs["parallel"]
        identical = all(
            _records(serial[2] / b.stem) == _records(run[2] / b.stem)
            for b in bags
            for run in runs.values()
        )
    result = {
        "bags": args.bags,
        "pairs_per_bag": args.pairs,
        "cores": cores,
        "serial": {
            "seconds": serial[0],
            "pairs_per_s": serial[1] / serial[0],
            "threads": serial[3],
        },
        "workers": args.workers,
        "parallel": {
            "seconds": parallel[0],
            "pairs_per_s": parallel[1] / parallel[0],
            "threads_per_worker": parallel[3],
        },
        "window_s": args.window,
        "speedup": serial[0] / parallel[0],
        "identical": identical,
    }
    windows = "" if args.window is None else f" in windows of {args.window:g} s"
    line = (
        f"{args.bags} bags × {args.pairs} pairs, classifier on, {cores} cores: "
        f"1 worker {serial[0]:.1f} s ({result['serial']['pairs_per_s']:.1f} pairs/s), "
        f"{args.workers} Ray workers{windows} {parallel[0]:.1f} s "
        f"({result['parallel']['pairs_per_s']:.1f} pairs/s): {result['speedup']:.2f}×"
    )
    if "serial_windowed" in runs:
        seconds = runs["serial_windowed"][0]
        result["serial_windowed"] = {"seconds": seconds, "cost": seconds / serial[0] - 1.0}
        line += f"; 1 worker{windows} {seconds:.1f} s ({seconds / serial[0] - 1.0:+.1%})"
    print(f"{line}; outputs identical: {identical}")
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
