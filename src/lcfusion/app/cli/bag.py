"""``lcfusion bag-info`` and ``lcfusion detect-bag``: ROS 1 and ROS 2 bags in, detections out."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from lcfusion.errors import BagError, ConfigError

__all__ = ["bag_info_command", "detect_bag_command", "register"]


def register(subparsers: Any) -> None:
    """Add ``bag-info`` and ``detect-bag`` to the ``lcfusion`` parser."""
    info = subparsers.add_parser(
        "bag-info",
        help="topics, types, counts, rates and time span of a ROS 1 or ROS 2 bag",
        description="Describe a ROS 1 or ROS 2 bag and say which topics lcfusion would use.",
    )
    info.add_argument(
        "bag", type=Path, help="ROS 1 .bag, rosbag2 folder, metadata.yaml or .mcap file"
    )
    info.add_argument("--json", action="store_true", help="print one JSON object")
    info.set_defaults(handler=bag_info_command)

    detect = subparsers.add_parser(
        "detect-bag",
        help="run the detector over a ROS 1 or ROS 2 bag (streaming)",
        description=(
            "Pair scans with images by stamp, run the detector on each pair (or cluster every "
            "scan with --no-camera / a bag without images) and write detections.jsonl, "
            "annotated frames and summary.json to --out."
        ),
    )
    detect.add_argument(
        "bag",
        type=Path,
        nargs="+",
        help=(
            "ROS 1 .bag, rosbag2 folder, metadata.yaml or .mcap file; several, a folder of "
            "bags or a quoted glob run as a batch, each into OUT/<bag name>/"
        ),
    )
    detect.add_argument("--out", type=Path, default=Path("out/detect-bag"), help="output folder")
    detect.add_argument("--every", type=int, default=1, help="process every N-th pair/scan")
    detect.add_argument("--start", type=float, help="seconds after the bag's start to begin")
    detect.add_argument("--end", type=float, help="seconds after the bag's start to stop")
    detect.add_argument("--all", action="store_true", help="recognise every cluster in view")
    detect.add_argument("--config", type=Path, help="detector settings YAML (see docs)")
    detect.add_argument(
        "--model",
        help="efficientnet_lite0 (default), resnet18, a .onnx or a model directory "
        "(overrides --config)",
    )
    detect.add_argument("--device", choices=("auto", "cpu", "cuda"))
    detect.add_argument("--no-camera", action="store_true", help="localisation only")
    detect.add_argument("--scan-topic", help="LaserScan topic (default: auto-detected)")
    detect.add_argument("--image-topic", help="Image/CompressedImage topic (default: auto)")
    detect.add_argument("--camera-info-topic", help="CameraInfo topic (default: auto)")
    detect.add_argument(
        "--extrinsic", type=Path, help="laser→camera extrinsic YAML (default: the bag's TF)"
    )
    detect.add_argument(
        "--camera", type=Path, help="camera_info YAML (default: the bag's CameraInfo)"
    )
    detect.add_argument("--slop", type=float, default=0.05, help="pairing tolerance, seconds")
    detect.add_argument(
        "--offset", type=float, default=0.0, help="seconds added to image stamps before pairing"
    )
    detect.add_argument("--no-frames", action="store_true", help="do not write PNG frames")
    detect.add_argument(
        "--video", type=float, metavar="FPS", help="also write the frames as an MP4 at FPS"
    )
    detect.add_argument(
        "--mcap",
        type=Path,
        metavar="FILE",
        help="also write scans, images and results as an MCAP file for Foxglove",
    )
    detect.add_argument("--resume", action="store_true", help="continue a run in --out")
    detect.add_argument(
        "--tracks",
        action="store_true",
        help="follow the clusters across scans: persistent ids, velocities, a label per track",
    )
    detect.add_argument(
        "--workers",
        type=int,
        default=1,
        help="bags processed at once, on Ray (local instance unless --ray-address) (1)",
    )
    detect.add_argument(
        "--window",
        type=float,
        metavar="SECONDS",
        help=(
            "split each bag into windows of about SECONDS, run as tasks of their own and "
            "merged into OUT/<bag name>/ (a long bag on several workers)"
        ),
    )
    detect.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="join a Ray cluster: auto, HOST:PORT or ray://HOST:PORT (a batch, on its workers)",
    )
    detect.add_argument(
        "--save-crops",
        type=Path,
        metavar="DIR",
        help="write each detection's chosen crop (PNG) and sidecar (JSON) there, by track "
        "with --tracks (one bag, serially)",
    )
    detect.add_argument("--json", action="store_true", help="print a JSON summary last")
    detect.add_argument("--quiet", action="store_true", help="no progress bar")
    detect.set_defaults(handler=detect_bag_command)


def bag_info_command(args: argparse.Namespace) -> int:
    """Print what the bag holds (a table, or JSON with ``--json``)."""
    from lcfusion.app.bootstrap import describe_bag

    info = describe_bag(args.bag)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"bag:       {info['path']}  ({info['reader']})")
    print(
        f"span:      {info['start']:.3f} .. {info['end']:.3f} s  "
        f"({info['duration_s']:.3f} s, {info['message_count']} messages)"
    )
    topics: list[dict[str, Any]] = info["topics"]  # type: ignore[assignment]
    width = max([len(t["name"]) for t in topics] + [5])
    print(f"{'topic':<{width}}  {'type':<32} {'count':>7} {'rate_hz':>9}")
    for topic in topics:
        rate = "-" if topic["rate_hz"] is None else f"{topic['rate_hz']:.2f}"
        print(f"{topic['name']:<{width}}  {topic['type']:<32} {topic['count']:>7} {rate:>9}")
    selected: dict[str, str | None] = info["selected"]  # type: ignore[assignment]
    print("lcfusion would use: " + ", ".join(f"{k}={v or '-'}" for k, v in selected.items()))
    return 0


def detect_bag_command(args: argparse.Namespace) -> int:
    """Run :func:`lcfusion.app.bootstrap.detect_bag`; exit 0 when the whole bag was read."""
    from lcfusion.app.bag_run import DEFAULT_SYNC, BagRunOptions
    from lcfusion.app.bootstrap import detect_bag, load_camera, load_extrinsic
    from lcfusion.app.config import detector_config_with_overrides
    from lcfusion.core.sync import SyncConfig

    extrinsic = None if args.extrinsic is None else load_extrinsic(args.extrinsic)
    camera = None if args.camera is None else load_camera(args.camera)
    config = detector_config_with_overrides(
        args.config,
        model={"name": args.model, "device": args.device},
        pipeline={"selection": "all" if args.all else None},
    )
    options = BagRunOptions(
        out_dir=args.out,
        every=args.every,
        start_s=args.start,
        end_s=args.end,
        no_camera=args.no_camera,
        scan_topic=args.scan_topic,
        image_topic=args.image_topic,
        camera_info_topic=args.camera_info_topic,
        extrinsic=extrinsic,
        camera=camera,
        resume=args.resume,
        write_frames=not args.no_frames,
        video_fps=args.video,
        mcap_path=args.mcap,
        tracks=args.tracks,
        tracking=config.tracking,
        sync=SyncConfig(
            slop_s=args.slop, offset_s=args.offset, max_delay_s=DEFAULT_SYNC.max_delay_s
        ),
    )
    from lcfusion.app.bag_batch import names_many

    single = (
        len(args.bag) == 1
        and args.workers == 1
        and args.ray_address is None
        and args.window is None
    )
    if not single or names_many(args.bag[0]):
        if args.save_crops is not None:
            raise ConfigError(
                "--save-crops takes one bag run serially (not a batch, --workers or --window)"
            )
        return _detect_bags(args, options, config)
    summary = detect_bag(
        args.bag[0], options, config, progress=not args.quiet, save_crops=args.save_crops
    )
    if args.json:
        print(json.dumps(summary.as_dict()))
        return 0 if summary.status == "complete" else 1
    labels = summary.label_counts
    print(
        f"{summary.status}: {summary.frames_processed} frames ({summary.mode}), "
        f"{summary.clusters_total} clusters, detections {labels or '{}'}, "
        f"warnings {summary.warnings or '{}'} -> {summary.out_dir}",
        file=sys.stdout,
    )
    if summary.status not in ("complete", "truncated"):
        raise ConfigError(f"run ended with status {summary.status}")
    return 0 if summary.status == "complete" else 1


def _detect_bags(args: argparse.Namespace, options: Any, config: Any) -> int:
    """A batch of bags (:func:`lcfusion.app.bootstrap.detect_bags`); exit 0 when every bag
    was read whole, 2 when a bag failed (after its retry)."""
    from lcfusion.app.bag_batch import batch_summary
    from lcfusion.app.bootstrap import detect_bags

    tasks, outcomes, seconds = detect_bags(
        args.bag,
        options,
        config,
        args.workers,
        args.ray_address,
        progress=not args.quiet,
        window_s=args.window,
    )
    summary = batch_summary(tasks, outcomes, args.workers, seconds)
    bags: list[dict[str, Any]] = summary["bags"]  # type: ignore[assignment]
    for bag in bags:
        note = " (complete before, skipped)" if bag["skipped"] else ""
        print(
            f"{bag['status']}: {bag['bag']}: {bag['lines']} lines, {bag['scans']} scans"
            f"{note} -> {bag['out_dir']}"
        )
    print(f"{len(bags)} bags, {args.workers} workers, {seconds:.1f} s")
    if args.json:
        print(json.dumps(summary))
    failed = [bag for bag in bags if bag["errors"]]
    if failed:
        listed = "; ".join(f"{bag['bag']}: {bag['errors'][-1]}" for bag in failed)
        raise BagError(f"{len(failed)} of {len(bags)} bags failed: {listed}")
    return 0 if all(bag["status"] == "complete" for bag in bags) else 1
