"""Time per frame of the multi-object tracker with N moving objects (target: 20 in ≤ 0.2 ms).

Usage::

    .venv/bin/python bench/tracking.py [--objects 20] [--frames 2000] [--repeats 5] [--json]

N objects walk straight lines at 0.3–1.5 m/s in a 10 m square, seen at 10 Hz with 2 cm of
noise (seeded); every frame goes through :meth:`MultiObjectTracker.update`. The baseline in
the same run is the same loop with no objects (the call's fixed cost). Prints the median of
``--repeats`` runs of the per-frame time and the spread.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from lcfusion.core.tracking import Measurement, MultiObjectTracker


def _frames(objects: int, frames: int, seed: int = 0) -> list[list[Measurement]]:
    rng = np.random.default_rng(seed)
    start = rng.uniform(-5.0, 5.0, (objects, 2))
    heading = rng.uniform(0.0, 2 * np.pi, objects)
    speed = rng.uniform(0.3, 1.5, objects)
    velocity = np.stack([np.cos(heading), np.sin(heading)], axis=1) * speed[:, None]
    out = []
    for k in range(frames):
        positions = start + velocity * 0.1 * k + rng.normal(0.0, 0.02, (objects, 2))
        out.append([Measurement(float(x), float(y)) for x, y in positions])
    return out


def _per_frame_ms(frames: list[list[Measurement]]) -> float:
    tracker = MultiObjectTracker()
    start = time.perf_counter()
    for k, measurements in enumerate(frames):
        tracker.update(0.1 * k, measurements)
    return (time.perf_counter() - start) * 1e3 / len(frames)


def main() -> None:
    """Run the tracker over the generated frames; print the per-frame times."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=20)
    parser.add_argument("--frames", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    loaded = _frames(args.objects, args.frames)
    empty: list[list[Measurement]] = [[] for _ in range(args.frames)]
    tracked = [_per_frame_ms(loaded) for _ in range(args.repeats)]
    baseline = [_per_frame_ms(empty) for _ in range(args.repeats)]
    result = {
        "objects": args.objects,
        "frames": args.frames,
        "ms_per_frame": statistics.median(tracked),
        "ms_per_frame_range": [min(tracked), max(tracked)],
        "baseline_ms_per_frame": statistics.median(baseline),
    }
    print(
        f"{args.objects} objects, {args.frames} frames: {result['ms_per_frame']:.3f} ms per "
        f"frame (median of {args.repeats}, {min(tracked):.3f}–{max(tracked):.3f}); "
        f"no objects {result['baseline_ms_per_frame']:.4f} ms"
    )
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
