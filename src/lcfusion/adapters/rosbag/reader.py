"""Streaming reader of ROS 1 and ROS 2 bags through ``rosbags`` (no ROS installation needed).

:class:`BagReader` opens a ROS 1 ``.bag`` file, a rosbag2 folder (SQLite ``.db3`` or MCAP
storage), that folder's ``metadata.yaml``, or a single ``.mcap``/``.db3`` file with
``rosbags.highlevel.AnyReader``. ROS 2 messages without embedded definitions decode with the
ROS 2 Humble typestore. When a ROS 1 bag's embedded message definitions are too old for
rosbags (2010-era bags such as CCNY's ``demo_indexfixed.bag``), it falls back to
``rosbags.rosbag1.Reader`` with the ROS 1 Noetic typestore. Messages are yielded one at a
time, undecoded until asked, so memory does not grow with the bag. Every failure of
``rosbags`` becomes a :class:`~lcfusion.errors.BagError` naming the path and what was wrong.
Message types keep rosbags' spelling (``sensor_msgs/msg/LaserScan``) for both ROS versions;
:meth:`BagReader.type_name` gives the spelling of the bag's own ROS version for messages.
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
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from lcfusion.errors import BagError

__all__ = [
    "BAG_PATH_HELP",
    "CAMERA_INFO_TYPE",
    "COMPRESSED_IMAGE_TYPE",
    "IMAGE_TYPE",
    "ODOMETRY_TYPE",
    "SCAN_TYPE",
    "TF_TYPES",
    "BagMessage",
    "BagReader",
    "TopicSummary",
    "resolve_bag_path",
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
#: What a bag path may name, for messages and ``--help``.
BAG_PATH_HELP = "a ROS 1 .bag file, a rosbag2 folder, its metadata.yaml, or a .mcap/.db3 file"
_ROS1_MAGIC = b"#ROSBAG V2.0\n"
_ROS2_STORAGE = {".mcap": "ros2-mcap", ".db3": "ros2-sqlite"}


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


def _rosbag2_storage(folder: Path) -> str:
    """``ros2-mcap`` or ``ros2-sqlite``: the storage of a rosbag2 folder, from its files."""
    for suffix, storage in _ROS2_STORAGE.items():
        if any(folder.glob(f"*{suffix}")):
            return storage
    raise BagError(f"rosbag2 folder {folder} holds no .mcap or .db3 storage file")


def resolve_bag_path(path: str | Path) -> tuple[Path, str]:
    """The path rosbags opens for ``path``, and the bag's format.

    The format is ``ros1``, ``ros2-sqlite`` or ``ros2-mcap``. ``metadata.yaml`` stands for
    its folder; a folder must hold a ``metadata.yaml``.

    Raises:
        BagError: nothing at ``path``, or a folder that is not a rosbag2 bag.
    """
    given = Path(path)
    if not given.exists():
        raise BagError(f"bag not found: {given} (expected {BAG_PATH_HELP})")
    if given.is_file() and given.name == "metadata.yaml":
        given = given.parent
    if given.is_dir():
        if not (given / "metadata.yaml").is_file():
            raise BagError(f"{given} is a folder without metadata.yaml, so not a rosbag2 bag")
        return given, _rosbag2_storage(given)
    return given, _ROS2_STORAGE.get(given.suffix.lower(), "ros1")


def _any_reader(path: Path, ros2: bool) -> AnyReader:
    """rosbags' AnyReader for a bag whose ROS version is already known.

    AnyReader guesses the version from the suffix (``.bag``: ROS 1, anything else: ROS 2), so
    it would take a rosbag2 folder named ``run.bag`` for ROS 1: the folder's ``metadata.yaml``
    decides instead. A ROS 1 bag must end in ``.bag`` (AnyReader opens any other name as
    rosbag2 storage).
    """
    if ros2:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        if not reader.is2:
            reader.is2, reader.readers = True, [Rosbag2Reader(path)]
        return reader
    if path.suffix != ".bag":
        raise BagError(f"{path} is a ROS 1 bag without the .bag suffix rosbags needs: rename it")
    return AnyReader([path])


class BagReader:
    """An open ROS 1 or ROS 2 bag. Use as a context manager, or call :meth:`close`.

    Attributes:
        path: what rosbags opened (a ``metadata.yaml`` is replaced by its folder).
        format: ``ros1``, ``ros2-sqlite`` or ``ros2-mcap``.
        fallback: the ROS 1 reader with the Noetic typestore is in use (old definitions).

    Raises :class:`~lcfusion.errors.BagError` when the path is missing, truncated, not a
    ROS 1 (v2.0) bag or rosbag2 storage, or has an index ``rosbags`` cannot read.
    """

    def __init__(self, path: str | Path) -> None:
        """Open the bag at ``path`` and read its index (not its messages)."""
        self.path, self.format = resolve_bag_path(path)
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

    @property
    def ros_version(self) -> int:
        """1 for a ROS 1 bag, 2 for rosbag2."""
        return 1 if self.format == "ros1" else 2

    def type_name(self, msgtype: str) -> str:
        """``msgtype`` as the bag's ROS version spells it (``sensor_msgs/LaserScan`` in ROS 1,
        ``sensor_msgs/msg/LaserScan`` in ROS 2)."""
        return ros1_type_name(msgtype) if self.ros_version == 1 else msgtype

    def _open(self) -> None:
        if self.ros_version == 2:
            reader = _any_reader(self.path, ros2=True)
            reader.open()
            self._any = reader
            return
        with self.path.open("rb") as handle:
            magic = handle.read(13)
        if magic != _ROS1_MAGIC:
            hint = " (ROS 1.2 bags are not supported)" if magic.startswith(b"#ROSRECORD") else ""
            raise BagError(
                f"{self.path} is not a ROS 1 v2.0 bag{hint}: starts with {magic!r} (expected "
                f"{BAG_PATH_HELP})"
            )
        reader = _any_reader(self.path, ros2=False)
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
                f"cannot decode a {self.type_name(msgtype)} message on {topic} "
                f"({len(raw)} bytes): {err or type(err).__name__}"
            ) from err
