"""``bench/thesis_baseline.py``: the fair baseline picks lcfusion's closest cluster, projecting
only that cluster."""

from __future__ import annotations

import importlib
import math
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from tests.real_scans import real_scans

from lcfusion.core.clustering import DEFAULT_CLUSTERING, localise, select_clusters
from lcfusion.core.types import CameraModel, Extrinsic, LaserScan

BENCH = Path(__file__).resolve().parents[2] / "bench"
CAMERA = CameraModel.from_intrinsics(525.0, 525.0, 319.5, 239.5, 640, 480)
EXTRINSIC = Extrinsic.thesis()


@pytest.fixture(scope="module")
def bench_modules() -> Iterator[tuple[ModuleType, ModuleType]]:
    """``thesis_baseline`` and ``run`` imported from bench/ (no package: on sys.path)."""
    sys.path.insert(0, str(BENCH))
    try:
        yield importlib.import_module("thesis_baseline"), importlib.import_module("run")
    finally:
        sys.path.remove(str(BENCH))


def _scan(objects: list[tuple[float, float]]) -> LaserScan:
    """A 361-beam, 180° scan, empty but for flat patches at (bearing °, range m), 5° wide."""
    bearings = np.degrees(-math.pi / 2 + math.radians(0.5) * np.arange(361))
    ranges = np.full(361, np.inf)
    for bearing, distance in objects:
        ranges[np.abs(bearings - bearing) <= 2.5] = distance
    return LaserScan(0.0, "laser", -math.pi / 2, math.radians(0.5), 0.02, 8.0, ranges)


def test_closest_cluster_is_lcfusions_and_only_it_is_projected(
    bench_modules: tuple[ModuleType, ModuleType], monkeypatch: pytest.MonkeyPatch
) -> None:
    baseline, run = bench_modules
    scan = run.lms200_scan()
    projected: list[int] = []
    original = baseline.cv2.projectPoints

    def counting(points: np.ndarray, *args: object) -> object:
        projected.append(len(points))
        return original(points, *args)

    monkeypatch.setattr(baseline.cv2, "projectPoints", counting)
    found, closest = baseline.baseline_localise(scan, EXTRINSIC, CAMERA, DEFAULT_CLUSTERING)
    clusters = localise(scan, EXTRINSIC, CAMERA, DEFAULT_CLUSTERING)
    assert len(clusters) > 1
    assert run.same_as_baseline(found, closest, clusters)
    assert projected == [closest.n_points]
    every = baseline.every_cluster_localise(scan, EXTRINSIC, CAMERA, DEFAULT_CLUSTERING)
    assert run.same_clusters(every, clusters)


def test_a_nearer_cluster_out_of_view_is_passed_over(
    bench_modules: tuple[ModuleType, ModuleType],
) -> None:
    baseline, run = bench_modules
    scan = _scan([(-80.0, 1.0), (5.0, 3.0)])  # the camera sees about ±31°
    found, closest = baseline.baseline_localise(scan, EXTRINSIC, CAMERA, DEFAULT_CLUSTERING)
    clusters = localise(scan, EXTRINSIC, CAMERA, DEFAULT_CLUSTERING)
    assert closest is not None
    assert closest.label == 1
    assert closest.nearest_m == pytest.approx(3.0)
    assert select_clusters(clusters)[0].label == 1
    assert run.same_as_baseline(found, closest, clusters)


def test_nothing_in_view_gives_no_closest_cluster(
    bench_modules: tuple[ModuleType, ModuleType],
) -> None:
    baseline, _ = bench_modules
    _, closest = baseline.baseline_localise(
        _scan([(-80.0, 1.0), (70.0, 2.0)]), EXTRINSIC, CAMERA, DEFAULT_CLUSTERING
    )
    assert closest is None


@pytest.mark.slow
def test_real_scans_match_lcfusions_clusters_and_closest(
    bench_modules: tuple[ModuleType, ModuleType], shared_data: Path
) -> None:
    baseline, run = bench_modules
    for name, scan in real_scans(shared_data)[::25]:
        found, closest = baseline.baseline_localise(scan, EXTRINSIC, CAMERA, DEFAULT_CLUSTERING)
        clusters = localise(scan, EXTRINSIC, CAMERA, DEFAULT_CLUSTERING)
        assert run.same_as_baseline(found, closest, clusters), name
