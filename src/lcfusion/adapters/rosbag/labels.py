"""Position labels in bags (``geometry_msgs/PoseArray``) and the scans they label.

Some bags label each scan with the positions of the objects in it: the leg_tracker bags
(``positive_N_extracted.bag``) hold ``/training_scan`` LaserScans and one
``/leg_cluster_positions`` PoseArray per scan, the annotated legs in the laser frame. Their
PoseArray header stamps are 0 and their log times span under a second (the files were written
in one batch), so neither time pairs a label with its scan. Labels are paired with scans **by
order**: the k-th label message of the labels topic with the k-th scan of the scan topic (in
those bags each label is written just before its scan).

Pairing by order is only right when the topics hold the same number of messages: one missing
message would shift every later label onto the wrong scan. :func:`select_eval_topics`
therefore refuses topics whose counts differ (a :class:`~lcfusion.errors.BagError` naming both
topics and counts) rather than pairing the first min(n) and scoring the rest against the
wrong labels. A message that is present but cannot be decoded keeps its place in the order:
only its pair is lost (:meth:`BagScanSample.decode` raises, the caller skips it).

Scans become :class:`~lcfusion.core.types.LaserScan` through the one message layer
(:func:`~lcfusion.adapters.ros.messages.scan_from_msg`); a label's frame must be the scan's
frame, both normalised as that layer does (no leading ``/``).

Frames and units: positions are (x, y) of each pose in the frame of the PoseArray's header
(here the laser frame: X forward, Y left), metres; the poses' z and orientation are not read.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass

from lcfusion.adapters.ros.messages import (
    positions_from_msg,
    scan_from_msg,
)
from lcfusion.adapters.rosbag.reader import (
    SCAN_TYPE,
    BagMessage,
    BagReader,
    TopicSummary,
)
from lcfusion.core.types import FloatArray, LaserScan
from lcfusion.errors import BagError

__all__ = [
    "POSE_ARRAY_TYPE",
    "BagScanSample",
    "EvalTopics",
    "eval_samples",
    "select_eval_topics",
]

POSE_ARRAY_TYPE = "geometry_msgs/msg/PoseArray"


@dataclass(frozen=True, eq=False)
class BagScanSample:
    """One scan message of a bag and, when labelled, the label message paired with it.

    Both stay undecoded until :meth:`decode`, so a bad message costs only its own pair.

    Attributes:
        topic: the scan's topic.
        index: the scan's position on its topic (0 for the first message).
        scan: the ``sensor_msgs/LaserScan`` message.
        label: the ``geometry_msgs/PoseArray`` paired with it by order, or ``None``.
    """

    topic: str
    index: int
    scan: BagMessage
    label: BagMessage | None = None

    def decode(self) -> tuple[LaserScan, FloatArray | None]:
        """The scan (laser frame) and its (M, 2) labelled positions (metres) or ``None``.

        Raises:
            BagError: an undecodable message, a non-finite label, or a label frame other
                than the scan's.
            ScanError: a malformed scan.
        """
        scan = scan_from_msg(self.scan.decode())
        if self.label is None:
            return scan, None
        labels = positions_from_msg(self.label.decode())
        if labels.frame_id != scan.frame_id:
            raise BagError(
                f"label message {self.index} on {self.label.topic} is in frame "
                f"'{labels.frame_id}' but its scan on {self.topic} is in frame '{scan.frame_id}'"
            )
        return scan, labels.positions_m


@dataclass(frozen=True)
class EvalTopics:
    """The topics a localisation evaluation reads.

    Attributes:
        scan_topics: the LaserScan topics evaluated (one when labelled).
        labels_topic: the PoseArray topic labelling them, or ``None`` (no labels).
    """

    scan_topics: tuple[str, ...]
    labels_topic: str | None = None


def _topic(reader: BagReader, name: str, msgtype: str, what: str) -> TopicSummary:
    by_name = {t.name: t for t in reader.topics()}
    if name not in by_name:
        raise BagError(f"{what} topic '{name}' is not in {reader.path}; topics: {sorted(by_name)}")
    found = by_name[name]
    if found.msgtype != msgtype:
        raise BagError(
            f"{what} topic '{name}' of {reader.path} has type {reader.type_name(found.msgtype)}, "
            f"expected {reader.type_name(msgtype)}"
        )
    return found


def select_eval_topics(
    reader: BagReader, labels_topic: str | None = None, scan_topic: str | None = None
) -> EvalTopics:
    """The topics to evaluate, checked against the bag's index.

    With ``labels_topic``: that PoseArray topic and ``scan_topic``, or the bag's only
    LaserScan topic when none is named; their message counts must agree (see the module
    docstring). Without: ``scan_topic``, or every LaserScan topic of the bag (by name).

    Raises:
        BagError: a named topic missing from the bag (the message lists the topics present)
            or of the wrong type; no LaserScan topic; several LaserScan topics and a labels
            topic but no ``scan_topic`` (the message lists them); label and scan counts that
            differ.
    """
    if scan_topic is not None:
        chosen = [_topic(reader, scan_topic, SCAN_TYPE, "scan")]
    else:
        chosen = sorted(reader.topics_of_type(SCAN_TYPE), key=lambda t: t.name)
    if not chosen:
        present = [f"{t.name} ({reader.type_name(t.msgtype)})" for t in reader.topics()]
        raise BagError(f"{reader.path} has no sensor_msgs/LaserScan topic; topics: {present}")
    if labels_topic is None:
        return EvalTopics(tuple(t.name for t in chosen))
    labels = _topic(reader, labels_topic, POSE_ARRAY_TYPE, "labels")
    if len(chosen) > 1:
        raise BagError(
            f"{reader.path} has {len(chosen)} LaserScan topics {[t.name for t in chosen]}: "
            f"name the one that {labels_topic} labels"
        )
    (scan,) = chosen
    if labels.count != scan.count:
        raise BagError(
            f"{reader.path}: labels are paired with scans by order, but {labels.name} has "
            f"{labels.count} messages and {scan.name} has {scan.count}"
        )
    return EvalTopics((scan.name,), labels.name)


def eval_samples(reader: BagReader, topics: EvalTopics) -> Iterator[BagScanSample]:
    """Every scan of ``topics.scan_topics`` in recording order, with its label when labelled.

    Messages are read one at a time and labels paired with scans by order (see the module
    docstring); only messages still waiting for their partner are held (in the leg_tracker
    bags, one label until its scan arrives).

    Raises:
        BagError: the bag is corrupt part-way (after yielding every sample before the damage).
    """
    wanted = [*topics.scan_topics, *([topics.labels_topic] if topics.labels_topic else [])]
    counts = dict.fromkeys(topics.scan_topics, 0)
    waiting_scans: deque[BagMessage] = deque()
    waiting_labels: deque[BagMessage] = deque()
    for message in reader.messages(wanted):
        if topics.labels_topic is None:
            index = counts[message.topic]
            counts[message.topic] = index + 1
            yield BagScanSample(message.topic, index, message)
            continue
        queue = waiting_labels if message.topic == topics.labels_topic else waiting_scans
        queue.append(message)
        while waiting_scans and waiting_labels:
            scan = waiting_scans.popleft()
            index = counts[scan.topic]
            counts[scan.topic] = index + 1
            yield BagScanSample(scan.topic, index, scan, waiting_labels.popleft())
