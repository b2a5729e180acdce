"""PCD reading (ascii and binary) and conversion of a planar cloud to a LaserScan."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lcfusion.adapters.formats.pcd import load_pcd_points, pcd_to_scan
from lcfusion.core.geometry import scan_to_points
from lcfusion.errors import FormatError

ACFR = (
    Path(__file__).resolve().parents[3]
    / ".."
    / "shared"
    / "data"
    / "laser_camera"
    / "acfr_rpg_camera_2d_lidar"
    / "lasers"
)


def _header(n: int, data: str, fields: str = "x y z rgb") -> str:
    k = len(fields.split())
    return (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
        f"FIELDS {fields}\nSIZE {' '.join(['4'] * k)}\nTYPE {' '.join(['F'] * k)}\n"
        f"COUNT {' '.join(['1'] * k)}\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
        f"POINTS {n}\nDATA {data}\n"
    )


def test_ascii_points_drop_zero_returns(tmp_path: Path) -> None:
    path = tmp_path / "a.pcd"
    path.write_text(_header(3, "ascii") + "1 2 0 5e-38\n0 0 0 0\n-1.5 0.25 0 1\n")
    np.testing.assert_array_equal(load_pcd_points(path), [[1, 2, 0], [-1.5, 0.25, 0]])
    assert load_pcd_points(path, keep_invalid=True).shape == (3, 3)


def test_binary_points_match_ascii(tmp_path: Path) -> None:
    values = np.array([[1.0, 2.0, 0.0, 7.0], [3.0, -4.0, 0.5, 8.0]], dtype=np.float32)
    path = tmp_path / "b.pcd"
    path.write_bytes(_header(2, "binary").encode() + values.tobytes())
    np.testing.assert_array_equal(load_pcd_points(path), values[:, :3].astype(np.float64))


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (_header(2, "ascii") + "1 2 0 0\n", "declares 2 points but holds 1"),
        (_header(1, "ascii", fields="x y rgb") + "1 2 0\n", r"lacks field\(s\) \['z'\]"),
        (_header(1, "binary_compressed") + "xx", "not supported"),
        (_header(1, "ascii") + "1 two 0 0\n", "malformed data row"),
        (_header(4, "binary") + "abc", "declares 4 points"),
        ("VERSION 0.7\nFIELDS x y z\n", "ends before its DATA line"),
    ],
)
def test_malformed_pcd_raises_format_error(tmp_path: Path, content: str, match: str) -> None:
    path = tmp_path / "bad.pcd"
    path.write_text(content)
    with pytest.raises(FormatError, match=match):
        load_pcd_points(path)


def test_scan_from_points_reproduces_the_points() -> None:
    bearings = np.deg2rad(np.arange(-30.0, 30.0, 0.5))
    ranges = 2.0 + 0.5 * np.sin(bearings * 3)
    points = np.stack([ranges * np.cos(bearings), ranges * np.sin(bearings), 0 * ranges], axis=1)
    shuffled = points[np.random.default_rng(0).permutation(len(points))]
    scan = pcd_to_scan(np.vstack([shuffled, np.zeros((4, 3))]))
    assert scan.n_beams == len(points)
    np.testing.assert_allclose(scan.angle_increment_rad, np.deg2rad(0.5), rtol=1e-9)
    np.testing.assert_allclose(scan_to_points(scan).xyz_m, points, atol=1e-9)


def test_scan_from_too_few_points_raises() -> None:
    with pytest.raises(FormatError, match="at least 2 valid points"):
        pcd_to_scan(np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]))


@pytest.mark.skipif(not ACFR.is_dir(), reason="ACFR laser-camera data not in ../shared/data")
def test_reads_the_acfr_scans() -> None:
    for path in sorted(ACFR.glob("*.pcd")):
        points = load_pcd_points(path)
        assert 300 < len(points) < 507
        assert np.all(points[:, 2] == 0.0)
        assert float(np.hypot(points[:, 0], points[:, 1]).max()) < 10.0
        scan = pcd_to_scan(points)
        assert abs(np.rad2deg(scan.angle_increment_rad) - 0.71) < 0.01
