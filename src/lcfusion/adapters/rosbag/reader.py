"""Streaming reader of ROS 1 bags through ``rosbags`` (no ROS installation needed).

:class:`BagReader` opens a bag with ``rosbags.highlevel.AnyReader`` and, when the bag's
embedded message definitions are too old for it (2010-era bags such as CCNY's
``demo_indexfixed.bag``), falls back to ``rosbags.rosbag1.Reader`` with the ROS 1 Noetic
typestore. Messages are yielded one at a time, undecoded until asked, so memory does not grow
with the bag. Every failure of ``rosbags`` becomes a :class:`~lcfusion.errors.BagError` naming
the file and what was wrong.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import Connection
from rosbags.rosbag1 import Reader, ReaderError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from lcfusion.errors import BagError

__all__ = [
    "CAMERA_INFO_TYPE",
    "COMPRESSED_IMAGE_TYPE",
    "IMAGE_TYPE",
    "ODOMETRY_TYPE",
    "SCAN_TYPE",
    "TF_TYPES",
    "BagMessage",
    "BagReader",
    "TopicSummary",
    "ros1_type_name",
    "ros1_typestore",
]

SCAN_TYPE = "sensor_msgs/msg/LaserScan"
IMAGE_TYPE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE_TYPE = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")

_TF_MSGDEF = "geometry_msgs/TransformStamped[] transforms"


def ros1_typestore() -> Typestore:
    """The ROS 1 Noetic typestore plus ``tf2_msgs/TFMessage`` and ``tf/tfMessage``."""
    store = get_typestore(Stores.ROS1_NOETIC)
    for name in TF_TYPES:
        if name not in store.fielddefs:
            store.register(get_types_from_msg(_TF_MSGDEF, name))
    return store


def ros1_type_name(msgtype: str) -> str:
    """``sensor_msgs/msg/LaserScan`` → ``sensor_msgs/LaserScan`` (the ROS 1 spelling)."""
    return msgtype.replace("/msg/", "/")


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag: its message type (rosbags spelling) and message count."""

    name: str
    msgtype: str
    count: int


@dataclass(frozen=True)
class BagMessage:
    """One message of a bag, decoded on demand.

    Attributes:
        topic: topic name.
        msgtype: message type, rosbags spelling (``sensor_msgs/msg/LaserScan``).
        log_time_s: the time the recorder wrote it, seconds since the epoch.
        raw: the serialised message.
    """

    topic: str
    msgtype: str
    log_time_s: float
    raw: bytes = field(repr=False)
    _reader: BagReader = field(repr=False, compare=False)

    def decode(self) -> Any:
        """The deserialised message; :class:`~lcfusion.errors.BagError` if it is corrupt."""
        return self._reader.deserialize(self.raw, self.msgtype, self.topic)


class BagReader:
    """An open ROS 1 bag. Use as a context manager, or call :meth:`close`.

    Raises :class:`~lcfusion.errors.BagError` when the file is missing, truncated, not a
    ROS 1 (v2.0) bag, or has an index ``rosbags`` cannot read.
    """

    def __init__(self, path: str | Path) -> None:
        """Open the bag at ``path`` and read its index (not its messages)."""
        self.path = Path(path)
        if not self.path.is_file():
            raise BagError(f"bag file not found: {self.path}")
        self._any: AnyReader | None = None
        self._raw: Reader | None = None
        self._store: Typestore | None = None
        self.fallback = False
        try:
            self._open()
        except BagError:
            raise
        except AssertionError as err:
            # rosbags asserts on inconsistent IndexData records (e.g. CCNY's 2010 demo.bag).
            raise BagError(
                f"cannot read bag {self.path}: its chunk index is inconsistent (rosbags "
                "assertion in the index reader); re-index it with `rosbag reindex` and retry"
            ) from err
        except (AnyReaderError, ReaderError, OSError, ValueError, KeyError) as err:
            detail = " ".join(str(a) for a in err.args) or type(err).__name__
            hint = (
                " (the file looks truncated: a recording cut short has no index; "
                "`rosbag reindex` can rebuild it)"
                if "index" in detail.lower()
                else ""
            )
            raise BagError(f"cannot read bag {self.path}: {detail}{hint}") from err

    def _open(self) -> None:
        with self.path.open("rb") as handle:
            magic = handle.read(13)
        if magic != b"#ROSBAG V2.0\n":
            hint = " (ROS 1.2 bags are not supported)" if magic.startswith(b"#ROSRECORD") else ""
            raise BagError(f"{self.path} is not a ROS 1 v2.0 bag{hint}: starts with {magic!r}")
        reader = AnyReader([self.path])
        try:
            reader.open()
        except AnyReaderError as err:
            if "unknown" not in str(err).lower():
                raise
            # Old-style embedded definitions: decode with the Noetic typestore instead.
            raw = Reader(self.path)
            raw.open()
            self._raw, self._store, self.fallback = raw, ros1_typestore(), True
            return
        self._any = reader

    def __enter__(self) -> BagReader:
        """Return the open reader."""
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        """Close the bag."""
        self.close()

    def close(self) -> None:
        """Release the file handles (idempotent)."""
        if self._any is not None:
            self._any.close()
            self._any = None
        if self._raw is not None:
            self._raw.close()
            self._raw = None

    @property
    def _connections(self) -> list[Connection]:
        if self._any is not None:
            return list(self._any.connections)
        if self._raw is not None:
            return list(self._raw.connections)
        raise BagError(f"bag {self.path} is closed")

    @property
    def start_s(self) -> float:
        """Log time of the first message, seconds since the epoch (0 for an empty bag)."""
        reader = self._any or self._raw
        if reader is None or self.message_count == 0:
            return 0.0
        return float(reader.start_time) * 1e-9

    @property
    def end_s(self) -> float:
        """Log time of the last message, seconds since the epoch (0 for an empty bag)."""
        reader = self._any or self._raw
        if reader is None or self.message_count == 0:
            return 0.0
        # rosbags reports end_time as last message + 1 ns.
        return float(reader.end_time - 1) * 1e-9

    @property
    def message_count(self) -> int:
        """Number of messages in the bag."""
        reader = self._any or self._raw
        return 0 if reader is None else int(reader.message_count)

    def topics(self) -> list[TopicSummary]:
        """Every topic with its type and count, sorted by name."""
        counts: dict[tuple[str, str], int] = {}
        for conn in self._connections:
            key = (conn.topic, conn.msgtype)
            counts[key] = counts.get(key, 0) + int(conn.msgcount)
        return [TopicSummary(t, m, n) for (t, m), n in sorted(counts.items())]

    def topics_of_type(self, *msgtypes: str) -> list[TopicSummary]:
        """Topics of any of ``msgtypes``, most messages first (ties by name)."""
        found = [t for t in self.topics() if t.msgtype in msgtypes]
        return sorted(found, key=lambda t: (-t.count, t.name))

    def count(
        self, topics: Sequence[str], start_s: float | None = None, end_s: float | None = None
    ) -> int:
        """How many messages of ``topics`` have log times in ``[start_s, end_s)``.

        Exact without a time window; with one, estimated from each topic's mean rate
        (reading the index entries one by one would cost a pass over the bag).
        """
        total = sum(t.count for t in self.topics() if t.name in set(topics))
        if start_s is None and end_s is None:
            return total
        span = max(self.end_s - self.start_s, 1e-9)
        lo = max(self.start_s, start_s if start_s is not None else -math.inf)
        hi = min(self.end_s, end_s if end_s is not None else math.inf)
        return max(0, round(total * max(0.0, hi - lo) / span))

    def messages(
        self,
        topics: Sequence[str] = (),
        start_s: float | None = None,
        end_s: float | None = None,
    ) -> Iterator[BagMessage]:
        """Messages of ``topics`` (all when empty) with log time in ``[start_s, end_s)``, in
        log-time order, one at a time.

        Raises :class:`~lcfusion.errors.BagError` when the bag's data is corrupt part-way
        (after yielding every message before the damage).
        """
        wanted = set(topics)
        conns = [c for c in self._connections if not wanted or c.topic in wanted]
        if wanted and not conns:
            return
        start = None if start_s is None else round(start_s * 1e9)
        stop = None if end_s is None else round(end_s * 1e9)
        reader = self._any if self._any is not None else self._raw
        if reader is None:
            raise BagError(f"bag {self.path} is closed")
        try:
            for conn, stamp_ns, raw in reader.messages(connections=conns, start=start, stop=stop):
                yield BagMessage(conn.topic, conn.msgtype, stamp_ns * 1e-9, bytes(raw), self)
        except (AnyReaderError, ReaderError, AssertionError, OSError, ValueError) as err:
            raise BagError(
                f"bag {self.path} is corrupt part-way: {err or type(err).__name__}"
            ) from err

    def deserialize(self, raw: bytes, msgtype: str, topic: str = "?") -> Any:
        """Decode one serialised message of ``msgtype``; raises :class:`BagError` if corrupt."""
        try:
            if self._any is not None:
                return self._any.deserialize(raw, msgtype)
            if self._store is None:
                raise BagError(f"bag {self.path} is closed")
            return self._store.deserialize_ros1(raw, msgtype)
        except BagError:
            raise
        except Exception as err:  # rosbags raises assorted errors for short or bad buffers
            raise BagError(
                f"cannot decode a {ros1_type_name(msgtype)} message on {topic} "
                f"({len(raw)} bytes): {err or type(err).__name__}"
            ) from err
