"""Throughput and peak memory of ``detect-bag`` on generated bags of N and 10·N pairs.

Usage::

    .venv/bin/python bench/bag_throughput.py [--pairs 1000] [--scale 10] [--frames]
        [--mode fake|localisation] [--format ros1 ros2-mcap ...]

Each bag holds ``pairs`` LaserScans (181 beams, 10 Hz) and as many 320×240 JPEG
CompressedImages 10 ms after each scan, camera_info and a static TF (the scene of
``tests/bag_scenes.py``). Every run happens in a fresh Python process so that its peak
resident memory (``ru_maxrss``) is its own; the number reported as "run peak" is the growth of
the peak over the process's footprint after imports. ``--mode fake`` runs the full detection
pipeline with a constant classifier (no network: this measures lcfusion, not the model);
``--mode localisation`` clusters only. ``--format`` names the bag formats to compare (ROS 1
first, the baseline: the same recording written as each format, run one after the other).
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from lcfusion.adapters.rosbag import BAG_FORMATS
from lcfusion.core.types import Prediction, UInt8Image

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # for tests.bag_scenes, the scene the test suite uses too


def _rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class ConstantClassifier:
    """A Classifier port implementation that answers "carton" for every crop."""

    name = "constant"
    labels = ("carton", "crate")

    def classify(self, crops: Sequence[UInt8Image], top_k: int = 5) -> list[Prediction]:
        """One constant prediction per crop."""
        return [Prediction((("carton", 0.9), ("crate", 0.1))[:top_k]) for _ in crops]


def child(bag: Path, mode: str, frames: bool) -> None:
    """Run once over ``bag`` and print one JSON line of measurements."""
    from lcfusion.app.bag_run import BagRunOptions
    from lcfusion.app.bootstrap import detect_bag

    with tempfile.TemporaryDirectory() as out:
        base = _rss_mib()
        start = time.perf_counter()
        summary = detect_bag(
            bag,
            BagRunOptions(out_dir=Path(out), write_frames=frames, no_camera=mode != "fake"),
            classifier=ConstantClassifier(),
        )
        wall = time.perf_counter() - start
    print(
        json.dumps(
            {
                "frames": summary.frames_processed,
                "wall_s": wall,
                "rate": summary.frames_processed / wall,
                "base_mib": base,
                "peak_mib": _rss_mib(),
                "labels": summary.label_counts,
            }
        )
    )


def write_bag(path: Path, pairs: int, bag_format: str) -> float:
    """Write the benchmark bag (a folder for rosbag2); returns its size in MiB."""
    from tests.bag_scenes import write_scene_bag

    write_scene_bag(path, n_scans=pairs, compressed=True, bag_format=bag_format)
    files = [path] if path.is_file() else [p for p in path.iterdir() if p.is_file()]
    return sum(p.stat().st_size for p in files) / 2**20


def main() -> None:
    """Write the bags, run each in a child process, print a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=1000)
    parser.add_argument("--scale", type=int, default=10)
    parser.add_argument("--mode", choices=("fake", "localisation"), default="fake")
    parser.add_argument("--frames", action="store_true", help="also write annotated PNGs")
    parser.add_argument(
        "--format", nargs="+", default=["ros1"], choices=BAG_FORMATS, help="bag formats (ros1)"
    )
    parser.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        child(args.child, args.mode, args.frames)
        return
    print(
        f"mode={args.mode} frames={'on' if args.frames else 'off'} python={sys.version.split()[0]}"
    )
    print(
        f"{'format':<12} {'pairs':>7} {'bag MiB':>8} {'frames':>7} {'s':>7} {'pairs/s':>8} "
        f"{'base MiB':>9} {'peak MiB':>9} {'run peak':>9}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for pairs in (args.pairs, args.pairs * args.scale):
            for bag_format in args.format:
                bag = Path(tmp) / f"bench_{pairs}_{bag_format}.bag"
                size = write_bag(bag, pairs, bag_format)
                command = [sys.executable, __file__, "--child", str(bag), "--mode", args.mode]
                if args.frames:
                    command.append("--frames")
                result = subprocess.run(command, capture_output=True, text=True, check=True)
                row = json.loads(result.stdout.strip().splitlines()[-1])
                print(
                    f"{bag_format:<12} {pairs:>7} {size:>8.1f} {row['frames']:>7} "
                    f"{row['wall_s']:>7.1f} {row['rate']:>8.1f} {row['base_mib']:>9.1f} "
                    f"{row['peak_mib']:>9.1f} {row['peak_mib'] - row['base_mib']:>9.1f}"
                )
                if bag.is_dir():
                    shutil.rmtree(bag)
                else:
                    bag.unlink()


if __name__ == "__main__":
    main()
