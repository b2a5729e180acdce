"""Every laser scan of the shared data (CARMEN logs and ROS bags), loaded once per session."""

from __future__ import annotations

from functools import cache
from pathlib import Path

from lcfusion.core.types import LaserScan

__all__ = ["real_scans"]


@cache
def real_scans(data: Path) -> tuple[tuple[str, LaserScan], ...]:
    """(source file name, scan) of every scan under ``data`` (the shared data folder)."""
    from lcfusion.adapters.formats.carmen import read_carmen_flaser
    from lcfusion.adapters.rosbag import BagReader, scan_from_msg

    scans: list[tuple[str, LaserScan]] = []
    for log in sorted((data / "carmen").glob("*.log.gz")):
        scans += [(log.name, record.scan) for record in read_carmen_flaser(log)]
    # demo.bag is the upstream file with a broken index; demo_indexfixed.bag holds its scans.
    for bag in sorted((data / "bags").rglob("*.bag")):
        if bag.name == "demo.bag":
            continue
        with BagReader(bag) as reader:
            topics = [t.name for t in reader.topics() if t.msgtype == "sensor_msgs/msg/LaserScan"]
            scans += [(bag.name, scan_from_msg(m.decode())) for m in reader.messages(topics)]
    return tuple(scans)
