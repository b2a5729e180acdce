"""CLEAR-MOT and identity counts of a scene through motmetrics."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("motmetrics", reason="the tracking metrics need motmetrics")

from lcfusion.adapters.mot import MotAccumulator

NO = np.nan


def test_a_switch_a_miss_and_the_matched_distances_are_counted() -> None:
    acc = MotAccumulator()
    acc.update(["box", "cup"], [1, 2], np.array([[0.1, NO], [NO, 0.2]]))
    acc.update(["box", "cup"], [1, 3], np.array([[0.1, NO], [NO, 0.0]]))  # cup: 2 -> 3
    acc.update(["box"], [], np.zeros((1, 0)))  # box missed
    counts = acc.counts()
    assert (counts.frames, counts.objects, counts.matches) == (3, 5, 4)
    assert (counts.misses, counts.false_positives, counts.switches) == (1, 0, 1)
    assert counts.mota == pytest.approx(1.0 - 2 / 5)
    assert counts.motp_m == pytest.approx(0.1)
    # Identities: box-1 (2 of 3 frames), cup-2 or cup-3 (1 of 2): IDTP 3, IDFN 2, IDFP 1.
    assert (counts.idtp, counts.idfn, counts.idfp) == (3, 2, 1)
    assert counts.idf1 == pytest.approx(6 / 9)


def test_a_track_on_nothing_is_a_false_positive_and_no_frames_count_nothing() -> None:
    assert MotAccumulator().counts().frames == 0
    acc = MotAccumulator()
    acc.update(["box"], [1, 2], np.array([[0.0, NO]]))
    counts = acc.counts()
    assert (counts.matches, counts.false_positives, counts.mota) == (1, 1, 0.0)
