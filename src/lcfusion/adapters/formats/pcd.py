"""PCD point clouds (Point Cloud Library format, v0.7): reading x, y, z, and turning a
planar cloud into a :class:`~lcfusion.core.types.LaserScan`.

Supported: ``DATA ascii`` and ``DATA binary`` with any fields, as long as ``x``, ``y`` and
``z`` are present (other fields such as ``rgb`` or ``intensity`` are read and dropped).
``binary_compressed`` is refused with a :class:`FormatError`. Points that are exactly
(0, 0, 0) or non-finite are the invalid returns of a 2D lidar exported to PCD (as in the ACFR
calibration set) and are dropped by :func:`load_pcd_points` unless ``keep_invalid`` is set.

Example::

    points = load_pcd_points("scan.pcd")                # (N, 3) float64, metres, laser frame
    scan = pcd_to_scan(points, frame_id="laser")        # planar scan binned by bearing
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lcfusion.core.types import FloatArray, LaserScan
from lcfusion.errors import FormatError

__all__ = ["load_pcd_points", "pcd_to_scan"]

_NUMPY_TYPES = {
    ("F", 4): np.float32,
    ("F", 8): np.float64,
    ("I", 1): np.int8,
    ("I", 2): np.int16,
    ("I", 4): np.int32,
    ("I", 8): np.int64,
    ("U", 1): np.uint8,
    ("U", 2): np.uint16,
    ("U", 4): np.uint32,
    ("U", 8): np.uint64,
}


def _split_header(blob: bytes, file: Path) -> tuple[dict[str, list[str]], int]:
    """The header (upper-case keyword → values) and the byte offset of the data."""
    header: dict[str, list[str]] = {}
    offset = 0
    while True:
        end = blob.find(b"\n", offset)
        if end < 0:
            raise FormatError(f"PCD file {file} ends before its DATA line")
        parts = blob[offset:end].decode("ascii", errors="replace").split()
        offset = end + 1
        if parts and not parts[0].startswith("#"):
            header[parts[0].upper()] = parts[1:]
            if parts[0].upper() == "DATA":
                break
    for key in ("FIELDS", "SIZE", "TYPE", "POINTS"):
        if key not in header:
            raise FormatError(f"PCD file {file} has no {key} line in its header")
    return header, offset


def _read_ascii(blob: bytes, columns: list[int], n_points: int, file: Path) -> FloatArray:
    rows = [line.split() for line in blob.decode("ascii", errors="replace").splitlines()]
    rows = [row for row in rows if row]
    if len(rows) != n_points:
        raise FormatError(f"PCD file {file} declares {n_points} points but holds {len(rows)}")
    try:
        return np.array([[float(row[c]) for c in columns] for row in rows], dtype=np.float64)
    except (ValueError, IndexError) as err:
        raise FormatError(f"PCD file {file} has a malformed data row: {err}") from err


def _read_binary(
    blob: bytes, header: dict[str, list[str]], n_points: int, file: Path
) -> FloatArray:
    fields = header["FIELDS"]
    try:
        dtype = np.dtype(
            [
                (name, _NUMPY_TYPES[(kind.upper(), int(size))], (int(count),))
                for name, kind, size, count in zip(
                    fields, header["TYPE"], header["SIZE"], header["COUNT"], strict=True
                )
            ]
        )
    except (KeyError, ValueError) as err:
        raise FormatError(f"PCD file {file} has an unsupported TYPE/SIZE/COUNT: {err}") from err
    if len(blob) < n_points * dtype.itemsize:
        raise FormatError(
            f"PCD file {file} declares {n_points} points of {dtype.itemsize} bytes but holds "
            f"only {len(blob)} bytes of data"
        )
    records = np.frombuffer(blob, dtype=dtype, count=n_points)
    return np.stack([records[name][:, 0].astype(np.float64) for name in ("x", "y", "z")], axis=1)


def load_pcd_points(path: str | Path, keep_invalid: bool = False) -> FloatArray:
    """Read the x, y, z of every point of a PCD file as an (N, 3) float64 array (metres).

    Args:
        path: the ``.pcd`` file.
        keep_invalid: keep (0, 0, 0) and non-finite points (default: drop them).

    Raises:
        FormatError: unreadable file, bad header, no x/y/z field, wrong point count,
            unsupported ``binary_compressed`` data.
    """
    file = Path(path)
    try:
        blob = file.read_bytes()
    except OSError as err:
        raise FormatError(f"cannot read PCD file {file}: {err.strerror}") from err
    header, offset = _split_header(blob, file)
    fields = header["FIELDS"]
    header.setdefault("COUNT", ["1"] * len(fields))
    if not len(fields) == len(header["SIZE"]) == len(header["TYPE"]) == len(header["COUNT"]):
        raise FormatError(f"PCD file {file}: FIELDS, SIZE, TYPE and COUNT disagree in length")
    missing = [name for name in ("x", "y", "z") if name not in fields]
    if missing:
        raise FormatError(f"PCD file {file} lacks field(s) {missing}; it has {fields}")
    try:
        n_points = int(header["POINTS"][0])
        counts = [int(c) for c in header["COUNT"]]
    except (ValueError, IndexError) as err:
        raise FormatError(f"PCD file {file} has a malformed POINTS or COUNT line") from err
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int).tolist()
    columns = [starts[fields.index(name)] for name in ("x", "y", "z")]
    data_kind = header["DATA"][0].lower() if header["DATA"] else ""
    if data_kind == "ascii":
        values = _read_ascii(blob[offset:], columns, n_points, file)
    elif data_kind == "binary":
        values = _read_binary(blob[offset:], header, n_points, file)
    else:
        raise FormatError(
            f"PCD file {file}: DATA {data_kind!r} is not supported (use ascii or binary)"
        )
    values = values.reshape(-1, 3)
    if keep_invalid:
        return values
    valid = np.all(np.isfinite(values), axis=1) & np.any(values != 0.0, axis=1)
    result: FloatArray = values[valid]
    return result


def pcd_to_scan(
    points_m: FloatArray,
    angle_increment_rad: float | None = None,
    frame_id: str = "laser",
    stamp_s: float = 0.0,
    range_min_m: float = 0.0,
    range_max_m: float | None = None,
) -> LaserScan:
    """Turn planar laser-frame points (N, 3) into a :class:`LaserScan` by binning bearings.

    Beam ``i`` covers bearing ``angle_min + i·increment`` (±half an increment) with
    ``angle_min`` the smallest point bearing; the nearest point of a bin gives its range and
    empty bins are NaN. The z coordinate is ignored (the scan plane is z = 0).

    Args:
        points_m: (N, 3) or (N, 2) points in the laser frame, metres.
        angle_increment_rad: beam spacing; default the median spacing of the sorted bearings.
        frame_id: the scan's frame name.
        stamp_s: the scan's stamp, seconds.
        range_min_m: the scan's minimum valid range, metres.
        range_max_m: the scan's maximum valid range (default: the largest range, plus 1 mm).

    Raises:
        FormatError: wrong shape, fewer than 2 valid points, or a non-positive increment.
    """
    pts = np.asarray(points_m, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3):
        raise FormatError(f"points_m must be (N, 2) or (N, 3), got shape {pts.shape}")
    pts = pts[:, :2]
    valid = np.all(np.isfinite(pts), axis=1) & np.any(pts != 0.0, axis=1)
    pts = pts[valid]
    if pts.shape[0] < 2:
        raise FormatError(f"a scan needs at least 2 valid points, got {pts.shape[0]}")
    ranges = np.hypot(pts[:, 0], pts[:, 1])
    bearings = np.arctan2(pts[:, 1], pts[:, 0])
    if angle_increment_rad is None:
        steps = np.diff(np.sort(bearings))
        steps = steps[steps > 1e-9]
        if steps.size == 0:
            raise FormatError("all points share one bearing; cannot infer angle_increment_rad")
        angle_increment_rad = float(np.median(steps))
    if not math.isfinite(angle_increment_rad) or angle_increment_rad <= 0.0:
        raise FormatError(f"angle_increment_rad must be positive, got {angle_increment_rad}")
    angle_min = float(bearings.min())
    bins = np.rint((bearings - angle_min) / angle_increment_rad).astype(np.int64)
    n_beams = int(bins.max()) + 1
    scan_ranges = np.full(n_beams, np.inf)
    np.minimum.at(scan_ranges, bins, ranges)
    scan_ranges[np.isinf(scan_ranges)] = np.nan
    top = float(ranges.max()) + 1e-3 if range_max_m is None else range_max_m
    return LaserScan(
        stamp_s=stamp_s,
        frame_id=frame_id,
        angle_min_rad=angle_min,
        angle_increment_rad=angle_increment_rad,
        range_min_m=range_min_m,
        range_max_m=top,
        ranges_m=scan_ranges,
    )
