"""Localisation scored against labelled positions: the service, its composition, the real bags."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from tests.adapters.test_rosbag_labels import (
    LABELS,
    LEGS,
    SCANS,
    legs_scan,
    write_labelled_bag,
)

from lcfusion.app.bag_eval import run_bag_eval
from lcfusion.app.bootstrap import evaluate_bag
from lcfusion.core.clustering import ClusteringConfig, localise
from lcfusion.core.types import CameraModel, Cluster, Extrinsic, FloatArray, LaserScan
from lcfusion.errors import BagError, EvaluationError

CONFIG = ClusteringConfig(engine="numpy")


@dataclass(frozen=True)
class FakeSample:
    """A sample whose scan is ``None`` when its message cannot be decoded."""

    topic: str
    index: int
    scan: LaserScan | None
    labels: FloatArray | None = None

    def decode(self) -> tuple[LaserScan, FloatArray | None]:
        if self.scan is None:
            raise BagError(f"cannot decode a sensor_msgs/LaserScan message on {self.topic}")
        return self.scan, self.labels


def _samples(*labels: FloatArray | None) -> list[FakeSample]:
    return [FakeSample(SCANS, k, legs_scan(float(k)), lab) for k, lab in enumerate(labels)]


def test_labels_on_both_legs_are_all_recalled_with_no_cluster_left_unlabelled() -> None:
    result = run_bag_eval(_samples(np.array(LEGS), np.array(LEGS)), localise, CONFIG, [SCANS])
    assert (result.recall, result.scans, result.labels) == (1.0, 2, 4)
    assert result.unlabelled_clusters_per_scan == 0.0
    assert result.clusters_per_scan == 2.0
    assert (result.skipped, result.warnings) == (0, ())


def test_with_a_tracker_the_legs_are_covered_once_their_tracks_are_confirmed() -> None:
    from lcfusion.core.tracking import MultiObjectTracker, TrackerConfig

    samples = _samples(*(np.array(LEGS) for _ in range(4)))
    tracker = MultiObjectTracker(TrackerConfig(birth_hits=2))
    result = run_bag_eval(samples, localise, CONFIG, [SCANS], LABELS, tracker=tracker)
    assert result.tracks is not None
    # Two legs in four scans; their tracks are confirmed at the second scan.
    assert (result.tracks.labels, result.tracks.covered) == (8, 6)
    assert (result.tracks.identities, result.tracks.id_switches, result.tracks.tracks) == (2, 0, 2)
    assert result.as_json()["tracks"] == result.tracks.as_json()
    assert "tracks" not in run_bag_eval(samples, localise, CONFIG, [SCANS], LABELS).as_json()


def test_a_label_no_cluster_comes_near_halves_the_recall() -> None:
    labels = np.array([LEGS[0], (4.0, -1.0)])
    result = run_bag_eval(_samples(labels), localise, CONFIG, [SCANS], LABELS)
    assert result.recall == 0.5
    assert result.unlabelled_clusters_per_scan == 1.0


def test_a_bad_message_is_skipped_with_a_warning_and_the_run_goes_on() -> None:
    samples = [*_samples(np.array(LEGS)), FakeSample(SCANS, 1, None), *_samples(np.array(LEGS))]
    result = run_bag_eval(samples, localise, CONFIG, [SCANS], LABELS)
    assert (result.scans, result.skipped, result.recall) == (2, 1, 1.0)
    (warning,) = result.warnings
    assert warning.startswith(f"skipped message 1 of {SCANS}: cannot decode")


def test_without_labels_recall_is_undefined_and_every_cluster_is_unlabelled() -> None:
    result = run_bag_eval(_samples(None, None, None), localise, CONFIG, ["/left", "/right"])
    assert result.recall is None
    assert (result.scans, result.labels, result.unlabelled_clusters_per_scan) == (3, 0, 2.0)
    assert result.scan_topics == ("/left", "/right")


def test_scans_are_clustered_laser_only_with_the_given_settings() -> None:
    seen: list[tuple[Extrinsic | None, CameraModel | None, ClusteringConfig | None]] = []

    def recording(
        scan: LaserScan,
        extrinsic: Extrinsic | None = None,
        camera: CameraModel | None = None,
        config: ClusteringConfig | None = None,
        z_m: float = 0.0,
    ) -> list[Cluster]:
        seen.append((extrinsic, camera, config))
        return localise(scan, extrinsic, camera, config, z_m)

    run_bag_eval(_samples(np.array(LEGS)), recording, CONFIG, [SCANS])
    assert seen == [(None, None, CONFIG)]


@pytest.mark.parametrize("radius", [0.0, math.nan])
def test_a_radius_that_is_not_a_positive_distance_stops_the_run(radius: float) -> None:
    with pytest.raises(EvaluationError, match=f"radius_m .* got {radius}"):
        run_bag_eval(_samples(None), localise, CONFIG, [SCANS], radius_m=radius)


def test_the_json_holds_the_figures_topics_and_settings() -> None:
    result = run_bag_eval(_samples(np.array(LEGS)), localise, CONFIG, [SCANS], LABELS, 0.1)
    document = json.loads(json.dumps(result.as_json()))
    assert document["recall"] == 1.0
    assert document["unlabelled_clusters_per_scan"] == 0.0
    assert document["scans"] == 1
    assert document["clusters_per_scan"] == 2.0
    assert (document["labels"], document["recalled"], document["skipped"]) == (2, 2, 0)
    assert (document["scan_topics"], document["labels_topic"]) == ([SCANS], LABELS)
    assert document["radius_m"] == 0.1
    assert document["clustering"]["engine"] == "numpy"


def test_evaluate_bag_scores_a_labelled_bag_end_to_end(tmp_path: Path) -> None:
    bag = write_labelled_bag(tmp_path / "l.bag", [LEGS, LEGS[:1], ()])
    result = evaluate_bag(bag, LABELS, engine="numpy")
    assert (result.scans, result.labels, result.recall) == (3, 3, 1.0)
    assert result.unlabelled_clusters_per_scan == 1.0  # 0, 1 and 2 legs unlabelled
    assert (result.scan_topics, result.labels_topic) == ((SCANS,), LABELS)
    assert result.clustering.engine == "numpy"


def test_evaluate_bag_reports_a_missing_bag_file(tmp_path: Path) -> None:
    with pytest.raises(BagError, match=r"bag not found: .*absent\.bag"):
        evaluate_bag(tmp_path / "absent.bag", LABELS)


def test_evaluate_bag_reports_an_unknown_topic_with_the_topics_present(tmp_path: Path) -> None:
    bag = write_labelled_bag(tmp_path / "l.bag", [LEGS])
    with pytest.raises(BagError, match=r"'/scan' is not in .*\['/leg_cluster_positions'"):
        evaluate_bag(bag, LABELS, scan_topic="/scan")


def test_evaluate_bag_reports_a_topic_of_the_wrong_message_type(tmp_path: Path) -> None:
    bag = write_labelled_bag(tmp_path / "l.bag", [LEGS])
    with pytest.raises(BagError, match="has type geometry_msgs/PoseArray, expected sensor_msgs"):
        evaluate_bag(bag, None, scan_topic=LABELS)


def test_positive_1_recalls_its_labelled_legs_over_197_scans(leg_tracker: Path) -> None:
    result = evaluate_bag(leg_tracker / "positive_1_extracted.bag", LABELS)
    assert result.recall is not None
    assert 0.0 < result.recall <= 1.0
    assert (result.scans, result.skipped) == (197, 0)


def test_negative_2_sums_its_three_scan_topics_with_no_recall(leg_tracker: Path) -> None:
    result = evaluate_bag(leg_tracker / "negative_2.bag", None)
    assert result.recall is None
    assert (result.scans, result.skipped) == (435 + 434 + 435, 0)
    assert result.scan_topics == ("/left_scan", "/rear_scan", "/right_scan")
