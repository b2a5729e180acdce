"""Scan/image pairing: hand-checked cases and invariants of the batch and streaming forms."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lcfusion.core.sync import (
    DropReason,
    StreamSynchronizer,
    SyncConfig,
    pair_by_stamp,
)
from lcfusion.errors import SyncError


def test_pairs_each_scan_with_nearest_image_within_slop() -> None:
    result = pair_by_stamp([0.0, 0.1, 0.2], [0.01, 0.13, 0.31])
    assert result.pairs == [(0, 0), (1, 1)]
    assert result.report.pairs == 2
    assert result.report.scans_dropped[DropReason.NO_MATCH] == 1
    assert result.report.images_dropped[DropReason.NO_MATCH] == 1
    assert result.report.max_abs_dt_s == pytest.approx(0.03)


def test_image_used_at_most_once_and_goes_to_the_nearer_following_scan() -> None:
    # 40 Hz laser, one image at 0.024: it belongs to the scan at 0.025, not the one at 0.0.
    result = pair_by_stamp([0.0, 0.025], [0.024])
    assert result.pairs == [(1, 0)]
    assert result.report.scans_dropped[DropReason.NO_MATCH] == 1


def test_equidistant_image_goes_to_the_earlier_scan() -> None:
    assert pair_by_stamp([0.0, 0.04], [0.02]).pairs == [(0, 0)]


def test_offset_moves_image_stamps_onto_the_scan_clock() -> None:
    assert pair_by_stamp([1.0], [1.2]).pairs == []
    result = pair_by_stamp([1.0], [1.2], SyncConfig(offset_s=-0.2))
    assert result.pairs == [(0, 0)]
    assert result.report.max_abs_dt_s == pytest.approx(0.0, abs=1e-12)


def test_batch_accepts_out_of_order_inputs() -> None:
    result = pair_by_stamp([0.2, 0.0, 0.1], [0.1, 0.2, 0.0])
    assert sorted(result.pairs) == [(0, 1), (1, 2), (2, 0)]


def test_duplicate_stamps_are_dropped_and_counted() -> None:
    result = pair_by_stamp([0.0, 0.0, 0.1], [0.0, 0.0, 0.1])
    assert result.pairs == [(0, 0), (2, 2)]
    assert result.report.scans_dropped[DropReason.DUPLICATE] == 1
    assert result.report.images_dropped[DropReason.DUPLICATE] == 1


def test_non_finite_stamps_are_dropped() -> None:
    result = pair_by_stamp([float("nan"), 0.0], [float("inf"), 0.0])
    assert result.pairs == [(1, 1)]
    assert result.report.scans_dropped[DropReason.NOT_FINITE] == 1
    assert result.report.images_dropped[DropReason.NOT_FINITE] == 1


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"slop_s": 0.0}, "slop_s must be a positive"),
        ({"slop_s": float("nan")}, "slop_s"),
        ({"offset_s": float("inf")}, "offset_s must be finite"),
        ({"max_delay_s": -1.0}, "max_delay_s"),
        ({"max_pending": 1}, "max_pending must be >= 2, got 1"),
    ],
)
def test_invalid_config_raises_sync_error(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(SyncError, match=match):
        SyncConfig(**kwargs)  # type: ignore[arg-type]


def test_stream_emits_a_pair_once_later_messages_settle_it() -> None:
    sync: StreamSynchronizer[str, str] = StreamSynchronizer(SyncConfig(slop_s=0.05))
    assert sync.push_scan(0.0, "s0") == []
    assert sync.push_image(0.01, "i0") == []
    assert sync.push_scan(0.11, "s1") == []  # scan watermark 0.11 > 0 + 2·slop
    pairs = sync.push_image(0.2, "i1")  # image watermark 0.2 > 0 + 3·slop
    assert [(p.scan, p.image) for p in pairs] == [("s0", "i0")]
    assert pairs[0].dt_s == pytest.approx(0.01)
    assert pairs[0].image_stamp_s == pytest.approx(0.01)
    tail = sync.flush()
    assert [(p.scan, p.image) for p in tail] == []
    report = sync.report
    assert report.scans_dropped[DropReason.NO_MATCH] == 1
    assert report.images_dropped[DropReason.NO_MATCH] == 1
    assert report.scans_pending == report.images_pending == 0


def test_stream_drops_messages_later_than_max_delay() -> None:
    sync: StreamSynchronizer[int, int] = StreamSynchronizer(SyncConfig(max_delay_s=0.1))
    sync.push_scan(1.0, 0)
    sync.push_scan(0.95, 1)  # within the delay: kept
    sync.push_scan(0.5, 2)  # too old
    assert sync.report.scans_dropped[DropReason.LATE] == 1
    assert sync.report.scans_pending == 2


def test_stream_memory_is_bounded_when_the_camera_stops() -> None:
    sync: StreamSynchronizer[int, int] = StreamSynchronizer(SyncConfig(max_pending=8))
    for i in range(1000):
        sync.push_scan(i * 0.1, i)
    report = sync.report
    assert report.scans_pending == 8
    assert report.scans_dropped[DropReason.OVERFLOW] == 992


def test_stream_memory_is_bounded_when_the_laser_stops() -> None:
    sync: StreamSynchronizer[int, int] = StreamSynchronizer(SyncConfig(max_pending=8))
    for i in range(1000):
        sync.push_image(i * 0.033, i)
    assert sync.report.images_pending == 8


stamps = st.lists(
    st.floats(min_value=0.0, max_value=5.0, allow_nan=False).map(lambda t: round(t, 3)),
    max_size=40,
)


@settings(max_examples=200, deadline=None)
@given(scans=stamps, images=stamps, slop=st.sampled_from([0.01, 0.05, 0.2]))
def test_pairs_respect_slop_and_use_each_message_once(
    scans: list[float], images: list[float], slop: float
) -> None:
    result = pair_by_stamp(scans, images, SyncConfig(slop_s=slop))
    used_scans = [s for s, _ in result.pairs]
    used_images = [i for _, i in result.pairs]
    assert len(set(used_scans)) == len(used_scans)
    assert len(set(used_images)) == len(used_images)
    for s, i in result.pairs:
        assert abs(scans[s] - images[i]) <= slop + 1e-12
    r = result.report
    assert r.scans_seen == len(scans) == r.pairs + sum(r.scans_dropped.values())
    assert r.images_seen == len(images) == r.pairs + sum(r.images_dropped.values())


@settings(max_examples=200, deadline=None)
@given(scans=stamps, images=stamps)
def test_a_scan_is_dropped_only_if_no_free_image_was_near(
    scans: list[float], images: list[float]
) -> None:
    # Maximality up to the one-scan look-ahead: an unpaired scan has no unused image in reach.
    result = pair_by_stamp(scans, images)
    used_scans = {s for s, _ in result.pairs}
    used_images = {i for _, i in result.pairs}
    first_scan = {}
    for k, t in enumerate(scans):
        first_scan.setdefault(t, k)
    first_image = {}
    for k, t in enumerate(images):
        first_image.setdefault(t, k)
    free = [t for t, k in first_image.items() if k not in used_images]
    for t, k in first_scan.items():
        if k not in used_scans:
            for ti in free:
                if abs(ti - t) <= 0.05:
                    # The only excuse: that image was reserved for the following scan.
                    later = [u for u in first_scan if t < u <= t + 0.1]
                    assert later, (t, ti)


@settings(max_examples=150, deadline=None)
@given(
    scans=stamps,
    images=stamps,
    offset=st.sampled_from([0.0, -0.02, 0.03]),
    seed=st.integers(0, 10_000),
)
def test_streaming_with_bounded_disorder_equals_batch(
    scans: list[float], images: list[float], offset: float, seed: int
) -> None:
    scans = sorted(set(scans))
    images = sorted(set(images))
    config = SyncConfig(slop_s=0.05, offset_s=offset, max_delay_s=0.3, max_pending=1000)
    expected = pair_by_stamp(scans, images, config).pairs
    # Arrival order: by stamp plus a random delay below max_delay_s.
    rng = random.Random(seed)
    events = [(t + rng.uniform(0, 0.29), 0, k) for k, t in enumerate(scans)]
    events += [(t + offset + rng.uniform(0, 0.29), 1, k) for k, t in enumerate(images)]
    events.sort()
    sync: StreamSynchronizer[int, int] = StreamSynchronizer(config)
    got = []
    for _, kind, k in events:
        if kind == 0:
            got += sync.push_scan(scans[k], k)
        else:
            got += sync.push_image(images[k], k)
    got += sync.flush()
    assert sync.report.scans_dropped[DropReason.LATE] == 0
    assert [(p.scan, p.image) for p in got] == expected
