"""PoseArray position labels in bags, paired by order with their scans; the leg_tracker bags."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from lcfusion.adapters.rosbag import (
    POSE_ARRAY_TYPE,
    BagReader,
    BagWriter,
    EvalTopics,
    eval_samples,
    select_eval_topics,
)
from lcfusion.core.types import LaserScan
from lcfusion.errors import BagError, EvaluationError

LABELS = "/leg_cluster_positions"
SCANS = "/training_scan"


#: Where :func:`legs_scan`'s two legs stand (x, y), laser frame, metres (within 1 cm of their
#: points' centroids).
LEGS = ((2.0, 0.05), (1.86, 0.73))


def legs_scan(stamp_s: float, frame_id: str = "laser") -> LaserScan:
    """A 181-beam scan (−90°…+90°, 1°) hitting two legs 2 m away, at bearings 0…3° and
    20…23° (four beams each, about 10 cm wide); every other beam returns nothing (NaN)."""
    ranges = np.full(181, np.nan)
    ranges[[90, 91, 92, 93, 110, 111, 112, 113]] = 2.0
    return LaserScan(stamp_s, frame_id, -math.pi / 2, math.radians(1.0), 0.02, 10.0, ranges)


def write_pose_array(
    writer: BagWriter, positions: Sequence[tuple[float, float]], frame_id: str, log_s: float
) -> None:
    """One ``geometry_msgs/PoseArray`` of ``positions`` (x, y; metres) with stamp 0."""
    types = writer.message_types
    poses = [
        types.new(
            "geometry_msgs/Pose",
            position=types.new("geometry_msgs/Point", x=x, y=y, z=0.0),
            orientation=types.new("geometry_msgs/Quaternion", x=0.0, y=0.0, z=0.0, w=1.0),
        )
        for x, y in positions
    ]
    header = types.new("std_msgs/Header", seq=0, stamp=types.time(0, 0), frame_id=frame_id)
    message = types.new("geometry_msgs/PoseArray", header=header, poses=poses)
    writer.write_message(LABELS, POSE_ARRAY_TYPE, message, log_s)


def write_labelled_bag(
    path: Path,
    labels_per_scan: Sequence[Sequence[tuple[float, float]]],
    n_scans: int | None = None,
    label_frame: str = "/laser",
    scan_frame: str = "laser",
) -> Path:
    """A bag like leg_tracker's: each PoseArray (stamp 0) written just before its scan.

    ``n_scans`` :func:`legs_scan` scans (default one per label message) on ``/training_scan``
    stamped 10, 11, … s; the label messages on ``/leg_cluster_positions``, in ``label_frame``.
    """
    n_scans = len(labels_per_scan) if n_scans is None else n_scans
    with BagWriter(path) as writer:
        for k in range(max(n_scans, len(labels_per_scan))):
            log_s = 100.0 + k
            if k < len(labels_per_scan):
                write_pose_array(writer, labels_per_scan[k], label_frame, log_s)
            if k < n_scans:
                writer.write_scan(legs_scan(10.0 + k, scan_frame), SCANS, log_s + 1e-3)
    return path


def test_labels_pair_with_their_scans_by_order_in_the_scans_frame(tmp_path: Path) -> None:
    labels = [[(1.0, 0.5)], [(2.0, -0.5), (2.5, 0.0)], []]
    bag = write_labelled_bag(tmp_path / "l.bag", labels)
    with BagReader(bag) as reader:
        topics = select_eval_topics(reader, LABELS)
        decoded = [(s.topic, s.index, *s.decode()) for s in eval_samples(reader, topics)]
    assert topics == EvalTopics((SCANS,), LABELS)
    assert [(topic, index, scan.stamp_s) for topic, index, scan, _ in decoded] == [
        (SCANS, 0, 10.0),
        (SCANS, 1, 11.0),
        (SCANS, 2, 12.0),
    ]
    for (*_, positions), expected in zip(decoded, labels, strict=True):
        assert positions is not None
        np.testing.assert_allclose(positions, np.reshape(expected, (-1, 2)))
        assert not positions.flags.writeable


def test_label_and_scan_counts_that_differ_are_refused_naming_both(tmp_path: Path) -> None:
    bag = write_labelled_bag(tmp_path / "m.bag", [[(1.0, 0.0)]] * 3, n_scans=4)
    with (
        BagReader(bag) as reader,
        pytest.raises(BagError, match=f"{LABELS} has 3 messages and {SCANS} has 4"),
    ):
        select_eval_topics(reader, LABELS)


def test_a_label_in_another_frame_than_its_scan_fails_naming_both(tmp_path: Path) -> None:
    bag = write_labelled_bag(tmp_path / "f.bag", [[(1.0, 0.0)]], label_frame="/base_link")
    with BagReader(bag) as reader:
        (sample,) = eval_samples(reader, select_eval_topics(reader, LABELS))
        with pytest.raises(BagError, match=r"frame 'base_link' but its scan .* frame 'laser'"):
            sample.decode()


def test_a_non_finite_label_fails_naming_the_pose(tmp_path: Path) -> None:
    bag = write_labelled_bag(tmp_path / "n.bag", [[(1.0, 0.0), (math.nan, 0.5)]])
    with BagReader(bag) as reader:
        (sample,) = eval_samples(reader, select_eval_topics(reader, LABELS))
        with pytest.raises(
            EvaluationError, match=r"non-finite position at pose 1: \(x, y\) = \(nan"
        ):
            sample.decode()


def test_an_unknown_labels_topic_is_refused_listing_the_topics(tmp_path: Path) -> None:
    bag = write_labelled_bag(tmp_path / "u.bag", [[(1.0, 0.0)]])
    with (
        BagReader(bag) as reader,
        pytest.raises(BagError, match=r"'/legs' is not in .*/training_scan"),
    ):
        select_eval_topics(reader, "/legs")


def test_a_labels_topic_of_another_type_is_refused_naming_both_types(tmp_path: Path) -> None:
    bag = write_labelled_bag(tmp_path / "t.bag", [[(1.0, 0.0)]])
    with (
        BagReader(bag) as reader,
        pytest.raises(BagError, match="sensor_msgs/LaserScan, expected geometry_msgs/PoseArray"),
    ):
        select_eval_topics(reader, SCANS)


def test_labels_with_several_scan_topics_need_the_scan_topic_named(tmp_path: Path) -> None:
    bag = tmp_path / "many.bag"
    with BagWriter(bag) as writer:
        write_pose_array(writer, [(1.0, 0.0)], "laser", 1.0)
        writer.write_scan(legs_scan(1.0), "/front")
        writer.write_scan(legs_scan(1.0), "/rear")
    with BagReader(bag) as reader:
        assert select_eval_topics(reader, LABELS, "/front") == EvalTopics(("/front",), LABELS)
        with pytest.raises(BagError, match=r"2 LaserScan topics \['/front', '/rear'\]"):
            select_eval_topics(reader, LABELS)


def test_without_labels_every_scan_topic_is_read_and_counted_per_topic(tmp_path: Path) -> None:
    bag = tmp_path / "neg.bag"
    with BagWriter(bag) as writer:
        for k in range(3):
            writer.write_scan(legs_scan(1.0 + k, "left"), "/left_scan")
            writer.write_scan(legs_scan(1.5 + k, "right"), "/right_scan")
    with BagReader(bag) as reader:
        topics = select_eval_topics(reader)
        samples = list(eval_samples(reader, topics))
        decoded = [s.decode() for s in samples]
    assert topics == EvalTopics(("/left_scan", "/right_scan"))
    assert [(s.topic, s.index) for s in samples] == [
        (topic, k) for k in range(3) for topic in ("/left_scan", "/right_scan")
    ]
    assert all(labels is None for _, labels in decoded)


def test_a_bag_without_a_scan_topic_is_refused_listing_its_topics(tmp_path: Path) -> None:
    bag = tmp_path / "labels_only.bag"
    with BagWriter(bag) as writer:
        write_pose_array(writer, [(1.0, 0.0)], "laser", 1.0)
    with (
        BagReader(bag) as reader,
        pytest.raises(BagError, match=r"no sensor_msgs/LaserScan topic.*geometry_msgs/PoseArray"),
    ):
        select_eval_topics(reader, LABELS)


def test_positive_1_pairs_its_197_scans_with_one_to_three_legs_each(leg_tracker: Path) -> None:
    with BagReader(leg_tracker / "positive_1_extracted.bag") as reader:
        topics = select_eval_topics(reader, LABELS)
        decoded = [sample.decode() for sample in eval_samples(reader, topics)]
    assert topics == EvalTopics((SCANS,), LABELS)
    assert len(decoded) == 197
    assert {scan.frame_id for scan, _ in decoded} == {"right_laser"}
    counts = {0 if labels is None else labels.shape[0] for _, labels in decoded}
    assert counts == {1, 2, 3}


def test_negative_2_reads_all_three_scan_topics(leg_tracker: Path) -> None:
    with BagReader(leg_tracker / "negative_2.bag") as reader:
        topics = select_eval_topics(reader)
        per_topic: dict[str, int] = {}
        for sample in eval_samples(reader, topics):
            per_topic[sample.topic] = per_topic.get(sample.topic, 0) + 1
    assert per_topic == {"/left_scan": 435, "/rear_scan": 435, "/right_scan": 434}
