"""``lcfusion ros detect`` and ``lcfusion ros navigate``: the live ROS 1 node.

Both accept ROS remapping arguments (``scan:=/front_scan``, ``__name:=lcf``), which
``roslaunch`` appends to a node's command line.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from lcfusion.errors import ConfigError

__all__ = ["register", "ros_detect_command", "ros_navigate_command"]


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--params", type=Path, help="settings YAML (layout: lcfusion.app.config.RosNodeConfig)"
    )
    parser.add_argument("--name", default="lcfusion", help="ROS node name (default: lcfusion)")
    parser.add_argument(
        "--model", help="efficientnet_lite0, resnet18, a .onnx file or a model directory"
    )
    parser.add_argument("--device", choices=("auto", "cpu", "cuda"), help="inference device")
    parser.add_argument("--all", action="store_true", help="recognise every cluster in view")
    parser.add_argument("--labels", nargs="+", help="objects of interest (ImageNet labels)")
    parser.add_argument("--min-score", type=float, help="drop detections scoring below this")
    parser.add_argument(
        "--extrinsic", type=Path, help="laser→camera extrinsic YAML (default: from TF)"
    )
    parser.add_argument(
        "remaps", nargs="*", metavar="NAME:=VALUE", help="ROS remappings (as roslaunch passes)"
    )


def register(subparsers: Any) -> None:
    """Add ``ros detect`` and ``ros navigate`` to the ``lcfusion`` parser."""
    ros = subparsers.add_parser(
        "ros",
        help="run lcfusion as a live ROS 1 node",
        description="Live ROS 1 node (needs ROS 1 from Debian's packages and a running roscore).",
    )
    commands = ros.add_subparsers(dest="ros_command", metavar="COMMAND", required=True)
    detect = commands.add_parser(
        "detect",
        help="publish detections of every synchronised scan/image pair",
        description=(
            "Subscribe to a LaserScan, an Image (or CompressedImage) and its CameraInfo; "
            "publish each pair's detections as std_msgs/String JSON on ~detections, RViz "
            "markers on ~markers and the annotated image on ~image_annotated."
        ),
    )
    _common(detect)
    detect.set_defaults(handler=ros_detect_command)
    navigate = commands.add_parser(
        "navigate",
        help="drive to a goal, stopping at objects of interest (publishes cmd_vel)",
        description=(
            "Run the mission over live topics: potential-field navigation to GOAL (odometry "
            "frame) from the scans and odometry, stopping for objects of interest; velocity "
            "commands on the cmd_vel topic (RosAria: /RosAria/cmd_vel). The last command is "
            "always zero velocity (goal, timeout, Ctrl-C)."
        ),
    )
    navigate.add_argument(
        "--goal", nargs=3, type=float, required=True, metavar=("X", "Y", "THETA"),
        help="goal pose: metres, metres, radians (odometry frame)",
    )  # fmt: skip
    navigate.add_argument("--dwell", type=float, help="seconds to stop at an object of interest")
    navigate.add_argument("--out", type=Path, help="folder for stop captures and trajectory.csv")
    _common(navigate)
    navigate.set_defaults(handler=ros_navigate_command)


def _overrides(args: argparse.Namespace) -> dict[str, object]:
    detector: dict[str, Any] = {"model": {}, "pipeline": {}}
    if args.model is not None:
        detector["model"]["name"] = args.model
    if args.device is not None:
        detector["model"]["device"] = args.device
    if args.all:
        detector["pipeline"]["selection"] = "all"
    navigation: dict[str, Any] = {"interest": {}}
    if args.labels is not None:
        detector["pipeline"]["interest_labels"] = list(args.labels)
        navigation["interest"]["labels"] = list(args.labels)
    if getattr(args, "dwell", None) is not None:
        navigation["interest"]["dwell_s"] = args.dwell
    if getattr(args, "out", None) is not None:
        navigation["out_dir"] = str(args.out)
    if args.min_score is not None:
        detector["pipeline"]["min_score"] = args.min_score
    overrides: dict[str, object] = {"detector": detector, "navigation": navigation}
    if args.extrinsic is not None:
        overrides["ros"] = {"extrinsic_yaml": str(args.extrinsic)}
    return overrides


def _check_remaps(remaps: list[str]) -> None:
    bad = [r for r in remaps if ":=" not in r]
    if bad:
        raise ConfigError(f"unexpected arguments {bad}: ROS remappings look like NAME:=VALUE")


def ros_detect_command(args: argparse.Namespace) -> int:
    """Run the detection node until SIGINT; print a one-line JSON summary at the end."""
    from lcfusion.app.bootstrap import build_ros_detect, start_ros_node
    from lcfusion.app.config import merge_node_config
    from lcfusion.app.ros_node import run_detect

    _check_remaps(args.remaps)
    config = start_ros_node(args.name, args.params, [sys.argv[0], *args.remaps])
    config = merge_node_config(config, _overrides(args))
    summary = run_detect(build_ros_detect(config), annotate=config.ros.annotate)
    latencies = sorted(summary.latency_ms)
    median = latencies[len(latencies) // 2] if latencies else None
    print(
        json.dumps(
            {
                "frames": summary.frames,
                "detections": summary.detections,
                "median_latency_ms": median,
                "frames_skipped": summary.frames_skipped,
                "sync": summary.sync,
                "errors": summary.errors,
            }
        )
    )
    return 0


def ros_navigate_command(args: argparse.Namespace) -> int:
    """Run the mission to ``--goal`` until it ends; print a one-line JSON summary.

    Exit code 0 when the goal was reached, 1 otherwise (timeout, interrupted).
    """
    from lcfusion.app.bootstrap import build_ros_navigate, start_ros_node
    from lcfusion.app.config import merge_node_config
    from lcfusion.app.ros_node import run_navigate
    from lcfusion.core.types import Pose2D

    _check_remaps(args.remaps)
    config = start_ros_node(args.name, args.params, [sys.argv[0], *args.remaps])
    config = merge_node_config(config, _overrides(args))
    ports, base, clock = build_ros_navigate(config)
    result = run_navigate(ports, base, clock, config.navigation, Pose2D(*args.goal))
    pose = result.final_pose
    print(
        json.dumps(
            {
                "goal_reached": result.goal_reached,
                "end_reason": result.end_reason,
                "final_pose": None if pose is None else [pose.x_m, pose.y_m, pose.theta_rad],
                "stops": [
                    {"label": s.label, "t_start": s.t_start, "t_end": s.t_end, "image": s.image}
                    for s in result.stops
                ],
                "seconds": result.sim_seconds,
                "stalls": result.stalls,
            }
        )
    )
    return 0 if result.goal_reached else 1
