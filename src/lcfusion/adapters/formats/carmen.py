"""Reader for CARMEN laser logs (``FLASER`` lines), plain or gzip-compressed.

A ``FLASER`` line reads::

    FLASER n r_1 … r_n x y theta odom_x odom_y odom_theta timestamp hostname logger_timestamp

with ranges in metres, the first beam at −90° and the n beams spanning 180° (CARMEN's front
laser). ``x y theta`` is the (in corrected logs: scan-matched) pose of the laser in the world
frame, metres and radians. Maximum-range readings (≥ ``max_range_m``) are kept in the scan but
fall outside its ``range_max_m`` and are dropped by :func:`~lcfusion.core.geometry.scan_to_points`.
"""

from __future__ import annotations

import gzip
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lcfusion.core.types import LaserScan, Pose2D
from lcfusion.errors import FormatError

__all__ = ["CarmenScan", "read_carmen_flaser"]


@dataclass(frozen=True, eq=False)
class CarmenScan:
    """One ``FLASER`` record: the scan, the laser's world pose and its raw odometry pose."""

    scan: LaserScan
    pose: Pose2D
    odom_pose: Pose2D
    line_number: int


def _parse_line(fields: list[str], line_number: int, path: Path, max_range_m: float) -> CarmenScan:
    try:
        n = int(fields[1])
        if n < 2:
            raise ValueError(f"need at least 2 beams, got {n}")
        if len(fields) < 2 + n + 7:
            raise ValueError(f"{n} beams announced but the line has only {len(fields)} fields")
        ranges = np.array([float(v) for v in fields[2 : 2 + n]])
        x, y, theta, ox, oy, otheta, stamp = (float(v) for v in fields[2 + n : 2 + n + 7])
    except ValueError as err:
        raise FormatError(f"{path}:{line_number}: malformed FLASER line: {err}") from err
    increment = math.pi / (n - 1)
    scan = LaserScan(
        stamp_s=stamp,
        frame_id="laser",
        angle_min_rad=-math.pi / 2,
        angle_increment_rad=increment,
        range_min_m=0.0,
        # Readings at the maximum range mean "no return"; keep them below the valid limit.
        range_max_m=math.nextafter(max_range_m, 0.0),
        ranges_m=ranges,
    )
    return CarmenScan(scan, Pose2D(x, y, theta), Pose2D(ox, oy, otheta), line_number)


def read_carmen_flaser(path: str | Path, max_range_m: float = 50.0) -> Iterator[CarmenScan]:
    """Stream the ``FLASER`` records of a CARMEN log (``.log`` or ``.log.gz``).

    Args:
        path: the log file.
        max_range_m: readings at or beyond this range (metres) are treated as no-return.

    Raises:
        FormatError: the file is missing, not a CARMEN log, or a ``FLASER`` line is malformed.
    """
    path = Path(path)
    if not path.is_file():
        raise FormatError(f"CARMEN log not found: {path}")
    opener = gzip.open if path.suffix == ".gz" else open
    try:
        with opener(path, "rt", encoding="ascii", errors="replace") as handle:
            for line_number, line in enumerate(handle, start=1):
                if line.startswith("FLASER"):
                    yield _parse_line(line.split(), line_number, path, max_range_m)
    except (OSError, EOFError) as err:
        raise FormatError(f"cannot read CARMEN log {path}: {err}") from err
