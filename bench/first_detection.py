"""Seconds from a process's start to its first detection record, with numba's cache empty.

    .venv/bin/python bench/first_detection.py [--json] [--runs 3] [--cold-model-cache]

Each run starts ``lcfusion demo`` (the ``thesis_lab`` mission, headless) and ``lcfusion
detect-bag`` (on a ROS 1 bag of that mission with images, recorded once beforehand by
``lcfusion record-sim``) as new processes with ``NUMBA_CACHE_DIR`` set to a fresh, empty
folder, so the compiled localiser finds nothing cached; the time is the wall-clock seconds
from starting the process until the first line of its ``detections.jsonl`` (each record is
flushed as it is written), after which the process is stopped. Python's own bytecode caches
stay warm (a fresh install compiles them once, ``pip`` at install time).

lcfusion's model cache (``$LCFUSION_CACHE``: the ONNX export of the shipped weights) is the
user's unless ``--cold-model-cache`` points it at a fresh folder too (then the first run also
pays the export from torch). The report splits the first record's own ``timing_ms`` and names
what dominates. Ends with one JSON line ``{"first_detection_s": the slowest command's median,
"seconds": {command: {"min", "median", "max", "runs"}}, …}``.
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
from collections.abc import Sequence
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
#: The simulated mission the demo runs, and the bag the detect-bag runs read.
SCENARIO = "thesis_lab"
LCFUSION = (sys.executable, "-m", "lcfusion")


def _env(numba_cache: Path, model_cache: Path | None) -> dict[str, str]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(numba_cache), "MUJOCO_GL": "egl"}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / "src"), env.get("PYTHONPATH", "")])
    if model_cache is not None:
        env["LCFUSION_CACHE"] = str(model_cache)
    return env


def first_record(
    argv: Sequence[str], records: Path, env: dict[str, str], timeout_s: float = 120.0
) -> dict[str, Any]:
    """Start ``argv``, wait for the first complete line of ``records``, stop the process.

    Returns the seconds to that line and the line's ``timing_ms`` (milliseconds per stage).
    """
    start = time.perf_counter()
    process = subprocess.Popen(
        argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    try:
        while True:
            elapsed = time.perf_counter() - start
            if records.is_file():
                text = records.read_text(encoding="utf-8")
                if "\n" in text:
                    record = json.loads(text.split("\n", 1)[0])
                    return {"seconds": elapsed, "timing_ms": record.get("timing_ms", {})}
            if process.poll() is not None:
                error = process.stderr.read() if process.stderr else ""
                raise RuntimeError(
                    f"{argv[3]} ended ({process.returncode}) before a record: {error}"
                )
            if elapsed > timeout_s:
                raise RuntimeError(f"{argv[3]}: no record within {timeout_s} s")
            time.sleep(0.002)
    finally:
        process.kill()
        process.wait()


def commands(work: Path, bag: Path) -> dict[str, tuple[list[str], Path]]:
    """Each measured command's argv and the records file it writes."""
    demo_out, bag_out = work / "demo", work / "detect-bag"
    demo = str(demo_out)
    return {
        "demo": (
            [*LCFUSION, "demo", SCENARIO, "--headless", "--no-video", "--quiet", "--out", demo],
            demo_out / "detections.jsonl",
        ),
        "detect-bag": (
            [*LCFUSION, "detect-bag", str(bag), "--out", str(bag_out), "--no-frames", "--quiet"],
            bag_out / "detections.jsonl",
        ),
    }


def measure(runs: int = 3, cold_model_cache: bool = False) -> dict[str, Any]:
    """``runs`` cold starts of each command: seconds to the first record, per run and summed up.

    ``first_detection_s`` is the slowest command's median (the headline of ``bench/run.py``).
    """
    with tempfile.TemporaryDirectory(prefix="lcfusion-first-") as folder:
        work = Path(folder)
        bag = work / "mission.bag"
        subprocess.run(
            [*LCFUSION, "record-sim", SCENARIO, "--seconds", "2", "--quiet", "--out", str(bag)],
            env=_env(work / "numba-warm", None),
            check=True,
            stdout=subprocess.DEVNULL,
        )
        results: dict[str, list[dict[str, Any]]] = {}
        for index in range(runs):
            for name, (command, records) in commands(work / f"run{index}", bag).items():
                cache = work / f"run{index}" / f"{name}-numba"
                models = work / f"run{index}" / f"{name}-models" if cold_model_cache else None
                results.setdefault(name, []).append(
                    first_record(command, records, _env(cache, models))
                )
    seconds = {name: [r["seconds"] for r in rs] for name, rs in results.items()}
    return {
        "first_detection_s": max(statistics.median(s) for s in seconds.values()),
        "seconds": {
            name: {"min": min(s), "median": statistics.median(s), "max": max(s), "runs": s}
            for name, s in seconds.items()
        },
        "first_record_timing_ms": {
            name: [r["timing_ms"] for r in rs] for name, rs in results.items()
        },
        "numba_cache": "empty (NUMBA_CACHE_DIR: a fresh folder per run)",
        "model_cache": "empty per run" if cold_model_cache else "the user's (LCFUSION_CACHE)",
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark; see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="end with one JSON summary line")
    parser.add_argument("--runs", type=int, default=3, help="runs per command (3)")
    parser.add_argument(
        "--cold-model-cache",
        action="store_true",
        help="also give each run an empty LCFUSION_CACHE (the ONNX export is redone)",
    )
    args = parser.parse_args(argv)
    load = os.getloadavg()[0]
    result = measure(args.runs, args.cold_model_cache)
    result["load_average"] = [load, os.getloadavg()[0]]
    for name, figures in result["seconds"].items():
        runs = ", ".join(f"{s:.2f}" for s in figures["runs"])
        stages = result["first_record_timing_ms"][name][0]
        print(f"{name}: {runs} s; first record's own stages (run 1): {stages}")
    print(f"first detection (slowest command's median): {result['first_detection_s']:.2f} s")
    if args.json:
        print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
