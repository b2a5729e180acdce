"""The multi-object tracker: its filter on hand-computed numbers, association through
crossings and occlusions, births and deaths, ids never reused, and the vote per track."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lcfusion.core.ports import Tracker
from lcfusion.core.tracking import (
    ConstantVelocityFilter,
    Measurement,
    MultiObjectTracker,
    Track,
    TrackerConfig,
    TrackVote,
)
from lcfusion.core.types import FloatArray
from lcfusion.errors import TrackingError


def _run(
    tracker: MultiObjectTracker, frames: list[list[tuple[float, float]]], dt: float = 0.1
) -> list[list[Track]]:
    return [
        tracker.update(k * dt, [Measurement(x, y) for x, y in frame])
        for k, frame in enumerate(frames)
    ]


def _ids_by_position(tracks: list[Track]) -> dict[int, tuple[float, float]]:
    return {t.id: t.position_m for t in tracks if t.id is not None}


def test_the_prediction_moves_the_state_and_grows_the_covariance_as_computed_by_hand() -> None:
    config = TrackerConfig(position_std_m=0.1, initial_speed_std_mps=2.0, accel_std_mps2=3.0)
    kf = ConstantVelocityFilter(1.0, 2.0, config, vx_mps=0.5, vy_mps=-1.0)
    kf.predict(0.5)
    assert kf.position == pytest.approx((1.25, 1.5))
    # P = F P0 Fᵀ + Q with P0 = diag(0.01, 0.01, 4, 4), dt = 0.5, σa² = 9:
    # Pxx = 0.01 + dt²·4 + dt⁴/4·9 = 0.01 + 1 + 0.140625; Pxv = dt·4 + dt³/2·9 = 2 + 0.5625;
    # Pvv = 4 + dt²·9 = 6.25.
    p = kf.covariance
    assert p[0, 0] == pytest.approx(1.150625)
    assert p[0, 2] == pytest.approx(2.5625)
    assert p[2, 2] == pytest.approx(6.25)
    assert p[0, 1] == pytest.approx(0.0)
    np.testing.assert_allclose(p, p.T)


def _matrix_filter(
    config: TrackerConfig, steps: list[tuple[float, float, float]]
) -> tuple[FloatArray, FloatArray]:
    """The textbook 4×4 Kalman filter over (dt, x, y) steps, for comparison."""
    x = np.array([steps[0][1], steps[0][2], 0.0, 0.0])
    p = np.diag([config.position_std_m**2] * 2 + [config.initial_speed_std_mps**2] * 2)
    h = np.hstack([np.eye(2), np.zeros((2, 2))])
    r = config.position_std_m**2 * np.eye(2)
    for dt, zx, zy in steps[1:]:
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        g = np.array([[dt**2 / 2, 0], [0, dt**2 / 2], [dt, 0], [0, dt]])
        x = f @ x
        p = f @ p @ f.T + config.accel_std_mps2**2 * g @ g.T
        k = p @ h.T @ np.linalg.inv(h @ p @ h.T + r)
        x = x + k @ (np.array([zx, zy]) - h @ x)
        p = (np.eye(4) - k @ h) @ p @ (np.eye(4) - k @ h).T + k @ r @ k.T
    return x, p


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0.0, 1.0), st.floats(-10, 10), st.floats(-10, 10)),
        min_size=1,
        max_size=12,
    )
)
def test_the_scalar_filter_is_the_matrix_filter(steps: list[tuple[float, float, float]]) -> None:
    config = TrackerConfig(position_std_m=0.07, initial_speed_std_mps=0.8, accel_std_mps2=1.3)
    kf = ConstantVelocityFilter(steps[0][1], steps[0][2], config)
    for dt, zx, zy in steps[1:]:
        kf.predict(dt)
        kf.update(zx, zy)
    state, covariance = _matrix_filter(config, steps)
    np.testing.assert_allclose(kf.state, state, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(kf.covariance, covariance, rtol=1e-9, atol=1e-12)


def test_an_update_weighs_prediction_and_measurement_by_their_variances() -> None:
    config = TrackerConfig(position_std_m=0.1, initial_speed_std_mps=1.0)
    kf = ConstantVelocityFilter(0.0, 0.0, config)
    kf.update(1.0, 0.0)  # prior variance 0.01 = measurement variance: halfway
    assert kf.position == pytest.approx((0.5, 0.0))
    assert kf.covariance[0, 0] == pytest.approx(0.005)
    assert kf.velocity == pytest.approx((0.0, 0.0))  # no position-velocity correlation yet


def test_a_steadily_moving_object_gets_its_velocity() -> None:
    tracker = MultiObjectTracker(TrackerConfig(birth_hits=2), frame="odom")
    history = _run(tracker, [[(1.0 + 0.05 * k, 2.0)] for k in range(30)])  # 0.5 m/s along x
    (track,) = history[-1]
    assert track.id == 0
    assert track.velocity_mps == pytest.approx((0.5, 0.0), abs=0.01)
    assert track.position_m == pytest.approx((1.0 + 0.05 * 29, 2.0), abs=0.01)
    assert (track.frame, track.age, track.hits, track.misses) == ("odom", 29, 30, 0)


def test_two_objects_crossing_keep_their_ids() -> None:
    tracker = MultiObjectTracker(TrackerConfig(birth_hits=2, gate_m=0.4))
    # Two people walking towards each other on parallel lines 0.2 m apart, crossing at k = 20.
    frames = [[(-2.0 + 0.1 * k, 0.1), (2.0 - 0.1 * k, -0.1)] for k in range(41)]
    history = _run(tracker, frames)
    start, end = _ids_by_position(history[2]), _ids_by_position(history[-1])
    left_walker = min(start, key=lambda i: start[i][0])
    assert end[left_walker][0] == pytest.approx(2.0, abs=0.05)
    assert all(len([t for t in h if t.confirmed]) == 2 for h in history[2:])


def test_an_occluded_object_coasts_and_keeps_its_id() -> None:
    tracker = MultiObjectTracker(TrackerConfig(birth_hits=2, death_misses=5))
    frames: list[list[tuple[float, float]]] = [[(0.1 * k, 0.0)] for k in range(10)]
    frames += [[] for _ in range(4)]  # hidden behind something for 4 frames
    frames += [[(0.1 * k, 0.0)] for k in range(14, 20)]
    history = _run(tracker, frames)
    coasting = history[12][0]
    assert (coasting.id, coasting.misses, coasting.measurement) == (0, 3, None)
    assert coasting.position_m[0] == pytest.approx(1.2, abs=0.05)  # predicted on
    assert [t.id for t in history[-1]] == [0]


def test_births_wait_for_confirmation_and_deaths_follow_the_misses() -> None:
    tracker = MultiObjectTracker(TrackerConfig(birth_hits=3, death_misses=2))
    history = _run(tracker, [[(1.0, 1.0)]] * 3 + [[]] * 3)
    assert [t.id for t in history[0]] == [None]
    assert [t.id for t in history[1]] == [None]
    assert [t.id for t in history[2]] == [0]
    assert [t.id for t in history[4]] == [0]  # two misses survived
    assert history[5] == []  # the third is death


def test_a_tentative_track_dies_at_its_first_miss() -> None:
    tracker = MultiObjectTracker(TrackerConfig(birth_hits=3))
    history = _run(tracker, [[(1.0, 1.0)], [(1.0, 1.0)], [], [(1.0, 1.0)]])
    assert history[2] == []
    assert [(t.id, t.age) for t in history[3]] == [(None, 0)]  # born again


def test_a_measurement_outside_the_gate_starts_a_new_track() -> None:
    tracker = MultiObjectTracker(TrackerConfig(birth_hits=1, gate_m=0.3))
    history = _run(tracker, [[(0.0, 0.0)], [(0.5, 0.0)]])
    assert [(t.id, t.misses, t.measurement) for t in history[1]] == [(0, 1, None), (1, 0, 0)]
    assert history[1][1].position_m == (0.5, 0.0)


def test_stamps_must_not_go_backwards() -> None:
    tracker = MultiObjectTracker()
    tracker.update(1.0, [])
    tracker.update(1.0, [])  # the same stamp is a frame of dt = 0
    with pytest.raises(TrackingError, match="earlier than the previous frame"):
        tracker.update(0.5, [])
    with pytest.raises(TrackingError, match="must be finite"):
        tracker.update(float("nan"), [])


def test_the_tracker_is_a_tracker_port() -> None:
    assert isinstance(MultiObjectTracker(), Tracker)


def test_the_vote_holds_its_label_through_flicker_and_changes_on_a_sustained_lead() -> None:
    vote = TrackVote(forgetting=0.9, hysteresis=1.5)
    vote.add({"carton": 0.6, "crate": 0.3})
    for _ in range(3):
        vote.add({"crate": 0.6, "carton": 0.3})  # one flickering frame after another
        assert vote.label == "carton"
        vote.add({"carton": 0.6, "crate": 0.3})
    for _ in range(12):
        vote.add({"crate": 0.7, "carton": 0.1})
    assert vote.label == "crate"
    assert 0.5 < vote.confidence < 1.0


def test_a_track_carries_the_vote_of_its_observations() -> None:
    tracker = MultiObjectTracker(TrackerConfig(birth_hits=1, hysteresis=1.5))
    labels = ["carton", "crate", "carton", "carton", "crate", "carton"]
    for k, label in enumerate(labels):
        other = "crate" if label == "carton" else "carton"
        (track,) = tracker.update(0.1 * k, [Measurement(1.0, 1.0, {label: 0.6, other: 0.3})])
        assert track.label == "carton"
    (unscored,) = tracker.update(0.7, [Measurement(1.0, 1.0)])
    assert unscored.label == "carton"


_points = st.lists(
    st.tuples(st.floats(-5, 5, allow_nan=False), st.floats(-5, 5, allow_nan=False)),
    max_size=6,
)


@settings(max_examples=150, deadline=None)
@given(st.lists(_points, min_size=1, max_size=25), st.integers(1, 3), st.integers(0, 3))
def test_ids_are_never_reused_and_matches_are_one_to_one(
    frames: list[list[tuple[float, float]]], birth_hits: int, death_misses: int
) -> None:
    tracker = MultiObjectTracker(TrackerConfig(birth_hits=birth_hits, death_misses=death_misses))
    dead: set[int] = set()
    alive: set[int] = set()
    for tracks in _run(tracker, frames):
        ids = {t.id for t in tracks if t.id is not None}
        assert not ids & dead
        dead |= alive - ids
        alive = ids
        matched = [t.measurement for t in tracks if t.measurement is not None]
        assert len(matched) == len(set(matched))
        assert len([t for t in tracks if t.id is not None]) == len(ids)
    assert alive | dead == set(range(len(alive | dead)))  # ids handed out 0, 1, 2, …
