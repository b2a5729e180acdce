"""CARMEN FLASER logs: parsing, and the core clustering on real SICK scans."""

from __future__ import annotations

import gzip
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lcfusion.adapters.formats.carmen import CarmenScan, read_carmen_flaser
from lcfusion.core.clustering import ClusteringConfig, localise
from lcfusion.core.geometry import scan_to_points
from lcfusion.errors import FormatError


def _to_map(record: CarmenScan, xy: np.ndarray, mirror: bool = False) -> np.ndarray:
    if mirror:
        xy = xy * np.array([1.0, -1.0])
    c, s = math.cos(record.pose.theta_rad), math.sin(record.pose.theta_rad)
    rotation = np.array([[c, -s], [s, c]])
    return xy @ rotation.T + np.array([record.pose.x_m, record.pose.y_m])


def _fraction_on_known_structure(records: list[CarmenScan], mirror: bool) -> float:
    config = ClusteringConfig(features="xy", eps_m=0.3, min_samples=3)
    medians = []
    for previous, current in itertools.pairwise(records):
        step = math.hypot(
            current.pose.x_m - previous.pose.x_m, current.pose.y_m - previous.pose.y_m
        )
        if step > 1.0:
            continue
        known = _to_map(previous, scan_to_points(previous.scan).xyz_m[:, :2], mirror)
        reference = cKDTree(known)
        for cluster in localise(current.scan, None, None, config):
            if cluster.n_points < 10 or cluster.nearest_m > 15.0:
                continue
            distances, _ = reference.query(_to_map(current, cluster.points_laser_m[:, :2], mirror))
            medians.append(float(np.median(distances)))
    assert len(medians) > 500
    return float(np.mean(np.array(medians) < 0.15))


@pytest.fixture(scope="module")
def csail(shared_data: Path) -> list[CarmenScan]:
    return list(read_carmen_flaser(shared_data / "carmen" / "csail-corrected.log.gz"))


def test_csail_log_has_406_lms200_scans(csail: list[CarmenScan]) -> None:
    assert len(csail) == 406
    scan = csail[0].scan
    assert scan.n_beams == 361
    assert scan.angle_increment_rad == pytest.approx(math.radians(0.5))
    assert scan.angle_max_rad == pytest.approx(math.pi / 2)


def test_max_range_readings_are_dropped(csail: list[CarmenScan]) -> None:
    for record in csail[:50]:
        points = scan_to_points(record.scan)
        assert points.ranges_m.max() < 50.0
        assert len(points) == int(np.sum(record.scan.ranges_m < 50.0))


def test_clusters_of_consecutive_scans_land_on_the_same_map_structure(
    csail: list[CarmenScan],
) -> None:
    """Real property: the world is static, so with the corrected poses most clusters seen in
    one scan lie on structure (walls, objects) seen in the previous one (the robot moves up
    to 1 m between these sparse scans, so some structure is new). A mirrored Y axis, the
    classic bearing-sign mistake, breaks it: the same check then fails for most clusters."""
    assert _fraction_on_known_structure(csail, mirror=False) > 0.65
    assert _fraction_on_known_structure(csail, mirror=True) < 0.25


def test_cluster_count_is_stable_across_consecutive_scans(csail: list[CarmenScan]) -> None:
    config = ClusteringConfig(features="thesis", eps_m=0.3, min_samples=3)
    counts = np.array([len(localise(r.scan, None, None, config)) for r in csail])
    assert counts.min() >= 1
    jumps = np.abs(np.diff(counts))
    assert np.median(jumps) <= 2
    assert np.percentile(jumps, 90) <= 6


def test_malformed_line_names_the_file_and_line(tmp_path: Path) -> None:
    log = tmp_path / "bad.log.gz"
    with gzip.open(log, "wt") as handle:
        handle.write("# header\nFLASER 3 1.0 2.0\n")
    with pytest.raises(FormatError, match=r"bad\.log\.gz:2: malformed FLASER line"):
        list(read_carmen_flaser(log))


def test_missing_log_raises(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="CARMEN log not found"):
        list(read_carmen_flaser(tmp_path / "none.log"))
