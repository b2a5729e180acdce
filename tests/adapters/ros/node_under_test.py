"""The live lcfusion node with the fake classifier, as a process of its own (for the tests).

    python tests/adapters/ros/node_under_test.py detect [NAME:=VALUE ...]
    python tests/adapters/ros/node_under_test.py navigate X Y THETA [NAME:=VALUE ...]

The classifier calls a crop ``espresso`` when most of its pixels are the red of
``world.py``'s cylinders, ``background`` otherwise, so the tests know the right label without
torch. Settings come from the node's private ROS parameters (``_param:=value`` remaps), as in
production; the node prints its run summary as one JSON line when it ends.
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict

import numpy as np
from tests.fakes import FakeClassifier

from lcfusion.app.bootstrap import build_ros_detect, build_ros_navigate, start_ros_node
from lcfusion.app.ros_node import run_detect, run_navigate
from lcfusion.core.types import Pose2D, Prediction, UInt8Image

NODE_NAME = "lcfusion_under_test"


def red_is_espresso(crop: UInt8Image) -> Prediction:
    """``espresso`` (0.9) for a mostly red crop, else ``background`` (0.6)."""
    red = (crop[:, :, 0] > 150) & (crop[:, :, 1] < 80)
    if crop.size and float(np.mean(red)) > 0.5:
        return Prediction((("espresso", 0.9), ("background", 0.1)))
    return Prediction((("background", 0.6), ("espresso", 0.05)))


def main(argv: list[str]) -> int:
    """Run the node in the mode ``argv[1]`` names."""
    mode = argv[1]
    remaps = [a for a in argv[2:] if ":=" in a]
    config = start_ros_node(NODE_NAME, None, [argv[0], *remaps])
    classifier = FakeClassifier(red_is_espresso, labels=("espresso", "background"))
    if mode == "detect":
        summary = run_detect(build_ros_detect(config, classifier), config.ros.annotate)
        printed = asdict(summary)
        printed["latency_ms"] = len(summary.latency_ms)
        print(json.dumps(printed), flush=True)
        return 0
    if mode == "navigate":
        goal = Pose2D(*(float(v) for v in argv[2:5]))
        ports, base, clock = build_ros_navigate(config, classifier)
        result = run_navigate(ports, base, clock, config.navigation, goal)
        stops = [[s.label, s.t_start, s.t_end] for s in result.stops]
        print(json.dumps({"end_reason": result.end_reason, "stops": stops}), flush=True)
        return 0
    raise SystemExit(f"unknown mode {mode!r}")


if __name__ == "__main__":
    sys.exit(main(sys.argv))
