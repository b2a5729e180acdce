"""Scan JSON (ROS LaserScan field names) and the scan-file dispatcher."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from lcfusion.adapters.formats.scan_file import load_scan
from lcfusion.adapters.formats.scan_json import (
    load_scan_json,
    parse_scan_json,
    save_scan_json,
    scan_to_json_dict,
)
from lcfusion.core.types import LaserScan
from lcfusion.errors import FormatError

INC = math.radians(0.5)


def scan_dict(**changes: object) -> dict[str, object]:
    data: dict[str, object] = {
        "header": {"stamp": 12.5, "frame_id": "base_laser"},
        "angle_min": -INC,
        "angle_max": INC,
        "angle_increment": INC,
        "range_min": 0.02,
        "range_max": 30.0,
        "ranges": [1.0, None, 2.5],
    }
    data.update(changes)
    return data


def write(tmp_path: Path, data: object, name: str = "scan.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def test_scan_json_fields_become_a_laser_scan(tmp_path: Path) -> None:
    scan = load_scan_json(write(tmp_path, scan_dict(intensities=[5.0, 0.0, 7.0])))
    assert (scan.stamp_s, scan.frame_id) == (12.5, "base_laser")
    assert scan.angle_min_rad == -INC
    assert scan.angle_increment_rad == INC
    assert (scan.range_min_m, scan.range_max_m) == (0.02, 30.0)
    assert scan.ranges_m[0] == 1.0
    assert math.isnan(scan.ranges_m[1])
    assert scan.intensities is not None
    assert scan.intensities.tolist() == [5.0, 0.0, 7.0]


def test_header_is_optional() -> None:
    data = scan_dict()
    del data["header"]
    scan = parse_scan_json(data)
    assert (scan.stamp_s, scan.frame_id) == (0.0, "laser")


@pytest.mark.parametrize(
    ("stamp", "seconds"),
    [
        ({"secs": 3, "nsecs": 500_000_000}, 3.5),
        ({"sec": 4, "nanosec": 250_000_000}, 4.25),
        (7, 7.0),
    ],
)
def test_ros1_and_ros2_stamps_are_read_as_seconds(stamp: object, seconds: float) -> None:
    scan = parse_scan_json(scan_dict(header={"stamp": stamp}))
    assert scan.stamp_s == pytest.approx(seconds)


def test_save_then_load_gives_the_same_scan(tmp_path: Path) -> None:
    original = LaserScan(
        1.25,
        "laser",
        -1.0,
        0.01,
        0.05,
        10.0,
        np.array([1.0, np.nan, np.inf, 3.0]),
        intensities=np.array([1.0, 2.0, 3.0, 4.0]),
    )
    loaded = load_scan_json(save_scan_json(original, tmp_path / "out" / "scan.json"))
    assert loaded.angle_min_rad == original.angle_min_rad
    assert loaded.angle_increment_rad == original.angle_increment_rad
    assert loaded.ranges_m[[0, 3]].tolist() == [1.0, 3.0]
    assert np.isnan(loaded.ranges_m[[1, 2]]).all()  # JSON has no inf: written as null
    assert loaded.intensities is not None
    assert loaded.intensities.tolist() == [1.0, 2.0, 3.0, 4.0]
    assert scan_to_json_dict(original)["angle_max"] == pytest.approx(-1.0 + 3 * 0.01)


def test_angle_max_one_increment_past_the_last_beam_is_accepted() -> None:
    scan = parse_scan_json(scan_dict(angle_max=2 * INC))
    assert scan.n_beams == 3


def test_angle_max_disagreeing_with_the_count_is_a_format_error() -> None:
    with pytest.raises(FormatError, match=r"'angle_max'.*3 ranges.*implies 5 beams"):
        parse_scan_json(scan_dict(angle_max=3 * INC))


@pytest.mark.parametrize("missing", ["angle_min", "angle_increment", "range_max", "ranges"])
def test_missing_field_is_a_format_error_naming_it(missing: str) -> None:
    data = scan_dict()
    del data[missing]
    with pytest.raises(FormatError, match=f"field '{missing}': Field required"):
        parse_scan_json(data)


def test_non_numeric_range_is_a_format_error_naming_its_index() -> None:
    with pytest.raises(FormatError, match=r"field 'ranges\.1"):
        parse_scan_json(scan_dict(ranges=[1.0, "far", 2.0]))


def test_zero_increment_is_a_format_error() -> None:
    with pytest.raises(FormatError, match="'angle_increment' must be non-zero"):
        parse_scan_json(scan_dict(angle_increment=0.0))


def test_empty_ranges_is_a_format_error() -> None:
    with pytest.raises(FormatError, match="'ranges' is empty"):
        parse_scan_json(scan_dict(ranges=[]))


def test_intensities_of_another_length_are_a_format_error() -> None:
    with pytest.raises(FormatError, match="'intensities' has 2 values but 'ranges' has 3"):
        parse_scan_json(scan_dict(intensities=[1.0, 2.0]))


def test_impossible_range_limits_are_a_format_error(tmp_path: Path) -> None:
    path = write(tmp_path, scan_dict(range_min=5.0, range_max=1.0))
    with pytest.raises(FormatError, match=r"scan\.json.*range_min_m=5\.0, range_max_m=1\.0"):
        load_scan_json(path)


def test_stamp_mapping_without_seconds_is_a_format_error() -> None:
    with pytest.raises(FormatError, match="field 'header'"):
        parse_scan_json(scan_dict(header={"stamp": {"nsecs": 5}}))


def test_not_json_is_a_format_error(tmp_path: Path) -> None:
    path = tmp_path / "scan.json"
    path.write_text("{ranges: [1, 2", encoding="utf-8")
    with pytest.raises(FormatError, match="not valid JSON"):
        load_scan_json(path)


def test_json_array_is_a_format_error(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="must be a JSON object"):
        load_scan_json(write(tmp_path, [1.0, 2.0]))


def test_missing_scan_file_is_a_format_error(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="cannot read scan file"):
        load_scan(tmp_path / "absent.json")


def test_load_scan_reads_json_by_suffix(tmp_path: Path) -> None:
    assert load_scan(write(tmp_path, scan_dict(), "scan.JSON")).n_beams == 3


def test_load_scan_reads_a_planar_pcd_and_drops_zero_points(tmp_path: Path) -> None:
    bearings = np.radians([-10.0, -5.0, 0.0, 5.0, 10.0])
    ranges = [2.0, 2.1, 0.0, 2.3, 2.4]  # the 0 is an invalid return, written as (0, 0, 0)
    rows = [f"{r * math.cos(b)} {r * math.sin(b)} 0" for r, b in zip(ranges, bearings, strict=True)]
    header = (
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
        "WIDTH 5\nHEIGHT 1\nPOINTS 5\nDATA ascii\n"
    )
    path = tmp_path / "scan.pcd"
    path.write_text(header + "\n".join(rows) + "\n", encoding="ascii")
    scan = load_scan(path, frame_id="lidar")
    assert scan.frame_id == "lidar"
    assert scan.n_beams == 5
    assert scan.angle_min_rad == pytest.approx(math.radians(-10.0), abs=1e-6)
    assert scan.angle_increment_rad == pytest.approx(math.radians(5.0), abs=1e-6)
    assert math.isnan(scan.ranges_m[2])
    assert scan.ranges_m[[0, 1, 3, 4]] == pytest.approx([2.0, 2.1, 2.3, 2.4], abs=1e-6)


def test_unknown_scan_suffix_is_a_format_error(tmp_path: Path) -> None:
    path = tmp_path / "scan.csv"
    path.write_text("1,2,3\n", encoding="ascii")
    with pytest.raises(FormatError, match=r"suffix '\.csv'; supported: \.json, \.pcd"):
        load_scan(path)
