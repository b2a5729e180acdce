"""Scan JSON: one ``sensor_msgs/LaserScan`` as a JSON object, with ROS's field names.

Layout (``header`` and ``intensities`` optional; other LaserScan fields such as
``time_increment`` and ``scan_time`` are accepted and ignored)::

    {"header": {"stamp": 1718000000.25, "frame_id": "laser"},
     "angle_min": -1.5708, "angle_max": 1.5708, "angle_increment": 0.008727,  # radians
     "range_min": 0.02, "range_max": 30.0,                                    # metres
     "ranges": [1.52, 1.51, null, ...],                                       # metres
     "intensities": [...]}

``ranges`` entries that are ``null`` (JSON has no NaN) are read as NaN, i.e. no return.
``header.stamp`` is seconds as a number, or ROS 1 ``{"secs", "nsecs"}``, or ROS 2
``{"sec", "nanosec"}``. ``angle_max`` must agree with the number of ranges: drivers differ
on whether it is the last beam's bearing or one increment past it, so a difference of up to
one increment is accepted and anything larger is a :class:`~lcfusion.errors.FormatError`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError, field_validator

from lcfusion.adapters.formats._io import read_text
from lcfusion.core.types import LaserScan
from lcfusion.errors import FormatError, ScanError, describe_validation_error

__all__ = ["load_scan_json", "parse_scan_json", "save_scan_json", "scan_to_json_dict"]


# Strict: JSON numbers only, so `true` is not a range of 1 m nor "1.5" a number.
class _Stamp(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    secs: int | None = None
    nsecs: int | None = None
    sec: int | None = None
    nanosec: int | None = None

    def seconds(self) -> float:
        if self.secs is not None:
            return self.secs + (self.nsecs or 0) * 1e-9
        if self.sec is not None:
            return self.sec + (self.nanosec or 0) * 1e-9
        raise ValueError("stamp needs 'secs'/'nsecs' (ROS 1) or 'sec'/'nanosec' (ROS 2)")


class _Header(BaseModel):
    model_config = ConfigDict(extra="ignore", strict=True)

    stamp: float | _Stamp = 0.0
    frame_id: str = "laser"


class _ScanJson(BaseModel):
    model_config = ConfigDict(extra="ignore", strict=True)

    header: _Header = _Header()
    angle_min: float
    angle_max: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: list[float | None]
    intensities: list[float] | None = None

    @field_validator("angle_min", "angle_max", "angle_increment", "range_min", "range_max")
    @classmethod
    def _finite(cls, value: float) -> float:
        if not math.isfinite(value):
            raise ValueError(f"must be finite, got {value}")
        return value


def parse_scan_json(data: object, source: str = "scan JSON") -> LaserScan:
    """Build a :class:`LaserScan` from a decoded scan JSON object.

    Raises:
        FormatError: a missing or malformed field, ``angle_max`` inconsistent with the number
            of ranges, or values no scan can have; ``source`` and the field are named.
    """
    if not isinstance(data, dict):
        raise FormatError(
            f"{source} must be a JSON object with LaserScan fields, got {type(data).__name__}"
        )
    try:
        content = _ScanJson.model_validate(data)
        stamp = content.header.stamp
        stamp_s = stamp if isinstance(stamp, float) else stamp.seconds()
    except (ValidationError, ValueError) as err:
        detail = (
            describe_validation_error(err)
            if isinstance(err, ValidationError)
            else f"field 'header': {err}"
        )
        raise FormatError(f"{source}: {detail}") from err
    n = len(content.ranges)
    if n == 0:
        raise FormatError(f"{source}: field 'ranges' is empty")
    increment = content.angle_increment
    if increment == 0.0:
        raise FormatError(f"{source}: field 'angle_increment' must be non-zero, got 0.0")
    last = content.angle_min + (n - 1) * increment
    if abs(content.angle_max - last) > abs(increment) * (1.0 + 1e-6) + 1e-9:
        implied = round((content.angle_max - content.angle_min) / increment) + 1
        raise FormatError(
            f"{source}: field 'angle_max' = {content.angle_max} disagrees with the {n} ranges: "
            f"angle_min + (n - 1) * angle_increment = {last} (angle_max implies {implied} beams)"
        )
    ranges = np.array([np.nan if r is None else r for r in content.ranges], dtype=np.float64)
    intensities = None
    if content.intensities:
        intensities = np.asarray(content.intensities, dtype=np.float64)
        if intensities.size != n:
            raise FormatError(
                f"{source}: field 'intensities' has {intensities.size} values but 'ranges' has {n}"
            )
    try:
        return LaserScan(
            stamp_s=float(stamp_s),
            frame_id=content.header.frame_id,
            angle_min_rad=content.angle_min,
            angle_increment_rad=increment,
            range_min_m=content.range_min,
            range_max_m=content.range_max,
            ranges_m=ranges,
            intensities=intensities,
        )
    except ScanError as err:
        raise FormatError(f"{source}: {err}") from err


def load_scan_json(path: str | Path) -> LaserScan:
    """Read a scan JSON file (see the module docstring).

    Raises:
        FormatError: the file is missing, is not JSON, or is not a valid LaserScan (the
            message names the file and the field).
    """
    file = Path(path)
    text = read_text(file, "scan")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise FormatError(f"scan file {file} is not valid JSON: {err}") from err
    except RecursionError as err:
        raise FormatError(f"scan file {file} nests its JSON too deeply to be a scan") from err
    return parse_scan_json(data, f"scan file {file}")


def _json_number(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def scan_to_json_dict(scan: LaserScan) -> dict[str, object]:
    """The scan JSON object of ``scan``; non-finite ranges (NaN, ±inf) become ``null``."""
    data: dict[str, object] = {
        "header": {"stamp": scan.stamp_s, "frame_id": scan.frame_id},
        "angle_min": scan.angle_min_rad,
        "angle_max": scan.angle_max_rad,
        "angle_increment": scan.angle_increment_rad,
        "range_min": scan.range_min_m,
        "range_max": scan.range_max_m,
        "ranges": [_json_number(r) for r in scan.ranges_m.tolist()],
    }
    if scan.intensities is not None:
        data["intensities"] = [float(i) for i in scan.intensities.tolist()]
    return data


def save_scan_json(scan: LaserScan, path: str | Path) -> Path:
    """Write ``scan`` as a scan JSON file and return its path (parents are created).

    Raises:
        FormatError: the file cannot be written.
    """
    file = Path(path)
    try:
        file.parent.mkdir(parents=True, exist_ok=True)
        file.write_text(json.dumps(scan_to_json_dict(scan), allow_nan=False), encoding="utf-8")
    except OSError as err:
        raise FormatError(f"cannot write scan file {file}: {err.strerror}") from err
    return file
