"""``lcfusion demo`` and ``lcfusion record-sim``: the simulated mission, headless.

``demo`` runs a scenario's mission in the MuJoCo simulator with the real classifier and writes
a report folder (see :mod:`lcfusion.app.demo`); its exit code is 0 when every check of the
report passed, 1 otherwise. ``record-sim`` runs the same mission and records its sensors as a
ROS 1 or ROS 2 bag. ``--list`` prints the bundled scenarios.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lcfusion.core.navigation.controller import CONTROLLERS
from lcfusion.core.types import UInt8Image

__all__ = ["demo_command", "record_sim_command", "register"]


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario",
        nargs="?",
        default="thesis_lab",
        help="bundled scenario name (thesis_lab, corridor, cluttered_room) or a YAML file",
    )
    parser.add_argument(
        "--seconds", type=float, help="sim-time limit, replacing the scenario's time_limit_s"
    )
    parser.add_argument(
        "--model",
        default="efficientnet_lite0",
        help="classifier name, .onnx file or model directory (lcfusion finetune)",
    )
    parser.add_argument("--threads", type=int, default=1, help="classifier threads (1)")
    parser.add_argument(
        "--parallel",
        action="store_true",
        help="run the detector on a worker thread (its detections arrive one frame late)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--controller",
        choices=CONTROLLERS,
        help="navigation controller, replacing the scenario's mission.controller "
        "(bundled scenarios: lcfusion-reactive; lcfusion plans on a map)",
    )


def register(subparsers: Any) -> None:
    """Add the ``demo`` and ``record-sim`` commands."""
    demo = subparsers.add_parser(
        "demo",
        help="run the simulated navigate-and-detect mission and write a report",
        description=(
            "Drive the simulated Pioneer through a scenario with the laser-camera detector "
            "and the potential-field controller, stop at objects of interest, and write "
            "report.json, report.md, plots, stop images and a camera video into --out."
        ),
    )
    _add_common(demo)
    demo.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    demo.add_argument(
        "--save-crops",
        type=Path,
        metavar="DIR",
        help="write each detection's chosen crop (PNG) and sidecar (JSON) there, by track",
    )
    demo.add_argument(
        "--headless",
        action="store_true",
        help="no live window (the default where no display or GUI backend exists)",
    )
    demo.add_argument("--no-video", action="store_true", help="do not write camera.mp4")
    demo.add_argument(
        "--mcap",
        type=Path,
        metavar="FILE",
        help="also write the camera frames and results as an MCAP file for Foxglove",
    )
    demo.add_argument(
        "--no-tracks",
        action="store_true",
        help="judge each frame alone: no tracks in the records, and the mission recognises "
        "an object it stopped at by its position only",
    )
    demo.add_argument(
        "--resume",
        action="store_true",
        help="complete the run in --out that was cut short: the scenario runs again from its "
        "start, the records already written are kept and checked (same scenario and options)",
    )
    demo.add_argument("--list", action="store_true", help="list the bundled scenarios and exit")
    demo.set_defaults(handler=demo_command)

    record = subparsers.add_parser(
        "record-sim",
        help="record a simulated mission's sensors as a ROS 1 or ROS 2 bag",
        description=(
            "Run a scenario's mission like `lcfusion demo` and record /scan, "
            "/camera/image_raw, /camera/camera_info, /odom, /tf and /tf_static into a bag; "
            "the detector settings are written beside it as BAG.detector.yaml."
        ),
    )
    _add_common(record)
    record.add_argument(
        "--out",
        type=Path,
        required=True,
        help="the bag to write: a file for ros1 (run.bag), a folder for ros2-* (run)",
    )
    record.add_argument(
        "--format",
        choices=("ros1", "ros2-sqlite", "ros2-mcap"),
        default="ros1",
        help="ROS 1 bag, or rosbag2 with SQLite or MCAP storage (ros1)",
    )
    record.add_argument("--report", type=Path, help="also write the demo report here")
    record.set_defaults(handler=record_sim_command)


def _live_view(headless: bool) -> Callable[[UInt8Image], None] | None:
    """The live camera window, or ``None`` when headless (asked, or no display/GUI backend)."""
    if headless:
        return None
    from lcfusion.adapters.render import open_live_view

    show = open_live_view()
    if show is None:
        print("no display or GUI backend: running headless", file=sys.stderr)
    return show


def _print_summary(report: dict[str, object], passed: bool, where: str) -> None:
    stops = report["stops"]
    assert isinstance(stops, list)
    labels = ", ".join(f"{s['label']} ({s['t_end'] - s['t_start']:.1f} s)" for s in stops)
    print(
        f"goal reached: {report['goal_reached']}   stops: {labels or 'none'}   "
        f"collisions: {report['collisions']}   sim {report['sim_seconds']:.1f} s in "
        f"{report['wall_seconds']:.1f} s wall"
    )
    print(f"{'PASS' if passed else 'FAIL'}: {where}")


def demo_command(args: argparse.Namespace) -> int:
    """Run ``lcfusion demo``."""
    from lcfusion.adapters.sim.scenario import list_scenarios

    if args.list:
        for name in list_scenarios():
            print(name)
        return 0
    from lcfusion.app.bootstrap import run_demo
    from lcfusion.app.demo import DemoOptions

    options = DemoOptions(
        scenario=args.scenario,
        out_dir=args.out,
        seconds=args.seconds,
        model=args.model,
        threads=args.threads,
        video=not args.no_video,
        mcap_path=args.mcap,
        progress=not args.quiet,
        parallel=args.parallel,
        resume=args.resume,
        tracks=not args.no_tracks,
        controller=args.controller,
    )
    result = run_demo(options, on_frame=_live_view(args.headless), save_crops=args.save_crops)
    _print_summary(result.report, result.passed, f"report in {args.out / 'report.md'}")
    return 0 if result.passed else 1


def record_sim_command(args: argparse.Namespace) -> int:
    """Run ``lcfusion record-sim``."""
    from lcfusion.app.bootstrap import run_demo
    from lcfusion.app.demo import DemoOptions
    from lcfusion.errors import BagError

    if args.out.exists():
        msg = f"{args.out} exists; record-sim does not overwrite bags"
        raise BagError(msg)
    options = DemoOptions(
        scenario=args.scenario,
        out_dir=args.report,
        seconds=args.seconds,
        model=args.model,
        threads=args.threads,
        bag_path=args.out,
        bag_format=args.format,
        progress=not args.quiet,
        parallel=args.parallel,
        controller=args.controller,
    )
    result = run_demo(options)
    _print_summary(result.report, result.passed, f"bag {args.out}")
    return 0
