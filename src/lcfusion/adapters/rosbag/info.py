"""What a bag holds (``lcfusion bag-info``) and which topics lcfusion would use.

Topic auto-detection by type: the LaserScan topic with the most messages; a raw
``sensor_msgs/Image`` topic before a ``CompressedImage`` one (most messages first); the
``CameraInfo`` topic beside the chosen image topic (same namespace) or else the busiest one.
Any choice can be overridden by name; an override naming a missing topic or one of the wrong
type is a :class:`~lcfusion.errors.BagError`.
"""

from __future__ import annotations

import posixpath
from array import array
from dataclasses import dataclass

import numpy as np

from lcfusion.adapters.ros.messages import stamp_of
from lcfusion.adapters.rosbag.reader import (
    CAMERA_INFO_TYPE,
    COMPRESSED_IMAGE_TYPE,
    IMAGE_TYPE,
    ODOMETRY_TYPE,
    SCAN_TYPE,
    TF_TYPES,
    BagReader,
    TopicSummary,
)
from lcfusion.errors import BagError

__all__ = ["TopicSelection", "bag_info", "select_topics"]


@dataclass(frozen=True)
class TopicSelection:
    """The topics lcfusion reads from a bag (``None``: the bag has none of that kind)."""

    scan: str | None
    image: str | None
    camera_info: str | None
    odometry: str | None
    tf: tuple[str, ...]

    def as_dict(self) -> dict[str, str | None]:
        """The ``selected`` block of ``bag-info --json``."""
        return {"scan": self.scan, "image": self.image, "camera_info": self.camera_info}


def _check_override(reader: BagReader, name: str, allowed: tuple[str, ...], what: str) -> str:
    by_name = {t.name: t for t in reader.topics()}
    if name not in by_name:
        raise BagError(f"{what} topic '{name}' is not in {reader.path}; topics: {sorted(by_name)}")
    if by_name[name].msgtype not in allowed:
        raise BagError(
            f"{what} topic '{name}' has type {reader.type_name(by_name[name].msgtype)}, expected "
            f"{' or '.join(reader.type_name(a) for a in allowed)}"
        )
    return name


def _first(topics: list[TopicSummary]) -> str | None:
    return topics[0].name if topics else None


def select_topics(
    reader: BagReader,
    scan_topic: str | None = None,
    image_topic: str | None = None,
    camera_info_topic: str | None = None,
) -> TopicSelection:
    """Pick the topics to read (auto-detected by type unless named)."""
    image_types = (IMAGE_TYPE, COMPRESSED_IMAGE_TYPE)
    scan = (
        _check_override(reader, scan_topic, (SCAN_TYPE,), "scan")
        if scan_topic
        else _first(reader.topics_of_type(SCAN_TYPE))
    )
    if image_topic:
        image: str | None = _check_override(reader, image_topic, image_types, "image")
    else:
        image = _first(reader.topics_of_type(IMAGE_TYPE)) or _first(
            reader.topics_of_type(COMPRESSED_IMAGE_TYPE)
        )
    if camera_info_topic:
        info: str | None = _check_override(
            reader, camera_info_topic, (CAMERA_INFO_TYPE,), "camera_info"
        )
    else:
        candidates = reader.topics_of_type(CAMERA_INFO_TYPE)
        info = _first(candidates)
        if image is not None:
            namespace = posixpath.dirname(image.removesuffix("/compressed"))
            beside = [t for t in candidates if posixpath.dirname(t.name) == namespace]
            info = _first(beside) or info
    tf = tuple(t.name for t in reader.topics_of_type(*TF_TYPES))
    return TopicSelection(scan, image, info, _first(reader.topics_of_type(ODOMETRY_TYPE)), tf)


def bag_info(reader: BagReader, selection: TopicSelection | None = None) -> dict[str, object]:
    """The ``bag-info --json`` record of an open bag (one streaming pass over its messages).

    Per topic, ``rate_hz`` is 1 / the median interval between successive header stamps (the
    sensor's rate, robust to gaps in extracted bags, like ``rosbag info --freq``) and
    ``mean_rate_hz`` is ``(count − 1) / span``. Both use the header stamps when every message
    of the topic has a non-zero one, else the log times (``rate_source`` says which); ``None``
    for a topic with fewer than two distinct times. ``start``/``end`` are log times (seconds
    since the epoch). Holds 16 bytes per message while it runs.
    """
    chosen = selection if selection is not None else select_topics(reader)
    log_times: dict[str, array[float]] = {}
    header_times: dict[str, array[float]] = {}
    undecodable: dict[str, int] = {}
    for message in reader.messages():
        log_times.setdefault(message.topic, array("d")).append(message.log_time_s)
        try:
            decoded = message.decode()
        except BagError:
            undecodable[message.topic] = undecodable.get(message.topic, 0) + 1
            continue
        try:
            stamp = stamp_of(decoded)
        except AttributeError:  # no header (TF, marker arrays): log times only
            continue
        if stamp > 0.0:
            header_times.setdefault(message.topic, array("d")).append(stamp)
    topics = []
    for topic in reader.topics():
        use_header = len(header_times.get(topic.name, ())) == topic.count
        times = (header_times if use_header else log_times).get(topic.name, array("d"))
        rate, mean_rate = _rates(times)
        entry: dict[str, object] = {
            "name": topic.name,
            "type": reader.type_name(topic.msgtype),
            "count": topic.count,
            "rate_hz": rate,
            "mean_rate_hz": mean_rate,
            "rate_source": "header" if use_header else "log",
        }
        if undecodable.get(topic.name):
            entry["undecodable"] = undecodable[topic.name]
        topics.append(entry)
    return {
        "path": str(reader.path),
        "format": reader.format,
        "topics": topics,
        "start": reader.start_s,
        "end": reader.end_s,
        "duration_s": reader.end_s - reader.start_s,
        "message_count": reader.message_count,
        "selected": chosen.as_dict(),
        "reader": "rosbag1.Reader + ROS1 Noetic typestore" if reader.fallback else "AnyReader",
    }


def _rates(times: array[float]) -> tuple[float | None, float | None]:
    """(1 / median interval, (n − 1) / span) of the times, Hz; ``None`` when undefined."""
    ordered = np.sort(np.frombuffer(times, dtype=np.float64))
    if ordered.size < 2 or ordered[-1] <= ordered[0]:
        return None, None
    intervals = np.diff(ordered)
    median = float(np.median(intervals[intervals > 0.0]))
    return 1.0 / median, (ordered.size - 1) / float(ordered[-1] - ordered[0])
