"""The compiled localiser gives core's clusters, and its DBSCAN scikit-learn's labels."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sklearn.cluster import DBSCAN
from tests.core.scenes import CAMERA, LASER_TO_OPTICAL, wall_segment_scan
from tests.point_sets import GRID_POINTS, REAL_POINTS
from tests.real_scans import real_scans

from lcfusion.adapters.formats.scan_json import save_scan_json
from lcfusion.core.clustering import ClusteringConfig, localise, scan_features
from lcfusion.core.types import CameraModel, Cluster, Extrinsic, LaserScan
from lcfusion.errors import ClusteringError

pytest.importorskip("numba", reason="the compiled localiser needs the [numba] extra")

from lcfusion.adapters.numba_localise import compiled_labels, compiled_localise

THESIS = Extrinsic.thesis()
DISTORTED = CameraModel.from_intrinsics(
    500.0, 500.0, 320.0, 240.0, 640, 480, distortion=(-0.28, 0.07, 0.001, -0.002, 0.0)
)


def _assert_same_clusters(ours: Sequence[Cluster], reference: Sequence[Cluster]) -> None:
    """Every field equal, bit for bit."""
    assert len(ours) == len(reference)
    for a, b in zip(ours, reference, strict=True):
        assert a.label == b.label
        np.testing.assert_array_equal(a.beam_index, b.beam_index)
        np.testing.assert_array_equal(a.points_laser_m, b.points_laser_m)
        np.testing.assert_array_equal(a.points_camera_m, b.points_camera_m)
        np.testing.assert_array_equal(a.centroid_laser_m, b.centroid_laser_m)
        for name in (
            "nearest_m",
            "bearing_min_rad",
            "bearing_max_rad",
            "width_m",
            "pixel_span_u",
            "pixel_v",
            "depth_m",
        ):
            assert getattr(a, name) == getattr(b, name), name
        assert not a.points_laser_m.flags.writeable
        assert not a.beam_index.flags.writeable


def _hall_scan(seed: int = 0, invalid: int = 0) -> LaserScan:
    """361 beams in a 9 m hall with five cylinders (the benchmark's scene) and noise."""
    bearings = -math.pi / 2 + math.radians(0.5) * np.arange(361)
    dx, dy = np.cos(bearings), np.sin(bearings)
    with np.errstate(divide="ignore"):
        ranges = np.where(np.abs(dy) > 1e-12, 4.5 / np.abs(dy), np.inf)
    for cx, cy, radius in ((1.6, 0.0, 0.15), (2.4, -0.9, 0.2), (3.0, 1.3, 0.25), (5.0, 0.8, 0.3)):
        along = dx * cx + dy * cy
        disc = along * along - (cx * cx + cy * cy - radius * radius)
        hit = np.where(disc >= 0.0, along - np.sqrt(np.maximum(disc, 0.0)), np.inf)
        ranges = np.minimum(ranges, np.where(hit > 0.0, hit, np.inf))
    rng = np.random.default_rng(seed)
    ranges = ranges + rng.normal(0.0, 0.01, 361)
    ranges[rng.choice(361, invalid, replace=False)] = np.nan
    return LaserScan(0.0, "laser", -math.pi / 2, math.radians(0.5), 0.02, 8.0, ranges)


@pytest.mark.parametrize(
    ("extrinsic", "camera"),
    [
        (THESIS, CAMERA),
        (THESIS, None),
        (None, None),
        (LASER_TO_OPTICAL, CAMERA),
        (LASER_TO_OPTICAL, DISTORTED),
        (THESIS, DISTORTED),
    ],
    ids=["thesis", "thesis-no-camera", "no-extrinsic", "optical", "optical-distorted", "distorted"],
)
@pytest.mark.parametrize("features", ["thesis", "xy"])
def test_compiled_localise_gives_cores_clusters_for_every_rig(
    extrinsic: Extrinsic | None, camera: CameraModel | None, features: str
) -> None:
    config = ClusteringConfig(features=features)  # type: ignore[arg-type]
    for seed in range(5):
        scan = _hall_scan(seed, invalid=10 * seed)
        _assert_same_clusters(
            compiled_localise(scan, extrinsic, camera, config, z_m=0.3),
            localise(scan, extrinsic, camera, config, z_m=0.3),
        )


@pytest.mark.parametrize("backend", ["sklearn", "breakpoint"])
def test_other_backends_label_in_numpy_and_summarise_compiled(backend: str) -> None:
    config = ClusteringConfig(backend=backend)  # type: ignore[arg-type]
    scan = _hall_scan(3)
    _assert_same_clusters(
        compiled_localise(scan, THESIS, CAMERA, config),
        localise(scan, THESIS, CAMERA, config),
    )


def test_a_scan_with_no_valid_beam_or_only_noise_has_no_clusters() -> None:
    empty = LaserScan(0.0, "laser", -1.0, 0.01, 0.1, 5.0, np.full(201, np.nan))
    assert compiled_localise(empty, THESIS, CAMERA) == []
    sparse = wall_segment_scan([(-0.5, 0.5, 2.0)])
    lonely = ClusteringConfig(eps_m=1e-6, min_samples=3)
    assert compiled_localise(sparse, THESIS, CAMERA, lonely) == []
    assert localise(sparse, THESIS, CAMERA, lonely) == []


def test_reversed_and_unordered_bearings_find_the_same_extremes() -> None:
    forward = _hall_scan(1)
    backward = LaserScan(
        0.0, "laser", math.pi / 2, -math.radians(0.5), 0.02, 8.0, forward.ranges_m[::-1]
    )
    for scan in (forward, backward):
        _assert_same_clusters(
            compiled_localise(scan, THESIS, CAMERA), localise(scan, THESIS, CAMERA)
        )


def test_invalid_parameters_raise_clustering_errors() -> None:
    scan = _hall_scan()
    with pytest.raises(ClusteringError, match="eps must be positive and finite"):
        compiled_localise(scan, THESIS, CAMERA, ClusteringConfig(eps_m=math.inf))
    with pytest.raises(ClusteringError, match=r"\(N, 2\) features"):
        compiled_labels(np.zeros((4, 3)), 0.1, 2)
    with pytest.raises(ClusteringError, match="min_samples"):
        compiled_labels(np.zeros((4, 2)), 0.1, 0)
    with pytest.raises(ClusteringError, match="NaN or inf"):
        compiled_labels(np.array([[0.0, np.nan]]), 0.1, 1)


def _sklearn(features: np.ndarray, eps: float, min_samples: int) -> np.ndarray:
    labels: np.ndarray = DBSCAN(eps=eps, min_samples=min_samples).fit_predict(features)
    return labels


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    features=st.one_of(GRID_POINTS, REAL_POINTS),
    eps=st.sampled_from([0.125, 0.25, 0.5, 0.3, 1.0]),
    min_samples=st.integers(1, 6),
)
def test_compiled_labels_equal_sklearns_on_random_points(
    features: np.ndarray, eps: float, min_samples: int
) -> None:
    # Same labels, not only the same partition: cluster numbers and border points too.
    expected = _sklearn(features, eps, min_samples) if len(features) else np.zeros(0)
    np.testing.assert_array_equal(compiled_labels(features, eps, min_samples), expected)


def test_a_border_point_between_two_clusters_joins_the_first_one() -> None:
    # Cores at 0…0.2 and at 0.6…0.8 (spacing 0.1, eps 0.25); 0.4 is a border point of both.
    features = np.array([[x, 0.0] for x in (0.6, 0.7, 0.8, 0.4, 0.0, 0.1, 0.2)])
    labels = compiled_labels(features, 0.25, 3)
    np.testing.assert_array_equal(labels, _sklearn(features, 0.25, 3))
    assert labels[3] == labels[0]  # cluster 0 is the one whose lowest core index is lowest


@pytest.mark.slow
def test_every_real_scan_localises_as_core_does(shared_data: Path) -> None:
    scans = real_scans(shared_data)
    assert len(scans) > 5000
    for index, (source, scan) in enumerate(scans):
        try:
            _assert_same_clusters(
                compiled_localise(scan, THESIS, CAMERA), localise(scan, THESIS, CAMERA)
            )
        except AssertionError as error:
            raise AssertionError(f"{source} scan {index}: {error}") from error


@pytest.mark.slow
@pytest.mark.parametrize(("eps", "min_samples"), [(0.05, 1), (0.3, 5)])
def test_sampled_real_scans_in_xy_features_label_as_sklearn(
    shared_data: Path, eps: float, min_samples: int
) -> None:
    for index, (source, scan) in enumerate(real_scans(shared_data)[::25]):
        features = scan_features(scan, config=ClusteringConfig(features="xy")).features
        np.testing.assert_array_equal(
            compiled_labels(features, eps, min_samples),
            _sklearn(features, eps, min_samples),
            err_msg=f"{source} scan {index * 25}",
        )


@pytest.mark.parametrize("eps", [0.1, 2e-4])
def test_labels_are_exact_whether_candidates_come_from_buckets_or_a_sort(eps: float) -> None:
    # 300 points over 6 m: eps 0.1 makes ~60 buckets (bucketed); eps 2e-4 would need ~30,000,
    # over 4 per point, so the points are sorted and swept instead. Clumps of points 1e-4
    # apart give both settings clusters.
    rng = np.random.default_rng(7)
    centres = rng.uniform(-3.0, 3.0, (30, 2))
    features = np.repeat(centres, 10, axis=0) + rng.integers(0, 3, (300, 2)) * 1e-4
    expected = _sklearn(features, eps, 3)
    assert expected.max() >= 5  # several clusters, so the test can fail
    np.testing.assert_array_equal(compiled_labels(features, eps, 3), expected)


def _dense_wall(n_beams: int) -> LaserScan:
    """Every beam on one circle 5 m round the laser: every point a neighbour of many."""
    increment = 2 * math.pi / n_beams
    return LaserScan(0.0, "laser", -math.pi, increment, 0.05, 30.0, np.full(n_beams, 5.0))


def test_a_scan_beyond_the_compiled_limit_is_localised_by_numpy_with_the_same_clusters(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from lcfusion.adapters.numba_localise import localiser

    scan = _dense_wall(localiser.COMPILED_MAX_BEAMS + 1)
    expected = localise(scan)

    def compiled_path(*_args: object) -> None:
        raise AssertionError("the compiled kernel ran past its limit")

    monkeypatch.setattr(localiser, "localise_translated", compiled_path)
    _assert_same_clusters(compiled_localise(scan), expected)


@pytest.mark.slow
def test_the_compiled_engine_stays_within_250_mib_on_a_60000_beam_wall(tmp_path: Path) -> None:
    path = save_scan_json(_dense_wall(60_000), tmp_path / "wall.json")
    code = (
        "import re, sys; from pathlib import Path; from lcfusion.app.cli import main;"
        "code = main(sys.argv[1:]);"
        "kib = re.search(r'VmHWM:\\s*(\\d+) kB', Path('/proc/self/status').read_text()).group(1);"
        "print(int(kib) // 1024, code)"
    )
    argv = ["localise", "--scan", str(path), "--engine", "numba", "--json"]
    result = subprocess.run(
        [sys.executable, "-c", code, *argv], capture_output=True, text=True, check=True
    )
    peak_mib, exit_code = (int(v) for v in result.stdout.split()[-2:])
    assert exit_code == 0
    assert peak_mib <= 250  # 588 MiB before the limit; numba's own import is about 190
    clusters = json.loads(result.stdout.splitlines()[0])["clusters"]
    assert [c["n_points"] for c in clusters] == [60_000]


def test_after_warm_up_no_rig_compiles_anything_more() -> None:
    """In a new process: warm_up() leaves nothing for a first scan of any rig to compile."""
    code = """
import json
from numba.core.registry import CPUDispatcher
from lcfusion.adapters.numba_localise import compiled_localise, kernels, warm_up
from lcfusion.core.clustering import ClusteringConfig
from tests.adapters.test_numba_localise import DISTORTED, THESIS, _hall_scan
from tests.core.scenes import CAMERA, LASER_TO_OPTICAL

def signatures():
    return {name: len(f.signatures) for name, f in vars(kernels).items()
            if isinstance(f, CPUDispatcher)}

warm_up()
warm = signatures()
for extrinsic, camera in [(THESIS, CAMERA), (THESIS, None), (None, None),
                          (LASER_TO_OPTICAL, CAMERA), (LASER_TO_OPTICAL, DISTORTED),
                          (THESIS, DISTORTED)]:
    for features in ("thesis", "xy"):
        compiled_localise(_hall_scan(1, invalid=5), extrinsic, camera,
                          ClusteringConfig(features=features), z_m=0.3)
print(json.dumps([warm, signatures()]))
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    warm, after = json.loads(run.stdout.strip().splitlines()[-1])
    assert warm["localise_translated"] >= 1
    assert warm["summarise"] >= 1
    assert warm["dbscan_labels"] >= 1
    assert after == warm
