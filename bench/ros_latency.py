"""Latency of the live ROS 1 node: scan published → detections received, on a real master.

Usage::

    .venv/bin/python bench/ros_latency.py [--records 200] [--slop 0.05]
        [--classifier fake|efficientnet_lite0] [--scan-rate 30] [--image-rate 10]

Starts its own ``rosmaster --core`` on a free port (logs in a temporary folder), the sensor
world of the tests (``tests/adapters/ros/world.py``: 181-beam scans at 30 Hz, 320×240 raw
images at 10 Hz stamped like every third scan, one cylinder 2 m ahead) and the node, then
records ``--records`` detection messages. Per message it reports

* ``end_to_end_ms``: receipt by this subscriber − the scan's stamp (the world stamps each scan
  with the ROS time at which it publishes it): transport in, synchronisation wait, pipeline,
  transport out;
* ``node_ms``: the node's own figure (``latency_ms`` of the record): scan arrival in the node
  → just before publishing.

``--classifier fake`` uses the tests' fake classifier (measures lcfusion and ROS, not the
network); ``efficientnet_lite0`` runs ``lcfusion ros detect`` with the offline model. The
synchroniser (``lcfusion.core.sync``) decides a scan once an image more than 3·slop newer has
arrived, so the wait dominates: expect about ``3·slop`` rounded up to the image period. Prints
one JSON object (median, p90, p99 in milliseconds) as its last line.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from lcfusion.adapters.ros import INSTALL_HINT, import_rospy, ros_available  # noqa: E402

WORLD = ROOT / "tests" / "adapters" / "ros" / "world.py"
FAKE_NODE = ROOT / "tests" / "adapters" / "ros" / "node_under_test.py"


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


def _percentiles(values: list[float]) -> dict[str, float]:
    array = np.asarray(values, dtype=np.float64)
    return {
        "median": round(float(np.median(array)), 1),
        "p90": round(float(np.percentile(array, 90)), 1),
        "p99": round(float(np.percentile(array, 99)), 1),
    }


def _wait_master(rosgraph: Any, uri: str, master: subprocess.Popen[bytes]) -> None:
    deadline = time.monotonic() + 15.0
    while not rosgraph.is_master_online(uri):
        if master.poll() is not None or time.monotonic() > deadline:
            raise SystemExit(f"rosmaster did not start at {uri}")
        time.sleep(0.05)


def _commands(args: argparse.Namespace) -> tuple[list[str], list[str], str]:
    """The world's and the node's command lines, and the node's name."""
    slop_param = f"_ros:={{slop_s: {args.slop}}}"
    if args.classifier == "fake":
        node = [sys.executable, str(FAKE_NODE), "detect", slop_param]
        name = "lcfusion_under_test"
    else:
        lcfusion = str(Path(sys.executable).with_name("lcfusion"))
        node = [lcfusion, "ros", "detect", "--model", args.classifier, slop_param]
        name = "lcfusion"
    world = [
        sys.executable, str(WORLD), "--object", "2.0", "0.0", "0.15",
        "--scan-rate", str(args.scan_rate), "--image-rate", str(args.image_rate),
    ]  # fmt: skip
    return world, node, name


def _collect(
    args: argparse.Namespace, env: dict[str, str], processes: list[subprocess.Popen[bytes]]
) -> list[tuple[float, dict[str, Any]]]:
    """Start the world and the node; return (receipt ROS time, record) of the timed records."""
    rospy = import_rospy()
    std_msgs = __import__("std_msgs.msg", fromlist=["String"])
    received: list[tuple[float, dict[str, Any]]] = []
    lock = threading.Lock()

    def on_record(msg: Any) -> None:
        now = rospy.get_time()
        with lock:
            received.append((now, json.loads(msg.data)))

    world_cmd, node_cmd, name = _commands(args)
    rospy.Subscriber(f"/{name}/detections", std_msgs.String, on_record, queue_size=100)
    processes.append(subprocess.Popen(world_cmd, env=env, stdin=subprocess.PIPE))
    node = subprocess.Popen(node_cmd, env=env)
    processes.append(node)
    wanted = args.records + args.warmup
    deadline = time.monotonic() + 120.0 + wanted / args.image_rate
    while True:
        with lock:
            if len(received) >= wanted:
                return received[args.warmup : wanted]
        if node.poll() is not None or time.monotonic() > deadline:
            raise SystemExit(f"node stopped or too slow: {len(received)} of {wanted} records")
        time.sleep(0.05)


def _stop_all(processes: list[subprocess.Popen[bytes]]) -> None:
    for process in reversed(processes):
        if process.poll() is None:
            os.kill(process.pid, signal.SIGINT)
            try:
                process.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                os.kill(process.pid, signal.SIGKILL)
                process.wait()


def main() -> int:
    """Run the measurement and print the JSON summary."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", type=int, default=200, help="detection messages to time")
    parser.add_argument("--warmup", type=int, default=10, help="first messages not counted")
    parser.add_argument("--slop", type=float, default=0.05, help="pairing tolerance, seconds")
    parser.add_argument("--classifier", choices=("fake", "efficientnet_lite0"), default="fake")
    parser.add_argument("--scan-rate", type=float, default=30.0)
    parser.add_argument("--image-rate", type=float, default=10.0)
    args = parser.parse_args()
    if not ros_available() or shutil.which("rosmaster") is None:
        raise SystemExit(f"ROS 1 is not installed: {INSTALL_HINT}")
    rospy = import_rospy()
    rosgraph = __import__("rosgraph")
    log_dir = Path(tempfile.mkdtemp(prefix="lcfusion-ros-bench-"))
    port = _free_port()
    uri = f"http://127.0.0.1:{port}"
    os.environ.update(
        {
            "ROS_MASTER_URI": uri,
            "ROS_LOG_DIR": str(log_dir),
            "ROS_HOME": str(log_dir),
            "ROS_IP": "127.0.0.1",
        }
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    master = subprocess.Popen(
        ["rosmaster", "--core", "-p", str(port)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    processes = [master]
    try:
        _wait_master(rosgraph, uri, master)
        rospy.init_node("lcfusion_latency_bench", anonymous=True, disable_signals=True)
        timed = _collect(args, env, processes)
    finally:
        _stop_all(processes)
        rospy.signal_shutdown("benchmark finished")
        shutil.rmtree(log_dir, ignore_errors=True)
    summary = {
        "records": len(timed),
        "classifier": args.classifier,
        "slop_s": args.slop,
        "scan_rate_hz": args.scan_rate,
        "image_rate_hz": args.image_rate,
        "end_to_end_ms": _percentiles([(t - float(r["stamp"])) * 1e3 for t, r in timed]),
        "node_ms": _percentiles([float(r["latency_ms"]) for _, r in timed]),
        "pipeline_ms": _percentiles([float(r["timing_ms"]["total"]) for _, r in timed]),
    }
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
